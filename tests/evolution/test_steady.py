"""The steady-state driver (Flatland, spec §8): lives as evaluations, the dead pool, Augmented
Competition, co-evolution, statistics every 500 evaluations, and exact resume after SIGKILL."""

from __future__ import annotations

import math

import interrupting
import numpy as np
import pytest
from run_snapshot import world_snapshot
from sqlalchemy import select, text

from dxnn_db.analysis.check import check
from dxnn_db.config import resolve
from dxnn_db.evolution import steady
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.evolution.selection import Candidate, allotment_weights, draw_parent, pool_keep
from dxnn_db.models import Agent, Population
from dxnn_db.store import open_store

# A small, quick world: short lives (max age 800), few agents.
SMALL = ["population_size=3", "scape.world={max_age = 800}"]


def _run(store, scape="flatland-food", budget=700, seed=4, sets=(), name=None, on_event=None):
    config = resolve(scape, sets=[*SMALL, f"max_evaluations={budget}", *sets])
    name, _ = new_population(store, scape, config, name=name, seed=seed)
    summary = make_driver(store, name, on_event=on_event).run()
    return name, summary


def _rows(store, query: str, **params) -> list:
    with store.read() as session:
        return session.execute(text(query), params).all()


# --- the dead pool and the draw (hand-computed) -------------------------------------------------


def test_the_dead_pool_keeps_the_best_population_size():
    pool = [Candidate(s, f, n) for s, f, n in [(1, 3.0, 2), (2, 9.0, 5), (3, 3.0, 1), (4, 1.0, 1)]]
    kept, dropped = pool_keep(pool, 3)
    assert [c.serial for c in kept] == [2, 3, 1]  # ties: fewer neurons first
    assert [c.serial for c in dropped] == [4]


def test_allotments_are_the_papers_over_the_whole_pool():
    # sum f = 12, sum n = 6: AverageEnergyCost 2; allotted = round((f / 2) / n)
    pool = [Candidate(1, 8.0, 1), Candidate(2, 3.0, 3), Candidate(3, 1.0, 2)]
    assert allotment_weights(pool) == [4.0, 1.0, 0.0]  # 4, round(0.5) = 1 (half away), round(.25)
    draws = [draw_parent(pool, np.random.default_rng(s)).serial for s in range(4000)]
    assert draws.count(3) == 0
    assert abs(draws.count(1) / len(draws) - 0.8) < 0.03
    assert allotment_weights([Candidate(1, 0.0, 1), Candidate(2, 0.0, 4)]) == [1.0, 1.0]


# --- a run, read back from the database ---------------------------------------------------------


@pytest.fixture(scope="module")
def food(tmp_path_factory):
    store = open_store(f"sqlite:///{tmp_path_factory.mktemp('steady') / 'food.sqlite'}")
    events: list = []
    name, summary = _run(store, budget=1000, on_event=events.append)
    yield store, name, summary, events
    store.dispose()


def test_every_life_is_one_evaluation_and_its_fitness_is_alive_points_plus_plants(food):
    store, name, summary, _ = food
    lives = _rows(
        store, "SELECT evaluation, start_step, end_step, fitness, plants, cause FROM life"
    )
    assert (
        [row.evaluation for row in lives]
        == list(range(1, 1001))
        == list(range(1, summary.evaluations + 1))
    )
    for row in lives:
        lived = row.end_step - row.start_step  # the step of death included
        assert row.fitness == pytest.approx(min(lived, 1000) / 1000 + row.plants, abs=1e-12)
        assert row.cause in ("energy", "age")  # no predators in food gathering
        assert lived <= 800


def test_an_agent_dies_for_good_after_exactly_max_mistakes_non_improving_lives(food):
    store, *_ = food
    phases = _rows(
        store,
        "SELECT t.agent_id, t.generation, t.max_mistakes, t.evaluations, a.status "
        "FROM tuning t JOIN agent a ON a.id = t.agent_id",
    )
    retired = 0
    for agent_id, phase, max_mistakes, evaluations, _ in phases:
        fitness = [
            row.fitness
            for row in _rows(
                store,
                "SELECT fitness FROM life WHERE agent_id = :a AND phase = :g ORDER BY evaluation",
                a=agent_id,
                g=phase,
            )
        ]
        assert len(fitness) == evaluations
        ended = _rows(store, "SELECT count(*) FROM dead_pool WHERE agent_id = :a", a=agent_id)
        if not ended[0][0]:
            continue  # still living when the budget ran out
        best, attempt = -math.inf, 1  # the rim tuner's AttemptCounter, from the lives alone
        for k, f in enumerate(fitness):
            if f > best:
                best, attempt = f, 1
            elif k:
                attempt += 1
        assert attempt == max_mistakes  # the last life made it reach MaxMistakes
        retired += 1
    assert retired >= 10


