"""`dxnn run`, `resume`, `status`, `list`, `config`: run populations and see where they are."""

from __future__ import annotations

import json
import sys

import click

from .common import (
    config_option,
    console,
    db_hint,
    db_option,
    echo_json,
    executor_option,
    format_option,
    name_option,
    opened,
    seed_option,
    set_option,
    workers_option,
)

progress_option = click.option(
    "--progress",
    type=click.Choice(["auto", "lines", "jsonl", "none"]),
    default="auto",
    show_default=True,
    help="Live view on a terminal, else a line per generation; jsonl: a JSON event per line.",
)


class _Progress:
    """Renders driver events: a live table on a terminal, plain lines or JSON lines otherwise."""

    def __init__(self, mode: str, max_evaluations: int, max_generations: int | None):
        if mode == "auto":
            mode = "live" if sys.stdout.isatty() else "lines"
        self.mode = mode
        self.max_evaluations = max_evaluations
        self.max_generations = max_generations
        self.rows: list[dict] = []
        self.tuned = 0
        self.agents = 0
        self.live = None

    def __enter__(self):
        if self.mode == "live":
            from rich.live import Live

            # Transient: the live table is replaced at the end by the whole table, printed once
            # (a live view taller than the terminal cannot be redrawn in place).
            self.live = Live(self._table(), console=console(), refresh_per_second=4, transient=True)
            self.live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self.live is not None:
            self.live.__exit__(*exc)
            self.live = None
            if self.rows:
                console().print(self._table(last=len(self.rows)))

    def __call__(self, event) -> None:
        if self.mode == "jsonl":
            from ..events import to_dict

            click.echo(json.dumps(to_dict(event), default=str), nl=True)
            sys.stdout.flush()
            return
        from ..events import describe

        kind = event.kind
        if kind == "tuning":
            self.agents, self.tuned = event.agents, 0
        elif kind == "tuned":
            self.tuned += 1
        elif kind == "generation":
            self.rows.append(event)
            if self.mode == "lines":
                click.echo(describe(event))
        elif kind in ("reseeded", "period"):  # a restart; a steady-state run's statistics
            echo = self.live.console.print if self.live is not None else click.echo
            echo(describe(event))
        if self.live is not None:
            self.live.update(self._table(event if kind != "generation" else None))

    def _table(self, current: dict | None = None, last: int | None = None):
        """The generations table: the `last` rows, by default as many as the terminal shows
        below the title, header, caption and borders."""
        from rich.table import Table

        if last is None:
            last = max(1, console().size.height - 8)

        table = Table(
            title=f"max {self.max_evaluations:,} evaluations"
            + ("" if self.max_generations is None else f", {self.max_generations} generations"),
            title_justify="left",
        )
        for column in (
            "generation",
            "evaluations",
            "best fitness",
            "neurons of best",
            "mean neurons",
            "diversity",
        ):  # a narrow terminal folds a cell onto two lines rather than cutting it
            table.add_column(column, justify="right", overflow="fold")
        for e in self.rows[-last:]:
            table.add_row(
                str(e["generation"]),
                f"{e['evaluations']:,}",
                f"{e['best_fitness']:.6g}",
                str(e["champion_neurons"]),
                f"{e['mean_neurons']:.1f}",
                str(e["diversity"]),
            )
        if current is not None and self.agents:
            table.caption = f"tuning: {self.tuned}/{self.agents} agents"
        return table


