"""Network evaluation speed: the compiled fast path, the plain-Python reference and neat-python.

    python benchmarks/runtime.py [--repeats 5] [--only network|champions] [--champions URL]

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
5. The generalization test (625 starts x 1,000 steps) of the champions of 10 dpb-nv runs (seeds
   1-10, the scape's defaults; evolved first, or read from --champions URL): the starts one after
   another, as the test ran before, beside all of them stepped together (the scape's), per
   champion. Target <= 40 ms. Both give the same score (checked).
6. One episode (at most 100,000 steps from the start state) of each of those champions: the
   scape's compiled episode (the generic network step over the compiled arrays) beside the same
   network written out as a plain numba loop (generated from it: each neuron's sum one expression,
   the weights literals), around the same physics functions. Target <= 1.3x. Both balance the
   same number of steps (checked).
Medians of --repeats runs, interleaved so every contestant sees the same machine load.
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time

import numba
import numpy as np

from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.jit import njit
from dxnn_db.runtime.kernels import new_state, reset, step
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.reference import ReferenceNetwork
from dxnn_db.sims.dpb.physics import P_RK_STEPS, control_step, failed, observe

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
    parser.add_argument("--champion-runs", type=int, default=10, help="dpb-nv runs (5, 6)")
    parser.add_argument(
        "--champions", metavar="URL", help="a database holding dpb-nv runs (else evolved here)"
    )
    parser.add_argument("--only", choices=["network", "champions"], help="sections 1-4 or 5-6")
    args = parser.parse_args()
    if args.only != "network":
        champions = dpb_champions(args.champions, args.champion_runs)
        generalization_section(champions, args.repeats)
        episode_section(champions, args.repeats, 100_000)
    if args.only == "champions":
        return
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


# ---- 5 and 6: evolved dpb-nv champions -----------------------------------------------------------


def dpb_champions(url: str | None, runs: int) -> list[tuple[str, object]]:
    """(name, compiled net) of the champions of `runs` dpb-nv runs (seeds 1..runs, the scape's
    defaults): evolved here into a scratch database unless `url` holds them already."""
    from sqlalchemy import select

    from dxnn_db.config import resolve
    from dxnn_db.evolution import experiments
    from dxnn_db.models import Agent, Population
    from dxnn_db.models.convert import load_genotype
    from dxnn_db.store import open_store

    store = open_store(url or f"sqlite:///{tempfile.mkdtemp()}/champions.sqlite")
    batch = experiments.Batch("dpb-nv", resolve("dpb-nv"), tuple(range(1, runs + 1)))
    if url is None:
        experiments.run(store, batch, 1)
    champions = []
    with store.read() as session:
        for population in session.scalars(
            select(Population).where(Population.scape == "dpb-nv").order_by(Population.id)
        ):
            if population.champion_serial is None:
                continue
            agent = session.scalar(
                select(Agent).where(
                    Agent.population_id == population.id,
                    Agent.serial == population.champion_serial,
                )
            )
            genotype = load_genotype(session, agent.id)
            net = compile_genotype(genotype, population.config["weight_clamp"]).net
            champions.append((population.name, net))
    store.dispose()
    return champions[:runs]


@njit
def balance_as_before(net, buf, w, p, state, velocities, max_steps):
    """The scape's episode as it was before the generalization test was batched (with numba's
    reference counting, its arrays made per episode)."""
    reset(net, buf, w)
    x = np.zeros(6 if velocities else 3)
    out = np.zeros(net.out_src.shape[0])
    for t in range(max_steps):
        observe(state, velocities, x)
        step(net, buf, w, x, out)
        control_step(state, 10.0 * out[0], p)
        if failed(state):
            return t
    return max_steps


@njit
def one_start_at_a_time(net, buf, w, p, starts, velocities, steps):
    """The generalization test as it was: each start's episode after the other's."""
    passed = 0
    for i in range(starts.shape[0]):
        if balance_as_before(net, buf, w, p, starts[i].copy(), velocities, steps) >= steps:
            passed += 1
    return passed


@njit
def trajectory_angles(net, buf, w, p, starts, steps, angles):
    """The pole angles (θ1, θ2) after every control step of every start's episode, as the
    generalization test steps them; returns how many steps were taken in all."""
    n = 0
    x = np.zeros(3)
    out = np.zeros(net.out_src.shape[0])
    for i in range(starts.shape[0]):
        state = starts[i].copy()
        reset(net, buf, w)
        for _ in range(steps):
            observe(state, False, x)
            step(net, buf, w, x, out)
            control_step(state, 10.0 * out[0], p)
            angles[n, 0], angles[n, 1] = state[2], state[4]
            n += 1
            if failed(state):
                break
    return n


@njit
def sines_of(angles, n, per_step):
    """The C library's sine and cosine of both angles of n steps, `per_step` times each: what
    a control step costs in sines (two RK4 steps of four stages, each at both angles)."""
    total = 0.0
    for _ in range(per_step):
        for k in range(n):
            a, b = angles[k, 0], angles[k, 1]
            total += math.sin(a) + math.cos(a) + math.sin(b) + math.cos(b)
    return total


def generalization_section(champions, repeats: int) -> None:
    """5. The champion's 625-start score: one start after another against all stepped together."""
    from dxnn_db.sims import make_scape
    from dxnn_db.sims.dpb.physics import generalization_starts

    scape = make_scape("dpb-nv")
    starts = generalization_starts()
    times: dict[str, list[list[float]]] = {"old": [], "new": [], "sines": []}
    scores, trajectories = [], []
    per_step = int(scape.p[P_RK_STEPS]) * 4  # RK4 stages a control step, each at both angles
    for _, net in champions:
        state = new_state(net)
        old = one_start_at_a_time(net, state.buf, state.w, scape.p, starts, False, 1_000)
        new = scape.generalization(net)
        assert old == new, "the batched score differs from the one-at-a-time count"
        scores.append(new)
        angles = np.empty((len(starts) * 1_000, 2))
        taken = trajectory_angles(net, state.buf, state.w, scape.p, starts, 1_000, angles)
        trajectories.append((angles, taken))
        sines_of(angles, 1, per_step)
        for times_of in times.values():
            times_of.append([])
    for _ in range(repeats):
        for k, (_, net) in enumerate(champions):
            state = new_state(net)
            started = time.perf_counter()
            one_start_at_a_time(net, state.buf, state.w, scape.p, starts, False, 1_000)
            times["old"][k].append(time.perf_counter() - started)
            started = time.perf_counter()
            scape.generalization(net)
            times["new"][k].append(time.perf_counter() - started)
            started = time.perf_counter()
            sines_of(*trajectories[k], per_step)
            times["sines"][k].append(time.perf_counter() - started)
    print(
        f"5. generalization test of {len(champions)} dpb-nv champions, 625 starts x 1,000 steps "
        f"(ms per champion, median of {repeats})"
    )
    print(
        f"   {'champion':<28}{'neurons':>8}{'score':>7}{'steps':>10}{'one by one':>12}"
        f"{'together':>10}{'x':>7}{'sines':>8}{'share':>7}"
    )
    for (name, net), score, (_, taken), old, new, sines in zip(
        champions, scores, trajectories, times["old"], times["new"], times["sines"], strict=True
    ):
        old_ms, new_ms = 1000 * statistics.median(old), 1000 * statistics.median(new)
        sines_ms = 1000 * statistics.median(sines)
        print(
            f"   {name:<28}{net.n_neurons:>8}{score:>7}{taken:>10,}{old_ms:>12.1f}{new_ms:>10.1f}"
            f"{old_ms / new_ms:>6.2f}x{sines_ms:>8.1f}{sines_ms / new_ms:>7.0%}"
        )
    old_all, new_all, sines_all = (
        statistics.median(1000 * statistics.median(t) for t in times[kind])
        for kind in ("old", "new", "sines")
    )
    verdict = "ok" if new_all <= 40 else "MISSED"
    print(
        f"   {'median over champions':<53}{old_all:>12.1f}{new_all:>10.1f}"
        f"{old_all / new_all:>6.2f}x{sines_all:>8.1f}  target <= 40 ms {verdict}"
    )
    print(
        f"   sines: the C library's sin and cos of both pole angles, {per_step} times per control "
        "step, over the steps the champion's 625 episodes take (its recorded angles):\n"
        "   what every start's arithmetic as it is costs in sines alone, whatever the batching"
    )


