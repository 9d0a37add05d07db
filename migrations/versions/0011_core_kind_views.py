"""species_size, generation_diversity, champion_line and run_summary get the core's kind

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-25 10:00:00

0009 gave agent_overview a `core_kind`; the other views that speak of agents or their species get
one too, so a mixed population (`core = ["neural", "substrate"]`) can be split by core type in SQL
(docs/queries.md):

- `species_size.core_kind`: the kind of the species' cores (a fingerprint names the core type, so
  a species has one; NULL where every genotype of it was pruned);
- `generation_diversity.core_kind`: `neural` or `substrate` when every species of the generation
  whose kind is known has it, `mixed` when both are there;
- `champion_line.core_kind`: each ancestor's core kind (NULL where its genotype was pruned);
- `run_summary.core_kind`: the population's, read the same way over its agents' cores, and
  `run_summary.champion_core_kind`: the champion's.

The new columns come last. A view cannot gain a column in place on SQLite, and PostgreSQL will
not drop a view another view reads: the four are dropped (generation_diversity before the
species_size it reads) and made again. Each new definition is 0005's text (kept here; downgrade
makes it again) with the column added; `_added` refuses an edit that does not apply once, so a
view cannot silently stay as it was.
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# 0005's definitions of the four views, in the order they are made (generation_diversity reads
# species_size).
VIEWS_0005: dict[str, str] = {
    "species_size": """
SELECT
    p.name AS population,
    a.population_id,
    t.generation,
    a.fingerprint,
    COUNT(*) AS agents,
    MAX(a.neuron_count) AS neurons,
    MAX(t.fitness) AS best_fitness,
    AVG(t.fitness) AS mean_fitness,
    MIN(a.serial) AS first_serial
FROM tuning t
JOIN agent a ON a.id = t.agent_id
JOIN population p ON p.id = a.population_id
GROUP BY p.name, a.population_id, t.generation, a.fingerprint
""",
    "generation_diversity": """
SELECT
    population,
    population_id,
    generation,
    SUM(agents) AS agents,
    COUNT(*) AS species,
    MAX(agents) AS largest_species,
    SUM(CASE WHEN agents = 1 THEN 1 ELSE 0 END) AS singletons,
    CAST(SUM(agents * neurons) AS DOUBLE PRECISION) / SUM(agents) AS mean_neurons,
    MAX(neurons) AS max_neurons
FROM species_size
GROUP BY population, population_id, generation
""",
    "champion_line": """
WITH RECURSIVE line(population_id, agent_id, depth) AS (
    SELECT p.id, a.id, 0
      FROM population p
      JOIN agent a ON a.population_id = p.id AND a.serial = p.champion_serial
    UNION ALL
    SELECT line.population_id, step.parent_id, line.depth + 1
      FROM line JOIN agent step ON step.id = line.agent_id
     WHERE step.parent_id IS NOT NULL
)
SELECT
    p.name AS population,
    line.population_id,
    p.champion_serial,
    line.depth,
    a.serial,
    a.born_generation,
    first_tuning.fitness AS fitness,
    a.neuron_count AS neurons,
    CASE WHEN c.id IS NULL THEN NULL
         ELSE (SELECT COUNT(*) FROM synapse s WHERE s.core_id = c.id) END AS synapses,
    c.generation AS core_generation,
    a.fingerprint,
    (SELECT COUNT(*) FROM mutation m WHERE m.agent_id = a.id) AS operators
FROM line
JOIN population p ON p.id = line.population_id
JOIN agent a ON a.id = line.agent_id
LEFT JOIN core c ON c.agent_id = a.id
LEFT JOIN tuning first_tuning
       ON first_tuning.agent_id = a.id AND first_tuning.generation = a.born_generation
""",
    "run_summary": """
SELECT
    p.name AS population,
    p.id AS population_id,
    p.scape,
    p.seed,
    p.stage,
    p.outcome,
    p.generation,
    p.evaluations,
    (SELECT COALESCE(SUM(t.evaluations), 0)
       FROM tuning t JOIN agent a ON a.id = t.agent_id
      WHERE a.population_id = p.id) AS evaluations_performed,
    (SELECT COUNT(*)
       FROM tuning t JOIN agent a ON a.id = t.agent_id
      WHERE a.population_id = p.id) AS tuning_phases,
    (SELECT COUNT(*) FROM agent a WHERE a.population_id = p.id) AS agents,
    (SELECT COUNT(*) FROM agent a WHERE a.population_id = p.id AND a.status = 'alive') AS alive,
    p.champion_serial,
    champion.fitness AS champion_fitness,
    champion.neuron_count AS champion_neurons,
    (SELECT COALESCE(SUM(s.wall_time), 0) FROM generation_stat s
      WHERE s.population_id = p.id) AS tuning_seconds
FROM population p
LEFT JOIN agent champion ON champion.population_id = p.id AND champion.serial = p.champion_serial
""",
}


def _kinds(column: str) -> str:
    """The kinds of several cores in one word: theirs when all agree, 'mixed' when they do not,
    NULL when none is known (MIN and MAX skip NULLs)."""
    return (
        f"CASE WHEN MIN({column}) = MAX({column}) THEN MIN({column})\n"
        f"         WHEN MIN({column}) IS NOT NULL THEN 'mixed' END"
    )


# Per view, (text of 0005's definition, what replaces it): each edit must apply exactly once.
EDITS: dict[str, list[tuple[str, str]]] = {
    "species_size": [
        (
            "MIN(a.serial) AS first_serial\n",
            "MIN(a.serial) AS first_serial,\n    MAX(c.kind) AS core_kind\n",
        ),
        (
            "JOIN population p ON p.id = a.population_id\n",
            "JOIN population p ON p.id = a.population_id\nLEFT JOIN core c ON c.agent_id = a.id\n",
        ),
    ],
    "generation_diversity": [
        (
            "MAX(neurons) AS max_neurons\n",
            f"MAX(neurons) AS max_neurons,\n    {_kinds('core_kind')} AS core_kind\n",
        ),
    ],
    "champion_line": [
        ("AS operators\n", "AS operators,\n    c.kind AS core_kind\n"),
    ],
    "run_summary": [
        (
            "AS tuning_seconds\n",
            "AS tuning_seconds,\n"
            f"    (SELECT {_kinds('c.kind')}\n"
            "       FROM core c JOIN agent a ON a.id = c.agent_id\n"
            "      WHERE a.population_id = p.id) AS core_kind,\n"
            "    (SELECT c.kind FROM core c WHERE c.agent_id = champion.id) AS champion_core_kind\n",
        ),
    ],
}


def _added(name: str) -> str:
    text = VIEWS_0005[name]
    for old, new in EDITS[name]:
        if text.count(old) != 1:
            raise RuntimeError(f"migration 0011: {old!r} is not once in 0005's {name}")
        text = text.replace(old, new)
    return text


# This revision's definitions, in the same order.
VIEWS: dict[str, str] = {name: _added(name) for name in VIEWS_0005}


def _make(definitions: dict[str, str]) -> None:
    for name in reversed(list(definitions)):  # a view before the view it reads
        op.execute(f"DROP VIEW {name}")
    for name, select in definitions.items():
        op.execute(f"CREATE VIEW {name} AS {select.strip()}")


def upgrade() -> None:
    _make(VIEWS)


def downgrade() -> None:
    _make(VIEWS_0005)
