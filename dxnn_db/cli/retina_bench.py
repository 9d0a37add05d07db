"""`dxnn bench retina`: the left & right retina (docs/retina.md) — DXNN's substrate core without
and with link expression (LEO seeded toward local links), its neural core, and abrain's
ES-HyperNEAT with LEO, on the same 256 retinas, error, fitness and budget. Per method: the share
of runs solved with its 95% interval, evaluations to solve, and the modularity (Newman's Q) of
the champions.

The DXNN runs are ordinary batches (`bench-retina-KEY-SEED`): the same command again reuses the
finished runs and resumes the others; the abrain runs are run again each time (not stored).
bench.py registers this command.

Seeds: the settings below were chosen on SELECTION_SEEDS; the command runs the held-out seeds
HELD_OUT_SEEDS (101 on) by default, on which nothing was chosen (docs/retina.md's figures).
"""

from __future__ import annotations

import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import click

from .common import (
    batch_executor_option,
    batch_progress,
    batch_workers_option,
    comma_choices,
    db_option,
    echo_json,
    format_option,
    opened,
    run_batches,
    set_option,
)

SCAPE = "retina"
METHODS = ("substrate", "substrate-leo", "neural", "abrain")
LABELS = {
    "substrate": "DXNN substrate",
    "substrate-leo": "DXNN substrate + LEO (local seed)",
    "neural": "DXNN neural",
    "abrain": "abrain ES-HyperNEAT + LEO",
}
# The substrate both substrate methods share (chosen on the selection seeds, docs/retina.md):
# one hidden 4×4 plane, Gauci's weight mapping, four CPPN activation functions.
SUBSTRATE = {
    "core": ["substrate"],
    "substrate_depth": 1,
    "substrate_density": 4,
    "substrate_weight_threshold": 0.2,
    "substrate_weight_scale": 3.0,
    "substrate_cpps": ["cartesian", "cartesian_coord_diffs"],
    "activations": ["tanh", "gaussian", "sin", "absolute"],
}
# The neural core (chosen on the selection seeds, docs/retina.md): links only upwards, since each
# retina is one step from reset and a recurrent link reads 0 there; DXNN2's one-layer seed (each
# answer reads every pixel) and its perturbation; tanh neurons; 5 agents a generation.
NEURAL = {
    "core": ["neural"],
    "activations": ["tanh"],
    "connection_architecture": "feedforward",
    "seed_layers": "dxnn2",
    "perturbation": "dxnn2",
    "population_size": 5,
}
OVERRIDES: dict[str, dict[str, Any]] = {
    "substrate": SUBSTRATE,
    "substrate-leo": {**SUBSTRATE, "substrate_link_expression": "leo_local"},
    "neural": NEURAL,
}
# The task every method runs unless --set scape.… changes it (chosen on the selection seeds,
# docs/retina.md): HANDS's raw squared error, which is smooth where GOES's thresholded count is
# flat, and ±1 pixels. Solved is the same either way: all 256 retinas right.
TASK = {"error": "squared", "encoding": "signed"}
DEFAULT_EVALUATIONS = 10_000
SELECTION_SEEDS = tuple(range(1, 11))
HELD_OUT_SEEDS = tuple(range(101, 121))


