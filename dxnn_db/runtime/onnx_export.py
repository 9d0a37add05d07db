"""A neural core as an ONNX graph of one sense-think step (docs/onnx.md), checked by onnxruntime.

The graph computes exactly docs/network.md's cycle, built from the compiled phenotype (so it reads
what the runtime reads): inputs are the sensor vectors (ascending sensor number) plus the state,
outputs the actuator vectors plus the next state. State is what a cycle leaves for the next: the
outputs of the neurons some recurrent synapse reads (`state_outputs`) and the weights that learn
(`state_weights`, in edge order); a network without either has no state inputs at all. The
modulation M is no state: each cycle computes it afresh from that cycle's values. A plastic
substrate (abcn, iterative) is its decoded substrate whose every link weight is state, changed
after each step by its rule as `kernels.substrate_learning` changes it: abcn with each link's
decoded [A, B, C, N] as constants, iterative with its CPPN as a subgraph run on all links at once.

Arithmetic is the runtime's, in float64 and in its order: the neurons of one layer never read each
other's outputs of this cycle, so a layer is computed as one vector, and its sums are built
column by column (0.0 + w₁x₁ + w₂x₂ + … + bias, padded with 0·0, which adds nothing: a sum that
starts at +0.0 is never −0.0). Nothing here touches a database: dxnn_db/onnx_file.py loads agents.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from ..catalog import ACTIVATIONS, LEARNING, PLASTIC_SUBSTRATES
from ..genotype import Genotype
from .decoded import decoded_genotype
from .net import ABCN, PlasticSubstrateNet
from .phenotype import DEFAULT_WEIGHT_CLAMP, compile_genotype

OPSET = 17  # Split takes its sizes as an input from opset 13; 17 is read by every current runtime
IR_VERSION = 8  # the oldest IR version that carries opset 17: older onnxruntimes load the file
STATE_OUTPUTS, STATE_WEIGHTS = "state_outputs", "state_weights"
NEXT = "next_"  # the output carrying a state input's value for the next step: next_<input name>
RESET_STATE = "dxnn.reset_state"  # metadata key: JSON of every state input's value after a reset

_DOUBLE = TensorProto.DOUBLE
_HEBBIAN, _OJA, _NEUROMODULATION = (
    LEARNING.index(t) for t in ("hebbian", "oja", "neuromodulation")
)


class _Graph:
    """Nodes and constants being collected, with fresh tensor names."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []
        self._count = 0
        self._constants: dict[tuple, str] = {}

    def name(self, hint: str) -> str:
        self._count += 1
        return f"/{hint}_{self._count}"  # "/": never a port's name (see _port_names)

    def const(self, value: Any, dtype=np.float64) -> str:
        array = np.asarray(value, dtype=dtype)
        key = (array.dtype.str, array.shape, array.tobytes())
        if key not in self._constants:
            name = self.name("c")
            self.initializers.append(numpy_helper.from_array(array, name))
            self._constants[key] = name
        return self._constants[key]

    def op(self, op_type: str, *inputs: str, output: str | None = None, **attributes) -> str:
        output = output or self.name(op_type.lower())
        self.nodes.append(helper.make_node(op_type, list(inputs), [output], **attributes))
        return output

    def gather(self, data: str, indices, output: str | None = None, axis: int = 0) -> str:
        return self.op("Gather", data, self.const(indices, np.int64), output=output, axis=axis)

    def concat(self, parts: list[str], output: str | None = None, axis: int = 0) -> str:
        if len(parts) == 1 and output is None:
            return parts[0]
        return self.op("Concat", *parts, output=output, axis=axis)

    def clip(self, x: str, bound: float, output: str | None = None) -> str:
        return self.op("Clip", x, self.const(-bound), self.const(bound), output=output)

    def flat(self, x: str, length: int, output: str | None = None) -> str:
        return self.op("Reshape", x, self.const([length], np.int64), output=output)

    def ordered_sum(self, products: str, width: int, depth: int) -> str:
        """Column sums of a [depth, width] matrix as a vector, added top to bottom from 0.0 (the
        order of docs/network.md)."""
        return self.flat(self.ordered_rows(products, width, depth), width)

    def ordered_rows(self, products: str, width: int, depth: int) -> str:
        """`ordered_sum` as a [1, width] row."""
        total = self.const(np.zeros((1, width)))
        parts = [] if depth == 0 else [products] if depth == 1 else self._split(products, depth)
        for part in parts:
            total = self.op("Add", total, part)
        return total

    def _split(self, x: str, parts: int) -> list[str]:
        outputs = [self.name("split") for _ in range(parts)]
        self.nodes.append(
            helper.make_node("Split", [x, self.const(np.ones(parts), np.int64)], outputs, axis=0)
        )
        return outputs


