"""The shipped views and ready queries, on real runs, against what Python computes from the tables.

One database per back end holds two finished XOR runs: one keeping every genotype, one pruning
the dead ones (retain_dead_genotypes = false), so every view is checked per population and with
missing genotypes. Each test computes its view's rows from the ORM rows and compares them all,
column by column. The runs are made once per module (a run per test would take minutes).
"""

from __future__ import annotations

import math
import re
import statistics
import uuid
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import func, inspect, select, text

import dxnn_db
from dxnn_db.analysis.queries import lineage
from dxnn_db.analysis.ready import QUERIES, VIEWS, lineage_steps, run_ready
from dxnn_db.analysis.sql import run_sql
from dxnn_db.models import Agent, Core, GenerationStat, Mutation, Population, Synapse, Tuning
from dxnn_db.store import open_store

# Named as `dxnn run xor` would name them, so the queries of docs/queries.md run here too.
RUNS = {
    "xor-1": {"seed": 7},
    "xor-2": {"seed": 8, "retain_dead_genotypes": False, "max_generations": 6},
}
DOCS = Path(__file__).resolve().parents[2] / "docs" / "queries.md"


@dataclass
class Tables:
    """Every row the views read, loaded through the ORM."""

    populations: dict[int, Population]
    agents: dict[int, Agent]
    tunings: dict[tuple[int, int], Tuning]  # (agent id, generation)
    mutations: list[Mutation]
    synapses: dict[int, int]  # agent id -> synapse count, for agents that still have a genotype
    cores: dict[int, Core]  # agent id -> core
    stats: list[GenerationStat]

    def name(self, agent: Agent) -> str:
        return self.populations[agent.population_id].name

    def tuning(self, agent_id: int | None, generation: int) -> Tuning | None:
        return self.tunings.get((agent_id, generation))

    def fitness(self, agent_id: int | None, generation: int) -> float | None:
        found = self.tuning(agent_id, generation)
        return None if found is None else found.fitness

    def operators(self, agent_id: int) -> list[Mutation]:
        return [m for m in self.mutations if m.agent_id == agent_id]

    def ancestors(self, agent: Agent) -> list[tuple[int, Agent]]:
        """(depth, agent) from the agent itself (0) up to its founder."""
        line, depth = [], 0
        while agent is not None:
            line.append((depth, agent))
            agent = self.agents.get(agent.parent_id)
            depth += 1
        return line


@dataclass
class Run:
    store: Any
    url: str
    tables: Tables


def _load(store) -> Tables:
    with store.read() as session:
        counts = dict(
            session.execute(
                select(Core.agent_id, func.count(Synapse.id))
                .outerjoin(Synapse, Synapse.core_id == Core.id)
                .group_by(Core.agent_id)
            ).all()
        )
        return Tables(
            populations={p.id: p for p in session.scalars(select(Population))},
            agents={a.id: a for a in session.scalars(select(Agent))},
            tunings={(t.agent_id, t.generation): t for t in session.scalars(select(Tuning))},
            mutations=list(session.scalars(select(Mutation).order_by(Mutation.id))),
            synapses=counts,
            cores={c.agent_id: c for c in session.scalars(select(Core))},
            stats=list(session.scalars(select(GenerationStat))),
        )


@pytest.fixture(
    scope="module", params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)]
)
def run(request, tmp_path_factory):
    """conftest's db_url, once per module: a fresh database per back end with both runs."""
    database = None
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('queries') / 'runs.sqlite'}"
    else:
        admin = request.getfixturevalue("postgres_admin")
        database = f"dxnn_test_{uuid.uuid4().hex[:16]}"
        with admin.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{database}"'))
        url = admin.url.set(database=database).render_as_string(hide_password=False)
    for name, settings in RUNS.items():
        dxnn_db.evolve("xor", db=url, name=name, **settings)
    store = open_store(url)
    yield Run(store, url, _load(store))
    store.dispose()
    if database is not None:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{database}" WITH (FORCE)'))