@click.command("retina")
@click.option("--runs", type=click.IntRange(1, 100_000), default=20, show_default=True)
@click.option(
    "--max-evaluations",
    type=click.IntRange(1),
    default=DEFAULT_EVALUATIONS,
    show_default=True,
    help="The budget of every run, all methods alike.",
)
@click.option(
    "--methods",
    default=",".join(METHODS),
    show_default=True,
    help="A subset of substrate, substrate-leo, neural, abrain.",
)
@click.option(
    "--png",
    "png_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Also draw the most and the least modular solved substrate champion into this folder.",
)
@batch_workers_option
@batch_executor_option
@click.option(
    "--seed",
    type=click.IntRange(0),
    default=HELD_OUT_SEEDS[0],
    show_default=True,
    help="Seed of the first run; run i uses seed + i (the default: the held-out seeds; the "
    f"settings were chosen on {SELECTION_SEEDS[0]}-{SELECTION_SEEDS[-1]}).",
)
@set_option
@format_option
@db_option
def retina(
    runs, max_evaluations, methods, png_dir, workers, executor, seed, sets, output, db_url
) -> None:
    """The left & right retina: RUNS seeded runs per method, the champions' modularity."""
    from ..analysis.report import run_records
    from ..analysis.tables import format_table
    from ..evolution import experiments
    from ..sims.retina import task_id

    chosen = comma_choices(methods, METHODS, "method", "--methods")
    seeds = tuple(range(seed, seed + runs))
    quiet = output == "json"
    batches = {
        method: experiments.Batch(SCAPE, method_config(method, sets, max_evaluations), seeds)
        for method in chosen
        if method in OVERRIDES
    }
    started = time.perf_counter()
    results: dict[str, list[dict[str, Any]]] = {}
    champions: dict[str, list] = {}
    if batches:
        store = opened(db_url)
        run_batches(store, list(batches.values()), workers, quiet=quiet, executor=executor)
        for method, batch in batches.items():
            results[method], champions[method] = _dxnn_results(store, batch, run_records, quiet)
    options = _scape_options(sets, max_evaluations)
    task = task_id(options["encoding"], options["error"])
    if "abrain" in chosen:
        results["abrain"] = _abrain_results(seeds, max_evaluations, options, workers, quiet)
    seconds = time.perf_counter() - started
    summaries = {method: summary(results[method]) for method in chosen}
    pictures = draw_extremes(png_dir, results, champions) if png_dir else []
    if output == "json":
        echo_json(
            {
                "task": SCAPE,
                "task_id": task,
                "max_evaluations": max_evaluations,
                "seeds": list(seeds),
                "wall_seconds": seconds,
                "pictures": [str(p) for p in pictures],
                "methods": {
                    m: {"label": LABELS[m], "summary": summaries[m], "runs": results[m]}
                    for m in chosen
                },
            }
        )
        return
    header = ["method", "solved", "95% interval", "median ev", "range", "Q solved", "L|R"]
    header += ["E all", "Q all", "L|R all"]
    rows = [[LABELS[m], *_cells(summaries[m])] for m in chosen]
    click.echo(
        f"retina ({task}): {runs} runs per method from seed {seed}, at most {max_evaluations:,} "
        f"evaluations each, {workers} worker{'s' if workers != 1 else ''}, {seconds:.0f} s wall "
        "time. Evaluations to solve over the solved runs; Q: Newman's modularity of the "
        "champions' networks (median), 'L|R': champions whose best split separates the two "
        "sides, of the solved runs and of all; E: wrong answers of 512 (median; docs/retina.md)"
    )
    click.echo(format_table(header, rows))
    for path in pictures:
        click.echo(f"drawn: {path}")


def method_config(method: str, sets, max_evaluations: int):
    """A DXNN method's configuration: its settings under --set (so --set can change them), the
    budget over both."""
    from ..config import resolve

    return resolve(
        SCAPE,
        sets=sets,
        overrides={"max_evaluations": max_evaluations},
        first=[(f"bench retina method {method}", {**OVERRIDES[method], "scape": TASK})],
    )


def _scape_options(sets, max_evaluations: int) -> dict[str, Any]:
    """The scape options as --set gives them (the abrain runs read the same retinas and error)."""
    from ..config import resolve

    return resolve(
        SCAPE,
        sets=sets,
        overrides={"max_evaluations": max_evaluations},
        first=[("bench retina task", {"scape": TASK})],
    ).scape


def _dxnn_results(store, batch, run_records, quiet: bool):
    """Per run of a DXNN batch: solved, evaluations, and its champion's errors and modularity
    (the scape's solution report, computed again from the stored champion)."""
    from ..models.convert import load_genotype
    from ..models.populations import find_agent
    from ..runtime.phenotype import compile_genotype
    from ..sims.registry import make_scape

    with store.read() as session:
        records = run_records(session, batch.names)
        genotypes = []
        for record in records:
            _, agent = find_agent(session, record.name)
            genotypes.append(load_genotype(session, agent.id, record.name))
    scape = make_scape(SCAPE, batch.config.scape)
    results = []
    with batch_progress(quiet) as bar:
        task = bar.add_task("measuring champions", total=len(records))
        for record, genotype in zip(records, genotypes, strict=True):
            net = compile_genotype(genotype, batch.config.weight_clamp).agent_net
            report = scape.solution_report(net)
            results.append(
                {
                    "name": record.name,
                    "seed": record.seed,
                    "solved": record.solved,
                    "evaluations": record.evaluations,
                    "fitness": scape.evaluate(net, 0).fitness,
                    **report,
                }
            )
            bar.advance(task)
    return results, genotypes


