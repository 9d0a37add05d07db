"""XOR from a single neuron without bias: DXNN (this implementation) beside neat-python 2.0.

    python benchmarks/xor.py [--runs 100] [--workers 2] [--set key=value ...]

DXNN: `--runs` seeds, the xor scape's defaults (population 10, tanh only, learning none,
BaseMaxMistakes 10, at most 50,000 evaluations or 100 generations), evaluations counted by the
lockstep rule. neat-python: its documented XOR configuration (benchmarks/neat-xor.cfg, population
150, fitness 4 - SSE, threshold 3.9, at most 300 generations), evaluations = genomes evaluated.
Neurons of a solution: DXNN counts every neuron; NEAT counts hidden and output nodes that an
enabled connection reaches (its input nodes are not neurons).
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent


def dxnn_run(url: str, seed: int, sets: list[str]) -> tuple[bool, int, int]:
    from dxnn_db.config import resolve
    from dxnn_db.evolution.generational import GenerationalDriver
    from dxnn_db.evolution.initialize import create_population
    from dxnn_db.store import open_store

    store = open_store(url)
    name = f"xor-seed-{seed}"
    with store.transaction() as session:
        create_population(
            session, name=name, scape="xor", config=resolve("xor", sets=sets), seed=seed
        )
    summary = GenerationalDriver(store, name).run()
    store.dispose()
    return summary.outcome == "solved", summary.evaluations, summary.champion_neurons or 0


def neat_run(seed: int) -> tuple[bool, int, int]:
    import neat

    random.seed(seed)
    config = neat.Config(
        neat.DefaultGenome,
        neat.DefaultReproduction,
        neat.DefaultSpeciesSet,
        neat.DefaultStagnation,
        str(HERE / "neat-xor.cfg"),
    )
    inputs = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)]
    targets = [0.0, 1.0, 1.0, 0.0]
    evaluations = 0

    def evaluate(genomes, config):
        nonlocal evaluations
        for _, genome in genomes:
            evaluations += 1
            net = neat.nn.FeedForwardNetwork.create(genome, config)
            genome.fitness = 4.0 - sum(
                (net.activate(x)[0] - t) ** 2 for x, t in zip(inputs, targets, strict=True)
            )

    population = neat.Population(config)
    winner = population.run(evaluate, 300)
    solved = winner.fitness >= config.fitness_threshold
    used = {key[1] for key, gene in winner.connections.items() if gene.enabled}
    neurons = len([n for n in winner.nodes if n in used or n in config.genome_config.output_keys])
    return solved, evaluations, neurons


def _summarise(label: str, results: list[tuple[bool, int, int]], seconds: float) -> str:
    solved = [r for r in results if r[0]]
    evaluations = [r[1] for r in solved]
    neurons = [r[2] for r in solved]
    if not solved:
        return f"{label:<22}{0:>4}/{len(results):<4}{'-':>10}{'-':>10}{'-':>14}{seconds:>10.1f}"
    counts = {n: neurons.count(n) for n in sorted(set(neurons))}
    spread = " ".join(f"{n}:{c}" for n, c in counts.items())
    return (
        f"{label:<22}{len(solved):>4}/{len(results):<4}{statistics.fmean(evaluations):>10,.0f}"
        f"{statistics.median(evaluations):>10,.0f}{min(neurons):>5}-{max(neurons):<3}"
        f" {spread:<14}{seconds:>8.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--skip-neat", action="store_true")
    args = parser.parse_args()
    url = f"sqlite:///{tempfile.mkdtemp()}/xor-bench.sqlite"
    from dxnn_db.store import open_store

    open_store(url).dispose()  # create the schema once, before the workers start
    seeds = list(range(1, args.runs + 1))
    rows = []
    with ProcessPoolExecutor(args.workers) as pool:
        started = time.perf_counter()
        results = list(pool.map(dxnn_run, [url] * len(seeds), seeds, [args.sets] * len(seeds)))
        rows.append(_summarise("DXNN (dxnn_db)", results, time.perf_counter() - started))
        if not args.skip_neat:
            started = time.perf_counter()
            results = list(pool.map(neat_run, seeds))
            rows.append(_summarise("neat-python 2.0", results, time.perf_counter() - started))
    print(
        f"XOR, {args.runs} runs each, {args.workers} worker processes"
        + (f", DXNN with {' '.join(args.sets)}" if args.sets else "")
    )
    print(f"{'':<22}{'solved':>9}{'mean ev':>10}{'median':>10}{'neurons (count)':>19}{'wall s':>8}")
    print(f"{'paper: DXNN':<22}{'100/100':>9}{'':>10}{'':>10}{'2-3':>7}")
    for row in rows:
        print(row)
    if not args.skip_neat:
        print("neat-python's config: benchmarks/neat-xor.cfg, its XOR example as shipped")


if __name__ == "__main__":
    main()