def view(run: Run, name: str) -> list[dict[str, Any]]:
    with run.store.read() as session:
        return [dict(row) for row in session.execute(text(f"SELECT * FROM {name}")).mappings()]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def assert_rows(actual: list[dict], expected: list[dict], key: tuple[str, ...]) -> None:
    """Same rows (by key), same columns, same values (floats to 1e-9)."""
    got = {tuple(row[k] for k in key): row for row in actual}
    want = {tuple(row[k] for k in key): row for row in expected}
    assert len(got) == len(actual), "the key is not unique in the view"
    assert sorted(got) == sorted(want)
    for k, row in want.items():
        assert set(got[k]) == set(row), k
        wrong = {c: (got[k][c], v) for c, v in row.items() if not _same(got[k][c], v)}
        assert not wrong, (k, wrong)


def _mean(values: list[float]) -> float | None:
    return statistics.fmean(values) if values else None


def _kinds(kinds) -> str | None:
    """Several cores' kinds in one word, as migration 0011's views give it: theirs when all
    the known ones agree, 'mixed' when they do not, None when none is known."""
    known = {k for k in kinds if k is not None}
    return None if not known else known.pop() if len(known) == 1 else "mixed"


def _kind(t: Tables, agent_id: int) -> str | None:
    core = t.cores.get(agent_id)
    return None if core is None else core.kind


# --- the views -----------------------------------------------------------------------------------


def test_the_listed_views_are_the_views_in_the_database(run):
    with run.store.engine.connect() as connection:
        assert set(inspect(connection).get_view_names()) == set(VIEWS)


def expected_ancestry(t: Tables) -> list[dict]:
    return [
        {
            "population": t.name(agent),
            "population_id": agent.population_id,
            "agent_id": agent.id,
            "serial": agent.serial,
            "depth": depth,
            "ancestor_id": ancestor.id,
            "ancestor_serial": ancestor.serial,
            "ancestor_born_generation": ancestor.born_generation,
        }
        for agent in t.agents.values()
        for depth, ancestor in t.ancestors(agent)
    ]


def test_agent_ancestry_is_every_agent_with_each_ancestor(run):
    rows = view(run, "agent_ancestry")
    assert_rows(rows, expected_ancestry(run.tables), ("agent_id", "depth"))
    assert max(r["depth"] for r in rows) >= 3  # real lineages, not just seeds


def test_descendant_count(run):
    t = run.tables
    below: dict[int, list[dict]] = defaultdict(list)
    for row in expected_ancestry(t):
        if row["depth"] > 0:
            below[row["ancestor_id"]].append(row)
    expected = []
    for agent in t.agents.values():
        family = below[agent.id]
        expected.append(
            {
                "population": t.name(agent),
                "population_id": agent.population_id,
                "agent_id": agent.id,
                "serial": agent.serial,
                "born_generation": agent.born_generation,
                "children": sum(1 for r in family if r["depth"] == 1),
                "descendants": len(family),
                "alive_descendants": sum(
                    1 for r in family if t.agents[r["agent_id"]].status == "alive"
                ),
                "deepest": max((r["depth"] for r in family), default=0),
                "last_born_generation": max(
                    (t.agents[r["agent_id"]].born_generation for r in family), default=None
                ),
            }
        )
    assert_rows(view(run, "descendant_count"), expected, ("agent_id",))


def expected_species(t: Tables) -> list[dict]:
    groups: dict[tuple, list[tuple[Agent, Tuning]]] = defaultdict(list)
    for (agent_id, generation), tuning in t.tunings.items():
        agent = t.agents[agent_id]
        groups[(agent.population_id, generation, agent.fingerprint)].append((agent, tuning))
    return [
        {
            "population": t.populations[population_id].name,
            "population_id": population_id,
            "generation": generation,
            "fingerprint": fingerprint,
            "agents": len(members),
            "neurons": max(a.neuron_count for a, _ in members),
            "best_fitness": max(tu.fitness for _, tu in members),
            "mean_fitness": _mean([tu.fitness for _, tu in members]),
            "first_serial": min(a.serial for a, _ in members),
            "core_kind": max(
                (k for a, _ in members if (k := _kind(t, a.id)) is not None), default=None
            ),
        }
        for (population_id, generation, fingerprint), members in groups.items()
    ]


