"""Substrate decode speed: ours beside MultiNEAT's HyperNEAT decode, each figure beside its limit.

    python benchmarks/substrate.py [--repeats 7] [--quick]

Needs the bench extra (`pip install -e .[bench]`: multineat). One core (nothing here is
parallel). Every figure is the median of --repeats; the contestants of one row run interleaved,
so they see the same machine load. Times are given twice: wall clock, and the CPU time of the
thread (what a shared, busy machine inflates least), of which "sys" is the kernel's (e.g. providing
fresh memory); "ratio" and "x limit" are of CPU times.

1. Decode of a 5-neuron CPPN over the 11×11 depth-0 substrate (14,641 links), the way every
   evaluation does it (`Phenotype.with_params`: the decode plus the Net), beside MultiNEAT 0.12's
   `Genome.BuildHyperNEATPhenotype` on the same layout (121 inputs, 121 outputs, input→output
   links only, spec B1.5: `Substrate()` with `m_input_coords` etc. assigned as `DoublesList2D`)
   with a 5-neuron CPPN of the same activations (hidden gaussian, sine, sigmoid, tanh; output
   tanh; MultiNEAT's reads x1, y1, x2, y2 and a bias input, ours the cartesian CPP, 8 values, and
   neuron biases). Target: ours <= 0.25x theirs.
2. The same CPPN at 33×33 (1.19 M links) and 55×55 (9.15 M links): decode to a Net (float64) and
   to float32 weight matrices, with the peak memory of each (a fresh process: the growth of its
   peak resident set over its size before the decode, and tracemalloc's peak of numpy's
   allocations), beside the size of the weights themselves. Target: 55×55 <= 1 s.
3. One boxes evaluation at 11×11: the decode plus the 75 trials through the boxes scape
   (`dxnn_db.sims.boxes`) when it is installed, else the decode plus a 75-column
   `kernels.step_many` pass of the decoded Net (said in the table). Target: <= 1 ms. With the
   5-neuron CPPN and with DXNN2's seed CPPN (one tanh neuron), where a run starts.

The limit of each figure: its pairs × the CPPN's work per pair (its multiply-adds, bias adds
included, and one activation per neuron) and nothing else, as a plain compiled loop over rows of
512 values (t += w·x; each activation over fixed arguments uniform in [-2, 2], a tanh neuron's
by the decode's pinned tanh, docs/substrate.md) timed interleaved with the row; for the boxes
row, plus the 75 trials' multiply-adds and libm tanh (the substrate's neurodes keep libm's).
"x limit" is the row's CPU time over the limit's.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
)
from dxnn_db.jit import njit
from dxnn_db.runtime import substrate
from dxnn_db.runtime.activations import ACTIVATIONS
from dxnn_db.runtime.dispatch import activate_many
from dxnn_db.runtime.kernels import reset_many, step_many
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.pinned_tanh import pinned_tanh_many

_TANH = ACTIVATIONS.code("tanh")
HIDDEN = ("gaussian", "sin", "sigmoid", "tanh")
OUTPUT = "tanh"
ROW = 512


# ---- the CPPN and the substrate ----------------------------------------------------------------


def boxes_substrate(side: int) -> SubstrateGene:
    """side×side input sheet straight to a side×side output sheet, Gauci's weight mapping."""
    return SubstrateGene(
        (0, 1, side, side),
        (PortGene(1, "field", side * side, (side, side)),),
        (PortGene(1, "answer", side * side, (side, side)),),
        weight_threshold=0.2,
        weight_scale=3.0,
    )


def five_neuron_cppn(side: int, seed: int = 1) -> Genotype:
    """Four hidden neurons reading the cartesian CPP (8 values), one output reading them."""
    rng = np.random.default_rng(seed)
    neurons = tuple(
        NeuronGene(j + 1, 0.0, name, "none", 0, float(rng.normal()))
        for j, name in enumerate(HIDDEN)
    ) + (NeuronGene(5, 0.5, OUTPUT, "none", 0, float(rng.normal())),)
    synapses = tuple(
        SynapseGene(j + 1, j + 1, "block", tuple(rng.normal(size=8).tolist()), from_sensor=1)
        for j in range(4)
    ) + tuple(
        SynapseGene(5 + j, 5, "neuron", (float(rng.normal()),), from_neuron=j + 1) for j in range(4)
    )
    return Genotype(
        label="bench-1/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(1, "cartesian", 8),),
        actuators=(ActuatorGene(1, "set_weight", 1, (5,)),),
        neurons=neurons,
        synapses=synapses,
        substrate=boxes_substrate(side),
    )


