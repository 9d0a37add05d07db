"""Ready queries: the shipped views' descriptions, and named parameterised SQL texts.

A view cannot take a parameter, so the questions about one agent (its lineage, its descendants,
its common ancestor with another) are SQL texts with named parameters (`:population`,
`:serial` …) that run the same on SQLite and PostgreSQL. `dxnn sql NAME -p key=value` runs one;
`dxnn sql --list` prints these descriptions. The views themselves are created by migration 0005;
docs/queries.md shows every one on a real run.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from ..errors import UserError

# view name -> what it answers (one line), in the order docs/queries.md presents them
VIEWS: dict[str, str] = {
    "agent_overview": "one row per agent: population, parent serial, sizes, core generation",
    "agent_ancestry": "every agent with each of its ancestors and the depth (0 = itself)",
    "descendant_count": "per agent: children, descendants, living descendants, deepest line",
    "species_size": "agents per fingerprint (species) per generation, their best and mean fitness",
    "generation_diversity": "per generation: agents, species, largest species, singletons, size",
    "offspring_gain": "per offspring: parent's fitness when it was cloned, its first fitness, gain",
    "operator_effect": "per mutation operator: offspring made, how many improved, mean gain",
    "operator_usage": "per generation and operator: times applied to the entering offspring",
    "champion_line": "the champion's ancestors: fitness, neurons, synapses along the winning line",
    "lineage_survival": "per founder (seed agent): descendants and how many generations it lasted",
    "tuning_phase": "per tuning phase: start fitness, fitness reached, gain, evaluations used",
    "tuning_effort": "per generation, new vs re-tuned agents: phases, evaluations, gains",
    "agent_life": "per agent: its generations, tuning phases, evaluations, best fitness, children",
    "run_summary": "per population: outcome, evaluations counted and performed, champion",
}


@dataclass(frozen=True)
class ReadyQuery:
    name: str
    description: str
    parameters: tuple[str, ...]
    sql: str


def _line(name: str = "line", serial: str = "serial") -> str:
    """A recursive CTE `name(id, parent_id, depth)`: the agent :population/:serial and its
    ancestors, depth 0 for the agent itself."""
    return f"""{name}(id, parent_id, depth) AS (
    SELECT a.id, a.parent_id, 0
      FROM agent a JOIN population p ON p.id = a.population_id
     WHERE p.name = :population AND a.serial = :{serial}
    UNION ALL
    SELECT a.id, a.parent_id, {name}.depth + 1 FROM agent a JOIN {name} ON a.id = {name}.parent_id
)"""


_QUERIES = [
    ReadyQuery(
        "lineage",
        "an agent's ancestors, oldest first: fitness at birth, gain over the parent, size",
        ("population", "serial"),
        f"""WITH RECURSIVE {_line()}
SELECT
    line.depth,
    a.serial,
    parent.serial AS parent_serial,
    a.born_generation,
    a.died_generation,
    first_tuning.fitness AS fitness,
    parent_tuning.fitness AS parent_fitness,
    first_tuning.fitness - parent_tuning.fitness AS gain,
    a.neuron_count AS neurons,
    CASE WHEN c.id IS NULL THEN NULL
         ELSE (SELECT COUNT(*) FROM synapse s WHERE s.core_id = c.id) END AS synapses,
    (SELECT COUNT(*) FROM mutation m WHERE m.agent_id = a.id) AS operators,
    a.fingerprint
FROM line
JOIN agent a ON a.id = line.id
LEFT JOIN agent parent ON parent.id = a.parent_id
LEFT JOIN core c ON c.agent_id = a.id
LEFT JOIN tuning first_tuning
       ON first_tuning.agent_id = a.id AND first_tuning.generation = a.born_generation
LEFT JOIN tuning parent_tuning
       ON parent_tuning.agent_id = a.parent_id
      AND parent_tuning.generation = a.born_generation - 1
ORDER BY line.depth DESC""",
    ),
    ReadyQuery(
        "lineage_mutations",
        "the paper's History of an agent: every operator along its line, oldest first",
        ("population", "serial"),
        f"""WITH RECURSIVE {_line()}
SELECT line.depth, a.serial, a.born_generation, m.seq, m.operator, m.element
FROM line
JOIN agent a ON a.id = line.id
JOIN mutation m ON m.agent_id = a.id
ORDER BY line.depth DESC, m.seq""",
    ),
    ReadyQuery(
        "descendants",
        "every descendant of an agent with its depth below it, in birth order",
        ("population", "serial"),
        """WITH RECURSIVE tree(id, depth) AS (
    SELECT a.id, 0
      FROM agent a JOIN population p ON p.id = a.population_id
     WHERE p.name = :population AND a.serial = :serial
    UNION ALL
    SELECT a.id, tree.depth + 1 FROM agent a JOIN tree ON a.parent_id = tree.id
)
SELECT
    tree.depth,
    a.serial,
    parent.serial AS parent_serial,
    a.born_generation,
    a.died_generation,
    a.status,
    a.fitness,
    a.neuron_count AS neurons,
    a.fingerprint
FROM tree
JOIN agent a ON a.id = tree.id
JOIN agent parent ON parent.id = a.parent_id
WHERE tree.depth > 0
ORDER BY a.born_generation, a.serial""",
    ),
    ReadyQuery(
        "family",
        "the agents alive in the population's last N generations, with their parents",
        ("population", "generations"),
        """SELECT
    a.serial,
    parent.serial AS parent_serial,
    a.born_generation,
    a.died_generation,
    a.status,
    a.fitness,
    a.neuron_count AS neurons,
    a.fingerprint
