"""analysis views: lineage, descendants, diversity, species, operator effects, survival, tuning

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16 12:00:00

Every view is plain SQL that SQLite and PostgreSQL read the same way: no JSON functions, no
string aggregation, averages cast to DOUBLE PRECISION (PostgreSQL's AVG of integers is NUMERIC),
flags counted with CASE (a comparison is a boolean in PostgreSQL, an integer in SQLite). What each
view answers, with its output on a real run, is in docs/queries.md; the one-line descriptions that
`dxnn sql --list` prints are in dxnn_db/analysis/ready.py.

"The population of generation g" is the agents with a tuning row for g: that is what the
generation's statistics were computed from (a survivor is re-tuned every generation).

SQLite checks every view when a table is renamed, so a later migration that rebuilds a table in
batch mode must drop the views that read it first and create them again after.
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

# (name, SELECT): created in this order, dropped in the reverse (later views read earlier ones).
VIEWS: list[tuple[str, str]] = [
    # Every agent with each of its ancestors, itself included at depth 0. A view takes no
    # parameter, so this is the whole relation: filter on agent_id for one agent's lineage, on
    # ancestor_id for one agent's descendants.
    (
        "agent_ancestry",
        """
WITH RECURSIVE ancestry(agent_id, ancestor_id, depth) AS (
    SELECT id, id, 0 FROM agent
    UNION ALL
    SELECT ancestry.agent_id, step.parent_id, ancestry.depth + 1
      FROM ancestry JOIN agent step ON step.id = ancestry.ancestor_id
     WHERE step.parent_id IS NOT NULL
)
SELECT
    p.name AS population,
    a.population_id,
    ancestry.agent_id,
    a.serial,
    ancestry.depth,
    ancestry.ancestor_id,
    ancestor.serial AS ancestor_serial,
    ancestor.born_generation AS ancestor_born_generation
FROM ancestry
JOIN agent a ON a.id = ancestry.agent_id
JOIN agent ancestor ON ancestor.id = ancestry.ancestor_id
JOIN population p ON p.id = a.population_id
""",
    ),
    # Per agent: how large its family became.
    (
        "descendant_count",
        """
SELECT
    p.name AS population,
    a.population_id,
    a.id AS agent_id,
    a.serial,
    a.born_generation,
    COALESCE(SUM(CASE WHEN r.depth = 1 THEN 1 ELSE 0 END), 0) AS children,
    COUNT(r.agent_id) AS descendants,
    COALESCE(SUM(CASE WHEN d.status = 'alive' THEN 1 ELSE 0 END), 0) AS alive_descendants,
    COALESCE(MAX(r.depth), 0) AS deepest,
    MAX(d.born_generation) AS last_born_generation
