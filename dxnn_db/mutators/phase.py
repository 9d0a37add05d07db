"""The topological mutation phase of offspring (spec §5): planned in memory, written in batches.

Topological RIM: n_mut uniform in 1..max(1, round(sqrt(neurons of the parent))) successful
operators. Each draw is add_sensor_tag with probability X, add_actuator_tag with probability Y, and
otherwise one of the six structural operators uniformly. A draw for a substrate core is first
add_cpp or add_cep with probability 1/175 each (DXNN2's weights), else that same draw. An
operator that finds nothing to do is undone (its recorded edits dropped, the genome restored:
the spec's savepoint) and another drawn.

`plan_mutation` runs the operators on a genome in memory and returns the SQL edits that make the
rows match; `write_mutations` executes the plans of any number of offspring in a few batched
statements: edit k of every offspring together (order within one core is kept; cores are
independent), then the history and the derived columns.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace

import numpy as np
from sqlalchemy import bindparam, update
from sqlalchemy.engine import Connection
from sqlalchemy.orm import Session

from ..config import Config
from ..genotype import Genotype
from ..models import Core, Mutation
from ..models.convert import core_of, load_genotype, write_topology
from ..rng import round_half_away
from ..store import pipelined, pipelined_insert
from .context import Edit, MutationContext, NothingToDo
from .genes import choose
from .operators import BOOK_OPERATORS, OPERATORS, SUBSTRATE_OPERATORS, TAG_OPERATORS

MAX_DRAWS = 1000  # add_neuron always applies, so this is reached only by a broken genotype
_CORE = Core.__table__
_SET_GENERATION = (
    update(_CORE).where(_CORE.c.id == bindparam("core")).values(generation=bindparam("g"))
)
_INSERT_HISTORY = pipelined_insert(Mutation.__table__)


@dataclass(frozen=True)
class MutationPlan:
    agent_id: int
    core_id: int
    operators: list[str]  # applied, in order
    genome: Genotype  # the mutated genome: what the rows hold once the edits are written
    edits: list[Edit]
    history: list[dict]  # the `mutation` rows


def operator_count(neurons: int, rng: np.random.Generator) -> int:
    return int(rng.integers(1, max(1, round_half_away(math.sqrt(neurons))) + 1))


# DXNN2's operator weights in Sher's substrate benchmarks sum to 175, add_cpp and add_cep 1 each.
SUBSTRATE_DRAW = 175


# Sher's book (Ch_16 and Ch_17 records.hrl, mutation_operators = "book"): thirteen operators of
# weight 1 each, as ours: add_outlink and add_inlink are both add_link, add_sensor and
# add_actuator the tags, mutate_plasticity_parameters change_learning (with learning "none"
# both find nothing to do). An operator that finds nothing is drawn again, as his are.
BOOK_DRAW = (
    "mutate_weights",
    "add_bias",
    "remove_bias",
    "change_activation",
    "add_link",
    "add_link",
    "add_neuron",
    "splice",
    "add_sensor_tag",
    "add_actuator_tag",
    "change_learning",
    "add_cpp",
    "add_cep",
)


def draw_operator(config: Config, rng: np.random.Generator, kind: str = "neural") -> str:
    """One operator for a core of `kind`. A neural core's draw is unchanged by substrates: the
    extra slot draw is made for substrate cores only."""
    if config.mutation_operators == "book":
        return BOOK_DRAW[int(rng.integers(len(BOOK_DRAW)))]
    if kind == "substrate":
        slot = int(rng.integers(SUBSTRATE_DRAW))
        if slot < len(SUBSTRATE_OPERATORS):
            return list(SUBSTRATE_OPERATORS)[slot]
    r = rng.random()
    if r < config.sensor_tag_probability:
        return "add_sensor_tag"
    if r < config.sensor_tag_probability + config.actuator_tag_probability:
        return "add_actuator_tag"
    return choose(rng, list(OPERATORS))


def plan_mutation(
    agent_id: int, core_id: int, genome: Genotype, config: Config, rng: np.random.Generator
) -> MutationPlan:
    """The phase on a clone whose rows are `genome` (its parent's, as cloned), in memory."""
    generation = genome.generation + 1
    context = MutationContext(
        core_id, generation, config, rng, replace(genome, generation=generation)
    )
    context.edits.append((_SET_GENERATION, {"core": core_id, "g": generation}))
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
        name = draw_operator(config, rng, genome.kind)
        operator = (
            OPERATORS.get(name)
            or TAG_OPERATORS.get(name)
            or BOOK_OPERATORS.get(name)
            or SUBSTRATE_OPERATORS[name]
        )
        before, recorded = context.genome, len(context.edits)
        try:
            result = operator(context, before)
        except NothingToDo:
            context.genome = before
            del context.edits[recorded:]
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
    return MutationPlan(agent_id, core_id, applied, context.genome, context.edits, history)


def write_mutations(connection: Connection, plans: Sequence[MutationPlan]) -> None:
    """Execute the plans' edits, history rows and derived columns (writes only: one round trip
    on PostgreSQL)."""
    with pipelined(connection):
        for statement, rows in _batches([plan.edits for plan in plans]):
            connection.execute(statement, rows)
        history = [row for plan in plans for row in plan.history]
        if history:
            connection.execute(_INSERT_HISTORY, history)
        write_topology(connection, [(plan.agent_id, plan.genome) for plan in plans])


def _batches(edits: Sequence[Sequence[tuple[object, dict]]]) -> Iterator[tuple[object, list]]:
    """Few executemany batches that keep each plan's edits in its own order: again and again the
    statement heading the most plans' remaining edits, with each such plan's run of it. Plans
    edit their own cores only, so edits of different plans commute."""
    queues = [deque(plan) for plan in edits if plan]
    while queues:
        heads = Counter(queue[0][0] for queue in queues)
        statement = max(heads, key=heads.__getitem__)  # ties: the first plan's
        rows = []
        for queue in queues:
            while queue and queue[0][0] is statement:
                rows.append(queue.popleft()[1])
        yield statement, rows
        queues = [queue for queue in queues if queue]


def mutate_genome(
    session: Session,
    agent_id: int,
    core_id: int,
    genome: Genotype,
    config: Config,
    rng: np.random.Generator,
) -> tuple[list[str], Genotype]:
    """Plan and write one offspring's phase; (operators applied, the mutated genome)."""
    plan = plan_mutation(agent_id, core_id, genome, config, rng)
    write_mutations(session.connection(), [plan])
    return plan.operators, plan.genome


def mutate(session: Session, agent_id: int, config: Config, rng: np.random.Generator) -> list[str]:
    """Apply the phase to the agent's genotype (a fresh clone); returns the operators applied."""
    core = core_of(session, agent_id)
    genome = load_genotype(session, agent_id)
    return mutate_genome(session, agent_id, core.id, genome, config, rng)[0]
