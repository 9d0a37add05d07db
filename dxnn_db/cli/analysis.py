"""`dxnn sql`, `lineage`, `report`, `export-phylogeny`: ask the database and look at a run."""

from __future__ import annotations

from pathlib import Path

import click

from .common import db_option, echo_json, format_option, opened

NULL = "NULL"


def _plain(value):
    """A value as JSON can hold it: numbers stay numbers, the rest becomes text."""
    import datetime
    import decimal

    if isinstance(value, decimal.Decimal):  # PostgreSQL's NUMERIC (e.g. AVG of integers)
        return float(value)
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    if isinstance(value, bytes | memoryview):
        return bytes(value).hex()
    return value


def _cell(value) -> str:
    """A value as table or CSV text (JSON columns as JSON text on both back ends)."""
    import json

    value = _plain(value)
    if value is None:
        return ""
    if isinstance(value, dict | list):
        return json.dumps(value, sort_keys=True)
    return str(value)


def _print_result(columns: list[str], rows: list[tuple], output: str) -> None:
    if output == "json":
        echo_json([{c: _plain(v) for c, v in zip(columns, row, strict=True)} for row in rows])
        return
    if output == "csv":
        import csv
        import sys

        writer = csv.writer(sys.stdout, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([[_cell(v) for v in row] for row in rows])
        return
    from ..analysis.tables import format_table

    if not columns:
        click.echo("(no result)")
        return

    def shown(value) -> str:
        value = _plain(value)
        if value is None:
            return NULL
        return f"{value:.6g}" if isinstance(value, float) else _cell(value)

    text_columns = tuple(
        i for i in range(len(columns)) if any(isinstance(row[i], str) for row in rows)
    )
    click.echo(format_table(columns, [[shown(v) for v in row] for row in rows], text_columns))
    click.echo(f"({len(rows)} row{'' if len(rows) == 1 else 's'})")


def _parameters(params: tuple[str, ...]) -> dict[str, str]:
    from ..errors import UserError

    values = {}
    for item in params:
        name, equals, value = item.partition("=")
        if not equals or not name:
            raise UserError(f"-p {item!r}: expected NAME=VALUE, e.g. -p serial=12")
        values[name.strip()] = value
    return values


def _print_listing(output: str = "table") -> None:
    from ..analysis.ready import QUERIES, VIEWS
    from ..analysis.tables import format_table

    if output == "json":
        echo_json(
            {
                "views": [{"view": v, "answers": what} for v, what in VIEWS.items()],
                "queries": [
                    {"query": q.name, "parameters": list(q.parameters), "answers": q.description}
                    for q in QUERIES.values()
                ],
            }
        )
        return

    click.echo("views (SELECT … FROM name):")
    click.echo(format_table(["view", "what it answers"], list(VIEWS.items()), left=(0, 1)))
    click.echo("\nready queries (dxnn sql NAME -p key=value …):")
    rows = [
        [q.name, " ".join(f"{p}=" for p in q.parameters), q.description] for q in QUERIES.values()
    ]
    click.echo(format_table(["query", "parameters", "what it answers"], rows, left=(0, 1, 2)))
    click.echo("\ndocs/queries.md shows each on a real run.")


@click.command(name="sql")
@click.argument("statement", required=False)
@click.option(
    "--format",
    "output",
    type=click.Choice(["table", "csv", "json"]),
    default="table",
    show_default=True,
)
@click.option("--list", "listing", is_flag=True, help="Name the views and ready queries.")
@click.option(
    "-p",
    "--param",
    "params",
    multiple=True,
    metavar="NAME=VALUE",
    help="A parameter of a ready query (STATEMENT is then the query's name).",
)
@db_option
def sql(statement, output, listing, params, db_url) -> None:
    """Run one read-only SQL STATEMENT (or a ready query by name) and print its rows.

    The database is opened read-only: a statement that would write is refused and changes
    nothing. Views and ready queries: dxnn sql --list.
    """
    from ..analysis.ready import QUERIES
    from ..analysis.sql import run_ready_query, run_sql
    from ..errors import UserError

    if listing:
        _print_listing(output)
        return
    if statement is None:
        raise UserError('no SQL given: dxnn sql "SELECT …", or dxnn sql --list')
    name = statement.strip()
    if name in QUERIES:
        result = run_ready_query(db_url, name, _parameters(params))
    elif params:
        raise UserError(
            f"-p sets a ready query's parameters; {name[:40]!r} is not one of {', '.join(QUERIES)}"
        )
    else:
        result = run_sql(db_url, statement)
    _print_result(result.columns, result.rows, output)


def _operators_text(operators: list[str]) -> str:
    counts: dict[str, int] = {}
    for name in operators:
        counts[name] = counts.get(name, 0) + 1
    return ", ".join(f"{n}×{c}" if c > 1 else n for n, c in counts.items()) or "(seed)"


def _number(value, digits: str = ".5g") -> str:
    return "-" if value is None else format(value, digits)


@click.command()
@click.argument("agent")
@click.option(
    "--png",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Draw the line to this PNG: fitness and neurons by generation, operators noted.",
)
@click.option(
    "--tree",
    type=click.IntRange(1, 2**31 - 1),  # generations: a 32-bit column
    metavar="N",
    help="With --png: draw the family tree of the population's last N generations instead.",
)
@format_option
@db_option
def lineage(agent, png, tree, output, db_url) -> None:
    """The ancestor line of AGENT (POPULATION/SERIAL, or POPULATION for its champion), oldest
    first: each step's operators, fitness at birth, gain over its parent, and size."""
    from ..analysis.queries import find_agent
    from ..analysis.ready import family, lineage_steps
    from ..errors import UserError

    if tree is not None and png is None:
        raise UserError("--tree N draws a picture: give the file with --png FILE.png")
    if png is not None:
        from ..analysis.plots import require_plotting

        require_plotting("dxnn lineage --png")  # before any work
        from ..portable import check_writable

        check_writable(png)
    store = opened(db_url)
    with store.read() as session:
        population, row = find_agent(session, agent)
        label = f"{population.name}/{row.serial}"
        steps = lineage_steps(session, population.name, row.serial)
        agents = family(session, population.name, tree) if tree is not None else None
    if png is not None:
        from ..analysis import trees

        if agents is not None:
            trees.family_tree_plot(
                agents,
                png,
                title=f"{population.name}: the last {tree} generations",
                mark=(row.serial, label),
            )
        else:
            trees.lineage_plot(steps, png, title=f"Lineage of {label}, oldest first")
    if output == "json":
        echo_json(steps)
    else:
        from ..analysis.tables import format_table

        founder = steps[0]
        click.echo(
            f"lineage of {label}: {len(steps) - 1} ancestors, founder "
            f"{population.name}/{founder['serial']} (born in generation "
            f"{founder['born_generation']})"
        )
        header = ["gen", "serial", "fitness", "gain", "neurons", "synapses", "operators"]
        rows = [
            [
                s["born_generation"],
                s["serial"],
                _number(s["fitness"]),
                _number(s["gain"], "+.3g"),
                s["neurons"],
                "-" if s["synapses"] is None else s["synapses"],
                _operators_text(s["operators"]),
            ]
            for s in steps
        ]
        click.echo(format_table(header, rows, left=(6,)))
    if png is not None:
        what = f"family tree of the last {tree} generations" if tree else "lineage"
        click.echo(f"wrote the {what} to {png}", err=output == "json")


@click.command()
@click.argument("name")
@click.option(
    "-o",
    "--output",
    "directory",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Folder for the PNGs and index.html (made if missing).",
)
@db_option
def report(name, directory, db_url) -> None:
    """Write population NAME's report: fitness, neurons and diversity vs evaluations and
    generations, operator effects, the champion's network and lineage, and index.html."""
    from ..analysis.plots import require_plotting
    from ..analysis.run_report import write_run_report

    require_plotting("dxnn report")  # before any work
    store = opened(db_url)
    page, figures = write_run_report(store, name, directory)
    click.echo(f"wrote {len(figures)} figures to {directory} and the page {page}")


@click.command(name="export-phylogeny")
@click.argument("name")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="CSV file to write.",
)
@db_option
def export_phylogeny(name, output, db_url) -> None:
    """Write population NAME's family tree as an ALife Data Standards phylogeny CSV (id,
    ancestor_list, origin_time, destruction_time, fitness, neurons, species)."""
    from ..analysis.phylogeny import write_phylogeny

    store = opened(db_url)
    with store.read() as session:
        count = write_phylogeny(session, name, output)
    click.echo(f"wrote {count} agents of {name} to {output}")
