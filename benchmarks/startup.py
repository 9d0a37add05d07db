"""Start-up cost of the `dxnn` command, as whole processes, beside `python -c pass`.

    python benchmarks/startup.py [--repeats 15] [--populations 50]

Each command runs `--repeats` times, interleaved with the others (the machine's noise falls on all
of them alike); the table gives the median wall time and its ratio to an empty interpreter. The
database holds `--populations` seed populations of xor (made once, before timing). Targets (issue
9): `dxnn --version` <= 0.3 s and `dxnn list` on 50 populations <= 0.5 s.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGETS = {"dxnn --version": 0.3, "dxnn list": 0.5}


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
    for _ in range(args.repeats):
        for name, argv in cases.items():
            started = time.perf_counter()
            subprocess.run(argv, check=True, capture_output=True)
            times[name].append(time.perf_counter() - started)
    base = statistics.median(times["python -c pass"])
    print(
        f"start-up, median of {args.repeats} interleaved runs, {args.populations} populations, "
        f"command {' '.join(command)}"
    )
    print(f"{'command':<18}{'median s':>10}{'min s':>8}{'x python':>10}{'target s':>10}")
    for name, values in times.items():
        target = TARGETS.get(name)
        median = statistics.median(values)
        verdict = "" if target is None else (" ok" if median <= target else " MISSED")
        print(
            f"{name:<18}{median:>10.3f}{min(values):>8.3f}{median / base:>10.1f}"
            f"{'' if target is None else f'{target:.1f}':>10}{verdict}"
        )


if __name__ == "__main__":
    main()