def test_the_pool_holds_at_most_population_size_and_drops_the_lowest(food):
    store, *_ = food
    entries = _rows(
        store, "SELECT agent_id, fitness, entered_at, left_at, left_reason FROM dead_pool"
    )
    for at in sorted({e.entered_at for e in entries}):
        inside = [
            e for e in entries if e.entered_at <= at and (e.left_at is None or e.left_at > at)
        ]
        assert len(inside) <= 3
        dropped_now = [e for e in entries if e.left_at == at and e.left_reason == "dropped"]
        for gone in dropped_now:  # what stayed is at least as good as what was dropped
            assert all(e.fitness >= gone.fitness for e in inside)


def test_a_reentry_takes_the_parent_out_of_the_pool_and_tunes_it_anew(tmp_path, monkeypatch):
    monkeypatch.setattr(steady, "REENTRY", 1.0)  # every replacement is its parent
    store = open_store(f"sqlite:///{tmp_path / 'reentry.sqlite'}")
    name, _ = _run(store, budget=300)
    exits = _rows(store, "SELECT agent_id, left_at FROM dead_pool WHERE left_reason = 'reentered'")
    assert exits
    for agent_id, _ in exits:
        phases = _rows(store, "SELECT generation FROM tuning WHERE agent_id = :a", a=agent_id)
        lives = _rows(
            store, "SELECT DISTINCT phase FROM life WHERE agent_id = :a ORDER BY phase", a=agent_id
        )
        assert len(lives) >= 2 and [p for (p,) in lives][:2] == [0, 1]  # a second phase
        assert len(phases) >= 1
    born = _rows(store, "SELECT count(*) FROM agent WHERE parent_id IS NOT NULL")
    assert born[0][0] == 0  # no mutant was made
    store.dispose()


def test_statistics_every_500_evaluations_over_the_total_population_set(food):
    store, *_ = food
    stats = _rows(store, "SELECT evaluations, living, pool_size, diversity FROM world_stat")
    assert [s.evaluations for s in stats] == [500, 1000]
    assert all(s.living == 3 and 0 < s.pool_size <= 3 for s in stats)
    assert all(1 <= s.diversity <= s.living + s.pool_size for s in stats)


def test_the_run_keeps_every_invariant_and_its_mutants_have_lineage(food):
    store, name, *_ = food
    with store.read() as session:
        assert check(session) == []
        children = session.scalars(select(Agent).where(Agent.parent_id.is_not(None))).all()
    assert children and all(child.species == "prey" for child in children)
    operators = _rows(store, "SELECT DISTINCT operator FROM mutation")
    assert operators


def test_co_evolution_keeps_the_species_apart(tmp_path):
    store = open_store(f"sqlite:///{tmp_path / 'predprey.sqlite'}")
    name, _ = _run(store, scape="flatland-predprey", budget=600)
    pairs = _rows(
        store,
        "SELECT c.species, p.species FROM agent c JOIN agent p ON p.id = c.parent_id",
    )
    assert pairs and all(child == parent for child, parent in pairs)
    pools = _rows(
        store, "SELECT d.species, a.species FROM dead_pool d JOIN agent a ON a.id = d.agent_id"
    )
    assert {s for s, _ in pools} == {"prey", "predator"} and all(d == a for d, a in pools)
    stats = _rows(store, "SELECT evaluations, species, living FROM world_stat")
    assert sorted(stats) == [(e, s, 3) for e in (500, 600) for s in ("predator", "prey")]
    eaten = _rows(store, "SELECT count(*) FROM life WHERE cause = 'eaten'")
    assert eaten[0][0] >= 0
    store.dispose()


# --- exact resume after SIGKILL -----------------------------------------------------------------

RUN = ["--seed", "5", "--set", "max_evaluations=2200"] + [
    arg for s in SMALL for arg in ("--set", s)
]


def _killed(arguments: list[str], nth: int) -> bool:
    """Start `dxnn …`; after its first checkpoint, SIGKILL it at its nth replacement (inside
    that transaction: the test hook pauses there). True if killed before the end."""
    process = interrupting.start(arguments, pause="0.02")
    at = interrupting.nth("replacement", nth, after="checkpoint")
    watched = interrupting.watch(process, interrupting.kill(process), at=at)
    if not watched.killed:
        assert watched.returncode == 0, watched.stderr
    return watched.killed


