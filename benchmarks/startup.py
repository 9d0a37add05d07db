"""Start-up cost of the `dxnn` command, as whole processes, beside `python -c pass`.

    python benchmarks/startup.py [--repeats 15] [--populations 50]

Each command runs `--repeats` times, interleaved with the others (the machine's noise falls on all
of them alike); the table gives the median wall time and its ratio to an empty interpreter. The
database holds `--populations` seed populations of xor (made once, before timing). Targets:
`dxnn --version` <= 0.3 s (issue 9), `dxnn list` on 50 populations <= 0.3 s (issue 31).

The last row is a short bench command's fixed cost: `dxnn bench dpb --task dpb-v --runs 1
--set tuning=cmaes --set max_generations=1 --format json` on that (existing) database, a new seed
each time, its wall minus the batch's own wall as the command reports it (`wall_seconds`: the
population made and its run). What is left is the interpreter, the imports, the configuration's
validation, opening the store and the report. Target (issue 31): <= 0.6 s above `python -c pass`.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"dxnn --version": 0.3, "dxnn list": 0.3}
BENCH_ABOVE_PYTHON = 0.6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--populations", type=int, default=50)
    args = parser.parse_args()
    dxnn = shutil.which("dxnn") or None
    command = [dxnn] if dxnn else [sys.executable, "-m", "dxnn_db"]
    url = f"sqlite:///{Path(tempfile.mkdtemp()) / 'startup.sqlite'}"
    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import new_population
    from dxnn_db.store import open_store

    store = open_store(url)
    for i in range(args.populations):
        new_population(store, "xor", resolve("xor"), name=f"p{i}", seed=i)
    store.dispose()
    cases = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "dxnn --version": [*command, "--version"],
        "dxnn --help": [*command, "--help"],
        "dxnn list": [*command, "list", "--db", url],
        "dxnn status": [*command, "status", "--db", url],
        "dxnn status p0": [*command, "status", "p0", "--db", url],
    }
    times: dict[str, list[float]] = {name: [] for name in cases}
    bench = "bench outside its run"
    times[bench] = []
    for repeat in range(args.repeats):
        for name, argv in cases.items():
            started = time.perf_counter()
            subprocess.run(argv, check=True, capture_output=True)
            times[name].append(time.perf_counter() - started)
        argv = [
            *command, "bench", "dpb", "--task", "dpb-v", "--runs", "1", "--workers", "1",
            "--seed", str(1000 + repeat), "--set", "tuning=cmaes", "--set", "max_generations=1",
            "--format", "json", "--db", url,
        ]  # fmt: skip
        started = time.perf_counter()
        done = subprocess.run(argv, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - started
        times[bench].append(wall - json.loads(done.stdout)["wall_seconds"])
    base = statistics.median(times["python -c pass"])
    print(
        f"start-up, median of {args.repeats} interleaved runs, {args.populations} populations, "
        f"command {' '.join(command)}"
    )
    print(f"{'command':<22}{'median s':>10}{'min s':>8}{'x python':>10}{'target s':>10}")
    for name, values in times.items():
        target = TARGETS.get(name)
        if name == bench:
            target = base + BENCH_ABOVE_PYTHON
        median = statistics.median(values)
        verdict = "" if target is None else (" ok" if median <= target else " MISSED")
        print(
            f"{name:<22}{median:>10.3f}{min(values):>8.3f}{median / base:>10.1f}"
            f"{'' if target is None else f'{target:.2f}':>10}{verdict}"
        )


if __name__ == "__main__":
    main()
