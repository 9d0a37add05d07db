"""Network evaluation speed: the compiled fast path, the plain-Python reference and neat-python.

    python benchmarks/runtime.py [--repeats 5]

1. A 100,000-cycle episode of a 3-neuron recurrent network with 6 inputs, over one stand-in
   dynamics (a damped 6-d linear system driven by the network's output), on the fast path (episode
   loop compiled, calling the compiled network step), on the reference evaluator, and on
   neat-python 2.0's RecurrentNetwork built with the same weights (its recurrence semantics differ:
   every link reads the previous step; this is a timing comparison).
2. Cycles per second of a 1,000-neuron random recurrent network.
3. Compile time from the database: load_genotype + compile_genotype.
4. Double-pole episodes (dpb-v) of the 3-neuron network with 200 random weight sets (short ones):
   the compiled scape beside the same episodes through gymnasium (`gym:dxnn/DoublePole-v0`, one
   Python call per step).
Medians of --repeats runs, interleaved so every contestant sees the same machine load.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.jit import njit
from dxnn_db.runtime.kernels import new_state, reset, step
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.reference import ReferenceNetwork

CYCLES = 100_000
# The stand-in dynamics: x <- A x + b u, with A a damped rotation of each pair of coordinates.
_A = np.zeros((6, 6))
for _k in range(3):
    _c, _s = 0.999 * np.cos(0.05 * (_k + 1)), 0.999 * np.sin(0.05 * (_k + 1))
    _A[2 * _k : 2 * _k + 2, 2 * _k : 2 * _k + 2] = [[_c, -_s], [_s, _c]]
_B = np.array([0.01, 0.02, -0.01, 0.015, 0.005, -0.02])
A_LIST, B_LIST = _A.tolist(), _B.tolist()


def three_neuron_genotype() -> Genotype:
    """Neuron 0 reads the 6 inputs; 1 and 2 share a layer (recurrent both ways) and loop on 1."""
    return Genotype(
        label="bench/0",
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "state", 6),),
        actuators=(ActuatorGene(0, "force", 1, (2,)),),
        neurons=(
            NeuronGene(0, 0.0, "tanh", "none", 0, 0.1),
            NeuronGene(1, 0.5, "tanh", "none", 0),
            NeuronGene(2, 0.5, "tanh", "none", 0, -0.2),
        ),
        synapses=(
            SynapseGene(0, 0, "block", (0.5, -0.3, 0.8, 0.1, -0.6, 0.4), from_sensor=0),
            SynapseGene(1, 1, "neuron", (1.2,), from_neuron=0),
            SynapseGene(2, 1, "neuron", (0.7,), from_neuron=1),
            SynapseGene(3, 1, "neuron", (-0.4,), from_neuron=2),
            SynapseGene(4, 2, "neuron", (0.9,), from_neuron=1),
            SynapseGene(5, 2, "neuron", (0.3,), from_neuron=0),
        ),
    )


@njit
def fast_episode(net, buf, w, cycles, a, b):
    x = np.zeros(6)
    x[0] = 1.0
    nxt = np.zeros(6)
    out = np.zeros(1)
    reset(net, buf, w)
    total = 0.0
    for _ in range(cycles):
        step(net, buf, w, x, out)
        for i in range(6):
            acc = b[i] * out[0]
            for j in range(6):
                acc += a[i, j] * x[j]
            nxt[i] = acc
        x[:] = nxt
        total += out[0]
    return total


def python_episode(activate, cycles: int) -> float:
    """The same dynamics in plain Python around any `activate(inputs) -> outputs`."""
    x = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    total = 0.0
    for _ in range(cycles):
        u = activate(x)[0]
        x = [sum(A_LIST[i][j] * x[j] for j in range(6)) + B_LIST[i] * u for i in range(6)]
        total += u
    return total


def neat_network(genotype: Genotype):
    from neat.activations import tanh_activation
    from neat.aggregations import sum_aggregation
    from neat.nn import RecurrentNetwork

    inputs = [-(i + 1) for i in range(6)]
    evals = []
    for neuron in genotype.neurons:
        links = []
        for synapse in genotype.inputs_of(neuron.number):
            if synapse.link_type == "block":
                links += list(zip(inputs, synapse.weights, strict=True))
            else:
                links.append((synapse.from_neuron, synapse.weights[0]))
        evals.append(
            (neuron.number, tanh_activation, sum_aggregation, neuron.bias or 0.0, 1.0, links)
        )
    return RecurrentNetwork(inputs, [2], evals)


def random_genotype(rng, neurons: int, fan_in: int, label: str) -> Genotype:
    layers = rng.choice([0.0, 0.25, 0.5, 0.75], size=neurons)
    synapses = [SynapseGene(0, 0, "block", tuple(rng.normal(size=4)), from_sensor=0)]
    for n in range(neurons):
        for _ in range(fan_in):
            synapses.append(
                SynapseGene(
                    len(synapses),
                    n,
                    "neuron",
                    (float(rng.normal(0, 0.5)),),
                    from_neuron=int(rng.integers(neurons)),
                )
            )
    return Genotype(
        label=label,
        kind="neural",
        generation=0,
        sensors=(SensorGene(0, "s", 4),),
        actuators=(ActuatorGene(0, "a", 1, (neurons - 1,)),),
        neurons=tuple(NeuronGene(i, float(layers[i]), "tanh", "none", 0) for i in range(neurons)),
        synapses=tuple(synapses),
    )


@njit
def cycles_loop(net, buf, w, cycles):
    x = np.full(net.n_inputs, 0.5)
    out = np.zeros(net.out_src.shape[0])
    for _ in range(cycles):
        step(net, buf, w, x, out)
    return out[0]


def cycles_per_second(net, cycles: int, repeats: int) -> float:
    state = new_state(net)
    cycles_loop(net, state.buf, state.w, 10)  # compile
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        cycles_loop(net, state.buf, state.w, cycles)
        times.append(time.perf_counter() - started)
    return cycles / statistics.median(times)


def compile_from_database(repeats: int) -> tuple[float, float]:
    from dxnn_db.config import resolve
    from dxnn_db.models import Agent, Population
    from dxnn_db.models.convert import insert_genotype, load_genotype
    from dxnn_db.store import open_store

    store = open_store(f"sqlite:///{tempfile.mkdtemp()}/runtime.sqlite")
    rng = np.random.default_rng(1)
    genotypes = {
        "3 neurons": three_neuron_genotype(),
        "1,000 neurons": random_genotype(rng, 1000, 10, "big/0"),
    }
    ids = {}
    with store.transaction() as session:
        population = Population(name="bench", scape="xor", seed=0, config=resolve("xor").to_dict())
        session.add(population)
        session.flush()
        for serial, (name, genotype) in enumerate(genotypes.items()):
            agent = Agent(population_id=population.id, serial=serial)
            session.add(agent)
            session.flush()
            insert_genotype(session, agent.id, genotype)
            ids[name] = agent.id
    result = []
    for name in genotypes:
        times = []
        for _ in range(repeats):
            started = time.perf_counter()
            with store.read() as session:
                genotype = load_genotype(session, ids[name])
            compile_genotype(genotype)
            times.append(time.perf_counter() - started)
        result.append(statistics.median(times) * 1000)
    store.dispose()
    return result[0], result[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    genotype = three_neuron_genotype()
    net = compile_genotype(genotype).net
    state = new_state(net)
    fast_episode(net, state.buf, state.w, 10, _A, _B)  # compile (or load from the cache)
    reference = ReferenceNetwork(genotype)
    neat = neat_network(genotype)
    times: dict[str, list[float]] = {"fast": [], "reference": [], "neat": []}
    for _ in range(args.repeats):
        started = time.perf_counter()
        fast_episode(net, state.buf, state.w, CYCLES, _A, _B)
        times["fast"].append(time.perf_counter() - started)
        reference.reset()
        started = time.perf_counter()
        python_episode(reference.step, CYCLES)
        times["reference"].append(time.perf_counter() - started)
        neat.reset()
        started = time.perf_counter()
        python_episode(neat.activate, CYCLES)
        times["neat"].append(time.perf_counter() - started)
    median = {key: statistics.median(values) for key, values in times.items()}
    print(
        f"1. {CYCLES:,}-cycle episode, 3-neuron recurrent network, 6 inputs "
        f"(median of {args.repeats})"
    )
    print(f"   {'path':<24}{'seconds':>10}{'fast is':>12}{'target':>10}")
    print(f"   {'fast (compiled)':<24}{median['fast']:>10.4f}{'':>12}{'':>10}")
    print(
        f"   {'reference (Python)':<24}{median['reference']:>10.3f}"
        f"{median['reference'] / median['fast']:>11.0f}x{'>= 50x':>10}"
    )
    print(
        f"   {'neat-python 2.0':<24}{median['neat']:>10.3f}"
        f"{median['neat'] / median['fast']:>11.0f}x{'>= 20x':>10}"
    )

    rng = np.random.default_rng(0)
    big = compile_genotype(random_genotype(rng, 1000, 10, "big/0")).net
    print("2. cycles per second")
    print(
        f"   1,000-neuron recurrent network (10,000 links): "
        f"{cycles_per_second(big, 2_000, args.repeats):,.0f}"
    )
    small, large = compile_from_database(args.repeats)
    print("3. compile from the database (load_genotype + compile_genotype)")
    print(f"   3 neurons: {small:.2f} ms    1,000 neurons / 10,000 synapses: {large:.1f} ms")
    native, gym, steps = gym_path(args.repeats)
    print(f"4. {steps:,} double-pole steps in 200 episodes (random weights)")
    print(
        f"   compiled scape dpb-v: {native * 1000:.1f} ms    gym:dxnn/DoublePole-v0: "
        f"{gym * 1000:.1f} ms ({gym / native:.0f}x slower)"
    )


def gym_path(repeats: int) -> tuple[float, float, int]:
    """Seconds (median) for the same episodes on the compiled scape and through gymnasium."""
    from dxnn_db.sims import make_scape

    rng = np.random.default_rng(0)
    phenotype = compile_genotype(three_neuron_genotype())
    nets = [phenotype.with_params(rng.uniform(-2, 2, phenotype.params.size)) for _ in range(200)]
    native, gym = make_scape("dpb-v"), make_scape("gym:dxnn/DoublePole-v0", {"squash": "none"})
    scapes = {"native": native, "gym": gym}
    for scape in scapes.values():
        scape.evaluate(nets[0], 1)  # compile / load from the cache
    times: dict[str, list[float]] = {name: [] for name in scapes}
    for _ in range(repeats):
        for name, scape in scapes.items():
            started = time.perf_counter()
            steps = sum(int(scape.evaluate(net, 1).fitness) for net in nets)
            times[name].append(time.perf_counter() - started)
    seconds = {name: statistics.median(values) for name, values in times.items()}
    return seconds["native"], seconds["gym"], steps


if __name__ == "__main__":
    main()
