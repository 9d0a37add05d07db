"""Sher's discrete T-maze (docs/tmaze.md): `dxnn bench tmaze` on the held-out seeds, each setting
beside Sher's figures with the issue's targets (the best run reaches 149.2 no later than his; the
population average at 5,000 evaluations at least his), and what one evaluation costs.

    python benchmarks/tmaze.py [--runs 20] [--settings jordan,iterative,neural,feedforward]
        [--workers 2] [--db sqlite:///tmaze-bench.sqlite] [--plots tmaze-bench]

The runs are recorded in --db (a second call reuses the finished ones).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np
from timing import median_seconds

from dxnn_db.cli.tmaze_bench import LABELS, SETTINGS, SHER


def evaluation_microseconds(repeats: int = 2000) -> float:
    """Median time of one evaluation (100 trials) of a seed neural agent, compiled and warm."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import seed_genotype
    from dxnn_db.runtime.phenotype import compile_genotype
    from dxnn_db.sims.registry import make_scape, scape_spec

    config = resolve("tmaze")
    genotype = seed_genotype(scape_spec("tmaze"), config, np.random.default_rng(1), "t/0")
    net = compile_genotype(genotype, config.weight_clamp).agent_net
    scape = make_scape("tmaze", config.scape)
    seeds = iter(range(repeats + 1))  # a new swap trial each call
    return median_seconds(lambda: scape.evaluate(net, next(seeds)), repeats) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--settings", default=",".join(SETTINGS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--db", default="sqlite:///tmaze-bench.sqlite")
    parser.add_argument("--plots", default="tmaze-bench")
    args = parser.parse_args()
    command = [sys.executable, "-m", "dxnn_db", "bench", "tmaze", "--runs", str(args.runs)]
    command += ["--settings", args.settings, "--workers", str(args.workers)]
    command += ["--plots", args.plots, "--db", args.db, "--format", "json"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(done.stderr.strip() or f"dxnn bench tmaze exited with {done.returncode}")
    report = json.loads(done.stdout)
    print(
        f"T-maze, {args.runs} runs per setting on the held-out seeds, "
        f"{report['max_evaluations']:,} evaluations, {report['wall_seconds']:.0f} s; plots: "
        + ", ".join(report["plots"])
    )
    header = ("setting", "best run ev", "Sher", "met", "pop. avg ± sd", "as Sher samples")
    header += ("Sher", "met")
    print(
        f"{header[0]:64} {header[1]:>11} {header[2]:>6} {header[3]:>4} "
        f"{header[4]:>14} {header[5]:>15} {header[6]:>13} {header[7]:>4}"
    )
    for name, setting in report["settings"].items():
        s, sher = setting["summary"], SHER.get(name)
        best = s["best_run_evaluations"]
        sd = s["average_sd"] if s["average_sd"] is not None else 0.0
        cells = [
            f"{best:,}" if best is not None else "never",
            f"{sher['best_reaches']:,}" if sher else "-",
            ("yes" if best is not None and best <= sher["best_reaches"] else "no") if sher else "-",
            f"{s['average']:.1f} ± {sd:.1f}",
            f"{s['sampled']:.1f} ± {s['sampled_sd'] or 0.0:.1f}",
            f"{sher['average']} ± {sher['average_sd']}" if sher else "-",
            # Sher's figure is sampled as he samples (docs/tmaze.md, "What is measured")
            ("yes" if s["sampled"] >= sher["average"] else "no") if sher else "-",
        ]
        print(
            f"{LABELS[name]:64} {cells[0]:>11} {cells[1]:>6} {cells[2]:>4} "
            f"{cells[3]:>14} {cells[4]:>15} {cells[5]:>13} {cells[6]:>4}"
        )
    print(
        f"\none evaluation (100 trials) of a seed neural agent: "
        f"{evaluation_microseconds():.1f} µs (median)"
    )


if __name__ == "__main__":
    main()
