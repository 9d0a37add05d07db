"""Double pole balancing, everything side by side in one run: the paper's rows, DXNN with the
paper's tuning (rim) and with CMA-ES tuning, and the peers on the same simulator.

    python benchmarks/dpb.py [--tasks dpb-v,dpb-nv,dpb-nv-damped] [--runs 100] [--seed 1]
        [--workers 2] [--neat-runs 20] [--db sqlite:///bench.sqlite]

DXNN rows are batches of `dxnn bench dpb` (recorded in --db, so a second call reuses finished runs):
- "rim (paper settings)": the scape's defaults (population 10, BaseMaxMistakes 10 / 20);
- each entry of TUNED below: a documented configuration (the issue allows any population size and
  BaseMaxMistakes) found by the measurements in docs/benchmarks.md;
- "restart when stalled" (and "the same, DXNN2's perturbation"), "recurrent seed": the named
  options of docs/algorithm.md ("Beyond the paper"), chosen on seeds 1001-1100 (the recurrent
  seed: 1001-1200) and reported on 2001-2100 (`--seed 2001`) and 3001-3100.
Under each table: how many neurons the DXNN solutions have.
Peers (benchmarks/peers.py): CMA-ES on a fixed minimal network (--runs runs), and neat-python
(--neat-runs runs: slow, so fewer).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import peers  # noqa: E402 - benchmarks/peers.py

from dxnn_db.analysis import paper  # noqa: E402
from dxnn_db.analysis.report import run_records, spending, summarise  # noqa: E402
from dxnn_db.analysis.tables import count_cell, print_table, summary_cells  # noqa: E402
from dxnn_db.config import resolve  # noqa: E402
from dxnn_db.evolution import experiments  # noqa: E402
from dxnn_db.evolution.experiments import Batch  # noqa: E402
from dxnn_db.sims.registry import scape_spec  # noqa: E402
from dxnn_db.store import open_store  # noqa: E402

# Configurations beside the paper's defaults, per task (see docs/benchmarks.md for how they
# were chosen).
RESTART = ["base_max_mistakes=5", "stall_generations=5", "stall_gain=0.05"]
# A recurrent seed (output neurons linked to themselves) with DXNN2's perturbation.
RECURRENT = ["seed_recurrent=true", "perturbation=dxnn2"]
TUNED = {
    "dpb-v": {
        "rim, BaseMaxMistakes 10 (paper)": [],
        "cmaes, population 10, BMM 10, sigma 1": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=10",
            "cmaes_sigma=1.0",
        ],
        "cmaes, population 2, BMM 100, sigma 2, popsize 6": [
            "tuning=cmaes",
            "population_size=2",
            "base_max_mistakes=100",
            "cmaes_sigma=2.0",
            "cmaes_popsize=6",
        ],
        "restart when stalled (BMM 5; 5 generations, 5%)": RESTART,
    },
    "dpb-nv": {
        "rim, BaseMaxMistakes 20 (paper)": [],
        "rim, BaseMaxMistakes 8": ["base_max_mistakes=8"],
        "cmaes, population 10, BMM 10, sigma 1": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=10",
            "cmaes_sigma=1.0",
        ],
        "cmaes, population 10, BMM 10, sigma 0.5": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=10",
            "cmaes_sigma=0.5",
        ],
        "restart when stalled (BMM 5; 5 generations, 5%)": RESTART,
        "the same, DXNN2's perturbation": [*RESTART, "perturbation=dxnn2"],
        "recurrent seed, DXNN2's perturbation": RECURRENT,
        "the same, restart when stalled (BMM 5), population 5": [
            *RECURRENT,
            *RESTART,
            "population_size=5",
        ],
    },
    "dpb-nv-damped": {
        "rim, BaseMaxMistakes 20 (paper)": [],
        "cmaes, population 10, BMM 10, sigma 1": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=10",
            "cmaes_sigma=1.0",
        ],
        "cmaes, population 10, BMM 20, sigma 1": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=20",
            "cmaes_sigma=1.0",
        ],
        "cmaes, population 10, BMM 20, sigma 0.5": [
            "tuning=cmaes",
            "population_size=10",
            "base_max_mistakes=20",
            "cmaes_sigma=0.5",
        ],
        "restart when stalled (BMM 5; 5 generations, 5%), every test, 300 generations": [
            *RESTART,
            "scape.champion_test=every",
            "max_generations=300",
        ],
        "the same, DXNN2's perturbation": [
            *RESTART,
            "scape.champion_test=every",
            "max_generations=300",
            "perturbation=dxnn2",
        ],
        "the same, recurrent seed": [
            *RESTART,
            "scape.champion_test=every",
            "max_generations=300",
            *RECURRENT,
        ],
    },
}


def dxnn_rows(
    store, task: str, seeds: tuple[int, ...], workers: int
) -> tuple[list[list[str]], list[str]]:
    """The table rows of the DXNN configurations, and a line each on their solutions' sizes."""
    rows, sizes = [], []
    for label, sets in TUNED[task].items():
        batch = Batch(task, resolve(task, sets=sets), seeds)
        started = time.perf_counter()
        experiments.run(store, batch, workers)
        seconds = time.perf_counter() - started
        with store.read() as session:
            records = run_records(session, batch.names)
            summary = summarise(records)
            spent = spending(session, batch.names)
        neurons = Counter(r.neurons for r in records if r.solved and r.neurons is not None)
        sizes.append(
            f"  {label}: " + ", ".join(f"{n} neurons ×{neurons[n]}" for n in sorted(neurons))
        )
        performed = max(spent.performed, 1)
        rows.append(
            [
                f"DXNN {label}",
                *summary_cells(summary),
                f"{seconds:.0f}",
                f"{100 * spent.final_streak / performed:.0f}% confirming, "
                f"{100 * spent.removed / performed:.0f}% on removed agents",
            ]
        )
    return rows, sizes


