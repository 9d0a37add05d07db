"""The substrate decode (runtime/substrate.py): DXNN2's layout and pixel order, the CPP vectors,
the CEP mapping for DXNN2's and Gauci's settings, the saturation, the decoded Net against a
numpy forward pass of its layer matrices, and the compiled CPPN pass against `kernels.step` from
reset (bit for bit: the same compiled arithmetic in the same order) and against a plain-Python
reference decode written from the rules (to within libm: the reference calls Python's math)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from dxnn_db.catalog import cpp_vector_length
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
from dxnn_db.runtime import substrate_reference as reference
from dxnn_db.runtime.activations import ACTIVATIONS
from dxnn_db.runtime.dispatch import activate, activate_many
from dxnn_db.runtime.kernels import reset_many, step_many
from dxnn_db.runtime.network import Network
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.runtime.pinned_tanh import pinned_tanh

GRID11 = [(i - 5) / 5 for i in range(11)]  # DXNN2's build_CoordList(11), Gauci's (i - 5)/5


def port(number: int, geometry: tuple[int, ...] = (), length: int | None = None) -> PortGene:
    return PortGene(number, f"port{number}", length or math.prod(geometry), geometry)


def sheet(n: int) -> SubstrateGene:
    """The classic HyperNEAT layout: an n×n input sheet straight to an n×n output sheet."""
    return SubstrateGene((0, 1, n, n), (port(1, (n, n)),), (port(1, (n, n)),), "l2l_feedforward")


def cppn(
    gene: SubstrateGene,
    neurons: list[tuple[float, str, float | None]],
    links: list[tuple],
    cpps: tuple[str, ...] = ("cartesian",),
    learning: dict[int, tuple[str, tuple[float, ...]]] | None = None,
) -> Genotype:
    """A substrate core whose CPPN has `neurons` (layer, activation, bias), numbered from 1, the
    last one feeding the CEP; `links` are (to, "block", cpp number, weights), (to, "single", cpp
    number, index, weight) or (to, "neuron", from, weight, modulatory?)."""
    d = gene.dimensions
    sensors = tuple(
        SensorGene(k + 1, name, cpp_vector_length(name, d)) for k, name in enumerate(cpps)
    )
    learning = learning or {}
    genes = tuple(
        NeuronGene(
            j + 1,
            layer,
            activation,
            learning.get(j + 1, ("none", ()))[0],
            0,
            bias,
            learning.get(j + 1, ("none", ()))[1],
        )
        for j, (layer, activation, bias) in enumerate(neurons)
    )
    synapses = []
    for number, link in enumerate(links, start=1):
        to, kind = link[0], link[1]
        if kind == "block":
            synapses.append(SynapseGene(number, to, "block", tuple(link[3]), from_sensor=link[2]))
        elif kind == "single":
            synapses.append(
                SynapseGene(
                    number, to, "single", (link[4],), from_sensor=link[2], sensor_index=link[3]
                )
            )
        else:
            modulatory = len(link) > 4 and link[4]
            synapses.append(
                SynapseGene(
                    number, to, "neuron", (link[3],), from_neuron=link[2], modulatory=modulatory
                )
            )
    return Genotype(
        label="substrate-1/0",
        kind="substrate",
        generation=0,
        sensors=sensors,
        actuators=(ActuatorGene(1, "set_weight", 1, (len(neurons),)),),
        neurons=genes,
        synapses=tuple(synapses),
        substrate=gene,
    )


def five_neurons(gene: SubstrateGene, seed: int = 1, cpps=("cartesian",)) -> Genotype:
    """Four hidden neurons (gaussian, sin, sigmoid, tanh) reading every CPP value, one tanh output
    reading them: the benchmark's kind of CPPN."""
    rng = np.random.default_rng(seed)
    d = gene.dimensions
    neurons = [(0.0, a, float(rng.normal())) for a in ("gaussian", "sin", "sigmoid", "tanh")]
    neurons.append((0.5, "tanh", float(rng.normal())))
    links = [
        (j, "block", k + 1, rng.normal(size=cpp_vector_length(name, d)).tolist())
        for j in range(1, 5)
        for k, name in enumerate(cpps)
    ]
    links += [(5, "neuron", j, float(rng.normal())) for j in range(1, 5)]
    return cppn(gene, neurons, links, cpps)


