"""`dxnn db`: schema version, upgrade, integrity check."""

from __future__ import annotations

import click

from .common import connected, db_option, opened


def _migrating(store, direction: str, revision: str):
    """Run store.upgrade/downgrade to `revision`; Alembic's refusal of a revision (unknown, or
    on the wrong side of the current one) becomes one line naming the revisions there are.
    The migration runs in one transaction, so a refused one changes nothing."""
    from alembic.util import CommandError

    from ..errors import UserError
    from ..store import known_revisions

    revisions = ", ".join(["base", *sorted(known_revisions()), "head"])
    if not revision.strip():  # Alembic asserts on it
        raise UserError(f"name a revision to {direction} to: one of {revisions}")
    try:
        return getattr(store, direction)(revision)
    except CommandError as err:
        current = store.revision() or "base"
        detail = str(err).strip().splitlines()[0] if str(err).strip() else "refused"
        raise UserError(
            f"cannot {direction} to revision {revision!r}: {detail} (the revisions: "
            f"{revisions}; this database is at {current})"
        ) from None


@click.group()
def db() -> None:
    """The database itself: schema version, upgrade, integrity check."""


@db.command()
@db_option
def current(db_url: str | None) -> None:
    """Print the database's schema revision and whether it is current."""
    from ..store import SCHEMA_HEAD

    store = connected(db_url)
    revision = store.revision()
    head = SCHEMA_HEAD
    if revision is None:
        state = "empty (created at head when first used)"
    elif revision == head:
        state = "current"
    else:
        state = f"not current: this dxnn_db expects {head}"
    click.echo(f"{store.display_url}: revision {revision or '-'} ({state})")


@db.command()
@db_option
@click.option("--revision", default="head", show_default=True, help="Target revision.")
def upgrade(db_url: str | None, revision: str) -> None:
    """Migrate the schema (a new database is created)."""
    store = connected(db_url)
    before, after = _migrating(store, "upgrade", revision)
    if before == after and revision not in ("head", "heads", after):
        click.echo(
            f"{store.display_url}: at revision {after}, already past {revision}; nothing done "
            f"(`dxnn db downgrade {revision}` migrates back)"
        )
    elif before == after:
        click.echo(f"{store.display_url}: already at revision {after}")
    else:
        click.echo(f"{store.display_url}: upgraded {before or 'empty'} -> {after}")


@db.command()
@db_option
@click.argument("revision")
def downgrade(db_url: str | None, revision: str) -> None:
    """Migrate the schema back to REVISION ('base' drops every dxnn table: data is lost)."""
    store = connected(db_url)
    before, after = _migrating(store, "downgrade", revision)
    click.echo(f"{store.display_url}: downgraded {before} -> {after or 'base'}")


@db.command(name="check")
@db_option
@click.option("--population", metavar="NAME", help="Check one population only.")
@click.pass_context
def check_command(ctx: click.Context, db_url: str | None, population: str | None) -> None:
    """Verify every genotype invariant; exit status 1 when any is violated."""
    from ..analysis.check import INVARIANTS, check

    store = opened(db_url)
    from ..store import damaged, damaged_json

    problem = store.damage()  # the file itself first: SQLite's quick_check reads every page
    if problem is not None:
        raise damaged(store.path, problem)
    with store.read() as session:
        if population is not None:
            from ..analysis.queries import find_population

            find_population(session, population)
        violations = check(session, population)
    for violation in violations:
        click.echo(str(violation))
    scope = f"population {population}" if population else store.display_url
    if not violations and (which := damaged_json(store)) is not None:
        # A JSON value no invariant reads (a run's configuration): SQLite stores any bytes.
        raise damaged(store.path, f"{which} is not valid JSON")
    if violations:
        click.echo(f"{len(violations)} violation(s) in {scope}")
        ctx.exit(1)
    click.echo(f"{scope}: all {len(INVARIANTS)} invariants hold")