# _SCALARS: onnxruntime's basic graph optimisation drops x+c, x−c, x·c and x/c when the constant
# c has one element that is 0 or 1 *as a float32* (so a weight of 1 + 1e−12 counts as 1 and one of
# 1e−50 as 0): wrong in float64. So no constant operand of those four operations here has one
# element unless it is far from 0 and 1 (2.0, 0.01 …; 1.0 only as the first operand of Div, Sub
# or Add): weights, biases and learning parameters are rows of at least two, a lone neuron or
# edge being computed twice (`_wide`).


def _wide(items: list) -> list:
    """`items`, twice over when it has a single element (see _SCALARS); callers keep the first."""
    return items * 2 if len(items) == 1 else items


# --- activation functions: docs/network.md's table, with the runtime's operations in its order --


def _activation(g: _Graph, tag: str, x: str) -> str:
    if tag == "tanh":
        return g.op("Tanh", x)
    if tag == "sigmoid":  # 1 / (1 + e^(−x)), x clamped to ±500
        e = g.op("Exp", g.op("Neg", g.clip(x, 500.0)))
        return g.op("Div", g.const(1.0), g.op("Add", g.const(1.0), e))
    if tag == "sin":
        return g.op("Sin", x)
    if tag == "cos":
        return g.op("Cos", x)
    if tag == "gaussian":  # e^(−x·x), x clamped to ±10
        c = g.clip(x, 10.0)
        return g.op("Exp", g.op("Neg", g.op("Mul", c, c)))
    if tag == "linear":
        return x
    if tag == "absolute":
        return g.op("Abs", x)
    if tag == "sqrt":  # sgn(x)·√|x|
        return g.op("Mul", g.op("Sign", x), g.op("Sqrt", g.op("Abs", x)))
    if tag == "log":  # sgn(x)·ln|x|, 0 at 0 (where ln gives −inf)
        signed = g.op("Mul", g.op("Sign", x), g.op("Log", g.op("Abs", x)))
        zero = g.const(0.0)
        return g.op("Where", g.op("Equal", x, zero), zero, signed)
    if tag == "sgn":
        return g.op("Sign", x)
    if tag == "bin":
        return g.op("Cast", g.op("Greater", x, g.const(0.0)), to=_DOUBLE)
    if tag == "trinary":
        up = g.op("Cast", g.op("GreaterOrEqual", x, g.const(0.33)), to=_DOUBLE)
        down = g.op("Cast", g.op("LessOrEqual", x, g.const(-0.33)), to=_DOUBLE)
        return g.op("Sub", up, down)
    if tag == "multiquadric":  # √(x² + 0.01)
        return g.op("Sqrt", g.op("Add", g.op("Mul", x, x), g.const(0.01)))
    if tag == "quadratic":  # sgn(x)·x²
        return g.op("Mul", g.op("Sign", x), g.op("Mul", x, x))
    if tag == "mexican_hat":  # (1 − x²)·e^(−x²/2)
        square = g.op("Mul", x, x)
        e = g.op("Exp", g.op("Div", g.op("Neg", square), g.const(2.0)))
        return g.op("Mul", g.op("Sub", g.const(1.0), square), e)
    raise ValueError(f"no ONNX form for activation function {tag!r}")  # catalog and this disagree


