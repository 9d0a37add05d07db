"""The wall time users feel: 1,000 evaluations of a late food-gathering run, this tree against
another commit, side by side.

    python benchmarks/flatland_late.py [--against 2a00162] [--checkpoint late-food.db]
                                       [--evaluations 1000] [--repeats 3]

A late run is one whose lives reach the 20,000-step maximum age, so that its world steps are most
of its wall. The checkpoint is a SQLite copy of a `dxnn bench flatland --experiment food
--versions p10-range+color --runs 1 --seed 1` run taken when it passed --at evaluations (default
20,000). Without the --checkpoint file, the script makes it first with the other commit's tree
(about 10 minutes of one core for the code before issue 27): the older tree cannot read a newer
schema, while this tree upgrades a copy (`dxnn db upgrade`, untimed).

Each repeat times, for each tree in turn (interleaved, so both see the same machine load), the
whole command a user gives, `dxnn resume NAME --max-evaluations E+N` on a fresh copy (a fresh
process: imports and the numba cache load included, ≈ 2 s), after one untimed resume per tree
that fills its numba cache. Both trees must store the same lives (fitness, counts, steps) for the
evaluations run: the table says whether they did. Prints the median (min-max) seconds of each
tree per 1,000 evaluations and their ratio; the target is >= 4x against the code before issue 27
(2a00162).
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flatland_versus import HERE, export

COMMAND = """
import sys
sys.path.insert(0, sys.argv[1])
from dxnn_db.cli.main import main
sys.argv = ["dxnn", *sys.argv[2:]]
main()
"""
BUILD = ["bench", "flatland", "--experiment", "food", "--runs", "1"]
BUILD += ["--versions", "p10-range+color", "--seed", "1", "--quiet"]
LIVES = (
    "SELECT evaluation, species, phase, start_step, end_step, fitness, plants, poison, prey, cause"
    " FROM life WHERE evaluation > ? ORDER BY evaluation"
)


def dxnn(root: Path, cache: Path, *args: str, **popen) -> subprocess.Popen:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env.pop("PYTHONPATH", None)
    return subprocess.Popen([sys.executable, "-c", COMMAND, str(root), *args], env=env, **popen)


def copy(source: Path, target: Path) -> None:
    """A consistent copy of a SQLite file (its write-ahead log included)."""
    for suffix in ("", "-wal", "-shm"):
        Path(f"{target}{suffix}").unlink(missing_ok=True)
    with sqlite3.connect(source) as src, sqlite3.connect(target) as dst:
        src.backup(dst)


def run_state(path: Path) -> tuple[str, int]:
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
        name, evaluations = db.execute("SELECT name, evaluations FROM population").fetchone()
    return name, evaluations


def build(root: Path, cache: Path, checkpoint: Path, at: int, work: Path) -> None:
    """Runs the food run with `root`'s code until it passes `at` evaluations, then keeps a copy."""
    live = work / "building.db"
    print(f"making {checkpoint}: a food run with the other tree, until {at:,} evaluations")
    process = dxnn(root, cache, *BUILD, "--db", f"sqlite:///{live}", "-o", str(work / "plots"))
    try:
        while process.poll() is None:
            time.sleep(10)
            if not live.exists():
                continue
            try:
                _, evaluations = run_state(live)
            except sqlite3.Error:
                continue  # not created yet
            print(f"  {evaluations:,} evaluations", flush=True)
            if evaluations >= at:
                copy(live, checkpoint)
                break
        else:
            raise SystemExit(f"the run ended (status {process.returncode}) before {at:,}")
    finally:
        process.terminate()
        process.wait()
    with sqlite3.connect(checkpoint) as db:  # the copy was taken from a running process
        db.execute(
            "UPDATE population SET lease_host = NULL, lease_pid = NULL, lease_token = NULL,"
            " lease_expires_at = NULL"
        )


def resume(root: Path, cache: Path, checkpoint: Path, work: Path, evaluations: int, upgrade: bool):
    """Seconds of `dxnn resume` for `evaluations` more on a fresh copy, and the lives stored."""
    target = work / "resumed.db"
    copy(checkpoint, target)
    url = f"sqlite:///{target}"
    if upgrade:
        dxnn(root, cache, "db", "upgrade", "--db", url, stdout=subprocess.DEVNULL).wait()
    name, start = run_state(target)
    args = ["resume", name, "--max-evaluations", str(start + evaluations), "--progress", "none"]
    began = time.perf_counter()
    status = dxnn(root, cache, *args, "--db", url, stdout=subprocess.DEVNULL).wait()
    seconds = time.perf_counter() - began
    if status != 0:
        raise SystemExit(f"dxnn resume failed with status {status} ({root})")
    with sqlite3.connect(target) as db:
        lives = db.execute(LIVES, (start,)).fetchall()
    return seconds, lives


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--against", default="2a00162", help="the other commit (default: before issue 27)"
    )
    parser.add_argument("--checkpoint", type=Path, default=Path("late-food.db"))
    parser.add_argument("--at", type=int, default=20_000, help="evaluations of a new checkpoint")
    parser.add_argument("--evaluations", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="flatland-late-") as tmp:
        work = Path(tmp)
        trees = {args.against: export(args.against, work), "this tree": HERE}
        caches = {name: work / f"numba-{i}" for i, name in enumerate(trees)}
        if not args.checkpoint.exists():
            build(trees[args.against], caches[args.against], args.checkpoint, args.at, work)
        name, start = run_state(args.checkpoint)
        upgrade = {args.against: False, "this tree": True}
        for tree, root in trees.items():  # fills each tree's numba cache, untimed
            resume(root, caches[tree], args.checkpoint, work, 100, upgrade[tree])
        seconds: dict[str, list[float]] = {tree: [] for tree in trees}
        lives: dict[str, list] = {}
        for _ in range(args.repeats):
            for tree, root in trees.items():
                wall, stored = resume(
                    root, caches[tree], args.checkpoint, work, args.evaluations, upgrade[tree]
                )
                seconds[tree].append(wall * 1000 / args.evaluations)
                lives.setdefault(tree, stored)
    same = lives[args.against] == lives["this tree"]
    print(f"{name}: resumed at {start:,} evaluations for {args.evaluations:,} more,")
    print(f"median of {args.repeats} interleaved runs of `dxnn resume` (fresh processes)\n")
    header = f"{'tree':<12} {'seconds per 1,000 evaluations (min-max)':>40}"
    print(header)
    print("-" * len(header))
    for tree in trees:
        runs = seconds[tree]
        cell = f"{statistics.median(runs):.1f} ({min(runs):.1f}-{max(runs):.1f})"
        print(f"{tree:<12} {cell:>40}")
    ratio = statistics.median(seconds[args.against]) / statistics.median(seconds["this tree"])
    print(f"\nthis tree is {ratio:.2f}x as fast (target >= 4x against the code before issue 27)")
    print(
        f"both trees stored the same {len(lives['this tree']):,} lives: {'yes' if same else 'NO'}"
    )


if __name__ == "__main__":
    main()
