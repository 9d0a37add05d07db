"""`dxnn delete`, `rename`: remove a population with everything that belongs to it, or rename it."""

from __future__ import annotations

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
    runs it."""
    from ..models.housekeeping import delete_population, population_size_of

    store = opened(db_url)
    size = population_size_of(store, name)
    if not yes:  # a declined (or unanswered: end of input) confirmation changes nothing
        click.confirm(
            f"delete population {name} ({size['agents']:,} agents, generation "
            f"{size['generation']}, {size['evaluations']:,} evaluations)? It cannot be undone",
            abort=True,
            err=True,
        )
    deleted = delete_population(store, name)
    if output == "json":
        echo_json({"deleted": deleted.name, "rows": deleted.rows})
        return
    counts = ", ".join(f"{count:,} {table}" for table, count in deleted.rows.items())
    click.echo(f"deleted population {deleted.name}: {deleted.total:,} rows ({counts})")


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
