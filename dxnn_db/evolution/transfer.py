"""Genotype files in and out of the database: export an agent, import a file as a living agent.

The file format itself is portable.py; this module is what a file means to a population.
"""

from __future__ import annotations

import math
from typing import Any

from ..config import from_stored, resolve
from ..errors import GenotypeError, UserError
from ..models import Agent, Population
from ..models.convert import insert_genotype, load_genotype
from ..models.lineage import history
from ..models.populations import (
    add_agent,
    add_history,
    add_population,
    check_population_name,
    last_serial,
    population_named,
)
from ..portable import (
    document,
    evolved_under,
    genotype_from_dict,
    history_of,
    scape_of,
    weight_problem,
)
from ..sims.registry import scape_spec


def export_agent(session, population: Population, agent: Agent) -> dict[str, Any]:
    genotype = load_genotype(session, agent.id, f"{population.name}/{agent.serial}")
    return document(
        genotype,
        scape=population.scape,
        scape_options=dict(population.config.get("scape", {})),
        weight_clamp=population.config.get("weight_clamp", 10 * math.pi),
        source={
            "population": population.name,
            "serial": agent.serial,
            "fitness": agent.fitness,
            "born_generation": agent.born_generation,
        },
        history=[
            {
                "generation": m.generation,
                "operator": m.operator,
                "element": m.element,
                "info": m.info,
            }
            for m in history(session, agent.id)
        ],
    )


def import_agent(
    session, file: dict[str, Any], origin: str, population_name: str | None = None
) -> tuple[Population, Agent]:
    """Add the file's genotype as a living agent of a population (made if it does not exist)."""
    scape = scape_of(file, origin)
    spec = scape_spec(scape)
    name = population_name or "imported"
    check_population_name(name)
    population = population_named(session, name)
    if population is None:
        # A new population takes what the file was evolved under (so its own weights fit).
        config = resolve(scape, first=[(origin, evolved_under(file, origin))])
        population = add_population(
            session, name=name, scape=scape, config=config.to_dict(), seed=0, next_serial=0
        )
    elif population.scape != scape:
        raise UserError(
            f"{origin} is a genotype for scape {scape!r}; population {name!r} runs "
            f"{population.scape!r}: import it into another --population"
        )
    elif population.stage in ("select", "mutate"):
        raise UserError(
            f"population {name!r} is between tuning and the next generation (stage "
            f"{population.stage}): resume it to the next generation first, or import elsewhere"
        )
    serial = max(population.next_serial, last_serial(session, population.id) + 1)
    genotype = genotype_from_dict(file, f"{name}/{serial}", origin)
    bound = from_stored(scape, population.config).weight_bound
    if problem := weight_problem(genotype, bound):
        raise GenotypeError(
            f"{origin}: {problem}, the most population {name!r} stores (its weight_clamp, or "
            "init_weight_range when larger): edit the file, or import into a --population "
            "whose weight_clamp admits it"
        )
    sensors, actuators = spec.morphology(population.config.get("scape", {}))
    ports = (
        [(s.name, s.vector_length) for s in genotype.scape_sensors],
        [(a.name, a.vector_length) for a in genotype.scape_actuators],
    )
    expected = (
        [(p.name, p.vector_length) for p in sensors],
        [(p.name, p.vector_length) for p in actuators],
    )
    if ports != expected:
        raise GenotypeError(
            f"{origin}: its sensors and actuators {ports} do not match scape {scape!r} {expected}"
        )
    agent = add_agent(session, population.id, serial, population.generation)
    insert_genotype(session, agent.id, genotype)
    add_history(session, agent.id, history_of(file, origin))
    population.next_serial = serial + 1
    return population, agent
