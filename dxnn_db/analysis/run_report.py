"""One run's report (`dxnn report NAME -o DIR`): its figures as PNGs and one self-contained page.

`gather` reads everything the report shows in one read transaction (generation statistics, the
operator_effect and run_summary views, the champion's genotype, lineage and family); `write_report`
then draws each figure into DIR and embeds them in DIR/index.html (analysis/html_report.py).

A steady-state (Flatland) run has no generations: its page shows instead, per species, the
`world_stat` curves (fitness, network size, diversity), every life's fitness, the operator
effects (steady.operator_gains: the view's pairing by generation finds none), the species'
champion (its network and its lineage) and the dead pool (analysis/steady.py).
"""

from __future__ import annotations

from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import and_, select, text
from sqlalchemy.orm import Session

from ..errors import GenotypeError
from ..genotype import Genotype
from ..models import Agent, GenerationStat
from ..models.convert import load_genotype
from ..store import Store
from .queries import champion, find_population
from .ready import family, lineage_steps
from .steady import SpeciesData, first_phase_fitness, is_steady, operator_gains, species_data

FAMILY_GENERATIONS = 10  # the family tree shows the last this many generations


@dataclass(frozen=True)
class RunData:
    name: str
    config: dict[str, Any]
    summary: dict[str, Any]
    series: list[dict[str, Any]]  # per generation: generation_stat and the champion's neurons
    operators: list[tuple[str, float | None, int]]  # (operator, mean gain, measured offspring)
    champion: Genotype | None  # None when its genotype was pruned
    lineage: list[dict[str, Any]]
    family: list[dict[str, Any]]
    species: list[SpeciesData] = field(default_factory=list)  # steady-state runs only
    champions: dict[str, Genotype] = field(default_factory=dict)  # species -> its champion
    lineages: dict[str, list[dict[str, Any]]] = field(default_factory=dict)  # species -> its line


def _series(session: Session, population_id: int) -> list[dict[str, Any]]:
    champion_neurons = Agent.neuron_count.label("champion_neurons")
    query = (
        select(GenerationStat, champion_neurons)
        .outerjoin(
            Agent,
            and_(
                Agent.population_id == GenerationStat.population_id,
                Agent.serial == GenerationStat.champion_serial,
            ),
        )
        .where(GenerationStat.population_id == population_id)
        .order_by(GenerationStat.generation)
    )
    return [
        {
            "generation": s.generation,
            "evaluations": s.evaluations,
            "population_size": s.population_size,
            "best_fitness": s.best_fitness,
            "mean_fitness": s.mean_fitness,
            "min_fitness": s.min_fitness,
            "mean_neurons": s.mean_neurons,
            "champion_neurons": neurons,
            "diversity": s.diversity,
        }
        for s, neurons in session.execute(query)
    ]


