"""Flatland world speed of this tree against another commit, side by side: benchmarks/flatland.py's
scenes run by each tree in turn (interleaved, so both see the same machine load).

    python benchmarks/flatland_versus.py [--against main] [--steps 4000] [--repeats 3]

The other commit is exported with `git archive` into a temporary directory; each run is a fresh
process importing one tree's `dxnn_db` and calling its benchmarks/flatland.py `run(scene,
"compiled", steps)` after an untimed run of 1,000 steps (numba compiles some typed-list methods
only when the first robot dies), with its own numba cache. Prints the median robot-steps/s of
each tree and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
SCENES = ("(a) 10 prey, 10 plants, 10 poison", "(b) 20 prey + 10 predators, 10 plants")
DRIVER = """
import json, sys
root = sys.argv[1]
sys.path[:0] = [root, root + "/benchmarks"]
import flatland
flatland.run(sys.argv[2], "compiled", 1000)  # warm-up: compiles what deaths and entries call
print(json.dumps(flatland.run(sys.argv[2], "compiled", int(sys.argv[3]))))
"""


def export(ref: str, into: Path) -> Path:
    archive = into / "tree.tar"
    subprocess.run(
        ["git", "-C", str(HERE), "archive", "--format=tar", "-o", str(archive), ref], check=True
    )
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def run(root: Path, cache: Path, scene: str, steps: int) -> dict[str, float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", DRIVER, str(root), scene, str(steps)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="main", help="the other commit (default: main)")
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="flatland-versus-") as tmp:
        trees = {"this tree": HERE, args.against: export(args.against, Path(tmp))}
        caches = {name: Path(tmp) / f"numba-{i}" for i, name in enumerate(trees)}
        for name, root in trees.items():  # compile (or load) each tree's kernels, untimed
            run(root, caches[name], SCENES[0], 100)
        rates: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.repeats):
            for scene in SCENES:
                for name, root in trees.items():
                    result = run(root, caches[name], scene, args.steps)
                    rates.setdefault((scene, name), []).append(result["rate"])
    print(f"Flatland robot-steps/s, one core, {args.steps} steps, median of {args.repeats}")
    print("(interleaved runs; each a fresh process)\n")
    header = f"{'scene':<40} {args.against:>26} {'this tree':>26} {'ratio':>7}"
    print(header + "   (median (min-max) robot-steps/s)")
    print("-" * len(header))
    for scene in SCENES:
        cells = []
        for name in (args.against, "this tree"):
            runs = rates[(scene, name)]
            cells.append(f"{statistics.median(runs):,.0f} ({min(runs):,.0f}-{max(runs):,.0f})")
        ratio = statistics.median(rates[(scene, "this tree")]) / statistics.median(
            rates[(scene, args.against)]
        )
        print(f"{scene:<40} {cells[0]:>26} {cells[1]:>26} {ratio:6.2f}x")


if __name__ == "__main__":
    main()
