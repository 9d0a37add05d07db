"""Peers on dxnn_db's double-pole simulator: CMA-ES on a fixed network, and neat-python 2.0.

    python benchmarks/peers.py --task dpb-v|dpb-nv [--runs 30] [--seed 1] [--workers 2]
        [--method cmaes|neat|all] [--neat-runs N] [--format table|json]
        [--neurons K] [--recurrent yes|no] [--bias yes|no] [--sigma0 1.0] [--popsize N]

Both peers use the same simulator as DXNN (dxnn_db.sims.dpb, gomez variant, specs/dpb.md): one
evaluation is one episode from the start state, fitness = control steps balanced (at most 100,000),
and a run is solved by the first evaluation that balances 100,000 steps. A run fails after
--max-evaluations (50,000) evaluations. Evaluations are counted up to and including the solving one.

CMA-ES (the `cma` package) optimises the flat parameter array (edge weights, then biases) of a
FIXED network built as a dxnn_db Genotype and compiled once: K tanh neurons in layer 0, each fed by
the whole sensor vector (one block link) and, when recurrent, by every neuron including itself
(`neuron` links, read from the previous cycle); optional biases; neuron 0 drives the cart force.
Each candidate is evaluated with make_scape(task).evaluate; candidates are evaluated one by one
(ask/tell) and the run stops at the solving evaluation, mid-population. Defaults:
- dpb-v: K=1, not recurrent, no bias: 6 weights;
- dpb-nv: K=2, fully recurrent, no bias: 2 x (3 + 2) = 10 weights;
- sigma0 = 1.0, x0 = zeros, popsize = CMA-ES's default 4 + floor(3 ln n);
- when CMA-ES stops on its own criteria (e.g. a flat fitness landscape) it restarts from x0 with
  the same settings (sampling continues from the run's generator); the evaluation count runs on.
Sampling is seeded per run: the `randn` option draws from numpy.random.default_rng(run seed), and
numpy's global RNG (which cma uses for anything else) is seeded with the run seed as well.

NEAT (neat-python 2.0, benchmarks/neat-dpb.cfg: population 150, recurrent genomes, tanh, the NEAT
paper's mutation rates) with neat.nn.RecurrentNetwork, reset before each episode. The episode is a
plain Python loop calling net.activate and the compiled physics.observe / control_step / failed
(slower per step than the compiled episodes, though most episodes are short). The force is
10 * output. Evaluations = genomes evaluated until the first balances 100,000 steps; the generation
cap is max-evaluations / 150. Python's `random` is seeded per run (Population seed).

Neurons of a solution: CMA-ES counts K; NEAT counts the hidden and output nodes that an enabled
connection reaches (its input nodes are not neurons).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np

from dxnn_db.analysis import paper
from dxnn_db.sims.registry import scape_spec

HERE = Path(__file__).resolve().parent
NEAT_CONFIG = HERE / "neat-dpb.cfg"
TASKS = ("dpb-v", "dpb-nv")
GOAL = 100_000  # steps balanced
MAX_EVALUATIONS = 50_000
FORCE = 10.0
# Default fixed networks for CMA-ES: (neurons, recurrent, bias).
CMA_NETWORKS = {"dpb-v": (1, False, False), "dpb-nv": (2, True, False)}
# Published evaluations to solve (mean): the DXNN paper's Tables 1 and 2 (which copy Gomez,
# Schmidhuber & Miikkulainen 2008), as dxnn_db/analysis/paper.py transcribes them.
PUBLISHED = {
    (method, task): dict(paper.double_pole_rows(scape_spec(task).paper))[row]
    for method, row in (("cmaes", "CMA-ES"), ("neat", "NEAT"))
    for task in ("dpb-v", "dpb-nv")
}


class Result(NamedTuple):
    solved: bool
    evaluations: int
    neurons: int  # of the solution; 0 when unsolved
    restarts: int = 0  # CMA-ES restarts after its own stopping criteria


# ---- CMA-ES on a fixed network -----------------------------------------------------------------


def fixed_network(task: str, neurons: int, recurrent: bool, bias: bool):
    """The CoSyNE-style fixed single-layer network as a dxnn_db Genotype, weights and biases 0."""
    from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
    from dxnn_db.sims.registry import scape_spec

    info = scape_spec(task)
    (sensor,), (actuator,) = info.sensors, info.actuators
    synapses = []
    for j in range(neurons):
        synapses.append(
            SynapseGene(len(synapses), j, "block", (0.0,) * sensor.vector_length, from_sensor=0)
        )
        if recurrent:
            for i in range(neurons):
                synapses.append(SynapseGene(len(synapses), j, "neuron", (0.0,), from_neuron=i))
    return Genotype(
        label=f"{task}-fixed-{neurons}",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, sensor.name, sensor.vector_length),),
        actuators=(ActuatorGene(0, actuator.name, actuator.vector_length, (0,)),),
        neurons=tuple(
            NeuronGene(j, 0.0, "tanh", "none", 0, 0.0 if bias else None) for j in range(neurons)
        ),
        synapses=tuple(synapses),
    )


def cmaes_run(
    task: str,
    seed: int,
    neurons: int,
    recurrent: bool,
    bias: bool,
    sigma0: float,
    popsize: int | None,
    max_evaluations: int,
) -> Result:
    import cma

    from dxnn_db.runtime.phenotype import compile_genotype
    from dxnn_db.sims.registry import make_scape

    phenotype = compile_genotype(fixed_network(task, neurons, recurrent, bias))
    scape = make_scape(task, {"variant": "gomez"})
    np.random.seed(seed)  # anything cma draws outside `randn`
    rng = np.random.default_rng(seed)
    # With its own `randn`, cma ignores 'seed' (NaN: skip its time-based seeding entirely).
    options = {
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": float("nan"),
        "verbose": -9,
    }
    if popsize:
        options["popsize"] = popsize
    x0 = np.zeros(len(phenotype.params))
    evaluations = 0
    restarts = -1
    while True:  # a restart whenever CMA-ES stops on its own criteria
        restarts += 1
        es = cma.CMAEvolutionStrategy(x0, sigma0, options)
        while not es.stop():
            candidates = es.ask()
            losses = []
            for x in candidates:
                evaluations += 1
                evaluation = scape.evaluate(phenotype.with_params(np.asarray(x, dtype=float)), 0)
                if evaluation.goal:
                    return Result(True, evaluations, neurons, restarts)
                if evaluations >= max_evaluations:
                    return Result(False, evaluations, 0, restarts)
                losses.append(-evaluation.fitness)  # cma minimises
            es.tell(candidates, losses)


# ---- NEAT with recurrent networks --------------------------------------------------------------


def neat_config(task: str):
    """benchmarks/neat-dpb.cfg with num_inputs set to the task's sensor length (6 or 3)."""
    import neat

    from dxnn_db.sims.registry import scape_spec

    config = neat.Config(
        neat.DefaultGenome,
        neat.DefaultReproduction,
        neat.DefaultSpeciesSet,
        neat.DefaultStagnation,
        str(NEAT_CONFIG),
    )
    genome = config.genome_config
    genome.num_inputs = scape_spec(task).sensors[0].vector_length
    genome.input_keys = [-i - 1 for i in range(genome.num_inputs)]
    return config