def _activate(g: _Graph, total: str, tags: list[str]) -> str:
    """AF per element (grouped by function, then put back in order), then clamp to [−1, 1]."""
    kinds = sorted(set(tags), key=tags.index)
    if len(kinds) == 1:
        return g.clip(_activation(g, kinds[0], total), 1.0)
    parts, order = [], []
    for tag in kinds:
        members = [i for i, t in enumerate(tags) if t == tag]
        parts.append(_activation(g, tag, g.gather(total, members)))
        order += members
    return g.clip(g.gather(g.concat(parts), np.argsort(order)), 1.0)


# --- the model -------------------------------------------------------------------------------


def _port_names(genes, reserved: set[str]) -> list[str]:
    """Each port's name, made unique (NAME_<number>) where ports share one or it is taken."""
    names = [gene.name for gene in genes]
    unique = []
    for gene, name in zip(genes, names, strict=True):
        if names.count(name) > 1 or name in reserved or not name or name.startswith("/"):
            name = f"{name or 'port'}_{gene.number}"
        unique.append(name)
        reserved.add(name)
    return unique


def build_model(
    genotype: Genotype,
    *,
    weight_clamp: float = DEFAULT_WEIGHT_CLAMP,
    metadata: Mapping[str, Any] | None = None,
) -> onnx.ModelProto:
    """The ONNX model of one step of `genotype`: a neural core, or a substrate core as its
    decoded substrate (runtime/decoded.py), a plastic one with its rule. `metadata`: agent,
    population, fitness, scape, … — written to the model's docstring and metadata properties."""
    plastic_substrate = None  # the decoded PlasticSubstrateNet: its rule and starting weights
    substrate_plasticity = getattr(genotype.substrate, "plasticity", "none")
    if substrate_plasticity in PLASTIC_SUBSTRATES:
        plastic_substrate = compile_genotype(genotype).agent_net
    genotype = decoded_genotype(genotype)
    phenotype = compile_genotype(genotype, weight_clamp)
    net = phenotype.net
    if plastic_substrate is not None:
        _check_same_links(net, plastic_substrate)
    n_in, n = net.n_inputs, net.n_neurons
    current, previous = n_in, n_in + n
    neurons = sorted(genotype.neurons, key=lambda g_: (g_.layer, g_.number))
    sensors = sorted(genotype.sensors, key=lambda s: s.number)
    actuators = sorted(genotype.actuators, key=lambda a: a.number)
    edge_neuron = np.repeat(np.arange(n), np.diff(net.edge_ptr))
    plastic = ~net.edge_mod & (net.lm[edge_neuron] != 0)
    if plastic_substrate is not None:  # every link's weight changes
        plastic = np.ones(net.n_edges, np.bool_)
    plastic_edges = np.flatnonzero(plastic)
    recurrent = sorted({int(s) - previous for s in net.edge_src if s >= previous})
    g = _Graph()

    # The values a cycle reads: [sensors | state_outputs | 0.0, 1.0 | this cycle's outputs].
    reserved = {STATE_OUTPUTS, STATE_WEIGHTS, NEXT + STATE_OUTPUTS, NEXT + STATE_WEIGHTS}
    sensor_names = _port_names(sensors, reserved)
    actuator_names = _port_names(actuators, reserved)
    inputs = [
        helper.make_tensor_value_info(name, _DOUBLE, [s.vector_length])
        for name, s in zip(sensor_names, sensors, strict=True)
    ]
    read = list(sensor_names)
    reset: dict[str, list[float]] = {}
    if recurrent:
        inputs.append(helper.make_tensor_value_info(STATE_OUTPUTS, _DOUBLE, [len(recurrent)]))
        read.append(STATE_OUTPUTS)
        reset[STATE_OUTPUTS] = [0.0] * len(recurrent)
    if len(plastic_edges):
        inputs.append(helper.make_tensor_value_info(STATE_WEIGHTS, _DOUBLE, [len(plastic_edges)]))
        start = net.params if plastic_substrate is None else plastic_substrate.params
        reset[STATE_WEIGHTS] = start[plastic_edges].tolist()
    read.append(g.const([0.0, 1.0]))
    zero = n_in + len(recurrent)
    one = zero + 1
    state_slot = {neuron: n_in + k for k, neuron in enumerate(recurrent)}

    def slot(source: int) -> int:
        """Where buffer index `source` (phenotype.py's layout) sits in the values read."""
        if source < current:
            return int(source)
        if source < previous:
            return one + 1 + int(source - current)
        return state_slot[int(source - previous)]

    # Weights and biases: constants, except the plastic weights, read from the state. A bias is
    # the weight of a last edge reading 1.0 (no bias: weight 0.0), added last as network.md says.
    biased = np.flatnonzero(net.bias >= 0)
    weight_pool = np.concatenate(
        [[0.0], net.params[: net.n_edges][~plastic], net.params[net.bias[biased]]]
    )
    pool_index = np.zeros(net.n_edges, np.int64)
    pool_index[~plastic] = np.arange(1, 1 + np.count_nonzero(~plastic))
    pool_index[plastic] = len(weight_pool) + np.arange(len(plastic_edges))
    bias_index = np.zeros(n, np.int64)
    bias_index[biased] = 1 + np.count_nonzero(~plastic) + np.arange(len(biased))
    pool = g.concat([g.const(weight_pool), STATE_WEIGHTS]) if len(plastic_edges) else None

    def weighted_sums(rows: list[list[int]], values: str, bias: list[int] | None = None) -> str:
        """Σ w·x over each edge list of `rows` in order, then + bias (a last edge reading 1.0):
        a vector. Shorter lists are padded with 0.0·0.0, which adds nothing."""
        width = len(rows)
        rows, bias = _wide(rows), None if bias is None else _wide(bias)
        depth = max((len(r) for r in rows), default=0)
        total_depth = depth + (bias is not None)
        x_index = np.full((total_depth, len(rows)), zero, np.int64)
        w_index = np.zeros((total_depth, len(rows)), np.int64)
        for j, edges in enumerate(rows):
            for k, e in enumerate(edges):
                x_index[k, j] = slot(net.edge_src[e])
                w_index[k, j] = pool_index[e]
        if bias is not None:
            x_index[depth] = one
            w_index[depth] = bias_index[bias]
        product = ""
        if total_depth:
            x = g.gather(values, x_index)
            if pool is not None and (w_index >= len(weight_pool)).any():
                w = g.gather(pool, w_index)
            else:
                w = g.const(weight_pool[w_index])
            product = g.op("Mul", w, x)
        total = g.ordered_sum(product, len(rows), total_depth)
        return total if len(rows) == width else g.gather(total, [0])

    def edges_of(j: int, modulatory: bool) -> list[int]:
        edges = range(net.edge_ptr[j], net.edge_ptr[j + 1])
        return [e for e in edges if bool(net.edge_mod[e]) == modulatory]

    # Neurons, one layer (a vector) at a time: a layer reads only earlier layers' outputs.
    layer_outputs: list[str] = []
    start = 0
    while start < n:
        stop = start
        while stop < n and neurons[stop].layer == neurons[start].layer:
            stop += 1
        rows = list(range(start, stop))
        values = g.concat(read + layer_outputs)
        total = weighted_sums([edges_of(j, False) for j in rows], values, bias=rows)
        layer_outputs.append(_activate(g, total, [neurons[j].activation for j in rows]))
        start = stop
    outputs = g.concat(layer_outputs) if layer_outputs else g.const(np.zeros(0))
    values = g.concat(read + layer_outputs)

    for name, actuator, offset in zip(
        actuator_names,
        actuators,
        np.cumsum([0] + [a.vector_length for a in actuators]),
        strict=False,
    ):
        sources = net.out_src[offset : offset + actuator.vector_length]
        g.gather(values, [slot(s) if s >= 0 else zero for s in sources], output=name)
    graph_outputs = [
        helper.make_tensor_value_info(name, _DOUBLE, [a.vector_length])
        for name, a in zip(actuator_names, actuators, strict=True)
    ]
    if recurrent:
        g.gather(outputs, recurrent, output=NEXT + STATE_OUTPUTS)
        graph_outputs.append(
            helper.make_tensor_value_info(NEXT + STATE_OUTPUTS, _DOUBLE, [len(recurrent)])
        )
    if plastic_substrate is not None:
        _substrate_learning(g, plastic_substrate, edge_neuron, values, outputs, slot)
    elif len(plastic_edges):
        _learning(
            g, net, plastic_edges, edge_neuron, values, outputs, slot, weighted_sums, edges_of
        )
    if len(plastic_edges):
        graph_outputs.append(
            helper.make_tensor_value_info(NEXT + STATE_WEIGHTS, _DOUBLE, [len(plastic_edges)])
        )

    graph = helper.make_graph(
        g.nodes, _identifier(genotype.label), inputs, graph_outputs, initializer=g.initializers
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="dxnn_db",
        producer_version=str((metadata or {}).get("dxnn_db", "")),
    )
    model.ir_version = IR_VERSION
    info = {key: value for key, value in (metadata or {}).items() if value is not None}
    model.doc_string = _docstring(
        genotype.label,
        {key: "unknown" if value is None else value for key, value in (metadata or {}).items()},
        sensor_names,
        actuator_names,
        recurrent,
        neurons,
        len(plastic_edges),
        None if plastic_substrate is None else substrate_plasticity,
    )
    properties = {
        **{key: str(value) for key, value in info.items()},
        "weight_clamp": repr(float(weight_clamp)),
        RESET_STATE: json.dumps(reset),
        "dxnn.state_outputs_neurons": json.dumps([neurons[i].number for i in recurrent]),
    }
    if plastic_substrate is None:
        properties["dxnn.state_weights_synapses"] = json.dumps(
            _weight_owners(phenotype, plastic_edges)
        )
    else:
        properties["dxnn.substrate_plasticity"] = substrate_plasticity
        properties["weight_saturation"] = repr(float(plastic_substrate.weight_clamp))
    helper.set_model_props(model, properties)
    onnx.checker.check_model(model)
    return model