def hand_written_episode(net, velocities: bool):
    """The same network written out as a plain numba loop (what one writes by hand for one fixed
    network: each neuron's sum one expression, its weights literals, no arrays for the network),
    around the same physics. Generated from `net`; non-plastic networks only."""
    from dxnn_db.runtime.activations import ACTIVATIONS

    functions = {entry.code: entry for entry in ACTIVATIONS.entries()}
    n_in, n = net.n_inputs, net.n_neurons
    lines = [
        "def episode(p, state, max_steps):",
        f"    observation = np.zeros({6 if velocities else 3})",
        *[f"    o{j} = 0.0" for j in range(n)],
        "    for t in range(max_steps):",
        f"        observe(state, {velocities}, observation)",
        *[f"        x{i} = observation[{i}]" for i in range(n_in)],
        *[f"        q{j} = o{j}" for j in range(n)],
    ]

    def read(source: int) -> str:
        if source < n_in:
            return f"x{source}"
        if source < n_in + n:
            return f"o{source - n_in}"
        return f"q{source - n_in - n}"

    for j in range(n):
        terms = [
            f"{net.params[e]!r} * {read(net.edge_src[e])}"
            for e in range(net.edge_ptr[j], net.edge_ptr[j + 1])
        ]
        if net.bias[j] >= 0:
            terms.append(repr(net.params[net.bias[j]]))
        total = " + ".join(terms) or "0.0"
        tag = functions[int(net.act[j])].tag
        function = "math.tanh" if tag == "tanh" else f"activation_{tag}"
        lines.append(f"        o{j} = min(max({function}({total}), -1.0), 1.0)")
    source = net.out_src[0]
    force = "0.0" if source < 0 else read(source)
    lines += [
        f"        control_step(state, 10.0 * {force}, p)",
        "        if failed(state):",
        "            return t",
        "    return max_steps",
    ]
    from dxnn_db.sims.dpb.physics import control_step, failed, observe

    namespace = {
        "np": np,
        "math": math,
        "observe": observe,
        "control_step": control_step,
        "failed": failed,
        **{f"activation_{entry.tag}": entry.function for entry in functions.values()},
    }
    exec("\n".join(lines), namespace)  # noqa: S102 - our own generated source
    return numba.njit(namespace["episode"])