def _run(
    store, name: str, workers: int, progress: str, executor: str = "local", db: str = ""
) -> None:
    from ..analysis.queries import find_population
    from ..config import from_stored
    from ..errors import Interrupted
    from ..evolution.runs import make_driver
    from ..store import fault_of

    with store.read() as session:
        population = find_population(session, name)
        config = from_stored(population.scape, population.config)
        generations = None if _steady(population.scape) else config.max_generations
    again = f"dxnn resume {name}{db}" + (" --executor queue" if executor == "queue" else "")
    interrupted: KeyboardInterrupt | None = None
    with _Progress(progress, config.max_evaluations, generations) as show:
        try:
            driver = make_driver(store, name, workers=workers, executor=executor, on_event=show)
            summary = driver.run()
        except KeyboardInterrupt as err:  # Ctrl-C, SIGTERM or SIGHUP (cli/main.py)
            interrupted = err  # said once the live view has ended (it would swallow the line)
        except Exception as err:  # a full or read-only disk, the server gone: one line, exit 3
            fault = fault_of(err, store, f"continue with `{again}`")
            if fault is None:
                raise
            raise fault from None
    if interrupted is not None:
        what = f" ({interrupted.name})" if isinstance(interrupted, Interrupted) else ""
        after_caret = "\n" if sys.stderr.isatty() else ""  # a terminal shows ^C first
        click.echo(
            f"{after_caret}interrupted{what}; nothing is lost: continue with `{again}`", err=True
        )
        status = interrupted.status if isinstance(interrupted, Interrupted) else 130
        raise SystemExit(status) from None
    if progress != "jsonl":
        _print_summary(store, summary, steady=driver.kind == "steady", db=db)


def _steady(scape: str) -> bool:
    """Whether runs of `scape` evolve steady-state (Flatland): no generations."""
    from ..sims.registry import scape_spec

    return scape_spec(scape).driver == "steady"


def generations_origin(max_generations, sets, config_file) -> str:
    """Where a new run's max_generations came from, for the refusal."""
    if max_generations:
        return f"--max-generations {max_generations}"
    given = [s for s in sets if s.partition("=")[0].strip() == "max_generations"]
    return f"--set {given[-1]}" if given else f"max_generations in {config_file}"


def _resumable(session, name: str):
    """The population to resume; when there is none, say that a run stopped before its first
    commit (the population and its seed agents are one transaction) leaves nothing to resume."""
    from ..analysis.queries import find_population
    from ..errors import UserError

    try:
        return find_population(session, name)
    except UserError as err:
        raise UserError(
            f"{err}; a `dxnn run … --name {name}` stopped before its first commit (killed while "
            "starting, before its seed agents were stored) leaves nothing to resume: give that "
            "`dxnn run` command again (the same --seed gives the same run)"
        ) from None


def _require_executor(store, executor: str) -> None:
    if executor == "queue":
        from ..evolution.queue import require_queue

        require_queue(store)


def _print_summary(store, summary, steady: bool = False, db: str = "") -> None:
    from ..analysis.queries import find_population
    from ..analysis.status import champion_account, explain_champion, population_rows

    outcome = {
        "solved": "solved",
        "max_evaluations": "stopped at the evaluation limit",
        "max_generations": "stopped at the generation limit",
    }.get(summary.outcome, summary.outcome)
    agent = f"{summary.name}/{summary.champion_serial}"
    with store.read() as session:
        account = champion_account(session, find_population(session, summary.name))
        species = population_rows(session, summary.name)[0]["species_champions"] if steady else []
    why = explain_champion(account)
    champions = (
        "\n".join(  # a run of several species: each one's champion, the run's first
            f"champion {c['champion']} ({c['species']}): fitness {c['fitness']:.6g}, "
            f"{_neurons(c['neurons'])}"
            for c in species
        )
        if len(species) > 1
        else f"champion {agent}: fitness {summary.champion_fitness:.6g}, "
        f"{_neurons(summary.champion_neurons)}"
    )
    click.echo(
        f"{summary.name}: {outcome}"
        + ("" if steady else f" in generation {summary.generation}")
        + f" after {summary.evaluations:,} evaluations\n"
        + champions
        + _report_text(account["champion_test"])
        + (f"\n{why}" if why else "")
        + f"\ninspect it: dxnn show {agent}{db} --tuples    "
        f"export it: dxnn export {agent}{db} -o champion.json"
    )


