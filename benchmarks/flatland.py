"""Flatland world speed: robot-steps per second on one core, and where the time goes.

    python benchmarks/flatland.py [--steps 4000] [--repeats 3]

Two scenes, each run as a steady state (a robot that dies is replaced at the end of the step by a
new one with fresh random weights, as the steady-state driver will do):
(a) food and poison: 10 prey, 10 plants, 10 poison;
(b) predators and prey: 20 prey, 10 predators, 10 plants.
Every robot is driven by a compiled 2-neuron network (one layer of tanh neurons for the
two_wheels actuator, each fed by the range and the color sensor, weights uniform in [-π/2, π/2]:
DXNN2's seed, `seed_layers = "dxnn2"`; the paper's seed has two more neurons in front). Each
scene runs four ways: "compiled" (the default world: rays, networks and moves in one compiled call
per step), "compiled, timed" (the same passes as three calls, each
timed: the phase split of the row above), "pymunk moves" (compiled rays, the moves robot by robot
through pymunk's queries: the reference, and the world before issue 27) and "pymunk" (the rays
through five `segment_query_first` calls per robot as well); all four give the same numbers.
robot-steps = sum over steps of the robots alive in it; lives = robots that entered (the first
ones and every replacement). The profile (every row but "compiled", whose step is not split)
splits the time per robot-step into the world's phases:
sense (rays), think (all networks, one compiled call), move (the drive, the moves with their
contacts, the charges: one compiled call, then the step's events and deaths in Python; or robot
by robot through pymunk), bookkeeping (the replacements' entry); "other" is the loop's own time
outside `World.step` (compiling the replacements' genotypes, add_robot). Medians of --repeats
runs, interleaved so every path sees the same machine load. The target is >= 400,000
robot-steps/s per core for both scenes (issue 27).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pymunk

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.phenotype import Net, compile_genotype
from dxnn_db.sims.flatland.config import (
    COLOR_SENSOR,
    DRIVE_ACTUATOR,
    N_RAYS,
    PREDATOR,
    PREY,
    RANGE_SENSOR,
    FlatlandConfig,
)
from dxnn_db.sims.flatland.world import World

SCENES = {
    "(a) 10 prey, 10 plants, 10 poison": (FlatlandConfig(poison=10), {PREY: 10}),
    "(b) 20 prey + 10 predators, 10 plants": (FlatlandConfig(), {PREY: 20, PREDATOR: 10}),
}
# path -> (ray pass, move phase, phases timed)
PATHS = {
    "compiled": ("compiled", "compiled", False),
    "compiled, timed": ("compiled", "compiled", True),
    "pymunk moves": ("compiled", "pymunk", True),
    "pymunk": ("pymunk", "pymunk", True),
}
PHASES = ("sense", "think", "move", "bookkeeping")


def seed_net(rng: np.random.Generator) -> Net:
    """Two tanh neurons, each reading range(5) and color(5), feeding two_wheels."""
    weights = rng.uniform(-np.pi / 2, np.pi / 2, size=(2, 2, N_RAYS))
    synapses = tuple(
        SynapseGene(2 * n + s, n, "block", tuple(weights[n, s]), from_sensor=s)
        for n in range(2)
        for s in range(2)
    )
    genotype = Genotype(
        label="bench",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, RANGE_SENSOR, N_RAYS), SensorGene(1, COLOR_SENSOR, N_RAYS)),
        actuators=(ActuatorGene(0, DRIVE_ACTUATOR, 2, (0, 1)),),
        neurons=tuple(NeuronGene(n, 0.0, "tanh", "none", 0) for n in range(2)),
        synapses=synapses,
    )
    return compile_genotype(genotype).net


def run(scene: str, path: str, steps: int, seed: int = 1) -> dict[str, float]:
    config, counts = SCENES[scene]
    ray_path, move_path, timed = PATHS[path]
    world = World(config, seed=seed, rays=ray_path, moves=move_path)
    rng = np.random.default_rng(seed + 1000)  # the networks' weights: the same for both paths
    serial = dict.fromkeys(counts, 0)

    def enter(species: str) -> None:
        world.add_robot(species, serial[species], seed_net(rng))
        serial[species] += 1

    for species, count in counts.items():
        for _ in range(count):
            enter(species)
    for _ in range(50):  # warm-up: numba's compile (or cache load), first allocations
        world.step()
    world.profile = dict.fromkeys(PHASES, 0.0) if timed else None
    robot_steps = 0
    start = time.perf_counter()
    for _ in range(steps):
        robot_steps += len(world)
        report = world.step()
        for life in report.deaths:
            enter(life.species)
    seconds = time.perf_counter() - start
    result = {
        "rate": robot_steps / seconds,
        "robot_steps": robot_steps,
        "lives": sum(serial.values()),
    }
    if timed:
        for phase in PHASES:
            result[phase] = world.profile[phase] / robot_steps * 1e6
        result["other"] = seconds / robot_steps * 1e6 - sum(result[p] for p in PHASES)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    results: dict[tuple[str, str], list[dict[str, float]]] = {}
    for _ in range(args.repeats):
        for scene in SCENES:
            for path in PATHS:
                results.setdefault((scene, path), []).append(run(scene, path, args.steps))

    print(f"Flatland, one core, {args.steps} steps per run, median of {args.repeats} runs")
    print(f"(numpy {np.__version__}, pymunk {pymunk.version})\n")
    header = (
        f"{'scene':<40} {'path':<15} {'lives':>6} {'robot-steps/s':>13}   "
        + "  ".join(f"{p:>6}" for p in (*PHASES, "other"))
        + "   (µs per robot-step)"
    )
    print(header)
    print("-" * len(header))
    for (scene, path), runs in results.items():
        median = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        phases = "  ".join(
            f"{median[p]:6.2f}" if p in median else f"{'-':>6}" for p in (*PHASES, "other")
        )
        print(f"{scene:<40} {path:<15} {median['lives']:6.0f} {median['rate']:13,.0f}   {phases}")
    print("\ntarget: >= 400,000 robot-steps/s per core on the compiled path (issue 27)")


if __name__ == "__main__":
    main()