def _learning(g, net, plastic_edges, edge_neuron, values, outputs, slot, weighted_sums, edges_of):
    """next_state_weights: each learning rule on its edges, clamped to ±WeightClamp."""
    owner = edge_neuron[plastic_edges]
    modulated = sorted({int(j) for j in owner if net.lm[j] == _NEUROMODULATION})
    if modulated:  # M = tanh(Σ modulatory w·x), of the neurons that use it
        modulation = g.op("Tanh", weighted_sums([edges_of(j, True) for j in modulated], values))
    parts, order = [], []
    for code in (_HEBBIAN, _OJA, _NEUROMODULATION):
        members = _wide([k for k, j in enumerate(owner) if net.lm[j] == code])
        if not members:
            continue
        edges = plastic_edges[members]
        neuron = owner[members]
        # rows [1, edges] of at least two (see _SCALARS)
        w = g.gather(STATE_WEIGHTS, [members])
        x = g.gather(values, [[slot(net.edge_src[e]) for e in edges]])
        o = g.gather(outputs, [neuron])

        def parameter(k: int, neuron=neuron) -> str:
            return g.const([net.params[net.lp[neuron] + k]])

        if code == _HEBBIAN:  # w + η·x·o
            change = g.op("Mul", g.op("Mul", parameter(0), x), o)
        elif code == _OJA:  # w + η·o·(x − o·w)
            change = g.op("Mul", g.op("Mul", parameter(0), o), g.op("Sub", x, g.op("Mul", o, w)))
        else:  # w + M·η·(A·x·o + B·x + C·o + D)
            m = g.gather(modulation, [[modulated.index(int(j)) for j in neuron]])
            inner = g.op(
                "Add",
                g.op(
                    "Add",
                    g.op(
                        "Add",
                        g.op("Mul", g.op("Mul", parameter(1), x), o),
                        g.op("Mul", parameter(2), x),
                    ),
                    g.op("Mul", parameter(3), o),
                ),
                parameter(4),
            )
            change = g.op("Mul", g.op("Mul", m, parameter(0)), inner)
        parts.append(g.op("Add", w, change))
        order += members
    learned = g.concat(parts, axis=1)
    positions = [order.index(k) for k in range(len(plastic_edges))]  # back to edge order
    if positions != list(range(len(order))):
        learned = g.gather(learned, positions, axis=1)
    g.flat(g.clip(learned, net.weight_clamp), len(positions), output=NEXT + STATE_WEIGHTS)