def _neurons(count: int | None) -> str:
    return f"{count} neuron" + ("" if count == 1 else "s")


def _report_text(test: dict | None) -> str:
    """The champion's stored test figures (e.g. the double pole generalization score)."""
    if not test:
        return ""
    words = {"long_run": "steps balanced", "generalization": "of 625 starts generalize"}
    parts = [f"{value} {words[key]}" for key, value in test.items() if key in words]
    return f" ({', '.join(parts)})" if parts else ""


@click.command()
@click.argument("scape")
@name_option
@seed_option
@config_option
@set_option
@click.option("--max-evaluations", type=click.IntRange(1), help="Stop after N evaluations.")
@click.option(
    "--max-generations",
    type=click.IntRange(1),
    help="Stop after N generations (refused on a steady-state flatland-* run: it has none).",
)
@workers_option
@executor_option
@progress_option
@db_option
def run(
    scape,
    name,
    seed,
    config_file,
    sets,
    max_evaluations,
    max_generations,
    workers,
    executor,
    progress,
    db_url,
) -> None:
    """Evolve a new population on SCAPE (xor, dpb-v, dpb-nv, dpb-nv-damped, …) until solved."""
    from ..config import refuse_generation_limit, resolve
    from ..evolution.initialize import new_population

    overrides = {
        key: value
        for key, value in (
            ("max_evaluations", max_evaluations),
            ("max_generations", max_generations),
        )
        if value
    }
    config = resolve(scape, config_file, sets, overrides)
    refuse_generation_limit(
        scape, config.max_generations, generations_origin(max_generations, sets, config_file)
    )
    store = opened(db_url)
    _require_executor(store, executor)
    name, seed = new_population(store, scape, config, name=name, seed=seed)
    db = db_hint(db_url)
    if progress != "jsonl":
        click.echo(
            f"population {name}: {scape}, seed {seed} (stored; the same seed repeats the run); "
            f"resume it with `dxnn resume {name}{db}`"
        )
    _run(store, name, workers, progress, executor, db)


@click.command()
@click.argument("name")
@click.option(
    "--max-evaluations",
    type=click.IntRange(1),
    help="New evaluation limit (stored; at least what the run has done).",
)
@click.option(
    "--max-generations",
    type=click.IntRange(1),
    help="New generation limit (stored; at least the generations begun; refused on a "
    "steady-state flatland-* run: it has none).",
)
@click.option(
    "--recompute",
    is_flag=True,
    help="With new limits the stored run cannot take exactly (a tuning phase was cut by the old "
    "limit): run it again from its seed under them.",
)
@workers_option
@executor_option
@progress_option
@db_option
def resume(
    name, max_evaluations, max_generations, recompute, workers, executor, progress, db_url
) -> None:
    """Continue population NAME from where it stopped (same result as an uninterrupted run).

    With --max-evaluations / --max-generations: new limits first, for a finished run too; the
    run then ends as one started with them would have (docs/commands.md)."""
    store = opened(db_url)
    _require_executor(store, executor)
    db = db_hint(db_url)
    with store.read() as session:
        population = _resumable(session, name)
        stage, outcome, scape = population.stage, population.outcome, population.scape
        stored_generations = population.config.get("max_generations", 1)
    if max_generations is not None:
        from ..config import refuse_generation_limit

        refuse_generation_limit(
            scape,
            max_generations,
            f"--max-generations {max_generations}",
            stored=stored_generations,
        )
    if max_evaluations is not None or max_generations is not None:
        from ..evolution.extend import extend

        extension = extend(
            store, name, max_evaluations, max_generations, recompute=recompute, db=db
        )
        (evaluations, generations), (before_e, before_g) = (
            extension.limits_after,
            extension.limits_before,
        )
        if progress != "jsonl":
            click.echo(
                f"{name}: limit {evaluations:,} evaluations (was {before_e:,})"
                if _steady(scape)
                else f"{name}: limits {evaluations:,} evaluations, {generations} generations "
                f"(were {before_e:,} and {before_g})"
            )
        stage, outcome = extension.stage_after, extension.outcome_after
        if extension.recomputed and progress != "jsonl":
            click.echo(f"{name}: started again from its seed under the new limits")
        if stage == "done":
            why = (
                "it is solved, and a run started with these limits is solved at the same point"
                if outcome == "solved"
                else f"a run started with these limits ends there too ({outcome})"
            )
            click.echo(f"population {name} stays finished: {why}; `dxnn status {name}{db}`")
            return
    elif recompute:
        from ..errors import UserError

        raise UserError("--recompute goes with new limits: --max-evaluations or --max-generations")
    elif stage == "done":
        if progress == "jsonl":  # the event the run ended with: a jsonl reader sees only JSON
            from ..events import Done, to_dict
            from ..evolution.runs import make_driver

            summary = make_driver(store, name).summary()
            click.echo(json.dumps(to_dict(Done(population=name, **summary.__dict__))))
            return
        limits = "--max-evaluations N" + ("" if _steady(scape) else " --max-generations G")
        click.echo(
            f"population {name} is finished ({outcome}); `dxnn status {name}{db}`; give it "
            f"more with `dxnn resume {name}{db} {limits}`"
        )
        return
    _run(store, name, workers, progress, executor, db)