def test_species_size_is_agents_per_fingerprint_per_generation(run):
    rows = view(run, "species_size")
    assert_rows(rows, expected_species(run.tables), ("population_id", "generation", "fingerprint"))
    # a fingerprint fixes the neuron count: a species never mixes sizes
    assert all(f"neurons={r['neurons']} " in r["fingerprint"] for r in rows)


def test_generation_diversity_is_the_generation_statistics(run):
    t = run.tables
    by_generation: dict[tuple[int, int], list[dict]] = defaultdict(list)
    for species in expected_species(t):
        by_generation[(species["population_id"], species["generation"])].append(species)
    expected = [
        {
            "population": t.populations[population_id].name,
            "population_id": population_id,
            "generation": generation,
            "agents": sum(s["agents"] for s in group),
            "species": len(group),
            "largest_species": max(s["agents"] for s in group),
            "singletons": sum(1 for s in group if s["agents"] == 1),
            "mean_neurons": sum(s["agents"] * s["neurons"] for s in group)
            / sum(s["agents"] for s in group),
            "max_neurons": max(s["neurons"] for s in group),
            "core_kind": _kinds(s["core_kind"] for s in group),
        }
        for (population_id, generation), group in by_generation.items()
    ]
    rows = view(run, "generation_diversity")
    assert_rows(rows, expected, ("population_id", "generation"))
    # and they agree with what the driver recorded for each generation
    recorded = {(s.population_id, s.generation): s for s in t.stats}
    assert set(recorded) == {(r["population_id"], r["generation"]) for r in rows}
    for row in rows:
        stat = recorded[(row["population_id"], row["generation"])]
        assert (row["species"], row["agents"]) == (stat.diversity, stat.population_size)
        assert math.isclose(row["mean_neurons"], stat.mean_neurons)


def expected_gains(t: Tables) -> list[dict]:
    rows = []
    for child in t.agents.values():
        parent = t.agents.get(child.parent_id)
        if parent is None:
            continue
        before = t.fitness(parent.id, child.born_generation - 1)
        after = t.fitness(child.id, child.born_generation)
        rows.append(
            {
                "population": t.name(child),
                "population_id": child.population_id,
                "agent_id": child.id,
                "serial": child.serial,
                "parent_serial": parent.serial,
                "born_generation": child.born_generation,
                "parent_fitness": before,
                "fitness": after,
                "gain": None if before is None or after is None else after - before,
                "neuron_change": child.neuron_count - parent.neuron_count,
                "operators": len(t.operators(child.id)),
            }
        )
    return rows


def test_offspring_gain_compares_a_child_with_its_parent_when_cloned(run):
    expected = expected_gains(run.tables)
    assert_rows(view(run, "offspring_gain"), expected, ("agent_id",))
    # every offspring was tuned in its first generation, from a parent tuned the one before
    assert expected and all(row["gain"] is not None for row in expected)


def test_operator_effect(run):
    t = run.tables
    per_operator: dict[tuple[int, str], list[dict]] = defaultdict(list)
    for gain in expected_gains(t):
        for operator in {m.operator for m in t.operators(gain["agent_id"])}:
            per_operator[(gain["population_id"], operator)].append(gain)
    expected = []
    for (population_id, operator), children in per_operator.items():
        measured = [c["gain"] for c in children if c["gain"] is not None]
        alone = [c for c in children if c["operators"] == 1]
        expected.append(
            {
                "population": t.populations[population_id].name,
                "population_id": population_id,
                "operator": operator,
                "children": len(children),
                "measured": len(measured),
                "improved": sum(1 for g in measured if g > 0),
                "mean_gain": _mean(measured),
                "alone": len(alone),
                "mean_gain_alone": _mean([c["gain"] for c in alone if c["gain"] is not None]),
            }
        )
    rows = view(run, "operator_effect")
    assert_rows(rows, expected, ("population_id", "operator"))
    assert {r["operator"] for r in rows} >= {"add_neuron", "add_link"}


