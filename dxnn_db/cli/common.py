"""Options and helpers shared by the command modules.

Command modules import only click at the top; what a command needs is imported when it runs, so
`dxnn --help`, `dxnn --version` and `dxnn list` start without numba, Alembic or matplotlib.
"""

from __future__ import annotations

import json
import time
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
# The options of the commands that run populations (run, init, resume) and of the benchmark
# batches (bench …), each declared once.
name_option = click.option("--name", help="Population name (default: the next free SCAPE-N).")
seed_option = click.option(
    "--seed", type=int, help="Seed of every random stream (default: random, stored)."
)
workers_option = click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=1,
    show_default=True,
    help="Processes tuning agents in parallel (the result does not depend on it).",
)
executor_option = click.option(
    "--executor",
    type=click.Choice(["local", "queue"]),
    default="local",
    show_default=True,
    help="local: tune in this machine's processes (--workers); queue: defer the tuning to "
    "`dxnn worker` processes on any machine through the job queue in the database (PostgreSQL "
    "only; --workers is then unused). The result is the same.",
)
batch_seed_option = click.option(
    "--seed",
    type=click.IntRange(0),
    default=1,
    show_default=True,
    help="Seed of the first run; run i uses seed + i.",
)
batch_workers_option = click.option(
    "--workers",
    type=click.IntRange(1, 256),
    default=2,
    show_default=True,
    help="Runs in parallel (one process each).",
)
batch_executor_option = click.option(
    "--executor",
    type=click.Choice(["local", "queue"]),
    default="local",
    show_default=True,
    help="local: runs in this machine's processes (--workers); queue: one job per run for "
    "`dxnn worker` processes on any machine (PostgreSQL only; --workers is then unused).",
)
format_option = click.option(
    "--format", "output", type=click.Choice(["table", "json"]), default="table", show_default=True
)


@cache
def console() -> Console:
    from rich.console import Console

    return Console(highlight=False)


def batch_progress(quiet: bool, *, time_remaining: bool = False):
    """A benchmark batch's progress bar: description, bar, done/total, time elapsed (and the
    estimate of what remains); hidden by --quiet, gone when the batch is."""
    if quiet:  # nothing to show: rich's import (30 ms) is skipped too
        return _NoProgress()
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn()]
    columns += [TimeElapsedColumn(), *([TimeRemainingColumn()] if time_remaining else [])]
    return Progress(*columns, console=console(), disable=quiet, transient=True)


class _NoProgress:
    """A hidden progress bar: what the batches call on one, doing nothing."""

    def __enter__(self) -> _NoProgress:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def add_task(self, *args, **kwargs) -> int:
        return 0

    def update(self, *args, **kwargs) -> None:
        return None

    advance = update


def echo_json(value) -> None:
    click.echo(json.dumps(value, indent=1, default=str))


# Which commands may make a database that does not exist, and which only read one (a SQLite file
# opened read-only: they change nothing, and work on a read-only file or filesystem). Any other
# command writes an existing database. Keyed by the command path after `dxnn`.
CREATING = {"run", "init", "import", "db upgrade", "bench", "worker"}
# ... but only on PostgreSQL: SQLite has no job queue, so a worker gets its SQLite store unopened
# and refuses it itself (the file is neither made nor touched).
POSTGRESQL_ONLY = {"worker"}
READING = {
    "list",
    "status",
    "show",
    "export",
    "sql",
    "lineage",
    "report",
    "export-phylogeny",
    "eval",
    "replay",
    "db check",
    "db current",
}
_last_store: Store | None = None  # the store the running command opened (fault messages name it)


def database_mode(command: str) -> str:
    """READ, WRITE or CREATE (dxnn_db/store) for a command path such as "db check"."""
    from ..store import CREATE, READ, WRITE

    words = command.split()
    for size in range(len(words), 0, -1):  # "bench dpb" is "bench"
        name = " ".join(words[:size])
        if name in READING:
            return READ
        if name in CREATING:
            return CREATE
    return WRITE


def _command() -> str:
    context = click.get_current_context(silent=True)
    path = context.command_path.split(maxsplit=1)[1:] if context is not None else []
    return path[0] if path else ""


