"""The topological mutation operators of spec §5, each an SQL edit of one core.

An operator takes the core's `MutationContext` (mutators/context.py) and its genome, makes its
random choices over the genome's deterministic order and changes the core through the context's
edit methods. An operator raises `NothingToDo` when it cannot apply (no candidate, the link
exists); its recorded edits are then dropped — the savepoint of the spec — and another is drawn.
Every element an operator creates or touches gets the core's new generation.

A substrate core (kind "substrate") is mutated as its CPPN: its sensors are its CPPs, its one
actuator the CEP, so the same operators grow it, with one rule more: new neuron-to-neuron links
go from a lower layer to a strictly higher one (`feedforward_only`). add_cpp and add_cep add a
CPP / CEP to a substrate core only (spec substrate.md §6); `CORE_TYPES_OF` says which operator
applies to which core type.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from .. import catalog
from ..catalog import modulated
from ..errors import GenotypeError
from ..genotype import Genotype, SubstrateGene, SynapseGene
from .context import ACTUATOR_LAYER, Applied, MutationContext, NothingToDo
from .genes import choose, new_learning_parameters, new_weights

# --- what a genome offers ---------------------------------------------------------------------


def neuron_numbers(genome: Genotype) -> list[int]:
    return sorted(n.number for n in genome.neurons)


def used_sensors(genome: Genotype) -> list[int]:
    """Sensors some link reads (single, block, or listed in an `all` link), in number order."""
    used = {s.from_sensor for s in genome.synapses if s.from_sensor is not None}
    for synapse in genome.synapses:
        used.update(synapse.sensor_list or ())
    return sorted(used)


def open_actuators(genome: Genotype) -> list[int]:
    """Connected actuators with fewer inputs than their vector length (an output can still join).
    An actuator with no input at all is unused: only add_actuator_tag connects it (spec §2)."""
    return sorted(a.number for a in genome.actuators if 0 < len(a.inputs) < a.vector_length)


def _describe(end: tuple[str, int]) -> str:
    return f"{end[0]} {end[1]}"


def _sources(genome: Genotype) -> list[tuple[str, int]]:
    return [("neuron", n) for n in neuron_numbers(genome)] + [
        ("sensor", s) for s in used_sensors(genome)
    ]


def feedforward_only(genome: Genotype, config) -> bool:
    """A substrate core's CPPN takes feedforward links only, as in Sher's substrate benchmarks:
    the decode queries the CPPN from reset once per (pre, post) pair, so a recurrent link would
    read 0 there (docs/substrate.md). A neural core does too under `connection_architecture =
    "feedforward"` (Sher's book constraint): for a task of one step from reset per input (the
    retina) a recurrent link only ever reads 0."""
    return genome.kind == "substrate" or config.connection_architecture == "feedforward"


def _above(genome: Genotype, layer: float) -> list[tuple[str, int]]:
    return [("neuron", n.number) for n in _by_number(genome) if n.layer > layer]


def _by_number(genome: Genotype):
    return sorted(genome.neurons, key=lambda n: n.number)


def _link_key(synapse: SynapseGene) -> tuple:
    return (
        synapse.to_neuron,
        synapse.link_type,
        synapse.from_neuron,
        synapse.from_sensor,
        synapse.sensor_list,
        synapse.sensor_index,
    )


def _link_exists(genome: Genotype, to_neuron: int, fields: dict[str, Any]) -> bool:
    wanted = SynapseGene(
        number=-1,
        to_neuron=to_neuron,
        link_type=fields["link_type"],
        weights=(),
        from_neuron=fields.get("from_neuron"),
        from_sensor=fields.get("from_sensor"),
        sensor_list=tuple(fields["sensor_list"]) if "sensor_list" in fields else None,
        sensor_index=fields.get("sensor_index"),
    )
    return any(_link_key(s) == _link_key(wanted) for s in genome.synapses)


def _link_from(
    ctx: MutationContext,
    genome: Genotype,
    source: tuple[str, int],
    to_neuron: int,
    target_learning: str,
    check_duplicate: bool,
    **extra: Any,
) -> tuple[int, dict]:
    kind, number = source
    if kind == "neuron":
        fields: dict[str, Any] = dict(link_type="neuron", from_neuron=number)
    else:
        fields = ctx.sensor_link(genome, number, used_sensors(genome))
    if check_duplicate and _link_exists(genome, to_neuron, fields):
        raise NothingToDo(f"{_describe(source)} already links to neuron {to_neuron}")
    synapse = ctx.new_synapse(to_neuron, target_learning, **fields, **extra)
    return synapse, fields


# --- the operators ------------------------------------------------------------------------------


def add_neuron(ctx: MutationContext, genome: Genotype) -> Applied:
    """A new neuron in a random existing layer, fed by a random neuron or used sensor and feeding
    a random neuron or open actuator."""
    layer = choose(ctx.rng, sorted({n.layer for n in genome.neurons}))
    actuators = [("actuator", a) for a in open_actuators(genome)]
    if feedforward_only(
        genome, ctx.config
    ):  # fed from below the new neuron's layer, feeding above it
        sources = [("neuron", n.number) for n in _by_number(genome) if n.layer < layer] + [
            ("sensor", s) for s in used_sensors(genome)
        ]
        targets = _above(genome, layer) + actuators
        if not sources or not targets:
            raise NothingToDo(f"no feedforward source and target around layer {layer}")
        source, target = choose(ctx.rng, sources), choose(ctx.rng, targets)
    else:
        source = choose(ctx.rng, _sources(genome))
        target = choose(ctx.rng, [("neuron", n) for n in neuron_numbers(genome)] + actuators)
    number, learning = ctx.new_neuron(layer)
    _, fields = _link_from(ctx, genome, source, number, learning, check_duplicate=False)
    if target[0] == "neuron":
        ctx.new_synapse(target[1], genome.neuron(target[1]).learning, "neuron", from_neuron=number)
    else:
        ctx.new_actuator_input(target[1], number)
    ctx.touch(
        number,
        source[1] if source[0] == "neuron" else None,
        target[1] if target[0] == "neuron" else None,
    )
    return Applied(
        f"neuron {number}",
        {
            "layer": layer,
            "from": _describe(source),
            "link": fields["link_type"],
            "to": _describe(target),
        },
    )


def add_link(ctx: MutationContext, genome: Genotype) -> Applied:
    """A new link from a neuron or used sensor to a neuron (any direction: recurrent allowed;
    feedforward only in a substrate's CPPN), or from a neuron to an open actuator. An existing
    link is not duplicated."""
    source = choose(ctx.rng, _sources(genome))
    if source[0] == "neuron" and feedforward_only(genome, ctx.config):
        targets = _above(genome, genome.neuron(source[1]).layer)
    else:
        targets = [("neuron", n) for n in neuron_numbers(genome)]
    if source[0] == "neuron":
        targets += [("actuator", a) for a in open_actuators(genome)]
    if not targets:
        raise NothingToDo(f"{_describe(source)} has no neuron above it to feed")
    target = choose(ctx.rng, targets)
    if target[0] == "actuator":
        actuator = next(a for a in genome.actuators if a.number == target[1])
        if source[1] in actuator.inputs:
            raise NothingToDo(f"neuron {source[1]} already feeds actuator {target[1]}")
        position = ctx.new_actuator_input(target[1], source[1])
        ctx.touch(source[1])
        return Applied(f"actuator {target[1]}", {"from": _describe(source), "position": position})
    synapse, fields = _link_from(
        ctx, genome, source, target[1], genome.neuron(target[1]).learning, check_duplicate=True
    )
    ctx.touch(target[1], source[1] if source[0] == "neuron" else None)
    return Applied(
        f"synapse {synapse}",
        {"from": _describe(source), "link": fields["link_type"], "to": _describe(target)},
    )


def splice(ctx: MutationContext, genome: Genotype) -> Applied:
    """Replace a feed-forward link A -> B (A a neuron, B a neuron in a higher layer or an
    actuator) by A -> N -> B, N in the first existing layer strictly between, else at the midpoint.

    A is always a neuron, as in DXNN2's outsplice: a sensor -> layer-0 link has no room below the
    seed layer, since neuron layers lie in [0, 1). Neutral weights (default): N -> B inherits the
    old weight and A -> N gets 1, so the splice starts close to neutral.
    """
    links: list[tuple[str, Any]] = [
        ("synapse", s)
        for s in genome.synapses
        if s.link_type == "neuron"
        and genome.neuron(s.to_neuron).layer > genome.neuron(s.from_neuron).layer
    ]
    links += [
        ("actuator", (a.number, p, n)) for a in genome.actuators for p, n in enumerate(a.inputs)
    ]
    if not links:
        raise NothingToDo("no feed-forward link from a neuron")
    kind, link = choose(ctx.rng, links)
    a = link.from_neuron if kind == "synapse" else link[2]
    lower = genome.neuron(a).layer
    upper = genome.neuron(link.to_neuron).layer if kind == "synapse" else ACTUATOR_LAYER
    between = sorted({n.layer for n in genome.neurons if lower < n.layer < upper})
    layer = between[0] if between else (lower + upper) / 2
    if not lower < layer < upper:
        raise NothingToDo(f"no float lies between layers {lower} and {upper}")
    number, learning = ctx.new_neuron(layer)
    neutral = ctx.config.splice_weights == "neutral"
    ctx.new_synapse(number, learning, "neuron", weights=(1.0,) if neutral else None, from_neuron=a)
    if kind == "synapse":
        ctx.delete_synapse(link.number)
        target_learning = genome.neuron(link.to_neuron).learning
        ctx.new_synapse(
            link.to_neuron,
            target_learning,
            "neuron",
            weights=link.weights if neutral else None,
            modulatory=link.modulatory if neutral else None,
            from_neuron=number,
        )
        ctx.touch(a, number, link.to_neuron)
        return Applied(
            f"neuron {number}",
            {
                "layer": layer,
                "from": f"neuron {a}",
                "to": f"neuron {link.to_neuron}",
                "removed": f"synapse {link.number}",
            },
        )
    actuator, position, _ = link
    ctx.replace_actuator_input(actuator, position, number)
    ctx.touch(a, number)
    return Applied(
        f"neuron {number}", {"layer": layer, "from": f"neuron {a}", "to": f"actuator {actuator}"}
    )


def _choose_neuron(ctx: MutationContext, genome: Genotype, eligible=lambda n: True):
    candidates = [n for n in sorted(genome.neurons, key=lambda n: n.number) if eligible(n)]
    if not candidates:
        raise NothingToDo("no eligible neuron")
    return choose(ctx.rng, candidates)


def change_activation(ctx: MutationContext, genome: Genotype) -> Applied:
    neuron = _choose_neuron(ctx, genome)
    options = [af for af in ctx.config.activations if af != neuron.activation]
    if not options:
        raise NothingToDo("the activation list offers no other function")
    new = choose(ctx.rng, options)
    ctx.update_neuron(neuron.number, activation=new, generation=ctx.generation)
    return Applied(f"neuron {neuron.number}", {"from": neuron.activation, "to": new})


def change_learning(ctx: MutationContext, genome: Genotype) -> Applied:
    """A different learning method, with fresh learning parameters. Leaving neuromodulation turns
    the neuron's modulatory synapses into ordinary ones (they would otherwise feed nothing)."""
    neuron = _choose_neuron(ctx, genome)
    options = [lm for lm in ctx.config.learning if lm != neuron.learning]
    if not options:
        raise NothingToDo("the learning list offers no other method")
    new = choose(ctx.rng, options)
    ctx.update_neuron(
        neuron.number,
        learning=new,
        parameters=new_learning_parameters(ctx.rng, new),
        generation=ctx.generation,
    )
    if not modulated(new):
        ctx.clear_modulatory(neuron.number)
    return Applied(f"neuron {neuron.number}", {"from": neuron.learning, "to": new})


def add_bias(ctx: MutationContext, genome: Genotype) -> Applied:
    neuron = _choose_neuron(ctx, genome, lambda n: n.bias is None)
    bias = new_weights(ctx.rng, 1, ctx.config)[0]
    ctx.update_neuron(neuron.number, bias=bias, generation=ctx.generation)
    return Applied(f"neuron {neuron.number}", {"bias": bias})


def mutate_weights(ctx: MutationContext, genome: Genotype) -> Applied:
    """Sher's book operator (mutation_operators = "book"): a random neuron's weights and bias,
    each moved with probability 1/sqrt(their count) by a value uniform in [-L, L], L =
    weight_limit (his ±π), then clamped to ±weight_clamp (his 2π). Applied even when no value
    was drawn, as his is. The neuron keeps its generation, as in his genome_mutator."""
    neuron = _choose_neuron(ctx, genome)
    synapses = sorted(
        (s for s in genome.synapses if s.to_neuron == neuron.number), key=lambda s: s.number
    )
    count = sum(len(s.weights) for s in synapses) + (neuron.bias is not None)
    if not count:
        raise NothingToDo(f"neuron {neuron.number} has no weight")
    chosen = ctx.rng.random(count) < 1 / math.sqrt(count)
    spread, clamp = ctx.config.weight_limit, ctx.config.weight_clamp
    moves = ctx.rng.uniform(-spread, spread, count)
    values = [w for s in synapses for w in s.weights] + (
        [neuron.bias] if neuron.bias is not None else []
    )
    new = [
        min(max(v + d, -clamp), clamp) if c else v
        for v, d, c in zip(values, moves.tolist(), chosen.tolist(), strict=True)
    ]
    at = 0
    for synapse in synapses:
        weights = tuple(new[at : at + len(synapse.weights)])
        at += len(synapse.weights)
        if weights != synapse.weights:
            ctx.update_weights(synapse.number, weights)
    if neuron.bias is not None and new[-1] != neuron.bias:
        ctx.update_neuron(neuron.number, bias=new[-1])
    return Applied(f"neuron {neuron.number}", {"moved": int(chosen.sum())})


def remove_bias(ctx: MutationContext, genome: Genotype) -> Applied:
    """Sher's book operator (mutation_operators = "book"): a random biased neuron loses its
    bias."""
    neuron = _choose_neuron(ctx, genome, lambda n: n.bias is not None)
    ctx.update_neuron(neuron.number, bias=None, generation=ctx.generation)
    return Applied(f"neuron {neuron.number}", {"bias": neuron.bias})


def add_sensor_tag(ctx: MutationContext, genome: Genotype) -> Applied:
    """Connect a sensor of the core's list that no link reads yet to a random neuron."""
    used = used_sensors(genome)
    unused = [s.number for s in genome.sensors if s.number not in used]
    if not unused:
        raise NothingToDo("every sensor is in use")
    sensor = choose(ctx.rng, unused)
    neuron = _choose_neuron(ctx, genome)
    fields = ctx.sensor_link(genome, sensor, used)
    synapse = ctx.new_synapse(neuron.number, neuron.learning, **fields)
    ctx.touch(neuron.number)
    return Applied(
        f"synapse {synapse}",
        {"sensor": sensor, "link": fields["link_type"], "to": f"neuron {neuron.number}"},
    )


def add_actuator_tag(ctx: MutationContext, genome: Genotype) -> Applied:
    """Connect an actuator with no inputs to a random neuron: the network gains an output (its
    other elements read 0 until add_link or add_neuron feed them)."""
    unused = [a.number for a in genome.actuators if not a.inputs]
    if not unused:
        raise NothingToDo("every actuator is in use")
    actuator = choose(ctx.rng, unused)
    neuron = _choose_neuron(ctx, genome)
    ctx.new_actuator_input(actuator, neuron.number)
    ctx.touch(neuron.number)
    return Applied(f"actuator {actuator}", {"from": f"neuron {neuron.number}"})


def _substrate(genome: Genotype) -> SubstrateGene:
    if genome.kind != "substrate":
        raise NothingToDo(f"a {genome.kind} core has no CPPs or CEPs")
    if genome.substrate is None:  # a caller's bug: the genome was loaded without its substrate
        raise GenotypeError(f"agent {genome.label}: a substrate core without its substrate")
    return genome.substrate


def available_cpps(genome: Genotype) -> list[str]:
    """DXNN2's get_SubstrateCPPs(Dimensions, Plasticity) minus the CPPs the core has: those that
    exist for the substrate's dimensions (catalog order), a link's [I, O, W] only for a plastic
    substrate."""
    substrate = _substrate(genome)
    dimensions = substrate.dimensions
    plastic = substrate.plasticity in catalog.PLASTIC_SUBSTRATES
    used = {s.name for s in genome.sensors}
    return [
        cpp
        for cpp in catalog.CPPS
        if cpp not in used
        and catalog.cpp_vector_length(cpp, dimensions) is not None
        and (plastic or cpp not in catalog.PLASTIC_CPPS)
    ]


def available_ceps(genome: Genotype) -> list[str]:
    """The CEPs of the substrate's plasticity a core may gain: none once it has its one CEP
    (a substrate core has exactly one, so add_cep never applies to a valid core)."""
    plasticity = _substrate(genome).plasticity
    return [] if genome.actuators else list(catalog.CEPS_OF_PLASTICITY[plasticity])


def add_cpp(ctx: MutationContext, genome: Genotype) -> Applied:
    """A substrate core's new CPP (one it does not use yet), read whole ("block") by a random
    CPPN neuron, as DXNN2's add_cpp: the CPPN sees one more function of each (pre, post) pair."""
    dimensions = _substrate(genome).dimensions
    options = available_cpps(genome)
    if not options:
        raise NothingToDo("already using all CPPs")
    name = choose(ctx.rng, options)
    neuron = _choose_neuron(ctx, genome)
    length = catalog.cpp_vector_length(name, dimensions)
    sensor = ctx.new_sensor(name, length)
    synapse = ctx.new_synapse(
        neuron.number,
        neuron.learning,
        "block",
        from_sensor=sensor,
        length=length,
    )
    ctx.touch(neuron.number)
    return Applied(
        f"sensor {sensor}",
        {"cpp": name, "to": f"neuron {neuron.number}", "synapse": synapse},
    )


def add_cep(ctx: MutationContext, genome: Genotype) -> Applied:
    """A substrate core's CEP, fed by a random CPPN neuron, as DXNN2's add_cep: only for a core
    without one (available_ceps). A valid core has exactly one CEP (one of its plasticity's,
    catalog.CEPS_OF_PLASTICITY), so for every valid core it refuses, as DXNN2's does."""
    options = available_ceps(genome)
    if not options:
        raise NothingToDo("already has its one CEP")
    name = choose(ctx.rng, options)
    neuron = _choose_neuron(ctx, genome)
    actuator = ctx.new_actuator(name, catalog.CEPS[name])
    ctx.new_actuator_input(actuator, neuron.number)
    ctx.touch(neuron.number)
    return Applied(f"actuator {actuator}", {"cep": name, "from": f"neuron {neuron.number}"})


Operator = Callable[[MutationContext, Genotype], Applied]
OPERATORS: dict[str, Operator] = {
    "add_neuron": add_neuron,
    "add_link": add_link,
    "splice": splice,
    "change_activation": change_activation,
    "change_learning": change_learning,
    "add_bias": add_bias,
}
TAG_OPERATORS: dict[str, Operator] = {
    "add_sensor_tag": add_sensor_tag,
    "add_actuator_tag": add_actuator_tag,
}
# The two operators of Sher's book that the paper's list lacks (mutation_operators = "book").
BOOK_OPERATORS: dict[str, Operator] = {
    "mutate_weights": mutate_weights,
    "remove_bias": remove_bias,
}
SUBSTRATE_OPERATORS: dict[str, Operator] = {
    "add_cpp": add_cpp,
    "add_cep": add_cep,
}
# Which core types each operator applies to (docs/algorithm.md): a substrate core is mutated as its
# CPPN, so every operator of a neural core applies to it too; add_cpp and add_cep only to it.
CORE_TYPES_OF: dict[str, tuple[str, ...]] = {
    **{name: catalog.CORE_TYPES for name in (*OPERATORS, *TAG_OPERATORS, *BOOK_OPERATORS)},
    **{name: ("substrate",) for name in SUBSTRATE_OPERATORS},
}
