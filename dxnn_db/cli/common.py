"""Options and helpers shared by the command modules.

Command modules import only click at the top; what a command needs is imported when it runs, so
`dxnn --help`, `dxnn --version` and `dxnn list` start without numba, Alembic or matplotlib.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import click

if TYPE_CHECKING:
    from rich.console import Console

    from ..store import Store

db_option = click.option(
    "--db",
    "db_url",
    metavar="URL",
    envvar="DXNN_DB",
    default=None,
    help="Database URL (default: $DXNN_DB, else sqlite:///dxnn.sqlite).",
)
config_option = click.option(
    "--config", "config_file", type=click.Path(path_type=Path), help="TOML configuration file."
)
set_option = click.option(
    "--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override one configuration key."
)
format_option = click.option(
    "--format", "output", type=click.Choice(["table", "json"]), default="table", show_default=True
)


@cache
def console() -> Console:
    from rich.console import Console

    return Console(highlight=False)


def echo_json(value) -> None:
    click.echo(json.dumps(value, indent=1, default=str))


def opened(db_url: str | None) -> Store:
    """The store, checked and at the current schema (created at head when new); its connections
    are closed when the command ends."""
    from ..store import open_store

    return _closing(open_store(db_url))


def connected(db_url: str | None) -> Store:
    """The store, connected but with its schema unchecked (for the commands that manage it)."""
    from ..store import Store

    store = _closing(Store(db_url))
    store.check_connection()
    return store


def _closing(store: Store) -> Store:
    context = click.get_current_context(silent=True)
    if context is not None:
        context.call_on_close(store.dispose)
    return store
