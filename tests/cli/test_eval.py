"""`dxnn eval AGENT|FILE.json`: the task's test re-run on a stored or exported agent reproduces
the figures the run stored."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import select, update

from dxnn_db.models import Agent, Population, Synapse, Tuning
from dxnn_db.models.genome import Core


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """A solved dpb-v run (seed 1: generation 1) and a short xor run, in one database."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import new_population
    from dxnn_db.evolution.runs import make_driver
    from dxnn_db.store import open_store

    url = f"sqlite:///{tmp_path_factory.mktemp('eval') / 'runs.sqlite'}"
    store = open_store(url)
    for name, scape, sets in (
        ("pole", "dpb-v", ["max_generations=5"]),
        ("x", "xor", ["population_size=4", "max_generations=2"]),
    ):
        new_population(store, scape, resolve(scape, sets=sets), name=name, seed=1)
        make_driver(store, name).run()
    yield store, url
    store.dispose()


def _eval(dxnn_inprocess, *args):
    result = dxnn_inprocess("eval", *args, "--format", "json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_the_champion_of_a_solved_dpb_v_run_reproduces_its_stored_figures(
    solved, dxnn_inprocess, tmp_path
):
    store, url = solved
    with store.read() as session:
        population = session.scalars(select(Population).where(Population.name == "pole")).one()
        assert population.outcome == "solved"
        champion = session.scalars(
            select(Agent).where(
                Agent.population_id == population.id, Agent.serial == population.champion_serial
            )
        ).one()
        test = session.scalar(
            select(Tuning.champion_test).where(
                Tuning.agent_id == champion.id, Tuning.generation == population.generation
            )
        )
    result = _eval(dxnn_inprocess, "pole", "--db", url)
    assert result["agent"] == f"pole/{champion.serial}"
    assert result["fitness"] == champion.fitness == 100_000  # balanced the whole long run
    assert result["long_run"] == 100_000 and result["solved"] is True
    assert result["generalization"] == test["generalization"]  # the stored solution report
    assert result["reproduced"] == {"fitness": True, "generalization": True}
    by_serial = _eval(dxnn_inprocess, f"pole/{champion.serial}", "--db", url)
    assert by_serial == result
    text = dxnn_inprocess("eval", "pole", "--db", url)
    assert f"generalization: {test['generalization']} of 625 starts" in text.stdout
    assert "fitness as stored, generalization as stored" in text.stdout
    # The exported file gives the same figures, without the database.
    file = tmp_path / "pole.json"
    assert dxnn_inprocess("export", "pole", "-o", str(file), "--db", url).returncode == 0
    exported = _eval(dxnn_inprocess, str(file))
    for key in ("fitness", "long_run", "generalization", "solved"):
        assert exported[key] == result[key], key
    assert exported["reproduced"] == {"fitness": True}


def test_xor_prints_the_four_outputs_and_the_fitness_they_give(solved, dxnn_inprocess):
    store, url = solved
    result = _eval(dxnn_inprocess, "x", "--db", url)
    outputs = result["outputs"]
    assert [o["inputs"] for o in outputs] == [[-1, -1], [-1, 1], [1, -1], [1, 1]]
    assert [o["target"] for o in outputs] == [-1, 1, 1, -1]
    sse = sum((o["output"] - o["target"]) ** 2 for o in outputs)
    assert result["fitness"] == pytest.approx(1 / (sse + 1e-5), rel=1e-12)
    assert result["solved"] == all(abs(o["output"] - o["target"]) <= 0.5 for o in outputs)
    assert result["reproduced"] == {"fitness": True}
    text = dxnn_inprocess("eval", "x", "--db", url).stdout
    assert text.count(" -> ") == 4 and "target" in text


def test_an_agent_changed_after_its_run_is_not_reproduced(solved, dxnn_inprocess):
    store, url = solved
    result = _eval(dxnn_inprocess, "x/0", "--db", url)
    with store.transaction() as session:
        agent_id = session.scalar(
            select(Agent.id)
            .join(Population, Population.id == Agent.population_id)
            .where(Population.name == "x", Agent.serial == 0)
        )
        core = session.scalar(select(Core.id).where(Core.agent_id == agent_id))
        synapse = session.scalars(select(Synapse).where(Synapse.core_id == core).limit(1)).one()
        old = list(synapse.weights)
        session.execute(
            update(Synapse).where(Synapse.id == synapse.id).values(weights=[w + 1.0 for w in old])
        )
    try:
        changed = dxnn_inprocess("eval", "x/0", "--db", url)
        assert changed.returncode == 1 and "fitness DIFFERS" in changed.stdout, changed
        assert f"'fitness': {result['fitness']}" in changed.stdout  # the stored figure shown
    finally:
        with store.transaction() as session:
            session.execute(update(Synapse).where(Synapse.id == synapse.id).values(weights=old))


def test_bad_subjects_are_one_line(solved, dxnn_inprocess, tmp_path):
    store, url = solved
    init = dxnn_inprocess("init", "flatland-food", "--name", "w", "--db", url)
    assert init.returncode == 0, init.stderr
    broken = tmp_path / "broken.json"
    broken.write_text("{")
    for args, problem in (
        (["nobody", "--db", url], "no population named 'nobody'"),
        (["x/999", "--db", url], "no agent with serial 999"),
        ([str(tmp_path / "missing.json")], "missing.json"),
        ([str(broken)], "broken.json"),
        (["w", "--db", url], "shared world"),
        (["x", "--set", "population_size=3", "--db", url], "--set applies to a genotype file"),
    ):
        result = dxnn_inprocess("eval", *args)
        assert result.returncode == 2, (args, result)
        assert result.stderr.count("\n") == 1 and problem in result.stderr, (args, result.stderr)
