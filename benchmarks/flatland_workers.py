"""What `dxnn bench flatland --workers 2` buys over `--workers 1`, beside the machine's ceiling.

    python benchmarks/flatland_workers.py [--runs 10] [--evaluations 5000] [--rounds 3]

Each round runs the same batch (by default the paper's 10 runs of a version), `dxnn bench
flatland --experiment food --versions p10-range+color --runs N --set max_evaluations=E --quiet
--format json` into a new SQLite file,
once with --workers 1 and once with --workers 2 (which goes first alternates), each the whole
command as a user gives it, and measures the machine's ceiling in the same round: two copies of a
pure CPU loop in two processes at once against one alone (benchmarks/workers.py). Medians over
the rounds, and the median of the rounds' own ratios (a round's two batches run minutes apart at
most, so its ratio is the least disturbed by a shared machine's drifting load). Two walls: the
whole command, and its runs alone (the `wall_seconds` the command reports: what is left out is
the interpreter, the imports, the store's opening, the summary and the plots, paid once either
way). Target (issue
27): workers 2 >= 1.8x workers 1 on a 2-core machine; the ceiling says what the machine could
give (on a shared machine, below 1.9x, repeat when it is quieter). The runs must end the same
with either number of workers (their stored measures compared).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from workers import ceiling

HERE = Path(__file__).resolve().parent.parent


def batch(runs: int, evaluations: int, workers: int, folder: Path) -> tuple[float, float, list]:
    """Wall seconds of the command and of its runs, and each run's (name, evaluations,
    measures)."""
    db = folder / f"w{workers}-{time.monotonic_ns()}.sqlite"
    command = [sys.executable, "-m", "dxnn_db.cli.main", "bench", "flatland"]
    command += ["--experiment", "food", "--versions", "p10-range+color", "--runs", str(runs)]
    command += ["--set", f"max_evaluations={evaluations}", "--workers", str(workers)]
    command += ["--db", f"sqlite:///{db}", "-o", str(folder / "plots"), "--quiet"]
    command += ["--format", "json"]
    began = time.perf_counter()
    out = subprocess.run(command, capture_output=True, text=True, cwd=HERE, env=os.environ)
    wall = time.perf_counter() - began
    if out.returncode != 0:
        raise SystemExit(f"dxnn bench flatland failed ({out.returncode}): {out.stderr[-2000:]}")
    document = json.loads(out.stdout)
    runs = [run for version in document["versions"] for run in version["runs"]]
    for run in runs:
        run.pop("wall_seconds")  # what may differ
    return wall, document["wall_seconds"], runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--evaluations", type=int, default=5_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    walls: dict[int, list[float]] = {1: [], 2: []}
    run_walls: dict[int, list[float]] = {1: [], 2: []}
    ceilings: list[float] = []
    results: dict[int, list] = {}
    with tempfile.TemporaryDirectory(prefix="flatland-workers-") as tmp:
        batch(1, 200, 1, Path(tmp))  # fills the numba cache, untimed
        for r in range(args.rounds):
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                wall, runs_wall, runs = batch(args.runs, args.evaluations, workers, Path(tmp))
                walls[workers].append(wall)
                run_walls[workers].append(runs_wall)
                results.setdefault(workers, runs)
            ceilings.append(ceiling())
    same = results[1] == results[2]
    print(
        f"`dxnn bench flatland --experiment food --runs {args.runs}` at "
        f"{args.evaluations:,} evaluations per run, median of {args.rounds} rounds "
        f"(load average {os.getloadavg()[0]:.1f} at the end)\n"
    )
    header = ("wall s (min-max)", "workers 1", "workers 2", "ratio", "rounds")
    print(f"{header[0]:<16} {header[1]:>20} {header[2]:>20} {header[3]:>7} {header[4]:>18}")
    for label, measured in (("whole command", walls), ("its runs", run_walls)):
        cells = [
            f"{statistics.median(w):.1f} ({min(w):.1f}-{max(w):.1f})"
            for w in (measured[1], measured[2])
        ]
        ratios = [a / b for a, b in zip(measured[1], measured[2], strict=True)]
        ratio = statistics.median(measured[1]) / statistics.median(measured[2])
        rounds = ", ".join(f"{r:.2f}" for r in ratios)
        print(f"{label:<16} {cells[0]:>20} {cells[1]:>20} {ratio:>6.2f}x {rounds:>18}")
    print("\ntarget (issue 27): workers 2 >= 1.8x workers 1")
    print(
        f"the machine's ceiling: {statistics.median(ceilings):.2f}x "
        f"({', '.join(f'{c:.2f}' for c in ceilings)})"
    )
    print(f"the runs ended the same with 1 and 2 workers: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