@click.command()
@click.argument("name", required=False)
@format_option
@db_option
def status(name, output, db_url) -> None:
    """Where populations are (all, or NAME with its configuration and recent generations)."""
    if _no_database_here(db_url):  # nothing is wrong: nothing has been run here yet
        if name is not None:
            from ..errors import UserError

            raise UserError(
                f"no population named {name!r}: there is no dxnn.sqlite here (no --db, no "
                "$DXNN_DB): run from the folder of your runs, or give --db"
            )
        if output == "json":
            echo_json([])
        else:
            click.echo(NOTHING_YET)
        return
    if name is None:
        rows = _population_rows(db_url)
        if output == "json":
            echo_json(rows)
        else:
            _print_populations(rows)
        return
    from ..analysis.queries import find_population
    from ..analysis.status import population_detail

    store = opened(db_url)
    with store.read() as session:
        population = find_population(session, name)
        row = population_detail(session, population)
        if store.backend == "postgresql":  # its jobs in the queue, if it has one
            from ..evolution.queue.status import queue_status

            row["queue"] = queue_status(session.connection(), population.id)
    if output == "json":
        echo_json(row)
        return
    _print_detail(row)


def _print_detail(row: dict) -> None:
    from ..analysis.tables import format_table

    state = row["outcome"] or f"stage {row['stage']}"
    click.echo(
        f"{row['name']}: {row['scape']}, seed {row['seed']}, generation {row['generation']}, "
        f"{state}, {row['evaluations']:,} evaluations, {row['alive']} alive"
        + (f", running ({row['running']})" if row["running"] else "")
    )
    if row["champion"]:
        from ..analysis.status import explain_champion

        fitness = row["champion_fitness"]
        click.echo(
            f"champion {row['champion']}: "
            + ("fitness -" if fitness is None else f"fitness {fitness:.6g}")
            + ("" if row["champion_neurons"] is None else f", {_neurons(row['champion_neurons'])}")
            + _report_text(row["champion_test"])
            + (f", {row['champion_is']}" if row["champion_is"] else "")
        )
        if why := explain_champion(row):
            click.echo(why)
    if row.get("queue"):
        from ..evolution.queue.status import describe

        for line in describe(row["queue"]):
            click.echo(line)
    click.echo(
        "configuration: "
        + ", ".join(f"{key}={json.dumps(value)}" for key, value in row["config"].items())
    )
    if row.get("species"):  # a steady-state run: its species, not generations
        from ..analysis.status import steady_lines

        for line in steady_lines(row):
            click.echo(line)
        return
    click.echo("generations")
    header = ["gen", "evaluations", "best", "mean", "min", "neurons", "diversity", "size"]
    rows = [
        [
            g["generation"],
            f"{g['evaluations']:,}",
            f"{g['best_fitness']:.5g}",
            f"{g['mean_fitness']:.5g}",
            f"{g['min_fitness']:.5g}",
            f"{g['mean_neurons']:.1f}",
            g["diversity"],
            g["population_size"],
        ]
        for g in row["generations"][-15:]
    ]
    click.echo(format_table(header, rows, left=()))