def _check_same_links(net, substrate: PlasticSubstrateNet) -> None:
    """The decoded genotype's compiled links are the substrate's, in its order: the rule's
    per-link arrays then index both alike."""
    for field in ("n_inputs", "n_neurons", "edge_ptr", "edge_src", "out_src"):
        if not np.array_equal(getattr(net, field), getattr(substrate, field)):
            raise RuntimeError(f"the decoded genotype's {field} is not the substrate's")
    if not np.array_equal(net.params[: net.n_edges], substrate.params):
        raise RuntimeError("the decoded genotype's weights are not the substrate's")


def _substrate_learning(g, substrate, edge_neuron, values, outputs, slot) -> None:
    """next_state_weights of a plastic substrate (docs/substrate.md §6), every link at once as
    `kernels.substrate_learning` computes each: I the value it read this step, O its neurode's
    output, W its weight; W becomes clamp(W + change, ±weight_saturation)."""
    rule = substrate.rule
    n_links = substrate.n_edges
    links = np.array(_wide(list(range(n_links))))  # rows [1, links] of at least two (_SCALARS)
    w = g.gather(STATE_WEIGHTS, [links])
    i = o = ""
    if rule.mode == ABCN or rule.iow >= 0:  # what each link read, its neurode's output
        i = g.gather(values, [[slot(substrate.edge_src[e]) for e in links]])
        o = g.gather(outputs, [edge_neuron[links]])
    saturation = substrate.weight_clamp
    if rule.mode == ABCN:  # N·(((A·I)·O + B·I) + C·O), each link its own [A, B, C, N]
        a, b, c, n = (g.const([rule.abcn[links, k]]) for k in range(4))
        inner = g.op(
            "Add",
            g.op("Add", g.op("Mul", g.op("Mul", a, i), o), g.op("Mul", b, i)),
            g.op("Mul", c, o),
        )
        change = g.op("Mul", n, inner)
    else:
        change = _iterative_change(g, rule, links, i, o, w, saturation)
    learned = g.op("Add", w, change)
    if len(links) != n_links:
        learned = g.gather(learned, list(range(n_links)), axis=1)
    g.flat(g.clip(learned, saturation), n_links, output=NEXT + STATE_WEIGHTS)


