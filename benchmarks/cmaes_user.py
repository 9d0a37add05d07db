"""Double pole balancing solved as a pycma user would: no dxnn_db anywhere in this file.

    python benchmarks/cmaes_user.py --task dpb-v|dpb-nv [--runs 10] [--seed 1] [--format json]

The independent peer of benchmarks/overhead.py's whole-command rows. Everything is written here
from the problem's description (specs/dpb.md, gomez variant): the cart and two poles integrated
by RK4 (two 0.01 s steps per 0.02 s control step, force held, clipped to [-10, 10], NaN -> +10,
|F| >= 10/256 N), failure at |x| > 2.4 m or |θ| > 0.628329 rad, the scaled observations
(dpb-v: all six, dpb-nv: x, θ1, θ2), and a fixed network of tanh neurons in one plain numba
loop: dpb-v one neuron on the six inputs (6 weights), dpb-nv two neurons on the three inputs and
on both neurons' previous outputs (10 weights); neuron 0's output times 10 N is the force.

CMA-ES (pycma, sigma0 1, x0 0, its default population, ask/tell one candidate at a time, a
restart from x0 whenever it stops on its own criteria) until one evaluation (an episode from the
4-degree start) balances 100,000 steps or 50,000 evaluations are spent; then, as the user's
report of a solution, its generalization score: of the 625 standard starts, how many it balances
for 1,000 steps. Sampling is seeded per run (numpy Generator of the run's seed).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from numba import njit

GOAL = 100_000
MAX_EVALUATIONS = 50_000
G, M_CART, M1, M2, L1, L2, MU_P, MU_C = -9.8, 1.0, 0.1, 0.01, 0.5, 0.05, 2e-6, 5e-4
MIN_FORCE = 10.0 / 256.0


@njit(cache=True)
def accelerations(xd, t1, t1d, t2, t2d, force):
    s1, c1, s2, c2 = math.sin(t1), math.cos(t1), math.sin(t2), math.cos(t2)
    fric1 = MU_P * t1d / (M1 * L1)
    fric2 = MU_P * t2d / (M2 * L2)
    f1 = M1 * L1 * t1d * t1d * s1 + 0.75 * M1 * c1 * (fric1 + G * s1)
    f2 = M2 * L2 * t2d * t2d * s2 + 0.75 * M2 * c2 * (fric2 + G * s2)
    mt1 = M1 * (1.0 - 0.75 * c1 * c1)
    mt2 = M2 * (1.0 - 0.75 * c2 * c2)
    xdd = (force - MU_C * (1.0 if xd >= 0.0 else -1.0) + f1 + f2) / (M_CART + mt1 + mt2)
    return xdd, -0.75 / L1 * (xdd * c1 + G * s1 + fric1), -0.75 / L2 * (xdd * c2 + G * s2 + fric2)


@njit(cache=True)
def control_step(s, force):
    if math.isnan(force):
        force = 10.0
    force = min(max(force, -10.0), 10.0)
    if 0.0 <= force < MIN_FORCE:
        force = MIN_FORCE
    elif -MIN_FORCE < force < 0.0:
        force = -MIN_FORCE
    h = 0.01
    for _ in range(2):
        x, xd, t1, t1d, t2, t2d = s[0], s[1], s[2], s[3], s[4], s[5]
        a1, b1, c1 = accelerations(xd, t1, t1d, t2, t2d, force)
        xd2, t1d2, t2d2 = xd + h / 2 * a1, t1d + h / 2 * b1, t2d + h / 2 * c1
        a2, b2, c2 = accelerations(xd2, t1 + h / 2 * t1d, t1d2, t2 + h / 2 * t2d, t2d2, force)
        xd3, t1d3, t2d3 = xd + h / 2 * a2, t1d + h / 2 * b2, t2d + h / 2 * c2
        a3, b3, c3 = accelerations(xd3, t1 + h / 2 * t1d2, t1d3, t2 + h / 2 * t2d2, t2d3, force)
        xd4, t1d4, t2d4 = xd + h * a3, t1d + h * b3, t2d + h * c3
        a4, b4, c4 = accelerations(xd4, t1 + h * t1d3, t1d4, t2 + h * t2d3, t2d4, force)
        s[0] = x + h / 6 * (xd + 2 * xd2 + 2 * xd3 + xd4)
        s[1] = xd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        s[2] = t1 + h / 6 * (t1d + 2 * t1d2 + 2 * t1d3 + t1d4)
        s[3] = t1d + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        s[4] = t2 + h / 6 * (t2d + 2 * t2d2 + 2 * t2d3 + t2d4)
        s[5] = t2d + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4)


@njit(cache=True)
def episode(w, velocities, start, max_steps):
    """Steps balanced by the fixed network with weights `w` from `start`."""
    s = start.copy()
    h0 = h1 = 0.0
    for t in range(max_steps):
        if velocities:
            u = (
                w[0] * s[0] / 2.4
                + w[1] * s[1] / 10.0
                + w[2] * s[2] / 0.628329
                + w[3] * s[3] / 5.0
                + w[4] * s[4] / 0.628329
                + w[5] * s[5] / 16.0
            )
            h0 = math.tanh(u)
        else:
            x, a, b = s[0] / 2.4, s[2] / 0.52, s[4] / 0.52
            n0 = math.tanh(w[0] * x + w[1] * a + w[2] * b + w[3] * h0 + w[4] * h1)
            n1 = math.tanh(w[5] * x + w[6] * a + w[7] * b + w[8] * h0 + w[9] * h1)
            h0, h1 = n0, n1
        control_step(s, 10.0 * h0)
        if not (abs(s[0]) <= 2.4 and abs(s[2]) <= 0.628329 and abs(s[4]) <= 0.628329):
            return t
    return max_steps


@njit(cache=True)
def generalization(w, velocities, starts):
    passed = 0
    for i in range(starts.shape[0]):
        if episode(w, velocities, starts[i], 1_000) >= 1_000:
            passed += 1
    return passed


def standard_starts() -> np.ndarray:
    v = np.array([0.05, 0.25, 0.5, 0.75, 0.95])
    grid = np.meshgrid(
        4.32 * v - 2.16, 2.70 * v - 1.35, 0.12566304 * v - 0.06283152, 0.30019504 * v - 0.15009752,
        indexing="ij",
    )  # fmt: skip
    starts = np.zeros((625, 6))
    starts[:, :4] = np.stack([g.ravel() for g in grid], axis=1)
    return starts


def solve(task: str, seed: int) -> dict:
    """One run: evaluations to the first 100,000-step episode, and that solution's score."""
    import cma

    velocities = task == "dpb-v"
    start = np.array([0.0, 0.0, math.radians(4.0), 0.0, 0.0, 0.0])
    rng = np.random.default_rng(seed)
    options = {"randn": lambda *shape: rng.standard_normal(shape), "seed": np.nan, "verbose": -9}
    evaluations = 0
    while evaluations < MAX_EVALUATIONS:
        es = cma.CMAEvolutionStrategy(np.zeros(6 if velocities else 10), 1.0, options)
        while not es.stop() and evaluations < MAX_EVALUATIONS:
            candidates = es.ask()
            losses = []
            for w in candidates:
                evaluations += 1
                steps = episode(np.asarray(w), velocities, start, GOAL)
                if steps >= GOAL:
                    score = generalization(np.asarray(w), velocities, standard_starts())
                    return {"seed": seed, "solved": True, "evaluations": evaluations,
                            "generalization": int(score)}  # fmt: skip
                losses.append(-float(steps))
            es.tell(candidates, losses)
    return {"seed": seed, "solved": False, "evaluations": evaluations, "generalization": None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", choices=["dpb-v", "dpb-nv"], required=True)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1, help="seed of the first run")
    parser.add_argument("--format", choices=["table", "json"], default="table")
    args = parser.parse_args()
    started = time.perf_counter()
    runs = [solve(args.task, seed) for seed in range(args.seed, args.seed + args.runs)]
    wall = time.perf_counter() - started
    if args.format == "json":
        print(json.dumps({"task": args.task, "wall_seconds": wall, "runs": runs}))
        return
    solved = [r for r in runs if r["solved"]]
    print(f"{args.task}: {len(solved)}/{len(runs)} solved, {wall:.1f} s")
    for r in runs:
        print(f"  seed {r['seed']}: {r['evaluations']} evaluations, score {r['generalization']}")


if __name__ == "__main__":
    main()
