"""`dxnn bench`: reproduce the paper's double-pole tables and figures beside what we measure.

Every run is an ordinary population in the database (`bench-SCAPE-KEY-SEED`), so an interrupted
benchmark resumes where it stopped when the same command is given again.
"""

from __future__ import annotations

from pathlib import Path

import click

from ..analysis import paper
from ..sims.registry import scape_names, scape_spec
from .common import batch_executor_option as executor_option
from .common import batch_seed_option as seed_option
from .common import batch_workers_option as workers_option
from .common import (
    db_option,
    echo_json,
    format_option,
    helpers_ahead,
    opened,
    run_batches,
    set_option,
)

# The scapes that reproduce one of the paper's tables (their spec names it).
TASKS = click.Choice([name for name in scape_names() if scape_spec(name).paper])
# A bound, not a limit anyone reaches: beyond it a list of runs overflows.
MAX_RUNS = 100_000
runs_option = click.option(
    "--runs", type=click.IntRange(1, MAX_RUNS), default=100, show_default=True
)
SUMMARY_HEADER = ["solved", "mean ev", "median", "std", "neurons (min-max)", "generalization"]


@click.group()
def bench() -> None:
    """Benchmarks: the paper's tables and figures, run and printed beside its figures."""


@bench.command()
@click.option("--task", type=TASKS, required=True)
@runs_option
@workers_option
@executor_option
@seed_option
@set_option
@format_option
@click.option("--explain", is_flag=True, help="Also say where the evaluations went.")
@db_option
def dpb(task, runs, workers, executor, seed, sets, output, explain, db_url) -> None:
    """Double pole balancing: RUNS seeded runs of TASK beside the paper's Table 1 or 2."""
    from ..config import resolve

    config = resolve(task, sets=sets)
    helpers_ahead(workers, executor, [(task, config)])
    from ..analysis.report import run_records, spending, summarise
    from ..analysis.tables import count_cell, format_table, summary_cells
    from ..evolution import experiments

    table = scape_spec(task).paper
    batch = experiments.Batch(task, config, tuple(range(seed, seed + runs)))
    store = opened(db_url)
    seconds = run_batches(store, [batch], workers, quiet=output == "json", executor=executor)
    with store.read() as session:
        records = run_records(session, batch.names)
        ours = summarise(records)
        others = [
            (label, summarise(run_records(session, names)))
            for label, names in experiments.recorded_batches(session, task, batch.key)
        ]
        spent = spending(session, batch.names)
    label = f"DXNN (dxnn_db) {experiments.label(task, config)}"
    if output == "json":
        echo_json(
            {
                "task": task,
                "label": label,
                "wall_seconds": seconds,
                "summary": ours.as_dict(),
                "runs": [r.__dict__ for r in records],
                "paper": dict(paper.double_pole_rows(table)),
                "other_batches": [{"label": lab, "summary": s.as_dict()} for lab, s in others],
            }
        )
        return
    rows = [
        [method, "", count_cell(value), "", "", "", ""]
        for method, value in paper.double_pole_rows(table)
    ]
    rows[-1][4] = paper.DXNN_NEURONS[table]
    rows.append([label, *summary_cells(ours)])
    rows += [[f"DXNN (dxnn_db) {lab}", *summary_cells(s)] for lab, s in others]
    click.echo(
        f"{task}: paper {table}, {runs} runs from seed {seed}, "
        f"{workers} workers, {seconds:.0f} s wall time"
        + (
            f"; the paper's peers generalised to {paper.PEER_GENERALIZATION} of 625"
            if task == "dpb-nv-damped"
            else ""
        )
    )
    click.echo(format_table(["method", *SUMMARY_HEADER], rows))
    if explain:
        _explain(spent)


def _explain(spent) -> None:
    def share(part: int) -> str:
        return f"{part:,} ({100 * part / max(spent.performed, 1):.0f}%)"

    click.echo(
        f"\nwhere the evaluations went: {spent.performed:,} performed over {spent.generations:,} "
        f"generations and {spent.tuning_phases:,} tuning phases; {spent.counted:,} counted "
        "(lockstep rule)\n"
        f"  first evaluation of a phase       {share(spent.first)}\n"
        f"  after the phase's best (confirming no gain)  {share(spent.final_streak)}\n"
        f"  by agents the next selection removed  {share(spent.removed)}\n"
        f"  by survivors tuned again          {share(spent.survivors_retuned)}\n"
        f"  in the generation that solved     {share(spent.solving_generation)}"
    )


def _setting_label(setting: dict) -> str:
    return " ".join(
        f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in setting.items()
    )