def _iterative_change(g, rule, links, i, o, w, saturation) -> str:
    """Each link's CEP value of its CPPN, one step from reset on its fixed CPP features with
    [I, O, W] written in (`kernels.cppn_value`, the CPPN compacted as the decode queries it):
    a [1, links] row per CPPN input and neuron, each neuron's sum from 0.0 over its terms in
    order, then its bias (0.0 where none), the activation, the clamp to [−1, 1]; then the
    set_weight mapping (`kernels.weight_of`) with saturation the substrate's."""
    width = len(links)

    def row(value) -> str:  # a constant [1, links] row (never one element: _SCALARS)
        return g.const(np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), (1, width))))

    n_features, n_cppn = rule.features.shape[0], len(rule.cppn_act)
    rows: list[str | None] = [None] * n_features  # a CPP feature's row is made when read
    if rule.iow >= 0:
        rows[rule.iow : rule.iow + 3] = [i, o, w]
    zeros = row(0.0)

    def value(r: int) -> str:
        """Row r of the CPPN's values: an input, a neuron computed so far, or the 0 row."""
        if r >= len(rows):
            return zeros  # a value still 0 from reset (or the CEP's missing input)
        if rows[r] is None:  # a CPP feature (a neuron's row is made before it is read)
            rows[r] = row(rule.features[r, links])
        return rows[r]

    needed = {rule.cep}  # the neurons the CEP's value depends on (the rest are not computed)
    for j in reversed(range(n_cppn)):
        if n_features + j in needed:
            needed.update(int(r) for r in rule.cppn_rows[rule.cppn_ptr[j] : rule.cppn_ptr[j + 1]])
    for j in range(n_cppn):
        if n_features + j not in needed:
            rows.append(None)
            continue
        terms = range(rule.cppn_ptr[j], rule.cppn_ptr[j + 1])
        read = [value(r) for r in rule.cppn_rows[terms]]
        weights = [*rule.cppn_weights[terms], rule.cppn_bias[j]]  # the bias: a term reading 1.0
        read.append(row(1.0))
        if len(weights) == 1:  # a weight column of two (_SCALARS): + 0.0·0.0 adds nothing
            weights.append(0.0)
            read.append(zeros)
        products = g.op("Mul", g.const(np.reshape(weights, (-1, 1))), g.concat(read))
        total = g.ordered_rows(products, width, len(weights))
        tag = ACTIVATIONS[int(rule.cppn_act[j])]
        rows.append(g.clip(_activation(g, tag, total), 1.0))
    cep = value(rule.cep)
    # sign(o)·min((|o| − t)/(1 − t)·scale, S) where |o| > t, else 0
    magnitude = g.op("Abs", cep)
    threshold = row(rule.threshold)
    mapped = g.op(
        "Min",
        g.op(
            "Mul",
            g.op("Div", g.op("Sub", magnitude, threshold), row(1.0 - rule.threshold)),
            row(rule.scale),
        ),
        row(saturation),
    )
    signed = g.op("Where", g.op("Greater", cep, zeros), mapped, g.op("Neg", mapped))
    return g.op("Where", g.op("Greater", magnitude, threshold), signed, zeros)


