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

"libm floor" is the tanh calls alone that an evaluation cannot avoid (one per tanh CPPN neuron
per link, one per output per trial: n × 14,641 + 75 × 121), a plain compiled loop over fixed
arguments uniform in [-2, 2], timed beside each row: the decode keeps every weight libm's, so
no evaluation of that CPPN can be faster than this on the machine.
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
def _tanh_calls(x, out, count):
    n = x.shape[0]
    done = 0
    while done < count:
        m = min(n, count - done)
        for i in range(m):
            out[i] = math.tanh(x[i])
        done += m


def _tanh_count(genotype: Genotype) -> int:
    """The tanh calls of one evaluation: per tanh CPPN neuron, one per link; one per output
    and trial (other activations are left out: the floor is then lower than the real one)."""
    neurons = sum(1 for n in genotype.neurons if n.activation == "tanh")
    return neurons * LINKS + TRIAL_OUTPUTS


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
    rows = []
    for label, genotype, phenotype in agents:
        params = phenotype.net.params
        net = phenotype.with_params(params)
        calls = _tanh_count(genotype)
        timed = {
            "decode": lambda p=phenotype, w=params: p.with_params(w),
            "trials": lambda n=net: scape.evaluate(n, 0),
            "both": lambda p=phenotype, w=params: scape.evaluate(p.with_params(w), 0),
            "floor": lambda c=calls: _tanh_calls(arguments, scratch, c),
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
        f"boxes at 11×11, one evaluation = decode + 75 trials; medians of {args.repeats} x "
        f"{BATCH} calls; ms"
    )
    header = (
        f"{'CPPN':38}{'decode CPU':>11}{'trials CPU':>11}{'eval CPU':>10}{'eval wall':>10}"
        f"{'libm floor':>11}{'x floor':>8}{'target':>8}  met"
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