FROM agent a
JOIN population p ON p.id = a.population_id
LEFT JOIN agent parent ON parent.id = a.parent_id
WHERE p.name = :population
  AND a.born_generation <= p.generation
  AND (a.died_generation IS NULL OR a.died_generation > p.generation - :generations)
ORDER BY a.born_generation, a.serial""",
    ),
    ReadyQuery(
        "common_ancestor",
        "the most recent common ancestor of two agents, and how far back it is from each",
        ("population", "serial", "other"),
        f"""WITH RECURSIVE {_line()},
{_line("other_line", "other")}
SELECT
    a.serial,
    a.born_generation,
    line.depth AS generations_from_serial,
    other_line.depth AS generations_from_other,
    a.fitness,
    a.neuron_count AS neurons
FROM line
JOIN other_line ON other_line.id = line.id
JOIN agent a ON a.id = line.id
ORDER BY line.depth
LIMIT 1""",
    ),
    ReadyQuery(
        "agent_lives",
        "a steady-state run's agents: lives, best and mean life, items eaten, how they died",
        ("population",),
        """SELECT
    a.serial,
    parent.serial AS parent_serial,
    l.species,
    COUNT(*) AS lives,
    MAX(l.phase) + 1 AS phases,
    MIN(l.evaluation) AS first_evaluation,
    MAX(l.evaluation) AS last_evaluation,
    MAX(l.fitness) AS best_life,
    AVG(l.fitness) AS mean_life,
    SUM(l.plants) AS plants,
    SUM(l.poison) AS poison,
    SUM(l.prey) AS prey,
    SUM(CASE WHEN l.cause = 'age' THEN 1 ELSE 0 END) AS died_of_age,
    SUM(CASE WHEN l.cause = 'energy' THEN 1 ELSE 0 END) AS starved,
    SUM(CASE WHEN l.cause = 'eaten' THEN 1 ELSE 0 END) AS eaten,
    a.neuron_count AS neurons,
    a.fingerprint
FROM life l
JOIN population p ON p.id = l.population_id
JOIN agent a ON a.id = l.agent_id
LEFT JOIN agent parent ON parent.id = a.parent_id
WHERE p.name = :population
GROUP BY a.id, a.serial, parent.serial, l.species, a.neuron_count, a.fingerprint
ORDER BY a.serial""",
    ),
    ReadyQuery(
        "dead_pool_at",
        "a steady-state run's dead pool as it stood after N evaluations, best first",
        ("population", "evaluation"),
        """SELECT
    d.species,
    a.serial,
    d.fitness,
    d.entered_at,
    d.left_at,
    d.left_reason,
    a.neuron_count AS neurons,
    a.fingerprint
FROM dead_pool d
JOIN population p ON p.id = d.population_id
JOIN agent a ON a.id = d.agent_id
WHERE p.name = :population
  AND d.entered_at <= :evaluation
  AND (d.left_at IS NULL OR d.left_at > :evaluation)
ORDER BY d.species, d.fitness DESC, a.serial""",
    ),
]
QUERIES: dict[str, ReadyQuery] = {q.name: q for q in _QUERIES}


def ready_query(name: str) -> ReadyQuery:
    try:
        return QUERIES[name]
    except KeyError:
        raise UserError(
            f"no ready query named {name!r}: `dxnn sql --list` shows them ({', '.join(QUERIES)})"
        ) from None


def bind(query: ReadyQuery, values: dict[str, Any]) -> dict[str, Any]:
    """The query's parameters from `values` (strings from the command line become numbers when
    they look like one); a missing or unknown parameter is a UserError naming them all."""
    missing = [p for p in query.parameters if p not in values]
    unknown = [p for p in values if p not in query.parameters]
    if missing or unknown:
        wanted = " ".join(f"-p {p}=…" for p in query.parameters)
        raise UserError(f"ready query {query.name!r} takes {wanted}")
    # `population` is a name (text, even "2024"); every other parameter is an integer (a serial,
    # a count of generations, an evaluation): text there would silently match nothing.
    bound = {
        name: str(values[name]) if name == "population" else _number_or_text(values[name])
        for name in query.parameters
    }
    for name, value in bound.items():
        if name != "population" and not (isinstance(value, int) and not isinstance(value, bool)):
            raise UserError(f"-p {name}={values[name]} must be an integer")
        if isinstance(value, int) and not -(2**63) <= value < 2**63:
            raise UserError(f"-p {name}={value} is beyond the database's 64-bit integers")
    return bound


def _number_or_text(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return value


def run_ready(session: Session, name: str, **values: Any) -> list[dict[str, Any]]:
    """Run a ready query in the caller's session; rows as dicts."""
    query = ready_query(name)
    result = session.execute(text(query.sql), bind(query, values))
    return [dict(row) for row in result.mappings()]


# --- shaped for the lineage command and the report ----------------------------------------------


def lineage_steps(session: Session, population: str, serial: int) -> list[dict[str, Any]]:
    """The agent's ancestor line, oldest first: each step with the operators that made it."""
    steps = run_ready(session, "lineage", population=population, serial=serial)
    operators: dict[int, list[str]] = defaultdict(list)
    for row in run_ready(session, "lineage_mutations", population=population, serial=serial):
        operators[row["serial"]].append(row["operator"])
    for step in steps:
        step["operators"] = operators.get(step["serial"], [])
    return steps


def family(session: Session, population: str, generations: int) -> list[dict[str, Any]]:
    """Agents alive in the last `generations` generations (family_tree_plot's input)."""
    if generations < 1:
        raise UserError(f"the family tree needs at least one generation, not {generations}")
    return run_ready(session, "family", population=population, generations=generations)
