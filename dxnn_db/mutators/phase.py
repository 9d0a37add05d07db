"""The topological mutation phase of one offspring (spec §5), inside the caller's transaction.

Topological RIM: n_mut uniform in 1..max(1, round(sqrt(neurons of the parent))) successful
operators. Each draw is add_sensor_tag with probability X, add_actuator_tag with probability Y, and
otherwise one of the six structural operators uniformly. Each operator runs under a savepoint;
one that finds nothing to do is rolled back and another is drawn. The genome is read once (or
given): the operators keep it in step with their edits, so nothing is read back.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from sqlalchemy import bindparam, insert, update
from sqlalchemy.orm import Session

from ..config import Config
from ..genotype import Genotype
from ..models import Core, Mutation
from ..models.convert import core_of, load_genotype, write_topology
from ..rng import round_half_away
from .genes import choose
from .operators import OPERATORS, TAG_OPERATORS, MutationContext, NothingToDo

MAX_DRAWS = 1000  # add_neuron always applies, so this is reached only by a broken genotype
_CORE = Core.__table__
_SET_GENERATION = (
    update(_CORE).where(_CORE.c.id == bindparam("core")).values(generation=bindparam("g"))
)
_INSERT_HISTORY = insert(Mutation.__table__)


def operator_count(neurons: int, rng: np.random.Generator) -> int:
    return int(rng.integers(1, max(1, round_half_away(math.sqrt(neurons))) + 1))


def draw_operator(config: Config, rng: np.random.Generator) -> str:
    r = rng.random()
    if r < config.sensor_tag_probability:
        return "add_sensor_tag"
    if r < config.sensor_tag_probability + config.actuator_tag_probability:
        return "add_actuator_tag"
    return choose(rng, list(OPERATORS))


def mutate(session: Session, agent_id: int, config: Config, rng: np.random.Generator) -> list[str]:
    """Apply the phase to the agent's genotype (a fresh clone); returns the operators applied."""
    core = core_of(session, agent_id)
    genome = load_genotype(session, agent_id)
    return mutate_genome(session, agent_id, core.id, genome, config, rng)[0]


def mutate_genome(
    session: Session,
    agent_id: int,
    core_id: int,
    genome: Genotype,
    config: Config,
    rng: np.random.Generator,
) -> tuple[list[str], Genotype]:
    """The phase on a clone whose rows are `genome` (its parent's, as cloned); returns the
    operators applied and the mutated genome (equal to what load_genotype would now read)."""
    generation = genome.generation + 1
    session.connection().execute(_SET_GENERATION, {"core": core_id, "g": generation})
    context = MutationContext(
        session, core_id, generation, config, rng, replace(genome, generation=generation)
    )
    wanted = operator_count(len(genome.neurons), rng)
    applied: list[str] = []
    history: list[dict] = []
    draws = 0
    while len(applied) < wanted:
        if draws == MAX_DRAWS:
            raise RuntimeError(
                f"agent {genome.label}: only {len(applied)} of {wanted} operators applied in "
                f"{MAX_DRAWS} draws"
            )
        draws += 1
        name = draw_operator(config, rng)
        operator = OPERATORS.get(name) or TAG_OPERATORS[name]
        before = context.genome
        try:
            with context.connection.begin_nested():
                result = operator(context, before)
        except NothingToDo:
            context.genome = before
            continue
        applied.append(name)
        history.append(
            dict(
                agent_id=agent_id,
                generation=generation,
                seq=len(history),
                operator=name,
                element=result.element,
                info=result.info,
            )
        )
    connection = session.connection()
    connection.execute(_INSERT_HISTORY, history)
    write_topology(connection, agent_id, context.genome)
    return applied, context.genome