# ---- the plain-Python reference decode (runtime/substrate_reference.py, docs/substrate.md) ----


def ref_inputs(genotype: Genotype, pre: list[float], post: list[float]) -> list[float]:
    """The CPPN's input for one pair, by the reference: every CPP's vector in sensor order."""
    x: list[float] = []
    for sensor in sorted(genotype.sensors, key=lambda s: s.number):
        x += reference.cpp_vector(sensor.name, pre, post)
    return x


def ref_decode(genotype: Genotype) -> list[np.ndarray]:
    """Per link layer, (n_post, n_pre): one reference step of the CPPN from reset per pair."""
    return [np.array(w) for w in reference.ReferenceSubstrate(genotype).weights]


def kernel_decode(genotype: Genotype, net=None) -> list[np.ndarray]:
    """Per link layer, the weights from the CPPN stepped from reset by `kernels.step_many` (bit
    for bit `kernels.step`), one column per pair, on the reference's CPP vectors."""
    gene = genotype.substrate
    phenotype = compile_genotype(genotype)
    net = phenotype.net if net is None else net
    weights = []
    for pres, posts in itertools.pairwise(reference.layout(gene)):
        x = np.array([ref_inputs(genotype, p, q) for q in posts for p in pres]).T.copy()
        m = x.shape[1]
        buf = np.zeros((net.buffer_length, m))
        w = np.zeros((net.n_edges, m))
        out = np.zeros((net.n_outputs, m))
        reset_many(net, buf, w, m)
        step_many(net, buf, w, m, x, out, np.zeros((2, m)))
        mapped = [reference.cep_weight(o, gene) for o in out[-1]]
        weights.append(np.array(mapped).reshape(len(posts), len(pres)))
    return weights


def pinned_decode(genotype: Genotype, net=None) -> list[np.ndarray]:
    """Per link layer, the weights from the CPPN stepped from reset the way the decode's contract
    says (docs/substrate.md §3), written independently of both compiled passes: numpy over all
    pairs at once (each + and × one IEEE operation, in edge order), tanh neurons through the
    pinned tanh run as plain Python (`pinned_tanh.py_func`, so CPython's float arithmetic
    checks the compiled one too), any other activation through the network step's dispatch."""
    gene = genotype.substrate
    phenotype = compile_genotype(genotype)
    net = phenotype.net if net is None else net
    tanh_code = ACTIVATIONS.code("tanh")
    pinned = np.vectorize(pinned_tanh.py_func, otypes=[np.float64])
    n_in = net.n_inputs
    weights = []
    for pres, posts in itertools.pairwise(reference.layout(gene)):
        x = np.array([ref_inputs(genotype, p, q) for q in posts for p in pres]).T
        buf = np.zeros((net.buffer_length, x.shape[1]))  # from reset: every value 0
        buf[:n_in] = x
        for j in range(net.n_neurons):
            total = np.zeros(x.shape[1])
            for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
                if not net.edge_mod[e]:  # modulation feeds learning only, after the outputs
                    total = total + net.params[e] * buf[net.edge_src[e]]
            if net.bias[j] >= 0:
                total = total + net.params[net.bias[j]]
            if net.act[j] == tanh_code:
                o = pinned(total)
            else:
                o = np.empty_like(total)
                _activate_each(net.act[j], total, o)
            buf[n_in + j] = np.minimum(np.maximum(o, -1.0), 1.0)
        mapped = [reference.cep_weight(o, gene) for o in buf[net.out_src[-1]]]
        weights.append(np.array(mapped).reshape(len(posts), len(pres)))
    return weights


def decoded(genotype: Genotype) -> list[np.ndarray]:
    phenotype = compile_genotype(genotype)
    return substrate.layer_weights(genotype.substrate, phenotype.net, phenotype.cpps)


# ---- layout -------------------------------------------------------------------------------


def test_coordinate_list_is_build_coordlist():
    assert substrate.coordinate_list(1).tolist() == [0.0]
    assert substrate.coordinate_list(2).tolist() == [-1.0, 1.0]
    assert substrate.coordinate_list(5).tolist() == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert substrate.coordinate_list(11).tolist() == GRID11