def neat_episode(net, velocities: bool, p: np.ndarray, max_steps: int = GOAL) -> int:
    """Steps balanced from the start state; the same loop as dxnn_db's compiled `balance`."""
    from dxnn_db.sims.dpb.physics import START_STATE, control_step, failed, observe

    net.reset()
    state = START_STATE.copy()
    x = np.zeros(6 if velocities else 3)
    for t in range(max_steps):
        observe(state, velocities, x)
        y = net.activate(x.tolist())[0]
        control_step(state, FORCE * y, p)
        if failed(state):
            return t
    return max_steps


def neat_run(task: str, seed: int, max_evaluations: int) -> Result:
    import neat

    from dxnn_db.sims.dpb.physics import params

    config = neat_config(task)
    p = params("gomez")
    velocities = task == "dpb-v"
    evaluations = 0
    winner = None

    def evaluate(genomes, config):
        nonlocal evaluations, winner
        for _, genome in genomes:
            if winner is not None or evaluations >= max_evaluations:
                genome.fitness = 0.0  # not evaluated: the run is over
                continue
            evaluations += 1
            net = neat.nn.RecurrentNetwork.create(genome, config)
            genome.fitness = float(neat_episode(net, velocities, p))
            if genome.fitness >= GOAL:
                winner = genome

    population = neat.Population(config, seed=seed)
    population.run(evaluate, math.ceil(max_evaluations / config.pop_size))
    if winner is None:
        return Result(False, evaluations, 0)
    used = {key[1] for key, gene in winner.connections.items() if gene.enabled}
    outputs = config.genome_config.output_keys
    neurons = len([n for n in winner.nodes if n in used or n in outputs])
    return Result(True, evaluations, neurons)


# ---- table -------------------------------------------------------------------------------------


def summarise(method: str, task: str, results: list[Result], seconds: float, setup: str) -> dict:
    solved = [r for r in results if r.solved]
    evaluations = [r.evaluations for r in solved]
    neurons = sorted({r.neurons for r in solved})
    return {
        "method": method,
        "task": task,
        "setup": setup,
        "runs": len(results),
        "solved": len(solved),
        "mean": statistics.fmean(evaluations) if solved else None,
        "median": statistics.median(evaluations) if solved else None,
        "std": statistics.stdev(evaluations) if len(solved) > 1 else None,
        "neurons": "-" if not neurons else "-".join(map(str, sorted({neurons[0], neurons[-1]}))),
        "evaluations": [r.evaluations for r in results],  # every run, seed order
        "restarts": [r.restarts for r in results],
        "published_mean": PUBLISHED.get((method, task)),
        "wall_s": seconds,
    }