def gather(session: Session, name: str) -> RunData:
    """Everything the report of population `name` shows."""
    population = find_population(session, name)
    overview = (
        session.execute(text("SELECT * FROM run_summary WHERE population = :name"), {"name": name})
        .mappings()
        .one()
    )
    operators = [
        (row.operator, row.mean_gain, row.measured)
        for row in session.execute(
            text(
                "SELECT operator, mean_gain, measured FROM operator_effect "
                "WHERE population = :name ORDER BY operator"
            ),
            {"name": name},
        )
    ]
    best = champion(session, population)
    genotype = None
    steps: list[dict[str, Any]] = []
    if best is not None:
        try:
            genotype = load_genotype(session, best.id, f"{name}/{best.serial}")
        except GenotypeError:
            genotype = None  # pruned (retain_dead_genotypes = false): no network to draw
        steps = lineage_steps(session, name, best.serial)
    series = _series(session, population.id)
    steady = species_data(session, population) if is_steady(session, population) else []
    if steady:
        operators = operator_gains(session, population)
    champions = {}
    lineages = {}
    first = first_phase_fitness(session, population) if steady else {}
    serials = select(Agent.serial, Agent.id).where(Agent.population_id == population.id)
    ids = dict(session.execute(serials).all()) if steady else {}
    for each in steady:
        if each.champion_serial is not None:
            line = lineage_steps(session, name, each.champion_serial)
            for step in line:  # the query's fitness at birth pairs tuning rows by generation
                step["fitness"] = first.get(ids.get(step["serial"]))
            lineages[each.species] = line
            agent = session.scalars(
                select(Agent).where(
                    Agent.population_id == population.id, Agent.serial == each.champion_serial
                )
            ).one()
            with suppress(GenotypeError):  # pruned: no network to draw
                champions[each.species] = load_genotype(
                    session, agent.id, f"{name}/{each.champion_serial}"
                )
    summary = {
        "population": name,
        "scape": overview["scape"],
        "seed": overview["seed"],
        "state": overview["outcome"] or f"stage {overview['stage']}",
        "generations": len(series),
        "evaluations (counted)": overview["evaluations"],
        "evaluations (performed)": overview["evaluations_performed"],
        "tuning phases": overview["tuning_phases"],
        "agents": overview["agents"],
        "alive": overview["alive"],
        "champion": f"{name}/{best.serial}" if best is not None else None,
        "champion fitness": best.fitness if best is not None else None,
        "champion neurons": best.neuron_count if best is not None else None,
        "champion synapses": len(genotype.synapses) if genotype is not None else None,
        "champion ancestors": max(len(steps) - 1, 0),
        "diversity (last generation)": series[-1]["diversity"] if series else None,
        "tuning time (s)": round(float(overview["tuning_seconds"]), 2),
        "created": population.created_at.isoformat(timespec="seconds"),
    }
    if steady:  # no generations: what a generation's figures would say is per species below
        for key in ("generations", "diversity (last generation)", "tuning time (s)"):
            del summary[key]
        summary["evolution"] = "steady-state: each life one evaluation, no generations"
        summary["species"] = ", ".join(each.species for each in steady)
    return RunData(
        name=name,
        config=dict(population.config),
        summary=summary,
        series=series,
        operators=operators,
        champion=genotype,
        lineage=steps,
        family=family(session, name, FAMILY_GENERATIONS),
        species=steady,
        champions=champions,
        lineages=lineages,
    )


def write_run_report(store: Store, name: str, directory: str | Path) -> tuple[Path, list[Path]]:
    """Draw the report of population `name` into `directory`; returns index.html and the PNGs."""
    from . import plots
    from .html_report import write_report

    plots.require_plotting("dxnn report")
    with store.read() as session:
        data = gather(session, name)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    images: list[tuple[str, Path]] = []

    def png(file: str, caption: str) -> Path:
        """The figure's path, listed (in order) for the page."""
        images.append((caption, directory / file))
        return directory / file

    if data.species:
        _steady_figures(data, png)
    else:
        _generational_figures(data, png)
    page = write_report(
        directory,
        title=f"dxnn report: {data.name}",
        summary=data.summary,
        config=data.config,
        images=images,
        cards=[(each.species, each.summary(data.name)) for each in data.species],
        tables=[
            (
                f"Dead pool of the {each.species} now ({len(each.pool)}), fittest first",
                ["agent", "fitness", "neurons", "entered at evaluation"],
                [[p["agent"], p["fitness"], p["neurons"], p["entered at"]] for p in each.pool],
            )
            for each in data.species
        ],
    )
    return page, [path for _, path in images]


def _generational_figures(data: RunData, png) -> None:
    from . import plots, trees

    for x, label in (("evaluations", "evaluations"), ("generation", "generations")):
        plots.fitness_plot(
            data.series, png(f"fitness-{label}.png", f"Best and mean fitness vs {label}"), x=x
        )
        plots.neurons_plot(
            data.series,
            png(f"neurons-{label}.png", f"Neurons (population mean and champion) vs {label}"),
            x=x,
        )
        plots.diversity_plot(
            data.series,
            png(f"diversity-{label}.png", f"Minimum Diversity (species) vs {label}"),
            x=x,
        )
    plots.operator_effects_plot(
        data.operators,
        png("operators.png", "Mean fitness change parent → child per mutation operator"),
    )
    label = data.summary["champion"]
    if data.champion is not None:
        inputs = None
        if data.champion.substrate is not None:
            from .substrate_drawing import episode_inputs

            inputs = episode_inputs(data.champion, data.summary["scape"], data.config)
        _champion_figures(data.champion, label, "champion", png, inputs=inputs)
    if data.lineage:
        trees.lineage_plot(
            data.lineage,
            png("lineage.png", f"Lineage of the champion {label}: its ancestors, oldest first"),
            title=f"Lineage of {label}, oldest first",
        )
    best = data.summary["champion"]
    trees.family_tree_plot(
        data.family,
        png(
            "family.png",
            f"Family tree of the last {FAMILY_GENERATIONS} generations, the champion marked",
        ),
        title=f"{data.name}: the last {FAMILY_GENERATIONS} generations",
        mark=None if best is None else (int(best.rpartition("/")[2]), f"champion {best}"),
    )