def opened(db_url: str | None, *, read_only: bool = False) -> Store:
    """The store, checked and at the current schema (created at head when new, by the commands
    that may create one); its connections are closed when the command ends. `read_only`: opened
    for reading whatever the command (e.g. `bench flatland --report-only`)."""
    from ..store import READ, Store

    command = _command()
    store = _closing(Store(db_url, READ if read_only else database_mode(command)))
    if command in POSTGRESQL_ONLY and store.backend == "sqlite":
        return store  # unopened: the command refuses SQLite in its own words
    store.check_connection()
    store.ensure_schema()
    return store


def connected(db_url: str | None) -> Store:
    """The store, connected but with its schema unchecked (for the commands that manage it)."""
    from ..store import Store

    store = _closing(Store(db_url, database_mode(_command())))
    store.check_connection()
    return store


def last_store() -> Store | None:
    return _last_store


def _closing(store: Store) -> Store:
    global _last_store
    _last_store = store
    context = click.get_current_context(silent=True)
    if context is not None:
        context.call_on_close(store.dispose)
    return store


def db_hint(db_url: str | None) -> str:
    """' --db URL' for the hints a command prints, when the user gave --db on the command line
    (from $DXNN_DB or the default, the same command finds the same database without it)."""
    import shlex

    from click.core import ParameterSource

    context = click.get_current_context(silent=True)
    given = context is not None and (
        context.get_parameter_source("db_url") == ParameterSource.COMMANDLINE
    )
    return f" --db {shlex.quote(db_url)}" if given and db_url else ""


def comma_choices(text: str, known, what: str, option: str) -> tuple[str, ...]:
    """A bench's comma-separated subset of `known` (its methods or settings), in the order
    given; a click usage error names the unknown ones and the choices."""
    chosen = tuple(item.strip() for item in text.split(",") if item.strip())
    unknown = [item for item in chosen if item not in known]
    if unknown or not chosen:
        raise click.BadParameter(
            f"unknown {what} {', '.join(unknown) or '(none)'}: choose from {', '.join(known)}",
            param_hint=option,
        )
    return chosen


# How often a batch's bar of evaluations reads the runs' counts (each run writes its own at each
# checkpoint: long runs, e.g. Flatland's, show progress between the ends of runs).
POLL_SECONDS = 2.0


def helpers_ahead(workers: int, executor: str, warm) -> None:
    """With helper processes to come, start their fork server now, before this process imports
    the store and the driver: its preload (the same imports, and `warm`'s (scape, Config) kernels)
    then overlaps this process's instead of delaying the first helper (benchmarks/workers.py)."""
    if workers > 1 and executor == "local":
        from ..evolution.processes import helper_context

        helper_context(warm)


def run_batches(
    store,
    batches,
    workers: int,
    quiet: bool,
    executor: str = "local",
    *,
    evaluations: bool = False,
    on_idle=None,
) -> float:
    """Run the batches (`dxnn bench`) with a progress bar, of runs done (and solved) or, with
    `evaluations`, of the runs' evaluations against their budgets; returns the wall time.
    `on_idle`: experiments.run's."""
    import threading

    from ..evolution import experiments
    from ..models.populations import evaluations_of

    if executor == "queue":
        from ..evolution.queue import require_queue

        require_queue(store)
    names = [name for batch in batches for name in batch.names]
    started = time.perf_counter()
    solved = 0
    with batch_progress(quiet, time_remaining=evaluations) as bar:
        done = len(names) - sum(len(experiments.prepare(store, batch)) for batch in batches)
        if evaluations:
            total = sum(batch.config.max_evaluations * len(batch.seeds) for batch in batches)
            task = bar.add_task("", total=total, completed=evaluations_of(store, names))
        else:
            task = bar.add_task("", total=len(names), completed=done)

        def describe() -> str:
            if evaluations:
                return f"evaluations ({done}/{len(names)} runs done)"
            return f"runs ({solved} solved)"

        bar.update(task, description=describe())

        def on_done(summary, seconds):
            nonlocal done, solved
            done += 1
            solved += summary.outcome == "solved"
            bar.update(task, advance=0 if evaluations else 1, description=describe())

        stop = threading.Event()

        def poll() -> None:
            while not stop.wait(POLL_SECONDS):
                bar.update(task, completed=evaluations_of(store, names))

        poller = threading.Thread(target=poll, daemon=True) if evaluations and not quiet else None
        if poller:
            poller.start()
        try:
            experiments.run(store, batches, workers, on_done, executor, on_idle)
        finally:
            stop.set()
            if poller:
                poller.join()
    return time.perf_counter() - started