def test_operator_usage(run):
    t = run.tables
    groups: dict[tuple, list[Mutation]] = defaultdict(list)
    for m in t.mutations:
        agent = t.agents[m.agent_id]
        groups[(agent.population_id, agent.born_generation, m.operator)].append(m)
    expected = [
        {
            "population": t.populations[population_id].name,
            "population_id": population_id,
            "generation": generation,
            "operator": operator,
            "applied": len(applied),
            "children": len({m.agent_id for m in applied}),
        }
        for (population_id, generation, operator), applied in groups.items()
    ]
    assert_rows(view(run, "operator_usage"), expected, ("population_id", "generation", "operator"))


def test_champion_line_is_the_champions_ancestors_with_their_sizes(run):
    t = run.tables
    expected = []
    for population in t.populations.values():
        champion = next(
            a
            for a in t.agents.values()
            if a.population_id == population.id and a.serial == population.champion_serial
        )
        for depth, agent in t.ancestors(champion):
            core = t.cores.get(agent.id)
            expected.append(
                {
                    "population": population.name,
                    "population_id": population.id,
                    "champion_serial": champion.serial,
                    "depth": depth,
                    "serial": agent.serial,
                    "born_generation": agent.born_generation,
                    "fitness": t.fitness(agent.id, agent.born_generation),
                    "neurons": agent.neuron_count,
                    "synapses": t.synapses.get(agent.id),
                    "core_generation": None if core is None else core.generation,
                    "fingerprint": agent.fingerprint,
                    "operators": len(t.operators(agent.id)),
                    "core_kind": _kind(t, agent.id),
                }
            )
    rows = view(run, "champion_line")
    assert_rows(rows, expected, ("population_id", "depth"))
    pruned = [r for r in rows if r["population"] == "xor-2" and r["depth"] > 0]
    assert any(r["synapses"] is None for r in pruned)  # dead ancestors lost their genotype
    assert all(r["synapses"] is not None for r in rows if r["population"] == "xor-1")


def test_lineage_survival_is_how_long_each_founders_family_lasted(run):
    t = run.tables
    last_tuned: dict[int, int] = {}
    for agent_id, generation in t.tunings:
        last_tuned[agent_id] = max(generation, last_tuned.get(agent_id, generation))
    clades: dict[int, list[Agent]] = defaultdict(list)
    for agent in t.agents.values():
        clades[t.ancestors(agent)[-1][1].id].append(agent)
    expected = []
    for founder_id, members in clades.items():
        founder = t.agents[founder_id]
        population = t.populations[founder.population_id]
        last = max((last_tuned[a.id] for a in members if a.id in last_tuned), default=None)
        expected.append(
            {
                "population": population.name,
                "population_id": population.id,
                "founder_id": founder.id,
                "founder_serial": founder.serial,
                "born_generation": founder.born_generation,
                "descendants": len(members) - 1,
                "alive": sum(1 for a in members if a.status == "alive"),
                "last_generation": last,
                "generations_lasted": None if last is None else last - founder.born_generation + 1,
                "holds_champion": sum(1 for a in members if a.serial == population.champion_serial),
            }
        )
    rows = view(run, "lineage_survival")
    assert_rows(rows, expected, ("founder_id",))
    for name in RUNS:  # exactly one founder per run holds the champion, and it is still alive
        holders = [r for r in rows if r["population"] == name and r["holds_champion"]]
        assert len(holders) == 1 and holders[0]["alive"] > 0


def expected_phases(t: Tables) -> list[dict]:
    rows = []
    for (agent_id, generation), tuning in t.tunings.items():
        agent = t.agents[agent_id]
        first = generation == agent.born_generation
        start = t.fitness(agent_id, generation - 1)
        if start is None and first:
            start = t.fitness(agent.parent_id, generation - 1)
        rows.append(
            {
                "population": t.name(agent),
                "population_id": agent.population_id,
                "agent_id": agent_id,
                "serial": agent.serial,
                "generation": generation,
                "kind": "first" if first else "retune",
                "start_fitness": start,
                "fitness": tuning.fitness,
                "gain": None if start is None else tuning.fitness - start,
                "evaluations": tuning.evaluations,
                "best_evaluation": tuning.best_evaluation,
                "goal_evaluation": tuning.goal_evaluation,
                "wall_time": tuning.wall_time,
            }
        )
    return rows