@bench.command()
@click.option("--study", type=click.Choice(list(paper.ABLATION)), required=True)
@click.option("--task", type=TASKS, default="dpb-nv-damped", show_default=True)
@click.option("--runs", type=click.IntRange(1, MAX_RUNS), default=10, show_default=True)
@workers_option
@executor_option
@seed_option
@set_option
@format_option
@db_option
def ablation(study, task, runs, workers, executor, seed, sets, output, db_url) -> None:
    """The paper's Tables 3 (bmm), 4 (popsize) and 5 (rim): one batch per setting."""
    from ..config import resolve

    settings = paper.study_settings(study)
    configs = [resolve(task, sets=sets, overrides=setting) for setting in settings]
    helpers_ahead(workers, executor, [(task, config) for config in configs])
    from ..analysis.report import run_records, summarise
    from ..analysis.tables import count_cell, format_table, summary_cells
    from ..evolution import experiments

    batches = [
        experiments.Batch(task, config, tuple(range(seed, seed + runs))) for config in configs
    ]
    store = opened(db_url)
    seconds = run_batches(store, batches, workers, quiet=output == "json", executor=executor)
    with store.read() as session:
        results = [
            (setting, summarise(run_records(session, batch.names)))
            for setting, batch in zip(settings, batches, strict=True)
        ]
    # The paper's figures are for dpb-nv-damped with population 10 unless a setting says else.
    published = {
        i: paper.ABLATION[study][tuple(setting.items())]
        if task == "dpb-nv-damped" and not sets
        else None
        for i, (setting, _) in enumerate(results)
    }
    if output == "json":
        echo_json(
            {
                "study": study,
                "task": task,
                "wall_seconds": seconds,
                "settings": [
                    {"setting": s, "summary": r.as_dict(), "paper": published[i]}
                    for i, (s, r) in enumerate(results)
                ],
            }
        )
        return
    click.echo(
        f"{study} study on {task}: {runs} runs per setting; a run fails when unsolved "
        f"after 50,000 evaluations or 100 generations; {seconds:.0f} s wall time. "
        "paper: its Table "
        + {"bmm": "3", "popsize": "4", "rim": "5"}[study]
        + " (mean evaluations, mean neurons, failures)"
    )
    header = ["setting", *SUMMARY_HEADER, "paper ev", "paper neurons", "paper failed"]
    rows = []
    for i, (setting, summary) in enumerate(results):
        figures = published[i]
        rows.append(
            [
                _setting_label(setting),
                *summary_cells(summary),
                *(
                    [count_cell(figures[0]), f"{figures[1]:.2f}", f"{figures[2]:.0%}"]
                    if figures
                    else ["-", "-", "-"]
                ),
            ]
        )
    click.echo(format_table(header, rows))


@bench.command()
@click.option(
    "--runs",
    type=click.IntRange(1, MAX_RUNS),
    default=10,
    show_default=True,
    help="Runs per setting (the paper used 50).",
)
@click.option(
    "--sizes", default="10,20,50,100", show_default=True, help="Population sizes, comma-separated."
)
@workers_option
@executor_option
@seed_option
@click.option(
    "-o",
    "--output",
    "png",
    type=click.Path(path_type=Path),
    default=Path("diversity.png"),
    show_default=True,
)
@set_option
@db_option
def diversity(runs, sizes, workers, executor, seed, png, sets, db_url) -> None:
    """Figs 8-9: Minimum Diversity per generation on dpb-nv-damped (a PNG plot and a table)."""
    from ..analysis.plots import diversity_by_generation_plot, require_plotting
    from ..analysis.status import diversity_by_generation
    from ..analysis.tables import format_table
    from ..config import resolve
    from ..evolution import experiments

    require_plotting()  # before any run: the plot is the point of the command
    try:
        population_sizes = [int(s) for s in sizes.split(",")]
    except ValueError:
        raise click.BadParameter(
            f"expected comma-separated integers, got {sizes!r}", param_hint="--sizes"
        ) from None
    activation_lists = [("tanh",), ("tanh", "sin", "gaussian")]
    settings = [(size, functions) for functions in activation_lists for size in population_sizes]
    batches = [
        experiments.Batch(
            "dpb-nv-damped",
            resolve(
                "dpb-nv-damped",
                sets=sets,
                overrides={"population_size": size, "activations": list(functions)},
            ),
            tuple(range(seed, seed + runs)),
        )
        for size, functions in settings
    ]
    store = opened(db_url)
    run_batches(store, batches, workers, quiet=False, executor=executor)
    with store.read() as session:
        curves = {
            setting: diversity_by_generation(session, batch.names)
            for setting, batch in zip(settings, batches, strict=True)
        }
    diversity_by_generation_plot(curves, activation_lists, png)
    marks = [0, 1, 2, 5, 10, 20, 50, 99]
    header = ["population", "activations", *[f"gen {g}" for g in marks]]
    rows = [
        [
            str(size),
            "{" + ",".join(functions) + "}",
            *[
                f"{curves[(size, functions)][g]:.1f}" if g in curves[(size, functions)] else "-"
                for g in marks
            ],
        ]
        for size, functions in settings
    ]
    click.echo(
        f"mean Minimum Diversity per generation, {runs} runs per setting (runs stop when "
        f"solved, so later generations average fewer runs); plot: {png}"
    )
    click.echo(format_table(header, rows))


# The Flatland experiments (paper §8) live in their own module; it gets the shared options.
from .flatland_bench import flatland  # noqa: E402 - after the group it joins

bench.add_command(flatland)

from .boxes_bench import boxes  # noqa: E402 - after the group it joins

bench.add_command(boxes)

from .tmaze_bench import tmaze  # noqa: E402 - after the group it joins

bench.add_command(tmaze)

from .retina_bench import retina  # noqa: E402 - after the group it joins

bench.add_command(retina)