def _print_populations(rows: list[dict]) -> None:
    from ..analysis.tables import format_table

    if not rows:
        click.echo("no populations yet: start one with `dxnn run xor`")
        return
    header = [
        "name",
        "scape",
        "seed",
        "generation",
        "state",
        "evaluations",
        "champion",
        "its fitness",
        "best (last gen)",
        "running",
    ]
    cells = [
        [
            r["name"],
            r["scape"],
            r["seed"],
            r["generation"],
            r["outcome"] or r["stage"],
            f"{r['evaluations']:,}",
            *_champion_cells(r),
            "-" if r["best_fitness"] is None else f"{r['best_fitness']:.5g}",
            r["running"] or "",
        ]
        for r in rows
    ]
    # every cell whole (format_table widens a column to its longest cell, never cuts one)
    click.echo(format_table(header, cells, left=(0, 1, 4, 6, 9)))


NOTHING_YET = "no populations yet (no dxnn.sqlite here): start one with `dxnn run xor`"


def _no_database_here(db_url: str | None) -> bool:
    """No --db, no $DXNN_DB and the default database not made yet (`list` and `status` say so
    and make no file)."""
    from pathlib import Path

    return db_url is None and not Path("dxnn.sqlite").exists()


def _champion_cells(row: dict) -> list[str]:
    """The champion and its fitness; of a run of several species, each one's (`pp/23 (prey),
    pp/18 (predator)` and `7, 56`)."""
    champions = row.get("species_champions") or []
    if len(champions) > 1:
        return [
            ", ".join(f"{c['champion']} ({c['species']})" for c in champions),
            ", ".join(f"{c['fitness']:.5g}" for c in champions),
        ]
    fitness = row["champion_fitness"]
    return [row["champion"] or "-", "-" if fitness is None else f"{fitness:.5g}"]


def _population_rows(db_url: str | None) -> list[dict]:
    """Every population's row: read with sqlite3 alone where it can be (a SQLite file at head:
    no SQLAlchemy import), else through the store, with all its checks."""
    from ..analysis.listing import quick_rows

    rows = quick_rows(db_url)
    if rows is None:
        from ..analysis.status import population_rows

        with opened(db_url).read() as session:
            rows = population_rows(session)
    return rows


@click.command(name="list")
@format_option
@db_option
def list_command(output, db_url) -> None:
    """The populations in the database."""
    if _no_database_here(db_url):
        if output == "json":
            echo_json([])
        else:
            click.echo(NOTHING_YET)
        return
    rows = _population_rows(db_url)
    if output == "json":
        echo_json(rows)
    else:
        _print_populations(rows)


@click.command(name="config")
@click.argument("scape")
@config_option
@set_option
def config_command(scape, config_file, sets) -> None:
    """Print the configuration a run of SCAPE would use (validated), as TOML."""
    from ..config import resolve

    config = resolve(scape, config_file, sets)
    options = config.to_dict()
    table = options.pop("scape")
    for key, value in options.items():
        click.echo(f"{key} = {json.dumps(value)}")
    if table:
        click.echo("\n[scape]")
        for key, value in table.items():
            click.echo(f"{key} = {json.dumps(value)}")