def test_tuning_phase(run):
    expected = expected_phases(run.tables)
    assert_rows(view(run, "tuning_phase"), expected, ("agent_id", "generation"))
    assert {r["kind"] for r in expected} == {"first", "retune"}


def test_tuning_effort(run):
    t = run.tables
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for phase in expected_phases(t):
        groups[(phase["population_id"], phase["generation"], phase["kind"])].append(phase)
    expected = []
    for (population_id, generation, kind), phases in groups.items():
        gains = [p["gain"] for p in phases if p["gain"] is not None]
        bests = [p["best_evaluation"] for p in phases if p["best_evaluation"] is not None]
        expected.append(
            {
                "population": t.populations[population_id].name,
                "population_id": population_id,
                "generation": generation,
                "kind": kind,
                "phases": len(phases),
                "evaluations": sum(p["evaluations"] for p in phases),
                "mean_evaluations": _mean([p["evaluations"] for p in phases]),
                "mean_best_evaluation": _mean(bests),
                "measured": len(gains),
                "improved": sum(1 for g in gains if g > 0),
                "mean_gain": _mean(gains),
            }
        )
    rows = view(run, "tuning_effort")
    assert_rows(rows, expected, ("population_id", "generation", "kind"))


def test_agent_life(run):
    t = run.tables
    expected = []
    for agent in t.agents.values():
        phases = [tu for (agent_id, _), tu in t.tunings.items() if agent_id == agent.id]
        expected.append(
            {
                "population": t.name(agent),
                "population_id": agent.population_id,
                "agent_id": agent.id,
                "serial": agent.serial,
                "status": agent.status,
                "born_generation": agent.born_generation,
                "died_generation": agent.died_generation,
                "tuning_phases": len(phases),
                "evaluations": sum(tu.evaluations for tu in phases),
                "best_fitness": max((tu.fitness for tu in phases), default=None),
                "children": sum(1 for a in t.agents.values() if a.parent_id == agent.id),
            }
        )
    rows = view(run, "agent_life")
    assert_rows(rows, expected, ("agent_id",))
    # the agent row's own running total agrees with its tuning phases
    assert all(r["evaluations"] == t.agents[r["agent_id"]].evaluations for r in rows)


def test_run_summary(run):
    t = run.tables
    expected = []
    for p in t.populations.values():
        agents = [a for a in t.agents.values() if a.population_id == p.id]
        ids = {a.id for a in agents}
        phases = [tu for (agent_id, _), tu in t.tunings.items() if agent_id in ids]
        champion = next(a for a in agents if a.serial == p.champion_serial)
        expected.append(
            {
                "population": p.name,
                "population_id": p.id,
                "scape": p.scape,
                "seed": p.seed,
                "stage": p.stage,
                "outcome": p.outcome,
                "generation": p.generation,
                "evaluations": p.evaluations,
                "evaluations_performed": sum(tu.evaluations for tu in phases),
                "tuning_phases": len(phases),
                "agents": len(agents),
                "alive": sum(1 for a in agents if a.status == "alive"),
                "champion_serial": p.champion_serial,
                "champion_fitness": champion.fitness,
                "champion_neurons": champion.neuron_count,
                "tuning_seconds": sum(s.wall_time for s in t.stats if s.population_id == p.id),
                "core_kind": _kinds(_kind(t, a.id) for a in agents),
                "champion_core_kind": _kind(t, champion.id),
            }
        )
    assert_rows(view(run, "run_summary"), expected, ("population",))


# --- ready queries -------------------------------------------------------------------------------


def _deepest(t: Tables, population: str) -> Agent:
    agents = [a for a in t.agents.values() if t.name(a) == population]
    return max(agents, key=lambda a: (len(t.ancestors(a)), -a.serial))


def test_ready_lineage_is_the_parent_chain_with_history(run):
    t = run.tables
    agent = _deepest(t, "xor-1")
    with run.store.read() as session:
        steps = lineage_steps(session, "xor-1", agent.serial)
        chain = lineage(session, agent.id)
    assert [s["serial"] for s in steps] == [a.serial for a in chain]
    assert [s["depth"] for s in steps] == list(range(len(chain) - 1, -1, -1))
    gains = {row["agent_id"]: row["gain"] for row in expected_gains(t)}
    for step, parent, child in zip(steps[1:], chain, chain[1:], strict=False):
        assert step["parent_serial"] == parent.serial
        assert step["operators"] == [m.operator for m in t.operators(child.id)]
        assert _same(step["gain"], gains[child.id])
        assert step["synapses"] == t.synapses[child.id]
    assert steps[0]["operators"] == [] and steps[0]["gain"] is None


