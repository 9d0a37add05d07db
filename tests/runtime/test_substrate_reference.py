"""The compiled substrate decode (runtime/substrate.py) against the plain-Python reference written
from docs/substrate.md (runtime/substrate_reference.py): the same coordinates, CPP vectors,
weights and outputs on small substrates of every CPP, both weight mappings, depth 0, 1 and 2.

Exact where both sides do the same correctly rounded arithmetic in the same order (coordinates,
the CPPs made of + - * and sqrt); within 1e-12 where a libm function (exp, atan2, acos, tanh, sin)
enters, since numba's calls and Python's math module need not be the same implementation."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from substrate_genotypes import grid_port, random_cppn_substrate

from dxnn_db import catalog
from dxnn_db.catalog import CPPS
from dxnn_db.genotype import (
    ActuatorGene,
    Genotype,
    NeuronGene,
    PortGene,
    SensorGene,
    SubstrateGene,
    SynapseGene,
    check_genotype,
)
from dxnn_db.runtime import substrate as compiled
from dxnn_db.runtime import substrate_reference as reference
from dxnn_db.runtime.kernels import new_state, step
from dxnn_db.runtime.phenotype import compile_genotype

EXACT_CPPS = ("cartesian", "centripetal_distances", "cartesian_distance", "cartesian_coord_diffs")

# (inputs, outputs, densities): no_geo 3 -> 1 at depth 1 (D = 3, DXNN2's default), an image
# 3x2 -> 2x3 at depth 0, 1 and 2 (D = 4), two input ports of different geometry.
SHAPES = {
    "no_geo-depth1": ((PortGene(1, "s", 3),), (PortGene(1, "a", 1),), (1, 1, 5)),
    "image-depth0": ((grid_port(1, 3, 2),), (grid_port(1, 2, 3),), (0, 1, 2, 2)),
    "image-depth1": ((grid_port(1, 3, 2),), (grid_port(1, 2, 3),), (1, 1, 3, 2)),
    "image-depth2": ((grid_port(1, 3, 2),), (grid_port(1, 2, 3),), (2, 1, 2, 3)),
    "two-ports": (
        (grid_port(2, 2, 2), PortGene(1, "line", 3)),
        (PortGene(1, "a", 2),),
        (1, 1, 2, 2),
    ),
}


def _cpps_for(densities: tuple[int, ...]) -> list[str]:
    d = len(densities)
    # iow (a plastic substrate's [I, O, W]) is tested in test_substrate_plastic.py
    return [name for name in CPPS if (name != "spherical" or d == 3) and name != "iow"]


CASES = [
    (shape, cpp, mapping)
    for shape, (_, _, densities) in SHAPES.items()
    for cpp in _cpps_for(densities)
    for mapping in ("dxnn2", "gauci")
]


def _genotype(shape: str, cpps: tuple[str, ...], mapping: str, seed: int = 3):
    inputs, outputs, densities = SHAPES[shape]
    return random_cppn_substrate(inputs, outputs, densities, cpps=cpps, mapping=mapping, seed=seed)


@pytest.mark.parametrize("shape", SHAPES)
def test_the_coordinates_are_exactly_the_reference_ones(shape):
    genotype = _genotype(shape, ("cartesian",), "dxnn2")
    ours = compiled.layout(genotype.substrate)
    theirs = reference.layout(genotype.substrate)
    assert [layer.tolist() for layer in ours] == theirs


def test_the_layout_is_the_documented_one():
    """docs/substrate.md's worked example: a 3x2 image (x fastest) to one hidden 2x3 plane at
    depth 2's interior points, by hand."""
    layers = reference.layout(_genotype("image-depth2", ("cartesian",), "gauci").substrate)
    third = 1.0 / 3.0
    assert layers[0] == [
        [-1.0, 0.0, y, x] for y in (-1.0, 1.0) for x in (-1.0, 0.0, 1.0)
    ]  # pixel k = (x, y) = (k % 3, k // 3)
    assert [p[0] for p in layers[1]] == [-third] * 6  # coordinate_list(4) = -1, -1/3, 1/3, 1
    assert [p[0] for p in layers[2]] == [third] * 6
    assert layers[1][:3] == [
        [-third, 0.0, -1.0, -1.0],
        [-third, 0.0, -1.0, 0.0],
        [-third, 0.0, -1.0, 1.0],
    ]
    assert layers[3] == [[1.0, 0.0, y, x] for y in (-1.0, 0.0, 1.0) for x in (-1.0, 1.0)]


def _probe(genotype, cpp: str, index: int):
    """The same substrate with a CPPN that passes element `index` of the CPP's vector, times
    0.25 (exact), straight to the CEP, whose mapping (threshold 0, scale 1) keeps it as it is:
    the weights are then that element of every pair's vector, through the public decode."""
    substrate = replace(genotype.substrate, weight_threshold=0.0, weight_scale=1.0)
    length = catalog.cpp_vector_length(cpp, substrate.dimensions)
    probe = Genotype(
        label="probe/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(1, cpp, length),),
        actuators=(ActuatorGene(1, "set_weight", 1, (1,)),),
        neurons=(NeuronGene(1, 0.0, "linear", "none", 0),),
        synapses=(SynapseGene(1, 1, "single", (0.25,), from_sensor=1, sensor_index=index),),
        substrate=substrate,
    )
    check_genotype(probe)
    return probe, length