def seed_cppn(side: int) -> Genotype:
    """DXNN2's seed CPPN: one tanh neuron reading the cartesian CPP (what a run starts from)."""
    rng = np.random.default_rng(2)
    return Genotype(
        label="bench-2/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(1, "cartesian", 8),),
        actuators=(ActuatorGene(1, "set_weight", 1, (1,)),),
        neurons=(NeuronGene(1, 0.0, "tanh", "none", 0, None),),
        synapses=(SynapseGene(1, 1, "block", tuple(rng.normal(size=8).tolist()), from_sensor=1),),
        substrate=boxes_substrate(side),
    )


def multineat_decoder(side: int, seed: int = 1):
    """MultiNEAT's substrate (spec B1.5) and a 5-neuron CPPN genome; returns a decode callable."""
    import multineat as mn

    def rows(points):
        table = mn.DoublesList2D()
        for point in points:
            row = mn.DoublesList()
            for value in point:
                row.append(value)
            table.append(row)
        return table

    grid = [(i - (side - 1) / 2) / ((side - 1) / 2) for i in range(side)]
    sheet = [[x, y] for y in grid for x in grid]
    layout = mn.Substrate()
    layout.m_input_coords = rows(sheet)
    layout.m_hidden_coords = mn.DoublesList2D()
    layout.m_output_coords = rows(sheet)
    layout.m_allow_input_output_links = True
    for flag in (
        "m_allow_input_hidden_links",
        "m_allow_hidden_hidden_links",
        "m_allow_hidden_output_links",
        "m_allow_output_hidden_links",
        "m_allow_output_output_links",
        "m_allow_looped_hidden_links",
        "m_allow_looped_output_links",
    ):
        setattr(layout, flag, False)
    layout.m_query_weights_only = True
    layout.m_max_weight_and_bias = 3.0
    layout.m_output_nodes_activation = mn.ActivationFunction.TANH
    parameters = mn.Parameters()
    act = mn.ActivationFunction
    genome = mn.Genome(
        0, layout.GetMinCPPNInputs(), 4, layout.GetMinCPPNOutputs(), False, act.TANH, act.TANH,
        1, parameters, 1,
    )  # fmt: skip
    hidden = [g for g in genome.NeuronGenes if g.Type == mn.NeuronType.HIDDEN]
    for gene, function in zip(
        hidden,
        (act.SIGNED_GAUSS, act.SIGNED_SINE, act.UNSIGNED_SIGMOID, act.TANH),
        strict=True,
    ):
        gene.ActFunction = function
    rng = mn.RNG()
    rng.Seed(seed)
    genome.CalculateDepth()
    n_neurons = genome.NumNeurons() - layout.GetMinCPPNInputs()

    def decode():
        net = mn.NeuralNetwork()
        genome.BuildHyperNEATPhenotype(net, layout, rng)
        return net

    links = len(decode().connections)
    return decode, n_neurons, links


# ---- timing --------------------------------------------------------------------------------


def timed(contestants: dict, repeats: int, calls: int = 1) -> dict[str, tuple[float, ...]]:
    """Median (wall s, CPU s, of which system s) per call of each contestant, interleaved repeat
    by repeat; CPU is the thread's (user + system)."""
    samples: dict[str, list[tuple[float, float, float]]] = {name: [] for name in contestants}
    for function in contestants.values():
        function()  # compile, fill caches
    for _ in range(repeats):
        for name, function in contestants.items():
            wall, cpu = time.perf_counter(), time.thread_time()
            system = resource.getrusage(resource.RUSAGE_THREAD).ru_stime
            for _ in range(calls):
                function()
            samples[name].append(
                (
                    (time.perf_counter() - wall) / calls,
                    (time.thread_time() - cpu) / calls,
                    (resource.getrusage(resource.RUSAGE_THREAD).ru_stime - system) / calls,
                )
            )
    return {
        name: tuple(statistics.median(column) for column in zip(*values, strict=True))
        for name, values in samples.items()
    }


@njit(cache=True)
def _limit_loop(codes, macs, rows, x, t, out, pinned):
    """The bare work of `rows` rows of ROW pairs: per row, `macs` passes of t += w·x and one
    activation pass per code, on fixed arguments; nothing else (no CPP features, no mapping).
    With `pinned`, tanh is the decode's pinned tanh (a CPPN's), else libm's (a network's)."""
    for _ in range(rows):
        for _ in range(macs):
            for c in range(x.shape[0]):
                t[c] += 0.3 * x[c]
        for code in codes:
            if pinned and code == _TANH:
                pinned_tanh_many(x, out, x.shape[0])
            else:
                activate_many(code, x, out, x.shape[0])


