"""`dxnn init`, `show`, `export`, `import`: make seed populations and read or move genotypes."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .common import config_option, db_hint, db_option, name_option, opened, seed_option, set_option


def _warn_if_broken(session, agent_id: int, label: str, done: str) -> None:
    """One line on stderr when `dxnn db check` would flag this agent: it is still shown or
    exported as stored, but the user must not take it for a sound genotype."""
    from ..analysis.check import check

    violations = check(session, agent_id=agent_id)
    if violations:
        more = f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""
        click.echo(
            f"warning: {label} breaks an invariant of `dxnn db check`: {violations[0]}{more}; "
            f"{done} as stored",
            err=True,
        )


@click.command()
@click.argument("scape")
@name_option
@seed_option
@config_option
@set_option
@db_option
def init(scape, name, seed, config_file, sets, db_url) -> None:
    """Create a population of seed agents for SCAPE (e.g. xor, dpb-v) without running it."""
    from ..config import refuse_generation_limit, resolve
    from ..evolution.initialize import new_population
    from .runs import generations_origin

    config = resolve(scape, config_file, sets)
    refuse_generation_limit(
        scape, config.max_generations, generations_origin(None, sets, config_file)
    )
    store = opened(db_url)
    name, seed = new_population(store, scape, config, name=name, seed=seed)
    click.echo(
        f"created population {name}: {config.population_size} seed agents of {scape}, "
        f"seed {seed}\ninspect one with: dxnn show {name}/0 --tuples{db_hint(db_url)}"
    )


@click.command()
@click.argument("agent")
@click.option("--tuples", is_flag=True, help="Print the paper's tuples (DXNN, Core, Neurons).")
@click.option(
    "--png",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Draw the network by layer to this PNG (a substrate core: its CPPN, and its decoded "
    "weights and sample output beside it, FILE-weights.png and FILE-activation.png).",
)
@click.option(
    "--svg",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Draw the network by layer to this SVG.",
)
@click.option("--dot", is_flag=True, help="Print the network as graphviz DOT text.")
@db_option
def show(agent, tuples, png, svg, dot, db_url) -> None:
    """Show AGENT (POPULATION/SERIAL, or POPULATION for its champion); --png/--svg draw its
    network (no graphviz needed), --dot prints it as DOT."""
    from ..analysis.queries import find_agent, history, lineage
    from ..analysis.tuples import render
    from ..errors import UserError
    from ..models.convert import core_of, load_genotype

    if tuples and dot:
        raise UserError("--tuples and --dot both print the agent: choose one")
    drawings = [(path, kind) for path, kind in ((png, "png"), (svg, "svg")) if path is not None]
    for path, _ in drawings:
        from ..portable import check_writable

        check_writable(path)
    if drawings:
        from ..analysis.plots import require_plotting

        require_plotting("dxnn show --png/--svg")  # before any work
    store = opened(db_url)
    with store.read() as session:
        population, row = find_agent(session, agent)
        label = f"{population.name}/{row.serial}"
        genotype = load_genotype(session, row.id, label)
        _warn_if_broken(session, row.id, label, "shown")
        if drawings or dot:
            from ..analysis.drawing import draw_network, to_dot

            for path, kind in drawings:
                if genotype.kind == "substrate":  # its CPPN, and its decoded weights beside it
                    from ..analysis.substrate_drawing import draw_substrate, episode_inputs

                    inputs = episode_inputs(genotype, population.scape, population.config)
                    written = draw_substrate(genotype, path, format=kind, inputs=inputs)
                    click.echo(f"drew {label} to {', '.join(map(str, written))}", err=dot)
                    continue
                draw_network(genotype, path, format=kind)
                click.echo(f"drew {label} to {path}", err=dot)
            if dot:
                click.echo(to_dot(genotype), nl=False)
            if not tuples:
                return
        if tuples:
            core = core_of(session, row.id)
            click.echo(render(genotype, core.id, history(session, row.id)))
            return
        parents = lineage(session, row.id)
        parent = parents[-2] if len(parents) > 1 else None
        lines = [
            f"agent {label}: {row.status}, born in generation {row.born_generation}"
            + (f", died in {row.died_generation}" if row.died_generation is not None else "")
            + (f", parent {population.name}/{parent.serial}" if parent else ""),
            f"fitness {row.fitness if row.fitness is not None else '-'}, "
            f"{row.evaluations} evaluations, {len(parents) - 1} ancestors",
            _core_line(genotype),
        ]

        # Rows edited behind dxnn_db's back may hold a NULL layer: shown as stored.
        def layer(neuron) -> float:
            return neuron.layer if isinstance(neuron.layer, float) else math.inf

        for neuron in sorted(genotype.neurons, key=lambda n: (layer(n), n.number)):
            inputs = ", ".join(
                f"{'neuron ' + str(s.from_neuron) if s.link_type == 'neuron' else 'sensor'}"
                f"({s.link_type}, {len(s.weights)})"
                for s in genotype.inputs_of(neuron.number)
            )
            bias = "-" if neuron.bias is None else f"{neuron.bias:.4g}"
            lines.append(
                f"  neuron {neuron.number} layer {layer(neuron):g} {neuron.activation}/"
                f"{neuron.learning} bias {bias} generation {neuron.generation} <- {inputs}"
            )
        click.echo("\n".join(lines))


@click.command(name="export")
@click.argument("agent")
@click.option(
    "-o", "--output", type=click.Path(path_type=Path), required=True, help="File to write."
)
@click.option(
    "--format",
    "file_format",
    type=click.Choice(["json", "onnx"]),
    default="json",
    show_default=True,
    help="json: the portable genotype file; onnx: one sense-think step as an ONNX graph "
    "(docs/onnx.md; needs the onnx extra).",
)
@db_option
def export_command(agent, output, file_format, db_url) -> None:
    """Write AGENT's genotype to a portable JSON file (docs/genotype-format.md), or its network
    to an ONNX file (--format onnx, docs/onnx.md)."""
    from ..analysis.queries import find_agent
    from ..evolution.transfer import export_agent
    from ..portable import check_writable, write_file

    if file_format == "onnx":
        from ..onnx_file import require_onnx

        require_onnx("dxnn export --format onnx")
    check_writable(output)  # before any work
    store = opened(db_url)
    with store.read() as session:
        population, row = find_agent(session, agent)
        document = export_agent(session, population, row)
        _warn_if_broken(session, row.id, f"{population.name}/{row.serial}", "exported")
    if file_format == "onnx":
        from ..onnx_file import model_of, write_model

        write_model(model_of(document, f"{population.name}/{row.serial}"), output)
    else:
        write_file(document, output)
    click.echo(f"wrote {population.name}/{row.serial} to {output}")


@click.command(name="import")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--population", help="Population to add it to (default 'imported', made if missing).")
@db_option
def import_command(file, population, db_url) -> None:
    """Add the genotype in FILE to a population as a new living agent."""
    from ..evolution.transfer import import_agent
    from ..portable import read_file

    document = read_file(file)
    store = opened(db_url)
    with store.transaction() as session:
        target, agent = import_agent(session, document, str(file), population)
        label = f"{target.name}/{agent.serial}"
    click.echo(f"imported {file} as {label}")


def _core_line(genotype) -> str:
    """The core in one line: its elements, and for a substrate core what its CPPN paints."""
    counts = f"{len(genotype.neurons)} neurons, {len(genotype.synapses)} synapses"
    substrate = genotype.substrate
    if substrate is None:
        return (
            f"core generation {genotype.generation}: {len(genotype.sensors)} sensors, "
            f"{len(genotype.actuators)} actuators, {counts}"
        )
    from ..runtime.substrate import link_count

    # A damaged substrate (db check flags it) is still shown: its links only when it has sheets.
    links = link_count(substrate) if substrate.inputs and substrate.outputs else 0
    ports = ", ".join(
        f"{p.name} {'×'.join(map(str, p.geometry)) or p.vector_length}"
        for p in (*substrate.inputs, *substrate.outputs)
    )
    return (
        f"substrate core generation {genotype.generation}: densities {list(substrate.densities)}, "
        f"{substrate.link_form}, plasticity {substrate.plasticity}, {links:,} links over "
        f"{ports}; its CPPN: {len(genotype.sensors)} CPPs "
        f"({', '.join(s.name for s in genotype.sensors)}), "
        f"CEP {', '.join(a.name for a in genotype.actuators) or 'none'}, {counts}"
    )