def peer_rows(
    task: str,
    runs: int = 30,
    workers: int = 2,
    methods: tuple[str, ...] = ("cmaes",),
    neat_runs: int | None = None,
    neurons: int | None = None,
    recurrent: bool | None = None,
    bias: bool | None = None,
    sigma0: float = 1.0,
    popsize: int | None = None,
    max_evaluations: int = MAX_EVALUATIONS,
    first_seed: int = 1,
) -> list[dict]:
    """One summary row per method (see `summarise`); runs use seeds first_seed.. (runs of
    them), in a process pool.

    neurons / recurrent / bias default to CMA_NETWORKS[task]; neat_runs defaults to runs.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    default = CMA_NETWORKS[task]
    k = neurons if neurons is not None else default[0]
    rec = recurrent if recurrent is not None else default[1]
    bia = bias if bias is not None else default[2]
    rows = []
    with ProcessPoolExecutor(workers) as pool:
        if "cmaes" in methods:
            run = partial(
                cmaes_run,
                task,
                neurons=k,
                recurrent=rec,
                bias=bia,
                sigma0=sigma0,
                popsize=popsize,
                max_evaluations=max_evaluations,
            )
            started = time.perf_counter()
            results = list(pool.map(run, range(first_seed, first_seed + runs)))
            n_params = len(_params_of(task, k, rec, bia))
            setup = (
                f"{k} tanh, {'recurrent' if rec else 'no recurrence'}, "
                f"{'bias' if bia else 'no bias'}: {n_params} params, sigma0 {sigma0}, "
                f"popsize {popsize or 4 + int(3 * math.log(n_params))}"
            )
            rows.append(summarise("cmaes", task, results, time.perf_counter() - started, setup))
        if "neat" in methods:
            count = neat_runs if neat_runs is not None else runs
            run = partial(neat_run, task, max_evaluations=max_evaluations)
            started = time.perf_counter()
            results = list(pool.map(run, range(first_seed, first_seed + count)))
            rows.append(
                summarise(
                    "neat",
                    task,
                    results,
                    time.perf_counter() - started,
                    "neat-python 2.0, neat-dpb.cfg, pop 150, recurrent",
                )
            )
    return rows


def _params_of(task: str, neurons: int, recurrent: bool, bias: bool) -> np.ndarray:
    from dxnn_db.runtime.phenotype import compile_genotype

    return compile_genotype(fixed_network(task, neurons, recurrent, bias)).params


def format_table(rows: list[dict]) -> str:
    def number(value, spec=",.0f"):
        return "-" if value is None else format(value, spec)

    lines = [
        f"{'method':<8}{'task':<8}{'solved':>8}{'mean ev':>10}{'median':>9}{'std':>9}"
        f"{'neurons':>9}{'wall s':>9}{'published':>11}  setup"
    ]
    for r in rows:
        lines.append(
            f"{r['method']:<8}{r['task']:<8}{str(r['solved']) + '/' + str(r['runs']):>8}"
            f"{number(r['mean']):>10}{number(r['median']):>9}{number(r['std']):>9}"
            f"{r['neurons']:>9}{r['wall_s']:>9.1f}{number(r['published_mean']):>11}  {r['setup']}"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    yes_no = {"yes": True, "no": False}
    parser.add_argument("--task", choices=TASKS, required=True)
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1, help="seed of the first run")
    parser.add_argument("--neat-runs", type=int, help="NEAT runs (default: --runs)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--method", choices=("cmaes", "neat", "all"), default="cmaes")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    parser.add_argument("--neurons", type=int, help="CMA-ES network size (default: per task)")
    parser.add_argument("--recurrent", choices=yes_no, help="CMA-ES recurrent links")
    parser.add_argument("--bias", choices=yes_no, help="CMA-ES neuron biases")
    parser.add_argument("--sigma0", type=float, default=1.0)
    parser.add_argument("--popsize", type=int, help="CMA-ES population (default 4 + 3 ln n)")
    parser.add_argument("--max-evaluations", type=int, default=MAX_EVALUATIONS)
    args = parser.parse_args()
    methods = ("cmaes", "neat") if args.method == "all" else (args.method,)
    rows = peer_rows(
        args.task,
        args.runs,
        args.workers,
        methods,
        neat_runs=args.neat_runs,
        neurons=args.neurons,
        recurrent=None if args.recurrent is None else yes_no[args.recurrent],
        bias=None if args.bias is None else yes_no[args.bias],
        sigma0=args.sigma0,
        popsize=args.popsize,
        max_evaluations=args.max_evaluations,
        first_seed=args.seed,
    )
    if args.format == "json":
        print(json.dumps(rows, indent=2))
        return
    print(
        f"{args.task}, gomez variant, {args.workers} worker processes; evaluations to the first "
        f"that balances {GOAL:,} steps, failure after {args.max_evaluations:,}; "
        "mean/median/std over solved runs"
    )
    print(format_table(rows))


if __name__ == "__main__":
    main()
