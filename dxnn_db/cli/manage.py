"""`dxnn delete`, `rename`: remove a population with everything that belongs to it, or rename it."""

from __future__ import annotations

import sys

import click

from .common import db_option, echo_json, format_option, opened


@click.command()
@click.argument("name")
@click.option("--yes", "-y", is_flag=True, help="Do not ask for confirmation.")
@format_option
@db_option
def delete(name, yes, output, db_url) -> None:
    """Delete population NAME and every row that belongs to it (agents, genotypes, history,
    statistics, world checkpoints, its queue jobs), in one transaction. Refused while a process
    runs it. Asks first (--yes skips it); declined: exit status 1, nothing deleted."""
    from ..models.housekeeping import delete_population, population_size_of

    store = opened(db_url)
    size = population_size_of(store, name)
    if not yes and not _confirmed(
        f"delete population {name} ({size['agents']:,} agents, generation "
        f"{size['generation']}, {size['evaluations']:,} evaluations)? It cannot be undone"
    ):
        newline = "" if sys.stdin.isatty() else "\n"  # piped input is not echoed
        click.echo(f"{newline}{name} not deleted", err=True)
        click.get_current_context().exit(1)
    deleted = delete_population(store, name)
    if output == "json":
        echo_json({"deleted": deleted.name, "rows": deleted.rows})
        return
    counts = ", ".join(f"{count:,} {table}" for table, count in deleted.rows.items())
    click.echo(f"deleted population {deleted.name}: {deleted.total:,} rows ({counts})")


def _confirmed(question: str) -> bool:
    """A yes to `question` on stderr; no answer (the end of the input) is a no."""
    try:
        return click.confirm(question, err=True)
    except click.Abort:
        return False


@click.command()
@click.argument("old")
@click.argument("new")
@db_option
def rename(old, new, db_url) -> None:
    """Rename population OLD to NEW (refused if NEW exists, or while a process runs OLD)."""
    from ..models.housekeeping import rename_population

    store = opened(db_url)
    rename_population(store, old, new)
    click.echo(f"renamed population {old} to {new}")