def test_ten_sigkills_resume_to_the_uninterrupted_run_row_for_row(db_url, dxnn):
    whole = dxnn(
        "run", "flatland-food", "--name", "whole", *RUN, "--progress", "none", "--db", db_url
    )
    assert whole.returncode == 0, whole.stderr
    rng = np.random.default_rng(20261216)
    command = ["run", "flatland-food", "--name", "killed", *RUN, "--db", db_url]
    kills = 0
    while kills < 10:
        if not _killed(command, int(rng.integers(1, 6))):
            break
        kills += 1
        command = ["resume", "killed", "--db", db_url]
        store = open_store(db_url)
        with store.read() as session:
            assert check(session) == []  # consistent after every kill
        store.dispose()
    assert kills == 10, f"the run ended after {kills} kills"
    result = dxnn("resume", "killed", "--progress", "none", "--db", db_url)
    assert result.returncode == 0, result.stderr
    store = open_store(db_url)
    assert world_snapshot(store, "killed") == world_snapshot(store, "whole")
    with store.read() as session:
        population = session.scalars(select(Population).where(Population.name == "killed")).one()
        assert population.stage == "done" and population.evaluations == 2200
    store.dispose()


class _Crash(Exception):
    pass


def _crashed_and_resumed(store, sets, crash, budget, seed=4) -> None:
    """Run "crashed" until `crash(event)` raises _Crash (in a replacement's transaction: that one
    is rolled back, all before it kept), resume it, and compare it with the "whole" run."""
    whole, _ = _run(store, budget=budget, seed=seed, name="whole", sets=sets)
    with pytest.raises(_Crash):
        _run(store, budget=budget, seed=seed, name="crashed", sets=sets, on_event=crash)
    make_driver(store, "crashed").run()
    assert world_snapshot(store, "crashed") == world_snapshot(store, whole)


def test_a_crash_before_the_first_checkpoint_replays_from_the_seeds(sqlite_store):
    """The mutants made before the crash are in the rows; the restart starts the world anew with
    the seed agents only and reads the mutants back when it makes them again."""

    def crash(event):
        assert event["event"] != "checkpoint"
        if event["event"] == "replacement" and event["evaluations"] >= 60:
            raise _Crash

    _crashed_and_resumed(sqlite_store, [], crash, budget=300)


def test_a_world_of_neural_and_substrate_robots_resumes_after_a_crash_as_the_whole_run(
    sqlite_store,
):
    """Robots of both core types share the world; a crash after the first checkpoint and a
    restart end row for row as the uninterrupted run."""

    def crash(event):
        if event["event"] == "replacement" and event["evaluations"] >= 250:
            raise _Crash

    sets = ['core=["neural", "substrate"]']
    _crashed_and_resumed(sqlite_store, sets, crash, budget=400)
    kinds = {g.kind for g in world_snapshot(sqlite_store, "crashed")["genotypes"].values()}
    assert kinds == {"neural", "substrate"}


def test_a_restart_does_not_see_rows_rewritten_after_its_checkpoint(sqlite_store, monkeypatch):
    """A pool member re-enters and retires again between two checkpoints (its rows rewritten
    with the new phase's best), then the run crashes: the restart takes the pool member's
    parameters from the checkpoint, not from the rows."""
    reentered: dict[int, float] | None = None  # since the last checkpoint: serial -> fitness
    best: dict[int, float] = {}  # serial -> fitness at its last retirement
    armed = []

    def crash(event):
        nonlocal reentered
        if event["event"] == "checkpoint":
            reentered = {}
        elif event["event"] == "replacement":
            died, fitness = event["died"], event["fitness"]
            if armed:
                raise _Crash  # the re-entered agent's second retirement is committed
            if reentered is not None and fitness > reentered.get(died, math.inf):
                armed.append(died)  # it improved: its rows now hold other parameters
            best[died] = fitness
            if event["reentry"] and reentered is not None:
                reentered[event["serial"]] = best[event["serial"]]

    # Short tuning phases and checkpoints far apart: a whole phase fits between two.
    monkeypatch.setattr(steady, "CHECKPOINT_EVERY", steady.STAT_EVERY)
    # A run in which that happens before the budget (found with DXNN2's one-layer seed network).
    sets = ["base_max_mistakes=2", 'seed_layers="dxnn2"']
    _crashed_and_resumed(sqlite_store, sets, crash, budget=1000, seed=2)


def test_a_checkpoint_from_before_the_parameters_were_kept_still_resumes(sqlite_store):
    """Checkpoints written before they held each agent's parameters ("values") resume from the
    rows (as they did then) instead of failing with a KeyError."""
    from dxnn_db.models.world import WorldCheckpoint

    def crash(event):
        if event["event"] == "checkpoint" and event.get("evaluations", 0) >= 200:
            raise _Crash

    with pytest.raises(_Crash):
        _run(sqlite_store, budget=400, name="old", on_event=crash)
    with sqlite_store.transaction() as session:
        for checkpoint in session.scalars(select(WorldCheckpoint)):
            state = dict(checkpoint.state)
            state.pop("values")
            checkpoint.state = state
    summary = make_driver(sqlite_store, "old").run()
    assert summary.evaluations == 400
    with sqlite_store.read() as session:
        assert check(session) == []