def peer_table_rows(
    task: str, seeds: tuple[int, ...], workers: int, neat_runs: int
) -> list[list[str]]:
    if task not in peers.TASKS:
        return []
    methods = ("cmaes", "neat") if neat_runs else ("cmaes",)
    return [
        [
            f"peer: {row['method']} ({row['setup'].split(':')[0]})",
            f"{row['solved']}/{row['runs']}",
            count_cell(row["mean"]),
            count_cell(row["median"]),
            count_cell(row["std"]),
            str(row["neurons"]),
            "-",
            f"{row['wall_s']:.0f}",
            "",
        ]
        for row in peers.peer_rows(
            task,
            runs=len(seeds),
            workers=workers,
            methods=methods,
            neat_runs=neat_runs,
            first_seed=seeds[0],
        )
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="dpb-v,dpb-nv,dpb-nv-damped")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1, help="seed of the first run")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--neat-runs",
        type=int,
        default=0,
        help="also run neat-python, this many runs (slow: ~15 s per run)",
    )
    parser.add_argument("--db", default=f"sqlite:///{tempfile.mkdtemp()}/dpb-bench.sqlite")
    args = parser.parse_args()
    store = open_store(args.db)
    header = ["method", "solved", "mean ev", "median", "std", "neurons", "generalization",
              "wall s", "where DXNN's evaluations went"]  # fmt: skip
    for task in args.tasks.split(","):
        rows = [
            [method, "", count_cell(value), "", "", "", "", "", ""]
            for method, value in paper.double_pole_rows(scape_spec(task).paper)
        ]
        rows[-1][5] = paper.DXNN_NEURONS[scape_spec(task).paper]  # the paper's DXNN row
        seeds = tuple(range(args.seed, args.seed + args.runs))
        dxnn, sizes = dxnn_rows(store, task, seeds, args.workers)
        rows += dxnn + peer_table_rows(task, seeds, args.workers, args.neat_runs)
        print(
            f"\n{task} ({scape_spec(task).paper}), {args.runs} runs per row, seeds "
            f"{seeds[0]}..{seeds[-1]}, {args.workers} workers; evaluations of solved runs "
            "(lockstep rule for DXNN)"
        )
        print_table(header, rows, left=(0, 8))
        print("neurons of the DXNN solutions:", *sizes, sep="\n")


if __name__ == "__main__":
    main()