@pytest.mark.parametrize("cpp", [c for c in CPPS if c not in catalog.PLASTIC_CPPS])
def test_the_cpp_vectors_match(cpp):
    """Each element of each CPP's vector (iow, 0 in a query before a plastic substrate runs, is
    tested with the plastic substrates in test_substrate_plastic.py)."""
    shape = "no_geo-depth1" if cpp == "spherical" else "image-depth1"
    genotype = _genotype(shape, (cpp,), "dxnn2")
    layers = reference.layout(genotype.substrate)
    _, length = _probe(genotype, cpp, 0)
    for index in range(length):
        probe, _ = _probe(genotype, cpp, index)
        ours = compiled.layer_weights(probe.substrate, compile_genotype(probe).net, probe.sensors)
        for k, mine in enumerate(ours):
            theirs = np.array(
                [
                    [0.25 * reference.cpp_vector(cpp, p, q)[index] for p in layers[k]]
                    for q in layers[k + 1]
                ]
            )
            assert np.abs(theirs).max() <= 1.0  # within the CPPN's output clamp
            if cpp in EXACT_CPPS:
                assert np.array_equal(mine, theirs)
            else:
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("shape", "cpp", "mapping"), CASES)
def test_the_weights_and_outputs_match_the_reference(shape, cpp, mapping):
    genotype = _genotype(shape, (cpp,), mapping)
    phenotype = compile_genotype(genotype)
    ours = compiled.layer_weights(genotype.substrate, phenotype.net, genotype.sensors)
    ref = reference.ReferenceSubstrate(genotype)
    assert [w.shape for w in ours] == [(len(b), len(a)) for a, b in itertools.pairwise(ref.layers)]
    for mine, theirs in zip(ours, ref.weights, strict=True):
        np.testing.assert_allclose(mine, np.array(theirs), rtol=0, atol=1e-12)
    assert any(np.count_nonzero(w) for w in ours), "a CPPN whose every weight is 0 tests nothing"

    net = compiled.decode(genotype.substrate, phenotype.net, genotype.sensors)
    rng = np.random.default_rng(11)
    for _ in range(3):  # the decoded Net holds no state between passes: every step is one pass
        x = rng.uniform(-1, 1, net.n_inputs)
        out = np.zeros(net.n_outputs)
        state = new_state(net)
        step(net, state.buf, state.w, x, out)
        np.testing.assert_allclose(out, ref.step(x.tolist()), rtol=0, atol=1e-12)


def test_several_cpps_are_read_in_sensor_number_order():
    genotype = _genotype(
        "image-depth1", ("cartesian_distance", "cartesian", "cartesian_coord_diffs"), "gauci"
    )
    phenotype = compile_genotype(genotype)
    ours = compiled.layer_weights(genotype.substrate, phenotype.net, genotype.sensors)
    ref = reference.ReferenceSubstrate(genotype)
    for mine, theirs in zip(ours, ref.weights, strict=True):
        np.testing.assert_allclose(mine, np.array(theirs), rtol=0, atol=1e-12)
    p, q = [-1.0, 0.0, 0.5, 1.0], [0.0, 0.0, -0.5, 0.0]
    assert ref.features(p, q) == [math.sqrt(3.0), *p, *q, 1.0, 0.0, -1.0, -1.0]


@pytest.mark.parametrize(
    ("o", "mapping", "expected"),
    [
        (0.33, "dxnn2", 0.0),
        (-0.2, "gauci", 0.0),
        (1.0, "dxnn2", 1.0),
        (-1.0, "gauci", -3.0),
        (0.6, "gauci", 1.5),  # (0.6 - 0.2)/0.8 * 3
        (-0.665, "dxnn2", -0.5),  # (0.665 - 0.33)/0.67
    ],
)
def test_the_cep_mapping(o, mapping, expected):
    genotype = _genotype("no_geo-depth1", ("cartesian",), mapping)
    assert reference.cep_weight(o, genotype.substrate) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize(
    ("mapping", "weights", "output"),
    [
        ("dxnn2", (-0.8584302, 0.1971898), -0.5791883),
        ("gauci", (-2.6443060, 0.9829393), -0.9304010),
    ],
)
def test_the_worked_example_of_the_docs(mapping, weights, output):
    """docs/substrate.md, "A worked example": 2 -> 1 no_geo at depth 0, one tanh CPPN neuron."""
    threshold, scale = {"dxnn2": (0.33, 1.0), "gauci": (0.2, 3.0)}[mapping]
    genotype = Genotype(
        label="example/0",
        kind="substrate",
        generation=0,
        sensors=(SensorGene(1, "cartesian", 6),),
        actuators=(ActuatorGene(1, "set_weight", 1, (1,)),),
        neurons=(NeuronGene(1, 0.0, "tanh", "none", 0),),
        synapses=(SynapseGene(1, 1, "block", (0.5, 0.0, 1.0, 0.0, 0.0, 0.0), from_sensor=1),),
        substrate=SubstrateGene(
            densities=(0, 1, 1),
            inputs=(PortGene(1, "s", 2),),
            outputs=(PortGene(1, "a", 1),),
            weight_threshold=threshold,
            weight_scale=scale,
        ),
    )
    check_genotype(genotype)
    ref = reference.ReferenceSubstrate(genotype)
    assert ref.layers == [[[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]]]
    assert ref.weights[0][0] == pytest.approx(list(weights), abs=5e-8)
    assert ref.step([1.0, 1.0]) == pytest.approx([output], abs=5e-8)
    net = compiled.decode(genotype.substrate, compile_genotype(genotype).net, genotype.sensors)
    assert net.params.tolist() == pytest.approx(list(weights), abs=5e-8)
    out = np.zeros(1)
    state = new_state(net)
    step(net, state.buf, state.w, np.ones(2), out)
    assert out[0] == pytest.approx(output, abs=5e-8)
