"""The steady-state ready queries (agent_lives, dead_pool_at) on a small Flatland run, on SQLite
and PostgreSQL, checked against the run's rows counted in Python."""

from __future__ import annotations

from collections import defaultdict

import pytest
from sqlalchemy import select

from dxnn_db.analysis.ready import run_ready
from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models import Agent
from dxnn_db.models.world import Life, PoolEntry

SMALL = ["population_size=3", "scape.world={max_age = 800}", "max_evaluations=600"]


@pytest.fixture
def run(store):
    """A small Flatland run, on SQLite and on PostgreSQL."""
    name, _ = new_population(store, "flatland-food", resolve("flatland-food", sets=SMALL), seed=3)
    make_driver(store, name).run()
    return store, name


def test_lives_per_agent_and_the_dead_pool_over_time(run):
    store, name = run
    with store.read() as session:
        rows = run_ready(session, "agent_lives", population=name)
        serial = dict(session.execute(select(Agent.id, Agent.serial)).all())
        lives = session.scalars(select(Life)).all()
    expected = defaultdict(list)
    for life in lives:
        expected[serial[life.agent_id]].append(life)
    assert [r["serial"] for r in rows] == sorted(expected)
    assert sum(r["lives"] for r in rows) == len(lives) == 600
    for row in rows:
        mine = expected[row["serial"]]
        assert row["lives"] == len(mine)
        assert row["best_life"] == max(life.fitness for life in mine)
        assert row["plants"] == sum(life.plants for life in mine)
        assert row["died_of_age"] + row["starved"] + row["eaten"] == len(mine)
        assert row["phases"] == max(life.phase for life in mine) + 1

    for evaluation in (350, 600):  # the dead pool as it stood
        with store.read() as session:
            rows = run_ready(session, "dead_pool_at", population=name, evaluation=evaluation)
            entries = session.scalars(select(PoolEntry)).all()
        members = {
            serial[e.agent_id]
            for e in entries
            if e.entered_at <= evaluation and (e.left_at is None or e.left_at > evaluation)
        }
        assert members and {r["serial"] for r in rows} == members
        assert len(rows) <= 3  # never more than PopulationSize
        assert [r["fitness"] for r in rows] == sorted((r["fitness"] for r in rows), reverse=True)


def test_a_population_named_like_a_number_is_found(store):
    """`-p population=2024` is a name, not the integer 2024 (which matches no text on SQLite)."""
    new_population(store, "xor", resolve("xor"), name="2024", seed=3)
    with store.read() as session:
        rows = run_ready(session, "lineage", population="2024", serial="0")
    assert [row["serial"] for row in rows] == [0]