def episode_section(champions, repeats: int, steps: int) -> None:
    """6. One episode from the standard start: the scape's compiled episode (the generic network
    step) against the same network written out by hand, same physics."""
    from dxnn_db.sims import make_scape
    from dxnn_db.sims.dpb.physics import START_STATE

    scape = make_scape("dpb-nv")
    rows = []
    for name, net in champions:
        if net.plastic:
            continue
        hand = hand_written_episode(net, False)
        ours = scape.episode(net, steps)
        theirs = hand(scape.p, START_STATE.copy(), steps)
        assert ours == theirs, f"{name}: the hand-written loop balances {theirs}, ours {ours}"
        rows.append((name, net, hand, ours))
    times = {name: ([], []) for name, *_ in rows}
    for _ in range(repeats):
        for name, net, hand, _ in rows:
            started = time.perf_counter()
            scape.episode(net, steps)
            times[name][0].append(time.perf_counter() - started)
            started = time.perf_counter()
            hand(scape.p, START_STATE.copy(), steps)
            times[name][1].append(time.perf_counter() - started)
    print(
        f"6. one dpb-nv episode of at most {steps:,} steps from the start state, "
        f"{len(rows)} champions (ns per step, median of {repeats})"
    )
    print(
        f"   {'champion':<28}{'neurons':>8}{'steps':>9}{'compiled':>10}{'by hand':>9}{'ratio':>8}"
    )
    ratios = []
    for name, net, _, balanced in rows:
        ours, theirs = (1e9 * statistics.median(t) / max(balanced, 1) for t in times[name])
        ratios.append(ours / theirs)
        print(
            f"   {name:<28}{net.n_neurons:>8}{balanced:>9,}{ours:>10.0f}{theirs:>9.0f}"
            f"{ours / theirs:>7.2f}x"
        )
    ratio = statistics.median(ratios)
    verdict = "ok" if ratio <= 1.3 else "MISSED"
    print(f"   {'median ratio':<64}{ratio:>7.2f}x  target <= 1.3x {verdict}")


if __name__ == "__main__":
    main()
