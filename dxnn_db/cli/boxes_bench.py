"""`dxnn bench boxes`: the boxes task (docs/boxes.md) — DXNN with a substrate core (HyperNEAT's
layout, Gauci's weight mapping), DXNN with a neural core 121 → 121 (the P-NEAT analogue) and
MultiNEAT's HyperNEAT, on the same trials, fitness and budget; each champion measured at 11×11 and,
for the indirect encodings, decoded again at 33×33 and 55×55 without re-evolution.

The DXNN runs are ordinary batches (`bench-boxes-KEY-SEED`), so the same command again reuses
the finished runs and resumes the others; the MultiNEAT runs are run again each time (they are
not in the database). bench.py registers this command.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import click

from .common import (
    batch_executor_option,
    batch_progress,
    batch_seed_option,
    batch_workers_option,
    comma_choices,
    db_option,
    echo_json,
    format_option,
    opened,
    run_batches,
    set_option,
)

SCAPE = "boxes"
METHODS = ("substrate", "neural", "multineat")
LABELS = {
    "substrate": "DXNN substrate (depth 0, threshold 0.2, scale 3.0)",
    "neural": "DXNN neural 121→121 (P-NEAT analogue)",
    "multineat": "MultiNEAT 0.12 HyperNEAT",
}
# What the DXNN methods set (on top of --set): HyperNEAT's boxes substrate, Gauci's mapping.
OVERRIDES = {
    "substrate": {
        "core": ["substrate"],
        "substrate_depth": 0,
        "substrate_weight_threshold": 0.2,
        "substrate_weight_scale": 3.0,
    },
    "neural": {"core": ["neural"]},
}
SIDES = ("11", "33", "55")


@click.command("boxes")
@click.option("--runs", type=click.IntRange(1, 100_000), default=10, show_default=True)
@click.option(
    "--max-evaluations",
    type=click.IntRange(1),
    default=30_000,
    show_default=True,
    help="The budget of every run, all methods alike.",
)
@click.option(
    "--methods",
    default=",".join(METHODS),
    show_default=True,
    help="A subset of substrate, neural, multineat.",
)
@batch_workers_option
@batch_executor_option
@batch_seed_option
@set_option
@format_option
@db_option
def boxes(runs, max_evaluations, methods, workers, executor, seed, sets, output, db_url) -> None:
    """Boxes visual discrimination: RUNS seeded runs per method, champions scaled to 33 and 55."""
    from ..analysis.report import run_records
    from ..analysis.tables import format_table
    from ..evolution import experiments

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
    if batches:
        store = opened(db_url)
        run_batches(store, list(batches.values()), workers, quiet=quiet, executor=executor)
        for method, batch in batches.items():
            results[method] = _dxnn_results(store, batch, run_records, quiet)
    if "multineat" in chosen:
        results["multineat"] = _multineat_results(seeds, max_evaluations, workers, quiet)
    seconds = time.perf_counter() - started
    summaries = {method: _summary(results[method]) for method in chosen}
    if output == "json":
        echo_json(
            {
                "task": SCAPE,
                "max_evaluations": max_evaluations,
                "seeds": list(seeds),
                "wall_seconds": seconds,
                "methods": {
                    m: {"label": LABELS[m], "summary": summaries[m], "runs": results[m]}
                    for m in chosen
                },
            }
        )
        return
    header = ["method", "solved", "mean ev", "median"]
    header += [f"{kind} {side}" for side in SIDES for kind in ("train", "gen")]
    rows = []
    for method in chosen:
        s = summaries[method]
        rows.append(
            [
                LABELS[method],
                f"{s['solved']}/{s['runs']}",
                _count(s["mean_evaluations"]),
                _count(s["median_evaluations"]),
                *[
                    _distance(s["errors"][side][kind])
                    for side in SIDES
                    for kind in ("train", "generalization")
                ],
            ]
        )
    click.echo(
        f"boxes: {runs} runs per method from seed {seed}, at most {max_evaluations:,} "
        f"evaluations each, {workers} worker{'s' if workers != 1 else ''}, {seconds:.0f} s wall "
        "time. Mean distance error of "
        "the champions (11×11 grid units) on the 75 training trials and the 7,952-pair "
        "generalization set, decoded at 11×11, 33×33 and 55×55 (docs/boxes.md)"
    )
    click.echo(format_table(header, rows))


def method_config(method: str, sets, max_evaluations: int):
    """A DXNN method's configuration: its settings under --set (so --set can change them), the
    budget over both."""
    from ..config import resolve

    return resolve(
        SCAPE,
        sets=sets,
        overrides={"max_evaluations": max_evaluations},
        first=[(f"bench boxes method {method}", OVERRIDES[method])],
    )


def _dxnn_results(store, batch, run_records, quiet: bool) -> list[dict[str, Any]]:
    """Per run of a DXNN batch: solved, evaluations, and its champion measured (sims/boxes.py)."""
    from ..models.convert import load_genotype
    from ..models.populations import find_agent
    from ..sims.boxes import measure_genotype

    with store.read() as session:
        records = run_records(session, batch.names)
        champions = []
        for record in records:
            _, agent = find_agent(session, record.name)
            champions.append(load_genotype(session, agent.id, record.name))
    results = []
    with batch_progress(quiet) as bar:
        task = bar.add_task("measuring champions", total=len(records))
        for record, genotype in zip(records, champions, strict=True):
            report = measure_genotype(genotype, batch.config.weight_clamp)
            # a substrate's errors at every side from one decoding path; a neural core's at 11
            errors = report.get("scaled") or {"11": report["11"]}
            results.append(
                {
                    "name": record.name,
                    "seed": record.seed,
                    "solved": record.solved,
                    "evaluations": record.evaluations,
                    "fitness": report["fitness"],
                    "errors": _mean_distances(errors),
                }
            )
            bar.advance(task)
    return results


def _multineat_results(seeds, max_evaluations: int, workers: int, quiet: bool) -> list[dict]:
    from ..sims import boxes_multineat

    boxes_multineat.parameters()  # a missing package is one line, before any process starts
    results = []
    from concurrent.futures import ProcessPoolExecutor  # only the peer's runs: not at import

    with batch_progress(quiet) as bar, ProcessPoolExecutor(min(workers, len(seeds))) as pool:
        task = bar.add_task("MultiNEAT runs", total=len(seeds))
        futures = [pool.submit(boxes_multineat.run, s, max_evaluations) for s in seeds]
        for future in futures:
            result = future.result()
            results.append(
                {
                    "seed": result.seed,
                    "solved": result.solved,
                    "evaluations": result.evaluations,
                    "fitness": result.fitness,
                    "errors": _mean_distances(result.report),
                }
            )
            bar.advance(task)
    return results


def _mean_distances(report: dict) -> dict[str, dict[str, float]]:
    return {
        side: {kind: report[side][kind]["mean_distance"] for kind in ("train", "generalization")}
        for side in report
        if side in SIDES
    }


def _summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    solved = [r["evaluations"] for r in results if r["solved"]]

    def mean(values):
        return statistics.fmean(values) if values else None

    return {
        "runs": len(results),
        "solved": len(solved),
        "mean_evaluations": mean(solved),
        "median_evaluations": statistics.median(solved) if solved else None,
        # over every run's champion, solved or not
        "errors": {
            side: {
                kind: mean([r["errors"][side][kind] for r in results if side in r["errors"]])
                for kind in ("train", "generalization")
            }
            for side in SIDES
        },
    }


def _count(value) -> str:
    return "-" if value is None else f"{value:,.0f}"


def _distance(value) -> str:
    return "-" if value is None else f"{value:.3f}"