def test_pixel_order_of_an_image_port():
    """Value k of an (11, 11) port is x = k % 11, y = k // 11, at [-1, 0, y_c, x_c]; the output
    sheet the same at layer +1; depth 0 links them directly."""
    pre, post = substrate.layout(sheet(11))
    assert pre.shape == post.shape == (121, 4)
    for k in range(121):
        x, y = k % 11, k // 11
        assert pre[k].tolist() == [-1.0, 0.0, GRID11[y], GRID11[x]]
        assert post[k].tolist() == [1.0, 0.0, GRID11[y], GRID11[x]]


def test_pixel_order_through_the_decoded_network():
    """A CPPN whose weight is the pre neurode's x coordinate: lighting pixel (x=7, y=2) alone,
    every output is tanh(w(x_c = 0.4)); the transposed image would read y_c = -0.6 instead."""
    gene = SubstrateGene(
        (0, 1, 11, 11),
        (port(1, (11, 11)),),
        (port(1, (11, 11)),),
        weight_threshold=0.2,
        weight_scale=3.0,
    )
    genotype = cppn(gene, [(0.0, "linear", None)], [(1, "single", 1, 3, 1.0)])
    phenotype = compile_genotype(genotype)
    net = substrate.decode(gene, phenotype.net, phenotype.cpps)
    image = np.zeros(121)
    image[2 * 11 + 7] = 1.0
    outputs = Network(net).step(image)
    expected = math.tanh((0.4 - 0.2) / 0.8 * 3.0)
    assert outputs == pytest.approx(np.full(121, expected), rel=1e-12)


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_hidden_layers_sit_at_the_interior_points(depth):
    """Depth h: hidden layers at points 1 … h of build_CoordList(h + 2), each a [layer, 0, y, x]
    plane of the densities' resolutions (the last varying fastest)."""
    gene = SubstrateGene((depth, 1, 3, 5), (port(1, (4, 3)),), (port(1, (2, 2)),))
    layers = substrate.layout(gene)
    assert len(layers) == depth + 2
    assert [len(layer) for layer in layers] == [12] + [15] * depth + [4]
    positions = {1: [0.0], 2: [-1 / 3, 1 / 3]}.get(depth, [])
    for layer, position in zip(layers[1:-1], positions, strict=True):
        for k, point in enumerate(layer):
            expected = [position, 0.0, [-1.0, 0.0, 1.0][k // 5], [-1.0, -0.5, 0.0, 0.5, 1.0][k % 5]]
            assert point == pytest.approx(expected, abs=0, rel=1e-15)
    for ours, theirs in zip(layers, reference.layout(gene), strict=True):
        assert ours.tolist() == theirs


def test_ports_get_depth_coordinates_and_padding():
    """Two input ports: depths build_CoordList(2) = -1, 1 in number order; a no_geo port in a
    4-dimensional substrate is padded with a 0 before its one coordinate."""
    gene = SubstrateGene((1, 1, 2, 2), (port(2, (3, 2)), port(1, (), 3)), (port(1, (), 2),))
    pre, hidden, post = substrate.layout(gene)
    assert pre[:3].tolist() == [[-1.0, -1.0, 0.0, x] for x in (-1.0, 0.0, 1.0)]  # port 1 first
    assert pre[3:].tolist() == [[-1.0, 1.0, y, x] for y in (-1.0, 1.0) for x in (-1.0, 0.0, 1.0)]
    assert post.tolist() == [[1.0, 0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 1.0]]
    assert hidden.tolist() == [[0.0, 0.0, y, x] for y in (-1.0, 1.0) for x in (-1.0, 1.0)]
    assert substrate.link_count(gene) == 9 * 4 + 4 * 2


# ---- CPPs, CEP, saturation ------------------------------------------------------------------

ALL_CPPS_4D = (
    "cartesian",
    "centripetal_distances",
    "cartesian_distance",
    "cartesian_coord_diffs",
    "cartesian_gaussed_coord_diffs",
)


@pytest.mark.parametrize(
    ("gene", "cpps"),
    [
        (SubstrateGene((1, 1, 3, 2), (port(1, (5, 3)),), (port(1, (2, 3)),)), ALL_CPPS_4D),
        (SubstrateGene((1, 1, 3), (port(1, (), 4),), (port(1, (), 3),)), ("spherical",)),
    ],
    ids=["4d", "spherical"],
)
def test_cpp_vectors_equal_the_reference(gene, cpps):
    """Every CPP's vector, pair by pair, as the compiled feature kernel fills a chunk (runs of
    one post neurode) against the rules written out in Python."""
    layers = substrate.layout(gene)
    genotype = five_neurons(gene, cpps=cpps)
    codes = substrate.cpp_codes(compile_genotype(genotype).cpps)
    for pre, post in itertools.pairwise(layers):
        ends = substrate._ends(codes, pre, post, pre.T.copy())
        n_pairs = len(pre) * len(post)
        width = sum(cpp_vector_length(name, gene.dimensions) for name in cpps)
        x = np.full((width, n_pairs), np.nan)
        first = 0
        for count in (7, 1, n_pairs):  # chunks that start and end inside runs
            count = min(count, n_pairs - first)
            substrate._features(codes, pre.T.copy(), post, ends, first, count, x[:, first:])
            first += count
        expected = np.array(
            [ref_inputs(genotype, p.tolist(), q.tolist()) for q in post for p in pre]
        ).T
        assert np.allclose(x, expected, rtol=1e-15, atol=1e-15), cpps


@pytest.mark.parametrize(
    ("threshold", "scale", "expected"),
    [
        # DXNN2 (0.33/1.0): (scale(o, 1, 0.33) + 1)/2 above, (scale(o, -0.33, -1) - 1)/2 below,
        # scale(v, max, min) = (2v - (max + min))/(max - min)
        (
            0.33,
            1.0,
            lambda o: (
                ((2 * o - 1.33) / 0.67 + 1) / 2
                if o > 0.33
                else ((2 * o + 1.33) / 0.67 - 1) / 2
                if o < -0.33
                else 0.0
            ),
        ),
        # Gauci's boxes (0.2/3.0): |o| > 0.2 -> (o -+ 0.2)/0.8 * 3
        (
            0.2,
            3.0,
            lambda o: (o - 0.2) / 0.8 * 3 if o > 0.2 else (o + 0.2) / 0.8 * 3 if o < -0.2 else 0.0,
        ),
    ],
    ids=["dxnn2", "gauci"],
)
def test_cep_mapping(threshold, scale, expected):
    """A linear CPPN whose output is 0.4·x_pre over 41 pre neurodes: o runs over [-0.4, 0.4] in
    steps of 0.02, both thresholds' dead zones included (o = ±0.2 exactly gives 0)."""
    gene = SubstrateGene(
        (0, 1, 41),
        (port(1, (), 41),),
        (port(1, (), 1),),
        weight_threshold=threshold,
        weight_scale=scale,
    )
    genotype = cppn(gene, [(0.0, "linear", None)], [(1, "single", 1, 2, 0.4)])
    (w,) = decoded(genotype)
    outputs = [0.4 * x for x in reference.coordinate_list(41)]
    assert w.shape == (1, 41)
    assert w[0] == pytest.approx([expected(o) for o in outputs], rel=1e-12, abs=1e-15)
    assert w[0, [10, 30]].tolist() == [0.0, 0.0]  # o = -0.2 and 0.2
    assert np.count_nonzero(w) == (8 if threshold == 0.33 else 20)  # |o| > t


def test_saturation():
    """With scale 10 the mapping overshoots: weights stop at ±saturation, keeping their sign."""
    gene = SubstrateGene(
        (0, 1, 5),
        (port(1, (), 5),),
        (port(1, (), 1),),
        weight_threshold=0.0,
        weight_scale=10.0,
        weight_saturation=3.1415,
    )
    genotype = cppn(gene, [(0.0, "linear", None)], [(1, "single", 1, 2, 1.0)])
    (w,) = decoded(genotype)
    assert w[0].tolist() == [-3.1415, -3.1415, 0.0, 3.1415, 3.1415]


# ---- the compiled CPPN pass: exact ----------------------------------------------------------


def test_decode_is_a_step_from_reset_with_the_pinned_tanh_bit_for_bit():
    """The 11×11 depth-0 decode of a 5-neuron CPPN (14,641 pairs: 28 chunks and a part) equals
    the CPPN stepped from reset with the pinned tanh, to the last bit. Its tanh neurons use the
    pinned tanh, not libm's (so it vectorises and is the same on every machine): against the
    generic kernel's step (libm) the weights differ in the last bits only — each tanh within
    about 3 ulp of libm's (pinned ≤ 0.8 ulp, glibc's up to 2.1 ulp of the true value,
    benchmarks/pinned_tanh.py), grown by the later neurons' weights and the mapping's scale —
    and the reference decode to within libm."""
    genotype = five_neurons(sheet(11))
    (ours,) = decoded(genotype)
    assert np.array_equal(ours, pinned_decode(genotype)[0])
    (kernel,) = kernel_decode(genotype)
    assert not np.array_equal(ours, kernel)  # the pinned tanh is in use: some last bits differ
    assert np.allclose(ours, kernel, rtol=0.0, atol=1e-13)
    assert np.count_nonzero(ours) > 1000  # the test CPPN draws a pattern, not a blank
    (reference,) = ref_decode(genotype)
    assert np.allclose(ours, reference, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("inputs", "outputs"),
    [
        ((port(1, (), 13),), (port(1, (), 50),)),  # 650 pairs: a chunk ends inside a post's run
        ((port(1, (23, 23)),), (port(1, (), 1),)),  # 529 pre neurodes: runs longer than a chunk
        ((port(1, (), 1),), (port(1, (), 3),)),  # 3 pairs: a chunk narrower than CHUNK
    ],
    ids=["650", "529", "3"],
)
def test_chunk_boundaries(inputs, outputs):
    d = max(len(p.geometry) or 1 for p in (*inputs, *outputs)) + 2
    gene = SubstrateGene((0, 1, *([1] * (d - 2))), inputs, outputs)
    n_pairs = inputs[0].vector_length * outputs[0].vector_length
    assert n_pairs % substrate.CHUNK != 0
    # CPPs whose vectors need no libm (sqrt is correctly rounded): the kernel's inputs are the
    # reference's to the bit, so the weights must be too, whichever chunk a pair falls in.
    genotype = five_neurons(gene, seed=3, cpps=ALL_CPPS_4D[:4])
    assert np.array_equal(decoded(genotype)[0], pinned_decode(genotype)[0])


def test_every_activation_bias_learning_and_modulation():
    """A CPPN with every activation function, biases, a plastic neuron and a modulatory link: one
    step from reset is still the network step's arithmetic, its tanh the pinned one (learning
    and modulation come after it)."""
    gene = SubstrateGene((1, 1, 3, 3), (port(1, (4, 4)),), (port(1, (2, 2)),))
    names = [
        "tanh", "sigmoid", "sin", "cos", "gaussian", "linear", "absolute", "sqrt", "log", "sgn",
        "bin", "trinary", "multiquadric", "quadratic", "mexican_hat",
    ]  # fmt: skip
    rng = np.random.default_rng(5)
    neurons = [(0.0, name, float(rng.normal())) for name in names] + [(0.5, "tanh", 0.1)]
    links = [(j, "block", 1, (2 * rng.normal(size=8)).tolist()) for j in range(1, 16)]
    links += [(16, "neuron", j, float(rng.normal())) for j in range(1, 16)]
    links.append((16, "neuron", 2, 0.7, True))  # modulatory
    learning = {16: ("neuromodulation", (0.1, 0.2, 0.3, 0.4, 0.5)), 1: ("hebbian", (0.5,))}
    genotype = cppn(gene, neurons, links, learning=learning)
    ours, stepped = decoded(genotype), pinned_decode(genotype)
    for a, b in zip(ours, stepped, strict=True):
        assert np.array_equal(a, b)


@njit(cache=False)
def _activate_each(code, x, out):
    for c in range(x.shape[0]):
        out[c] = activate(code, x[c])


@pytest.mark.parametrize("name", ACTIVATIONS.tags)
def test_activate_many_is_activate_per_value(name):
    """The decode's row-at-a-time activation gives what the network step's scalar dispatch gives,
    edge values included."""
    x = np.array([-1e3, -20.0, -1.0, -0.33, -1e-300, 0.0, 0.33, 0.5, 1.0, 20.0, 1e3])
    x = np.concatenate([x, np.linspace(-3, 3, 61), [np.nan, np.inf, -np.inf]])
    one, many = np.empty_like(x), np.empty_like(x)
    _activate_each(ACTIVATIONS.code(name), x, one)
    activate_many(ACTIVATIONS.code(name), x, many, len(x))
    assert np.array_equal(one, many, equal_nan=True)


def test_a_recurrent_cppn_link_reads_zero():
    """Links from a later layer, a neuron's own output and its own layer read last cycle's value,
    0 from reset: the weights equal the CPPN without those links; with a weight that is not
    finite (w·0 is NaN) they still match a step from reset."""
    gene = sheet(5)
    rng = np.random.default_rng(7)
    neurons = [(0.0, "tanh", 0.2), (0.0, "sin", None), (0.5, "tanh", -0.1)]
    forward = [
        (1, "block", 1, rng.normal(size=8).tolist()),
        (2, "block", 1, rng.normal(size=8).tolist()),
        (3, "neuron", 1, 0.9),
        (3, "neuron", 2, -1.3),
    ]
    recurrent = [(1, "neuron", 3, 2.0), (1, "neuron", 1, -0.5), (2, "neuron", 1, 0.8)]
    with_loops = cppn(gene, neurons, forward + recurrent)
    without = cppn(gene, neurons, forward)
    (a,), (b,) = decoded(with_loops), decoded(without)
    assert np.array_equal(a, b)
    assert np.array_equal(a, pinned_decode(with_loops)[0])
    phenotype = compile_genotype(with_loops)
    params = phenotype.net.params.copy()
    recurrent_edges = [e for e in range(phenotype.net.n_edges) if phenotype.param_synapse[e] >= 5]
    params[recurrent_edges[0]] = np.inf
    net = phenotype.net._replace(params=params)
    (ours,) = substrate.layer_weights(gene, net, phenotype.cpps)
    assert np.array_equal(ours, pinned_decode(with_loops, net)[0])
    assert not np.any(ours)  # NaN outputs map to 0 (|NaN| > t is false)


# ---- the decoded Net -----------------------------------------------------------------------


@pytest.mark.parametrize("depth", [0, 1, 2])
def test_decoded_net_steps_as_the_layer_matrices(depth):
    """One step of the decoded Net is tanh(W_L … tanh(W_1 x)): numpy's matrix products (BLAS
    sums in its own order, hence the tolerance)."""
    gene = SubstrateGene((depth, 1, 3, 4), (port(1, (5, 4)),), (port(1, (3, 2)), port(2, (), 2)))
    genotype = five_neurons(gene, seed=11)
    phenotype = compile_genotype(genotype)
    net = substrate.decode(gene, phenotype.net, phenotype.cpps)
    weights = substrate.layer_weights(gene, phenotype.net, phenotype.cpps)
    assert np.array_equal(net.params, np.concatenate([w.ravel() for w in weights]))
    assert net.n_edges == substrate.link_count(gene)
    network = Network(net)
    for x in np.random.default_rng(2).uniform(-1, 1, size=(3, 20)):
        value = x
        for w in weights:
            value = np.tanh(w @ value)
        network.reset()
        assert network.step(x) == pytest.approx(value, rel=1e-12, abs=1e-14)
    assert phenotype.with_params(phenotype.net.params).params.tolist() == net.params.tolist()


def test_decodes_share_their_structure_and_own_their_weights():
    gene = sheet(4)
    phenotype = compile_genotype(five_neurons(gene))
    a = substrate.decode(gene, phenotype.net, phenotype.cpps)
    b = phenotype.with_params(phenotype.net.params * 0.5)
    assert a.edge_src is b.edge_src and a.act is b.act  # built once per shape
    assert not a.edge_src.flags.writeable
    assert a.params is not b.params and not np.array_equal(a.params, b.params)


def _gaussed_features(pre, post, ends):
    codes = np.array([substrate.CPP_CODES["cartesian_gaussed_coord_diffs"]])
    pre_t = np.ascontiguousarray(pre.T)
    x = np.zeros((pre.shape[1], len(pre) * len(post)))
    substrate._features(codes, pre_t, post, ends, 0, x.shape[1], x)
    return x


@pytest.mark.parametrize("shape", ["sheet", "hidden", "signed zeros", "no grid"])
def test_gaussed_differences_looked_up_are_the_ones_computed_in_place(shape):
    """On a grid the decode looks exp(-(q - p)^2) up in a table of the axis' distinct values:
    the same bits as computing it per pair (also where a coordinate is -0.0); off a grid, where
    the table would not be smaller, it computes them."""
    rng = np.random.default_rng(3)
    if shape == "sheet":
        pre, post = substrate.layout(sheet(11))
    elif shape == "hidden":
        inputs, outputs = (port(1, (5, 5)),), (port(1, (2, 3)),)
        gene = SubstrateGene((1, 1, 3, 4), inputs, outputs, "l2l_feedforward")
        pre, post = substrate.layout(gene)[:2]
    elif shape == "signed zeros":
        pre = rng.choice([-0.0, 0.0, 0.5, -1.0, 12.0], (30, 3))
        post = rng.choice([-0.0, 0.0, -0.5, 1.0], (20, 3))
    else:
        pre, post = rng.uniform(-1, 1, (30, 3)), rng.uniform(-1, 1, (20, 3))
    pre, post = np.ascontiguousarray(pre), np.ascontiguousarray(post)
    codes = np.array([substrate.CPP_CODES["cartesian_gaussed_coord_diffs"]])
    ends = substrate._ends(codes, pre, post, np.ascontiguousarray(pre.T))
    assert (ends[6].shape[0] == 0) == (shape == "no grid")
    none = np.zeros((0, 0), np.int64)
    no_table = (*ends[:4], none, none, np.zeros((0, 1, 1)))
    looked_up = _gaussed_features(pre, post, ends)
    assert looked_up.tobytes() == _gaussed_features(pre, post, no_table).tobytes()
    k = len(pre) + 3  # pair k: post 1, pre 3
    delta = np.clip(post[1] - pre[3], -10.0, 10.0)
    assert list(looked_up[:, k]) == [math.exp(-(v * v)) for v in delta]


def test_float32_weights_are_the_float64_weights_rounded():
    gene = sheet(6)
    phenotype = compile_genotype(five_neurons(gene))
    (w64,) = substrate.layer_weights(gene, phenotype.net, phenotype.cpps)
    (w32,) = substrate.layer_weights(gene, phenotype.net, phenotype.cpps, dtype=np.float32)
    assert w32.dtype == np.float32
    assert np.array_equal(w32, w64.astype(np.float32))


def test_a_float32_decode_holds_no_float64_copy_of_its_layer():
    """A float32 layer is written straight (each weight rounded as it is stored): numpy's peak
    during the decode is the float32 output, not also a float64 layer twice its size."""
    import tracemalloc

    gene = sheet(24)  # 331,776 links: 1.3 MB of float32, 2.7 MB of float64
    phenotype = compile_genotype(five_neurons(gene))
    substrate.layer_weights(sheet(3), phenotype.net, phenotype.cpps, dtype=np.float32)  # compile
    tracemalloc.start()
    try:
        (w32,) = substrate.layer_weights(gene, phenotype.net, phenotype.cpps, dtype=np.float32)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert w32.dtype == np.float32
    assert peak < 1.25 * w32.nbytes, (peak, w32.nbytes)


def test_determinism_whatever_the_chunking():
    """The same CPPN gives the same bits every time, and a layer decoded a few post rows at a
    time (as a large field is) gives the bits of the whole layer at once."""
    gene = sheet(11)
    phenotype = compile_genotype(five_neurons(gene, seed=4))
    pre, post = substrate.layout(gene)
    (whole,) = substrate.layer_weights(gene, phenotype.net, phenotype.cpps)
    again = substrate.decode(gene, phenotype.net, phenotype.cpps).params
    assert np.array_equal(whole.ravel(), again)
    parts = [
        substrate.layer_weights(gene, phenotype.net, phenotype.cpps, (pre, post[rows]))[0]
        for rows in (slice(0, 5), slice(5, 6), slice(6, 121))
    ]
    assert np.array_equal(np.concatenate(parts), whole)


def test_a_cppn_that_does_not_fit_its_cpps_is_refused():
    gene = sheet(3)
    phenotype = compile_genotype(five_neurons(gene))
    wider = phenotype.net._replace(n_inputs=9)
    with pytest.raises(ValueError, match="reads 9 inputs but its CPPs give 8"):
        substrate.decode(gene, wider, phenotype.cpps)