def _abrain_results(seeds, max_evaluations: int, options, workers: int, quiet: bool):
    from ..sims import retina_abrain

    retina_abrain.require()  # a missing package is one line, before any process starts
    results = []
    with batch_progress(quiet) as bar, ProcessPoolExecutor(min(workers, len(seeds))) as pool:
        task = bar.add_task("abrain runs", total=len(seeds))
        futures = [
            pool.submit(
                retina_abrain.run, s, max_evaluations, options["encoding"], options["error"]
            )
            for s in seeds
        ]
        for future in futures:
            result = future.result()
            results.append(
                {
                    "seed": result.seed,
                    "solved": result.solved,
                    "evaluations": result.evaluations,
                    "fitness": result.fitness,
                    "errors": result.errors,
                    **result.report,
                }
            )
            bar.advance(task)
    return results


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95% Wilson score interval of a success rate (sound for small n and rates near 0 or 1,
    where the normal approximation is not)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    solved = [r for r in results if r["solved"]]
    evaluations = [r["evaluations"] for r in solved]
    low, high = wilson_interval(len(solved), len(results))

    def median(values):
        return statistics.median(values) if values else None

    return {
        "runs": len(results),
        "solved": len(solved),
        "interval_95": [low, high],
        "median_evaluations": median(evaluations),
        "min_evaluations": min(evaluations, default=None),
        "max_evaluations": max(evaluations, default=None),
        "q_solved_median": median([r["modularity_q"] for r in solved]),
        "q_solved": [r["modularity_q"] for r in solved],
        "separate_solved": sum(r["left_right_separate"] for r in solved),
        "errors_all_median": median([r["errors"] for r in results]),
        "q_all_median": median([r["modularity_q"] for r in results]),
        "q_all_range": [
            min((r["modularity_q"] for r in results), default=None),
            max((r["modularity_q"] for r in results), default=None),
        ],
        "separate_all": sum(r["left_right_separate"] for r in results),
    }


def _cells(s: dict[str, Any]) -> list[str]:
    low, high = s["interval_95"]

    def count(value):
        return "-" if value is None else f"{value:,.0f}"

    def q(value):
        return "-" if value is None else f"{value:.3f}"

    span = (
        "-"
        if s["min_evaluations"] is None
        else f"{s['min_evaluations']:,}-{s['max_evaluations']:,}"
    )
    return [
        f"{s['solved']}/{s['runs']}",
        f"{100 * low:.0f}-{100 * high:.0f}%",
        count(s["median_evaluations"]),
        span,
        q(s["q_solved_median"]),
        f"{s['separate_solved']}/{s['solved']}" if s["solved"] else "-",
        "-" if s["errors_all_median"] is None else f"{s['errors_all_median']:g}",
        q(s["q_all_median"]),
        f"{s['separate_all']}/{s['runs']}",
    ]


def draw_extremes(folder: Path, results, champions) -> list[Path]:
    """The most modular champion among the substrate methods' solved runs (or, when none solved,
    among all their champions) whose links reach both answers and whose best split separates
    the sides (dropping the first condition, then the second, while none has them), and the
    least modular one, drawn to FOLDER."""
    from ..analysis.retina_drawing import answers_reached, draw_retina_substrate

    runs = [
        (r["modularity_q"], method, k, r["left_right_separate"])
        for method in ("substrate-leo", "substrate")
        if method in results
        for k, r in enumerate(results[method])
    ]
    solved = [c for c in runs if results[c[1]][c[2]]["solved"]]
    candidates = solved or runs
    if not candidates:
        return []
    # the modular one: the highest Q among those that answer from their links and whose split
    # separates the sides (a champion whose answers no link reaches may score any Q)
    working = [c for c in candidates if answers_reached(champions[c[1]][c[2]])]
    separate = (
        [c for c in working if c[3]] or working or [c for c in candidates if c[3]] or candidates
    )
    folder.mkdir(parents=True, exist_ok=True)
    drawn = []
    for kind, (_, method, k, _) in (("modular", max(separate)), ("non-modular", min(candidates))):
        run = results[method][k]
        path = folder / f"retina-{kind}-{method}-seed{run['seed']}.png"
        title = (
            f"{LABELS[method]}, seed {run['seed']}: Q = {run['modularity_q']:.3f}, "
            f"{'sides separate' if run['left_right_separate'] else 'sides mixed'}, "
            f"{run['errors']} wrong"
        )
        draw_retina_substrate(champions[method][k], path, title)
        drawn.append(path)
    return drawn
