"""A substrate core's decoded network as a neural genotype (runtime/decoded.py): the same network
bit for bit, and so exportable to ONNX like any neural core."""

from __future__ import annotations

import numpy as np
import pytest

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import seed_genotype
from dxnn_db.runtime.decoded import decoded_genotype
from dxnn_db.runtime.kernels import new_state, step
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims.registry import Port, ScapeSpec, register, scape_spec

register(ScapeSpec("image-2x3", (Port("image", 6, (3, 2)), Port("bias", 1)), (Port("out", 2),)))


def _substrate(scape: str, depth: int, seed: int = 5):
    sets = ["core=substrate", f"substrate_depth={depth}", "substrate_density=3"]
    sets += ['substrate_cpps=["cartesian", "cartesian_distance"]', 'activations=["tanh", "sin"]']
    config = resolve(scape, sets=sets)
    return seed_genotype(scape_spec(scape), config, np.random.default_rng(seed), "s/1")


@pytest.mark.parametrize("scape", ["dpb-nv", "image-2x3"])
@pytest.mark.parametrize("depth", [0, 1, 2])
def test_the_decoded_genotype_is_the_decoded_substrate_bit_for_bit(scape, depth):
    genotype = _substrate(scape, depth)
    decoded = compile_genotype(genotype).agent_net
    neural = decoded_genotype(genotype)
    assert neural.kind == "neural" and neural.substrate is None
    _same_network(compile_genotype(neural).agent_net, decoded, steps=20)


def _same_network(net, decoded, steps: int) -> None:
    """The same arrays, and the same outputs bit for bit over `steps` random steps."""
    for field in ("n_inputs", "n_neurons", "params", "edge_ptr", "edge_src", "act", "out_src"):
        assert np.array_equal(getattr(net, field), getattr(decoded, field)), field
    rng = np.random.default_rng(2)
    a, b = new_state(net), new_state(decoded)
    out_a, out_b = np.zeros(net.n_outputs), np.zeros(decoded.n_outputs)
    for _ in range(steps):
        x = rng.uniform(-1, 1, net.n_inputs)
        step(net, a.buf, a.w, x, out_a)
        step(decoded, b.buf, b.w, x, out_b)
        assert np.array_equal(out_a, out_b)


def test_a_neural_genotype_is_its_own_decoded_genotype():
    config = resolve("xor")
    genotype = seed_genotype(scape_spec("xor"), config, np.random.default_rng(1), "x/1")
    assert decoded_genotype(genotype) is genotype


def test_a_substrate_core_exports_to_onnx_as_its_decoded_substrate():
    ort = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from dxnn_db.runtime.network import Network
    from dxnn_db.runtime.onnx_export import build_model

    genotype = _substrate("image-2x3", 1)
    model = build_model(genotype)
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    assert names == ["image", "bias"]  # a feedforward substrate has no state
    network = Network.from_genotype(genotype)
    rng = np.random.default_rng(3)
    for _ in range(10):
        image, bias = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 1)
        (got,) = session.run(None, {"image": image, "bias": bias})
        network.reset()
        np.testing.assert_allclose(got, network.step(np.concatenate([image, bias])), rtol=1e-12)


def _random(link_form: str, cep: str = "set_weight", plasticity: str = "none", depth: int = 1):
    from substrate_genotypes import random_cppn_substrate

    from dxnn_db.genotype import PortGene

    return random_cppn_substrate(
        (PortGene(1, "s", 3), PortGene(2, "t", 2)),
        (PortGene(1, "a", 2),),
        (depth, 1, 3),
        link_form=link_form,
        plasticity=plasticity,
        cep=cep,
        cpps=("cartesian",) if plasticity == "none" else ("iow", "cartesian"),
        seed=depth,
    )


@pytest.mark.parametrize("link_form", ["jordan_recurrent", "neuronself_recurrent"])
@pytest.mark.parametrize("cep", ["set_weight", "weight_expression"])
@pytest.mark.parametrize("depth", [0, 1, 2])
def test_a_recurrent_substrate_is_a_recurrent_neural_genotype_bit_for_bit(link_form, cep, depth):
    genotype = _random(link_form, cep, depth=depth)
    decoded = compile_genotype(genotype).agent_net
    _same_network(compile_genotype(decoded_genotype(genotype)).agent_net, decoded, steps=10)


@pytest.mark.parametrize("link_form", ["l2l_feedforward", "jordan_recurrent"])
@pytest.mark.parametrize(
    ("plasticity", "cep"), [("abcn", "set_abcn"), ("iterative", "delta_weight")]
)
def test_a_plastic_substrates_genotype_holds_its_starting_weights(link_form, plasticity, cep):
    """abcn's decoded W, iterative's 0: the first step (its rule changes the weights only after
    the outputs) is the substrate's bit for bit; the rule itself is the decoded net's."""
    genotype = _random(link_form, cep, plasticity)
    decoded = compile_genotype(genotype).agent_net
    assert decoded.rule.mode != 0
    neural = compile_genotype(decoded_genotype(genotype)).agent_net
    assert not neural.plastic
    _same_network(neural, decoded, steps=1)
    assert (plasticity == "iterative") == (not np.any(neural.params))


def test_a_jordan_substrate_exports_to_onnx_with_its_state():
    ort = pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from dxnn_db.runtime.network import Network
    from dxnn_db.runtime.onnx_export import build_model

    genotype = _random("jordan_recurrent")
    session = ort.InferenceSession(
        build_model(genotype).SerializeToString(), providers=["CPUExecutionProvider"]
    )
    names = [i.name for i in session.get_inputs()]
    assert names[:2] == ["s", "t"] and len(names) == 3  # the output sheet's last values
    state = np.zeros(2)
    network = Network.from_genotype(genotype)
    network.reset()
    rng = np.random.default_rng(5)
    for _ in range(6):
        s, t = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 2)
        got, *rest = session.run(None, {"s": s, "t": t, names[2]: state})
        state = rest[0]
        np.testing.assert_allclose(got, network.step(np.concatenate([s, t])), rtol=1e-12)