def limit(activations: list[str], macs: int, pairs: int, pinned: bool = True):
    """A callable doing `pairs` × (`macs` multiply-adds and one of each activation): the limit
    a decode of that many pairs could reach on this machine, timed beside it (`pinned`: tanh as
    the decode computes a CPPN's; False for the substrate's own neurodes, which use libm's)."""
    codes = np.array([ACTIVATIONS.code(name) for name in activations], dtype=np.int64)
    x = np.random.default_rng(0).uniform(-2.0, 2.0, ROW)
    t = np.zeros(ROW)
    out = np.zeros(ROW)
    rows = max(1, round(pairs / ROW))
    return lambda: _limit_loop(codes, macs, rows, x, t, out, pinned)


def cppn_work(genotype: Genotype) -> tuple[list[str], int]:
    """The CPPN's work per pair: one activation per neuron, its multiply-adds (weights and
    bias adds)."""
    macs = len([w for s in genotype.synapses for w in s.weights])
    macs += sum(1 for n in genotype.neurons if n.bias is not None)
    return [n.activation for n in genotype.neurons], macs


# ---- memory (a fresh process per measurement) -------------------------------------------------


def _status(key: str) -> int:
    """A size from /proc/self/status (Linux), in bytes."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise KeyError(key)


def _reset_peak() -> None:
    """Set the peak resident size (VmHWM) to the current one (Linux >= 4.0)."""
    with open("/proc/self/clear_refs", "w") as clear:
        clear.write("5")


def measure_memory(side: int, what: str) -> dict[str, float]:
    """In this (fresh) process: how far the decode raises the peak resident set above the size
    before it, and tracemalloc's peak (numpy's allocations), after a small decode of the same
    code path (compiled, nothing big cached)."""
    phenotype = compile_genotype(five_neuron_cppn(side))
    gene = phenotype.substrate
    small = boxes_substrate(3)
    substrate.decode(small, phenotype.net, phenotype.cpps)
    substrate.layer_weights(small, phenotype.net, phenotype.cpps, dtype=np.float32)
    _reset_peak()
    before = _status("VmRSS")
    tracemalloc.start()
    if what == "net":
        result = substrate.decode(gene, phenotype.net, phenotype.cpps)
        output = result.params.nbytes
        structure = sum(
            getattr(result, key).nbytes
            for key in ("edge_ptr", "edge_src", "edge_mod", "bias", "act", "lm", "lp", "out_src")
        )
    else:
        (weights,) = substrate.layer_weights(gene, phenotype.net, phenotype.cpps, dtype=np.float32)
        output, structure = weights.nbytes, 0
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    peak = _status("VmHWM")
    return {
        "weights": output,
        "structure": structure,
        "peak_rss_growth": max(0, peak - before),
        "traced_peak": traced,
    }


def memory_in_fresh_process(side: int, what: str) -> dict[str, float]:
    done = subprocess.run(
        [sys.executable, __file__, "--memory", str(side), what],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


# ---- one boxes evaluation ---------------------------------------------------------------------


def boxes_evaluation(phenotype):
    """(label, callable, extra limit in s): one evaluation at 11×11, decode included."""
    try:
        from dxnn_db.sims.boxes import Boxes
    except ImportError:
        Boxes = None
    if Boxes is not None:
        scape = Boxes()
        lit = 10  # the small box and the big box's 9 cells

        def evaluate():
            scape.evaluate(phenotype.with_params(phenotype.net.params), 0)

        return "boxes: decode + 75 trials", evaluate, 75 * 121 * lit, 75 * 121
    # No boxes scape here: the decoded Net stepped once from reset on 75 columns of input.
    net = phenotype.agent_net
    m = 75
    x = np.zeros((net.n_inputs, m))
    rng = np.random.default_rng(3)
    for c in range(m):
        x[rng.choice(net.n_inputs, 10, replace=False), c] = 1.0
    buf = np.zeros((net.buffer_length, m))
    w = np.zeros((net.n_edges, m))
    out = np.zeros((net.n_outputs, m))
    scratch = np.zeros((2, m))

    def evaluate():
        decoded = phenotype.with_params(phenotype.net.params)
        reset_many(decoded, buf, w, m)
        step_many(decoded, buf, w, m, x, out, scratch)

    return "no boxes scape: decode + step_many(75)", evaluate, m * net.n_edges, m * 121


# ---- the table ------------------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--quick", action="store_true", help="skip 55×55")
    parser.add_argument("--memory", nargs=2, metavar=("SIDE", "WHAT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory:
        print(json.dumps(measure_memory(int(args.memory[0]), args.memory[1])))
        return

    genotype = five_neuron_cppn(11)
    activations, macs = cppn_work(genotype)
    pairs = 1_000_000
    rates = timed(
        {"multiply-add": limit([], 1, pairs)}
        | {name: limit([name], 0, pairs) for name in sorted(set(activations))},
        args.repeats,
    )
    print(
        "this machine, ns per pair (CPU): "
        + ", ".join(f"{name} {value[1] / pairs * 1e9:.2f}" for name, value in rates.items())
    )
    print(
        f"CPPN: {len(activations)} neurons ({', '.join(activations)}), {macs} multiply-adds a "
        f"pair; medians of {args.repeats}; limit = that work alone, timed beside each row"
    )
    header = (
        f"{'what':<54}{'wall ms':>10}{'CPU ms':>10}{'sys ms':>8}{'ratio':>8}{'target':>10}"
        f"{'limit ms':>10}{'x limit':>9}"
    )
    print(header)
    print("-" * len(header))

    def row(what, times, ratio="", target="", floor=None):
        wall, cpu, system = times
        limits = f"{floor[1] * 1e3:>10.2f}{cpu / floor[1]:>9.2f}" if floor else ""
        print(
            f"{what:<54}{wall * 1e3:>10.2f}{cpu * 1e3:>10.2f}{system * 1e3:>8.1f}{ratio:>8}"
            f"{target:>10}{limits}"
        )

    # 1. 11×11 beside MultiNEAT
    phenotype = compile_genotype(genotype)
    params = phenotype.net.params
    theirs, n_theirs, links = multineat_decoder(11)
    assert links == 14_641, links
    pairs = substrate.link_count(phenotype.substrate)
    times = timed(
        {
            "ours": lambda: phenotype.with_params(params),
            "multineat": theirs,
            "limit": limit(activations, macs, pairs),
        },
        args.repeats,
        calls=20,
    )
    row(f"MultiNEAT BuildHyperNEATPhenotype 11×11 ({n_theirs} n.)", times["multineat"])
    row(
        "ours: decode + Net 11×11 (14,641 links)",
        times["ours"],
        f"{times['ours'][1] / times['multineat'][1]:.2f}x",
        "<=0.25x",
        times["limit"],
    )

    # 2. 33×33 and 55×55
    memory_rows = []
    for side in (33,) if args.quick else (33, 55):
        big = compile_genotype(five_neuron_cppn(side))
        gene = big.substrate
        pairs = substrate.link_count(gene)
        times = timed(
            {
                "net": lambda b=big: b.with_params(b.net.params),
                "f32": lambda b=big, g=gene: substrate.layer_weights(
                    g, b.net, b.cpps, dtype=np.float32
                ),
                "limit": limit(activations, macs, pairs),
            },
            max(3, args.repeats - 2),
        )
        target = "<=1000ms" if side == 55 else ""
        row(
            f"ours: decode + Net {side}×{side} ({pairs:,} links)",
            times["net"],
            "",
            target,
            times["limit"],
        )
        row(f"ours: float32 weights {side}×{side}", times["f32"], "", target, times["limit"])
        for what in ("net", "f32"):
            memory_rows.append((side, what, memory_in_fresh_process(side, what)))

    # 3. one boxes evaluation, with the 5-neuron CPPN and with DXNN2's one-neuron seed
    for name, cppn in (("5-n. CPPN", genotype), ("seed CPPN", seed_cppn(11))):
        agent = compile_genotype(cppn)
        label, evaluate, extra_macs, extra_tanh = boxes_evaluation(agent)
        work, work_macs = cppn_work(cppn)
        decode_limit = limit(work, work_macs, substrate.link_count(agent.substrate))
        trials_limit = limit(["tanh"], round(extra_macs / extra_tanh), extra_tanh, pinned=False)
        times = timed(
            {"eval": evaluate, "limit": lambda d=decode_limit, t=trials_limit: (d(), t())},
            args.repeats,
            calls=20,
        )
        row(f"{label}, {name}", times["eval"], "", "<=1ms", times["limit"])

    print("\npeak memory of a decode (a fresh process each; MB = 10^6 bytes)")
    print(
        f"{'decode':<28}{'weights MB':>12}{'structure MB':>14}{'peak RSS growth MB':>20}"
        f"{'traced peak MB':>16}"
    )
    for side, what, m in memory_rows:
        name = f"{side}×{side} " + ("Net (float64)" if what == "net" else "float32 weights")
        print(
            f"{name:<28}{m['weights'] / 1e6:>12.1f}{m['structure'] / 1e6:>14.1f}"
            f"{m['peak_rss_growth'] / 1e6:>20.1f}{m['traced_peak'] / 1e6:>16.1f}"
        )
    width = phenotype.net.n_inputs + phenotype.net.n_neurons + 1
    print(
        f"\nworking arrays of a decode besides its output: (CPPN inputs + neurons + 1) × "
        f"{substrate.CHUNK} floats = {width * substrate.CHUNK * 8 / 1e3:.0f} kB here"
    )


if __name__ == "__main__":
    main()
