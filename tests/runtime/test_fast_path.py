"""The compiled fast path: same outputs as the reference on random genotypes, parameter
maps for tuning, plain picklable data, and a compile cache that survives the process."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import numpy as np
import pytest
from genotype_strategies import genotypes
from hypothesis import given
from hypothesis import strategies as st

from dxnn_db.errors import GenotypeError
from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
from dxnn_db.runtime.kernels import new_state, reset, reset_many, step, step_many
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import BIAS, LEARNING_PARAMETER, WEIGHT, compile_genotype
from dxnn_db.runtime.reference import ReferenceNetwork

CYCLES = 6


def _inputs(genotype: Genotype, data) -> list[list[float]]:
    width = sum(s.vector_length for s in genotype.sensors)
    value = st.floats(-2, 2, allow_nan=False, allow_infinity=False)
    return [data.draw(st.lists(value, min_size=width, max_size=width)) for _ in range(CYCLES)]


@given(genotypes(), st.data())
def test_fast_path_equals_reference_on_random_genotypes(genotype, data):
    """Recurrent, plastic and modulated networks included; 1e-12 over several cycles and a reset."""
    reference = ReferenceNetwork(genotype)
    fast = Network(compile_genotype(genotype).net)
    inputs = _inputs(genotype, data)
    for episode in range(2):
        for x in inputs:
            np.testing.assert_allclose(fast.step(x), reference.step(x), rtol=0, atol=1e-12)
        if episode == 0:
            fast.reset()
            reference.reset()


@given(genotypes(), st.data())
def test_many_copies_step_exactly_as_one(genotype, data):
    """`step_many` on columns of different inputs: each column's outputs and state are bit for
    bit those of `step` on that copy alone (the same arithmetic, regrouped); the columns past m
    are left alone."""
    net = compile_genotype(genotype).net
    copies = data.draw(st.integers(1, 5))
    m = data.draw(st.integers(1, copies))
    inputs = [_inputs(genotype, data) for _ in range(copies)]
    buf = np.full((net.buffer_length, copies), 7.0)
    w = np.full((net.n_edges, copies), 7.0)
    reset_many(net, buf, w, m)
    out = np.empty((net.n_outputs, copies))
    scratch = np.empty((2, copies))
    singles = [new_state(net) for _ in range(m)]
    one_out = np.empty(net.n_outputs)
    for cycle in range(CYCLES):
        x = np.array([inputs[c][cycle] for c in range(copies)]).T.reshape(net.n_inputs, copies)
        step_many(net, buf, w, m, np.ascontiguousarray(x), out, scratch)
        for c, state in enumerate(singles):
            step(net, state.buf, state.w, np.ascontiguousarray(x[:, c]), one_out)
            assert out[:, c].tobytes() == one_out.tobytes()
            assert buf[:, c].tobytes() == state.buf.tobytes()
            assert w[:, c].tobytes() == state.w.tobytes()
    assert (buf[:, m:] == 7.0).all() and (w[:, m:] == 7.0).all()


def _two_neurons() -> Genotype:
    return Genotype(
        label="t/1",
        kind="neural",
        generation=2,
        sensors=(SensorGene(0, "s", 3),),
        actuators=(ActuatorGene(0, "a", 1, (7,)),),
        neurons=(
            NeuronGene(4, 0.0, "tanh", "hebbian", 1, 0.5, (0.1,)),
            NeuronGene(7, 0.5, "tanh", "none", 2, None),
        ),
        synapses=(
            SynapseGene(0, 4, "block", (0.1, 0.2, 0.3), from_sensor=0),
            SynapseGene(1, 7, "neuron", (1.5,), from_neuron=4),
            SynapseGene(2, 7, "neuron", (-0.5,), from_neuron=7),
        ),
    )


def test_parameters_map_back_to_synapses_and_neurons():
    phenotype = compile_genotype(_two_neurons())
    kinds = phenotype.param_kind.tolist()
    assert kinds == [WEIGHT] * 5 + [BIAS, LEARNING_PARAMETER]
    numbers = phenotype.neuron_numbers[phenotype.param_neuron].tolist()
    assert numbers == [4, 4, 4, 7, 7, 4, 4]
    assert phenotype.param_synapse.tolist() == [0, 0, 0, 1, 2, -1, -1]
    assert phenotype.param_slot.tolist() == [0, 1, 2, 0, 0, 0, 0]
    assert phenotype.params.tolist() == [0.1, 0.2, 0.3, 1.5, -0.5, 0.5, 0.1]
    assert phenotype.parameters_of(0).tolist() == [0, 1, 2, 5, 6]  # neuron 4 is index 0
    assert phenotype.neuron_generations.tolist() == [1, 2]


def test_perturb_and_restore_are_array_operations_and_changes_name_whole_rows():
    phenotype = compile_genotype(_two_neurons())
    params = phenotype.params.copy()
    assert not phenotype.changes(params)
    backup = params.copy()
    params[[1, 3, 5, 6]] += 0.25
    changes = phenotype.changes(params)
    assert changes.synapse_weights == {0: [0.1, 0.45, 0.3], 1: [1.75]}
    assert changes.neuron_bias == {4: 0.75}
    assert changes.neuron_parameters == {4: [0.35]}
    params[:] = backup
    assert not phenotype.changes(params)
    assert phenotype.params.tolist() == backup.tolist()  # the compiled genotype is untouched


def test_a_net_reads_its_parameter_array_so_tuning_never_recompiles():
    phenotype = compile_genotype(_two_neurons())
    params = phenotype.params.copy()
    net = phenotype.with_params(params)
    before = Network(net).step([1.0, 1.0, 1.0])
    params[1] += 1.0
    assert Network(net).step([1.0, 1.0, 1.0]) != before


def test_learning_never_changes_the_genotype_weights():
    phenotype = compile_genotype(_two_neurons())
    runner = Network(phenotype.net)
    for _ in range(20):
        runner.step([1.0, -1.0, 0.5])
    assert not np.allclose(runner.state.w, phenotype.params[: phenotype.net.n_edges])
    assert phenotype.params.tolist() == [0.1, 0.2, 0.3, 1.5, -0.5, 0.5, 0.1]
    runner.reset()
    assert runner.state.w.tolist() == [0.1, 0.2, 0.3, 1.5, -0.5]


def test_a_phenotype_is_plain_picklable_data():
    phenotype = compile_genotype(_two_neurons())
    clone = pickle.loads(pickle.dumps(phenotype))
    assert np.array_equal(
        Network(clone.net).step([1, 2, 3]), Network(phenotype.net).step([1, 2, 3])
    )
    assert len(pickle.dumps(phenotype)) < 4000


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("activation", "softsign", "neuron 4 has unknown activation function 'softsign'"),
        ("learning", "backprop", "neuron 4 has unknown learning method 'backprop'"),
    ],
)
def test_unknown_tags_name_the_tag_and_the_agent(field, value, words):
    genotype = _two_neurons()
    neurons = (
        genotype.neurons[0].__class__(**{**genotype.neurons[0].__dict__, field: value}),
        genotype.neurons[1],
    )
    with pytest.raises(GenotypeError, match=f"^agent t/1: {words}"):
        compile_genotype(Genotype(**{**genotype.__dict__, "neurons": neurons}))


def test_kernels_are_callable_from_compiled_code():
    from dxnn_db.jit import njit

    @njit(cache=False)
    def episode(net, buf, w, cycles):
        x = np.ones(net.n_inputs)
        out = np.zeros(net.out_src.shape[0])
        total = 0.0
        reset(net, buf, w)
        for _ in range(cycles):
            step(net, buf, w, x, out)
            total += out[0]
        return total

    phenotype = compile_genotype(_two_neurons())
    state = new_state(phenotype.net)
    runner = Network(phenotype.net)
    expected = sum(runner.step([1.0, 1.0, 1.0])[0] for _ in range(50))
    assert episode(phenotype.net, state.buf, state.w, 50) == pytest.approx(expected, abs=1e-12)


_CACHE_PROBE = """
import json, sys
from dxnn_db.runtime.kernels import step
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.genotype import *
g = Genotype("p/0", "neural", 0, (SensorGene(0, "s", 1),), (ActuatorGene(0, "a", 1, (0,)),),
             (NeuronGene(0, 0.0, "tanh", "none", 0),),
             (SynapseGene(0, 0, "block", (1.0,), from_sensor=0),))
Network(compile_genotype(g).net).step([0.5])
print(json.dumps({"hits": sum(step.stats.cache_hits.values()),
                  "misses": sum(step.stats.cache_misses.values())}))
"""


def test_compiled_code_is_cached_on_disk_for_new_processes(tmp_path):
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"}
    runs = [
        json.loads(
            subprocess.run(
                [sys.executable, "-c", _CACHE_PROBE],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            ).stdout
        )
        for _ in range(2)
    ]
    assert runs[0] == {"hits": 0, "misses": 1}  # the first process compiles and stores
    assert runs[1] == {"hits": 1, "misses": 0}  # the next one loads it