def _weight_owners(phenotype, plastic_edges) -> list[list[int]]:
    """[synapse number, weight index] of each state weight, for readers of the metadata."""
    return [[int(phenotype.param_synapse[e]), int(phenotype.param_slot[e])] for e in plastic_edges]


def _identifier(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label) or "network"


def _docstring(
    label, info, sensor_names, actuator_names, recurrent, neurons, learning, plasticity=None
) -> str:
    source = ", ".join(f"{key} {value}" for key, value in info.items())
    state = []
    if recurrent:
        state.append(
            f"{STATE_OUTPUTS} (last cycle's outputs of neurons "
            f"{', '.join(str(neurons[i].number) for i in recurrent)})"
        )
    if plasticity is not None:
        state.append(
            f"{STATE_WEIGHTS} (every link's weight in the substrate's link order, changed by "
            f"its {plasticity} rule)"
        )
    elif learning:
        state.append(f"{STATE_WEIGHTS} (the weights that learn)")
    return (
        f"DXNN network {label} ({source}): one sense-think step of docs/network.md. "
        f"Inputs: {', '.join(sensor_names)}"
        + (f"; state {', '.join(state)}" if state else "; no state (feed-forward)")
        + f". Outputs: {', '.join(actuator_names)}"
        + (
            f", and {NEXT}<state> to feed back next step. After a reset the state is metadata "
            f"{RESET_STATE!r}"
            if state
            else ""
        )
        + "."
    )
