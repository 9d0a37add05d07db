"""One boxes evaluation at 11×11 (the substrate decode that precedes it in a run, then the 75
trials), against the 1 ms target (issue 25; docs/boxes.md), by CPPN size.

    python benchmarks/boxes.py [--repeats 15] [--agent FILE.json ...]

The agents: the hand-made closeness CPPN of tests/sims/boxes_cppn.py (3 neurons: 2 gaussian, 1
tanh; the cartesian CPP), and CPPNs of 1 to 6 tanh neurons reading the CPPs evolved boxes
champions read (cartesian, centripetal_distances, cartesian_gaussed_coord_diffs: 14 inputs) —
the seed-101 champion of `dxnn bench boxes` has 5 tanh neurons and these 3 CPPs. Each has
depth 0 and Gauci's mapping: 14,641 links. `--agent` adds an exported boxes agent (`dxnn export
AGENT -o FILE.json`), e.g. a real champion. Every figure is the median of --repeats batches of 20
calls, CPU time of the thread (what the other tenants of a busy machine inflate least) and wall
time; the rows run interleaved.

"floor" is what an evaluation of that CPPN cannot avoid on this machine, timed beside each row:
the CPPN's multiply-adds over the links (its terms × 14,641, in rows of 512 as the decode runs
them), its tanh neurons' pinned tanh over the links (n × 14,641, the decode's own vectorised
loop), and libm's tanh for the trials' outputs (75 × 121: the substrate's neurodes keep libm's,
as every network does). The CPP features, the CEP mapping and the trials' sums are left out, so
the floor is below what any decode could reach. The first line gives the time per element of the
pinned tanh loop and of a libm tanh loop over the same arguments (how much the pinned one gains by
vectorising).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "sims"))

from boxes_cppn import boxes_substrate, closeness_genotype  # noqa: E402

from dxnn_db.catalog import cpp_vector_length  # noqa: E402
from dxnn_db.genotype import (  # noqa: E402
    ActuatorGene,
    Genotype,
    NeuronGene,
    SensorGene,
    SynapseGene,
    check_genotype,
)
from dxnn_db.jit import njit  # noqa: E402
from dxnn_db.portable import genotype_from_dict, read_file, weight_clamp_of  # noqa: E402
from dxnn_db.runtime.phenotype import compile_genotype  # noqa: E402
from dxnn_db.runtime.pinned_tanh import pinned_tanh_many  # noqa: E402
from dxnn_db.runtime.substrate import CHUNK, _terms  # noqa: E402
from dxnn_db.sims.registry import make_scape  # noqa: E402

TARGET_MS = 1.0
BATCH = 20
LINKS = 121 * 121
TRIAL_OUTPUTS = 75 * 121
CHAMPION_CPPS = ("cartesian", "centripetal_distances", "cartesian_gaussed_coord_diffs")


def tanh_cppn(neurons: int, seed: int = 1) -> Genotype:
    """`neurons` tanh neurons: all but the last in one hidden layer, each reading every CPP's
    vector; the last reading the hidden neurons and every CPP (the CEP reads it)."""
    rng = np.random.default_rng(seed)
    d = 4
    sensors = tuple(
        SensorGene(k, name, cpp_vector_length(name, d)) for k, name in enumerate(CHAMPION_CPPS)
    )
    out = neurons - 1
    genes = tuple(
        NeuronGene(j, 0.5 if j == out else 0.0, "tanh", "none", 0, bias=float(rng.normal()))
        for j in range(neurons)
    )
    synapses = []
    for j in range(neurons):
        for sensor in sensors:
            weights = tuple(float(w) for w in rng.normal(0.0, 1.5, sensor.vector_length))
            synapses.append(
                SynapseGene(len(synapses), j, "block", weights, from_sensor=sensor.number)
            )
    for j in range(out):
        weight = (float(rng.normal(0.0, 1.5)),)
        synapses.append(SynapseGene(len(synapses), out, "neuron", weight, from_neuron=j))
    genotype = Genotype(
        label=f"boxes-tanh-{neurons}",
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(0, "set_weight", 1, (out,)),),
        neurons=genes,
        synapses=tuple(synapses),
        substrate=boxes_substrate(0),
    )
    check_genotype(genotype)
    return genotype


@njit(cache=True)
def _libm_tanh(x, out, count):
    n = x.shape[0]
    done = 0
    while done < count:
        m = min(n, count - done)
        for i in range(m):
            out[i] = math.tanh(x[i])
        done += m


@njit(cache=True)
def _pinned_tanh(x, out, count):
    n = x.shape[0]
    done = 0
    while done < count:
        m = min(n, count - done)
        pinned_tanh_many(x, out, m)
        done += m


@njit(cache=True)
def _floor(terms, tanh_neurons, x, acc, out, scratch):
    """The CPPN's multiply-adds and its pinned tanh over every link, a row of CHUNK at a time,
    then libm's tanh of the trials' outputs."""
    done = 0
    while done < LINKS:
        m = min(CHUNK, LINKS - done)
        for _ in range(terms):
            for c in range(m):
                acc[c] += 0.5 * x[c]
        for _ in range(tanh_neurons):
            pinned_tanh_many(acc, out, m)
        done += m
    _libm_tanh(x, scratch, TRIAL_OUTPUTS)


def _floor_of(genotype: Genotype, net) -> tuple[int, int]:
    """(multiply-add terms, tanh neurons) of the CPPN as the decode computes it."""
    ptr, _, _ = _terms(net)
    neurons = sum(1 for n in genotype.neurons if n.activation == "tanh")
    return int(ptr[-1]) + sum(1 for b in net.bias if b >= 0), neurons


def _times(call) -> tuple[float, float]:
    """(CPU, wall) seconds of one call: one batch of BATCH calls."""
    cpu, wall = time.thread_time(), time.perf_counter()
    for _ in range(BATCH):
        call()
    return (time.thread_time() - cpu) / BATCH, (time.perf_counter() - wall) / BATCH


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--agent", type=Path, action="append", default=[])
    args = parser.parse_args()
    scape = make_scape("boxes")
    genotypes = [("closeness CPPN (2 gaussian, 1 tanh)", closeness_genotype(), None)]
    for n in range(1, 7):
        genotypes.append((f"{n} tanh neuron{'s' if n > 1 else ''}, 3 CPPs", tanh_cppn(n), None))
    for path in args.agent:
        data = read_file(path)
        genotype = genotype_from_dict(data, path.stem, str(path))
        clamp = weight_clamp_of(data, str(path))
        label = f"{path.name} ({len(genotype.neurons)} n., {len(genotype.sensors)} CPPs)"
        genotypes.append((label, genotype, clamp))
    agents = [
        (label, g, compile_genotype(g) if clamp is None else compile_genotype(g, clamp))
        for label, g, clamp in genotypes
    ]
    arguments = np.random.default_rng(0).uniform(-2.0, 2.0, 4096)
    scratch = np.empty_like(arguments)
    acc, out = np.zeros(CHUNK), np.empty(CHUNK)
    per_element = {}
    for name, loop in (("pinned", _pinned_tanh), ("libm", _libm_tanh)):
        loop(arguments, scratch, 4096)
        per_element[name] = statistics.median(
            _times(lambda f=loop: f(arguments, scratch, 40960))[0] / 40960 * 1e9
            for _ in range(args.repeats)
        )
    rows = []
    for label, genotype, phenotype in agents:
        params = phenotype.net.params
        net = phenotype.with_params(params)
        terms, tanh_neurons = _floor_of(genotype, phenotype.net)  # net: the CPPN
        timed = {
            "decode": lambda p=phenotype, w=params: p.with_params(w),
            "trials": lambda n=net: scape.evaluate(n, 0),
            "both": lambda p=phenotype, w=params: scape.evaluate(p.with_params(w), 0),
            "floor": lambda t=terms, n=tanh_neurons: _floor(t, n, arguments, acc, out, scratch),
        }
        for call in timed.values():
            call()  # compiled, caches warm
        samples = {name: [] for name in timed}
        for _ in range(args.repeats):
            for name, call in timed.items():
                samples[name].append(_times(call))
        median = {
            name: tuple(statistics.median(s[i] for s in values) * 1e3 for i in (0, 1))
            for name, values in samples.items()
        }
        rows.append((label, median))
    print(
        f"tanh per element (CPU ns, loops over 4096 arguments): pinned "
        f"{per_element['pinned']:.2f}, libm {per_element['libm']:.2f} "
        f"({per_element['libm'] / per_element['pinned']:.1f}x)"
    )
    print(
        f"boxes at 11×11, one evaluation = decode + 75 trials; medians of {args.repeats} x "
        f"{BATCH} calls; ms"
    )
    header = (
        f"{'CPPN':38}{'decode CPU':>11}{'trials CPU':>11}{'eval CPU':>10}{'eval wall':>10}"
        f"{'floor':>11}{'x floor':>8}{'target':>8}  met"
    )
    print(header)
    print("-" * len(header))
    for label, m in rows:
        met = "yes" if m["both"][0] <= TARGET_MS else "no"
        print(
            f"{label:38}{m['decode'][0]:11.3f}{m['trials'][0]:11.3f}{m['both'][0]:10.3f}"
            f"{m['both'][1]:10.3f}{m['floor'][0]:11.3f}{m['both'][0] / m['floor'][0]:8.2f}"
            f"{'<=1':>8}  {met}"
        )


if __name__ == "__main__":
    main()
