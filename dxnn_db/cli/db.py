"""`dxnn db`: schema version, upgrade, integrity check."""

from __future__ import annotations

import sys

import click

from .common import connected, db_option, opened


def _migrating(store, direction: str, revision: str, call=None):
    """Run store.upgrade/downgrade to `revision` (or `call(store, revision)`, a dry run of it);
    Alembic's refusal of a revision (unknown, or on the wrong side of the current one) becomes
    one line naming the revisions there are. The migration runs in one transaction, so a refused
    one changes nothing."""
    from alembic.util import CommandError

    from ..errors import UserError
    from ..store import known_revisions

    revisions = ", ".join(["base", *sorted(known_revisions()), "head"])
    if not revision.strip():  # Alembic asserts on it
        raise UserError(f"name a revision to {direction} to: one of {revisions}")
    try:
        if call is not None:
            return call(store, revision)
        return getattr(store, direction)(revision)
    except CommandError as err:
        current = store.revision() or "base"
        detail = str(err).strip().splitlines()[0] if str(err).strip() else "refused"
        raise UserError(
            f"cannot {direction} to revision {revision!r}: {detail} (the revisions: "
            f"{revisions}; this database is at {current})"
        ) from None


def _on_a_terminal() -> bool:
    return sys.stdin.isatty()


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
@click.option("--yes", "-y", is_flag=True, help="Do not ask before dropping data.")
def downgrade(db_url: str | None, revision: str, yes: bool) -> None:
    """Migrate the schema back to REVISION ('base' drops every dxnn table). When that drops
    rows, it says how many of each table and asks first (--yes skips it; without a terminal
    --yes is needed); declined: exit status 1, nothing changed."""
    from ..analysis.downgrade import downgrade_loss
    from ..errors import UserError
    from ..store import SCHEMA_HEAD

    store = connected(db_url)
    loss = _migrating(store, "downgrade", revision, downgrade_loss)
    if loss.before == loss.after:
        click.echo(f"{store.display_url}: already at revision {loss.after or 'base'}")
        return
    what = (
        f"downgrading {store.display_url} from {loss.before} to {loss.after or 'base'} drops "
        f"{loss.describe()}"
    )
    if loss.rows and not yes:
        if not _on_a_terminal():
            raise UserError(
                f"{what}; it cannot be undone: run it on a terminal to be asked, or add --yes"
            )
        try:
            agreed = click.confirm(f"{what}. It cannot be undone. Downgrade?", err=True)
        except click.Abort:
            agreed = False
        if not agreed:
            click.echo("not downgraded", err=True)
            click.get_current_context().exit(1)
    before, after = _migrating(store, "downgrade", revision)
    dropped = f", dropped {loss.describe()}" if loss.tables or loss.columns else ""
    click.echo(f"{store.display_url}: downgraded {before} -> {after or 'base'}{dropped}")
    click.echo(
        f"the schema is now behind this dxnn_db ({SCHEMA_HEAD}): other commands refuse the "
        f"database until `dxnn db upgrade --db {store.display_url}`"
    )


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