def test_ready_descendants_and_common_ancestor(run):
    t = run.tables
    agent = _deepest(t, "xor-1")
    founder = t.ancestors(agent)[-1][1]
    with run.store.read() as session:
        below = run_ready(session, "descendants", population="xor-1", serial=founder.serial)
        ancestor = run_ready(
            session, "common_ancestor", population="xor-1", serial=agent.serial, other=agent.serial
        )
        cousins = run_ready(
            session,
            "common_ancestor",
            population="xor-1",
            serial=agent.serial,
            other=t.agents[agent.parent_id].serial,
        )
    expected = {
        row["serial"]: row["depth"]
        for row in expected_ancestry(t)
        if row["ancestor_id"] == founder.id and row["depth"] > 0
    }
    assert {r["serial"]: r["depth"] for r in below} == expected
    assert [r["born_generation"] for r in below] == sorted(r["born_generation"] for r in below)
    assert ancestor[0]["serial"] == agent.serial and ancestor[0]["generations_from_other"] == 0
    assert (cousins[0]["serial"], cousins[0]["generations_from_serial"]) == (
        t.agents[agent.parent_id].serial,
        1,
    )


def test_ready_family_is_the_agents_alive_in_the_last_generations(run):
    t = run.tables
    population = next(p for p in t.populations.values() if p.name == "xor-1")
    last = population.generation
    with run.store.read() as session:
        rows = run_ready(session, "family", population="xor-1", generations=3)
    alive_in_window = {
        a.serial
        for a in t.agents.values()
        if a.population_id == population.id
        and any(t.tuning(a.id, g) for g in range(last - 2, last + 1))
    }
    assert {r["serial"] for r in rows} == alive_in_window


def test_every_ready_query_names_its_parameters_in_its_sql():
    for query in QUERIES.values():
        for parameter in query.parameters:
            assert f":{parameter}" in query.sql, (query.name, parameter)


# --- docs/queries.md ------------------------------------------------------------------------------


def _load_migration(name: str = "0005_queries"):
    import importlib.util

    path = DOCS.parents[1] / "migrations" / "versions" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"migration_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_view_and_ready_query_is_documented_with_its_sql():
    page = DOCS.read_text()
    newest = dict(_load_migration().VIEWS)  # each view's newest definition
    newest.update(_load_migration("0011_core_kind_views").VIEWS)
    for name, select_sql in newest.items():
        assert f"CREATE VIEW {name} AS\n{select_sql.strip()}\n```" in page, name
    overview = _load_migration("0009_substrate").AGENT_OVERVIEW  # its newest definition
    assert f"CREATE VIEW agent_overview AS\n{overview.strip()}\n```" in page
    for query in QUERIES.values():
        assert f"dxnn sql {query.name} -p" in page and query.sql.strip() in page, query.name
    assert set(re.findall(r"^### `(\w+)`", page, re.MULTILINE)) == set(VIEWS) | set(QUERIES)


def test_the_documented_queries_run_and_find_rows(run):
    page = re.sub(r"<details>.*?</details>", "", DOCS.read_text(), flags=re.DOTALL)
    blocks = re.findall(r"```sql\n(.*?)```", page, re.DOTALL)
    assert len(blocks) == len(VIEWS)
    for sql in blocks:
        result = run_sql(run.url, sql)
        if "'xor-1'" in sql or "WHERE" not in sql:
            assert result.rows, sql


def test_downgrade_drops_the_views_and_upgrade_brings_them_back(db_url):
    store = open_store(db_url)
    store.downgrade("0004")
    assert set(inspect(store.engine).get_view_names()) == {"agent_overview"}
    store.upgrade()
    assert set(inspect(store.engine).get_view_names()) == set(VIEWS)
    store.dispose()