FROM agent a
JOIN population p ON p.id = a.population_id
LEFT JOIN agent_ancestry r ON r.ancestor_id = a.id AND r.depth > 0
LEFT JOIN agent d ON d.id = r.agent_id
GROUP BY p.name, a.population_id, a.id, a.serial, a.born_generation
""",
    ),
    # Species (agents of one fingerprint, spec section 7) per generation.
    (
        "species_size",
        """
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
    ),
    # Per generation: how many species, how big the largest, how many of one agent.
    (
        "generation_diversity",
        """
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
    ),
    # Per offspring: its parent's fitness in the generation that cloned it, its own first
    # fitness (the tuning phase of the generation it was born in), and the difference.
    (
        "offspring_gain",
        """
SELECT
    p.name AS population,
    child.population_id,
    child.id AS agent_id,
    child.serial,
    parent.serial AS parent_serial,
    child.born_generation,
    parent_tuning.fitness AS parent_fitness,
    child_tuning.fitness AS fitness,
    child_tuning.fitness - parent_tuning.fitness AS gain,
    child.neuron_count - parent.neuron_count AS neuron_change,
    (SELECT COUNT(*) FROM mutation m WHERE m.agent_id = child.id) AS operators
FROM agent child
JOIN agent parent ON parent.id = child.parent_id
JOIN population p ON p.id = child.population_id
LEFT JOIN tuning parent_tuning
       ON parent_tuning.agent_id = parent.id
      AND parent_tuning.generation = child.born_generation - 1
LEFT JOIN tuning child_tuning
       ON child_tuning.agent_id = child.id
      AND child_tuning.generation = child.born_generation
""",
    ),
    # Per operator: the offspring it helped make and how their fitness compared with their
    # parents'. A child made by several operators counts for each (once per operator); the
    # `alone` columns keep the children that operator made by itself.
    (
        "operator_effect",
        """
SELECT
    g.population,
    g.population_id,
    m.operator,
    COUNT(*) AS children,
    COUNT(g.gain) AS measured,
    SUM(CASE WHEN g.gain > 0 THEN 1 ELSE 0 END) AS improved,
    AVG(g.gain) AS mean_gain,
    SUM(CASE WHEN g.operators = 1 THEN 1 ELSE 0 END) AS alone,
    AVG(CASE WHEN g.operators = 1 THEN g.gain END) AS mean_gain_alone
FROM offspring_gain g
JOIN (SELECT DISTINCT agent_id, operator FROM mutation) m ON m.agent_id = g.agent_id
GROUP BY g.population, g.population_id, m.operator
""",
    ),
    # How often each operator was applied to the offspring entering each generation.
    (
        "operator_usage",
        """
SELECT
    p.name AS population,
    a.population_id,
    a.born_generation AS generation,
    m.operator,
    COUNT(*) AS applied,
    COUNT(DISTINCT m.agent_id) AS children
FROM mutation m
JOIN agent a ON a.id = m.agent_id
JOIN population p ON p.id = a.population_id
GROUP BY p.name, a.population_id, a.born_generation, m.operator
""",
    ),
    # The champion of each population and its ancestors, oldest last (depth 0 is the champion):
    # how the topology grew along the winning line. synapses is NULL where the genotype was
    # pruned (retain_dead_genotypes = false); neurons are kept on the agent row.
    (
        "champion_line",
        """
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
    ),
    # Per founder (an agent without a parent: a seed, or an import): how long its lineage lasted.
    (
        "lineage_survival",
        """
WITH RECURSIVE clade(agent_id, founder_id) AS (
    SELECT id, id FROM agent WHERE parent_id IS NULL
    UNION ALL
    SELECT child.id, clade.founder_id FROM agent child JOIN clade ON child.parent_id = clade.agent_id
)
SELECT
    p.name AS population,
    f.population_id,
    f.id AS founder_id,
    f.serial AS founder_serial,
    f.born_generation,
    COUNT(*) - 1 AS descendants,
    SUM(CASE WHEN a.status = 'alive' THEN 1 ELSE 0 END) AS alive,
    MAX(last_tuning.generation) AS last_generation,
    MAX(last_tuning.generation) - f.born_generation + 1 AS generations_lasted,
    SUM(CASE WHEN a.serial = p.champion_serial THEN 1 ELSE 0 END) AS holds_champion
FROM clade
JOIN agent f ON f.id = clade.founder_id
JOIN agent a ON a.id = clade.agent_id
JOIN population p ON p.id = f.population_id
LEFT JOIN (SELECT agent_id, MAX(generation) AS generation FROM tuning GROUP BY agent_id)
       last_tuning ON last_tuning.agent_id = a.id
GROUP BY p.name, f.population_id, f.id, f.serial, f.born_generation
""",
    ),
    # Per tuning phase: the fitness it started from (the agent's previous phase, or for a new
    # offspring its parent's phase in the generation that cloned it), what it reached, and the
    # evaluations it took.
    (
        "tuning_phase",
        """
SELECT
    p.name AS population,
    a.population_id,
    t.agent_id,
    a.serial,
    t.generation,
    CASE WHEN t.generation = a.born_generation THEN 'first' ELSE 'retune' END AS kind,
    COALESCE(previous.fitness, parent_tuning.fitness) AS start_fitness,
    t.fitness,
    t.fitness - COALESCE(previous.fitness, parent_tuning.fitness) AS gain,
    t.evaluations,
    t.best_evaluation,
    t.goal_evaluation,
    t.wall_time
FROM tuning t
JOIN agent a ON a.id = t.agent_id
JOIN population p ON p.id = a.population_id
LEFT JOIN tuning previous
       ON previous.agent_id = t.agent_id AND previous.generation = t.generation - 1
LEFT JOIN tuning parent_tuning
       ON parent_tuning.agent_id = a.parent_id
      AND parent_tuning.generation = t.generation - 1
      AND t.generation = a.born_generation
""",
    ),
    # Tuning effort per generation, new offspring ('first') apart from re-tuned survivors.
    (
        "tuning_effort",
        """
SELECT
    population,
    population_id,
    generation,
    kind,
    COUNT(*) AS phases,
    SUM(evaluations) AS evaluations,
    AVG(CAST(evaluations AS DOUBLE PRECISION)) AS mean_evaluations,
    AVG(CAST(best_evaluation AS DOUBLE PRECISION)) AS mean_best_evaluation,
    COUNT(gain) AS measured,
    SUM(CASE WHEN gain > 0 THEN 1 ELSE 0 END) AS improved,
    AVG(gain) AS mean_gain
FROM tuning_phase
GROUP BY population, population_id, generation, kind
""",
    ),
    # Per agent: its life in generations, tuning phases and evaluations, and its children.
    (
        "agent_life",
        """
SELECT
    p.name AS population,
    a.population_id,
    a.id AS agent_id,
    a.serial,
    a.status,
    a.born_generation,
    a.died_generation,
    COUNT(t.id) AS tuning_phases,
    COALESCE(SUM(t.evaluations), 0) AS evaluations,
    MAX(t.fitness) AS best_fitness,
    (SELECT COUNT(*) FROM agent c WHERE c.parent_id = a.id) AS children
FROM agent a
JOIN population p ON p.id = a.population_id
LEFT JOIN tuning t ON t.agent_id = a.id
GROUP BY p.name, a.population_id, a.id, a.serial, a.status, a.born_generation, a.died_generation
""",
    ),
    # One row per population: where it ended and what it cost.
    (
        "run_summary",
        """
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
    ),
]


def upgrade() -> None:
    for name, select in VIEWS:
        op.execute(f"CREATE VIEW {name} AS {select.strip()}")


def downgrade() -> None:
    for name, _ in reversed(VIEWS):
        op.execute(f"DROP VIEW {name}")