def _champion_figures(
    genotype, label: str, stem: str, png, species: str | None = None, inputs=None
) -> None:
    """The champion's network; for a substrate core, its CPPN, its decoded weights and its
    output for a sample input (docs/substrate.md, "Pictures")."""
    from .drawing import draw_network

    whose = f"The {species} champion's" if species else "The champion's"
    if genotype.kind != "substrate":
        draw_network(genotype, png(f"{stem}.png", f"{whose} network, {label}"))
        return
    from . import substrate_drawing as pictures

    draw_network(genotype, png(f"{stem}.png", f"{whose} CPPN (a substrate core), {label}"))
    net, weights = pictures.decode(genotype)
    pictures.draw_weights(
        genotype,
        png(f"{stem}-weights.png", f"{whose} substrate weights, decoded from its CPPN, {label}"),
        weights=weights,
    )
    if genotype.substrate.plasticity != "none":
        pictures.draw_plasticity(
            genotype,
            png(
                f"{stem}-plasticity.png",
                f"{whose} substrate weights over a run from reset, {label}",
            ),
            inputs,
            net=net,
        )
    if pictures.has_plane_input(genotype):
        pictures.draw_activation(
            genotype,
            png(
                f"{stem}-activation.png",
                f"{whose} substrate output for a sample input of two boxes, {label}",
            ),
            net=net,
        )


def _steady_figures(data: RunData, png) -> None:
    from . import plots, trees

    stats = {each.species: each.stats for each in data.species}
    size = data.config.get("population_size")
    plots.species_curves_plot(
        stats,
        png(
            "world-fitness.png",
            "Fitness per species vs evaluations: the Total Population Set's "
            "mean and best, and the dead pool's best (a statistics row every 500 evaluations)",
        ),
        [
            ("mean_fitness", "mean", "-"),
            ("max_fitness", "best", "--"),
            ("pool_best", "dead pool best", ":"),
        ],
        "fitness",
        "Fitness per species",
    )
    plots.lives_plot(
        {each.species: each.lives for each in data.species},
        png("lives.png", "Every life's fitness (one evaluation each) and the mean of the last 50"),
    )
    plots.species_curves_plot(
        stats,
        png("world-neurons.png", "Mean neurons per species vs evaluations"),
        [("mean_neurons", "mean neurons", "-")],
        "neurons",
        "Network size per species",
    )
    plots.species_curves_plot(
        stats,
        png(
            "world-diversity.png",
            "Diversity per species (distinct fingerprints in the Total "
            "Population Set) vs evaluations",
        ),
        [("diversity", "diversity", "-")],
        "distinct fingerprints",
        "Diversity per species",
        references={"the most possible (living + dead pool)": 2 * size} if size else None,
    )
    plots.operator_effects_plot(
        data.operators,
        png("operators.png", "Mean fitness change parent → child per mutation operator"),
    )
    for each in data.species:
        genotype = data.champions.get(each.species)
        if genotype is not None:
            label = f"{data.name}/{each.champion_serial}"
            _champion_figures(genotype, label, f"champion-{each.species}", png, each.species)
    for each in data.species:  # an agent's born_generation is the run's evaluations then
        if steps := data.lineages.get(each.species):
            label = f"{data.name}/{each.champion_serial}"
            trees.lineage_plot(
                steps,
                png(
                    f"lineage-{each.species}.png",
                    f"Lineage of the {each.species} champion {label}: its ancestors, oldest first",
                ),
                title=f"Lineage of the {each.species} champion {label}, oldest first",
                x_label="evaluations at birth",
            )
