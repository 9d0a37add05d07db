"""Replaying a stored steady-state run (evolution/replay.py, `dxnn replay --run`): it lives the
stored lives again, from a kept checkpoint or from the start, writes nothing, and a run going on
beside it ends as it would have alone."""

from __future__ import annotations

import json

import pytest
from run_snapshot import world_snapshot
from sqlalchemy import text

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.replay import NOT_STORED, RUN_ENDED, Check, replay_run
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models.world_storage import WorldStorage
from dxnn_db.store import open_store

# A small, quick world (short lives, few agents) with short tuning phases, so that every stretch
# of the run has retirements, re-entries and newborns.
SETS = ["population_size=3", "scape.world={max_age = 400}", "base_max_mistakes=2"]
BUDGET = 600  # kept checkpoints: the first after 500 evaluations, and the last


def _new(store, name: str, budget: int = BUDGET) -> str:
    config = resolve("flatland-food", sets=[*SETS, f"max_evaluations={budget}"])
    return new_population(store, "flatland-food", config, name=name, seed=4)[0]


def _rows(store, query: str, **params) -> list[tuple]:
    with store.read() as session:
        return [tuple(row) for row in session.execute(text(query), params)]


def _population_id(store, name: str) -> int:
    return _rows(store, "SELECT id FROM population WHERE name = :n", n=name)[0][0]


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """A finished run "whole"; the same run again as "live", replayed by the test hook at its
    first checkpoint while it goes on; and a generational population "xor"."""
    path = tmp_path_factory.mktemp("replay") / "runs.sqlite"
    url = f"sqlite:///{path}"
    store = open_store(url)
    make_driver(store, _new(store, "whole")).run()
    seen = {}

    def replay_meanwhile(event):
        if event["event"] == "checkpoint" and not seen:
            seen["at"] = event["evaluations"]
            seen["replay"] = replay_run(store, "live", None, steps=10**6)
            seen["check"] = seen["replay"].check()  # against what the run had stored then

    make_driver(store, _new(store, "live"), on_event=replay_meanwhile).run()
    new_population(store, "xor", resolve("xor"), name="xor", seed=1)
    store.dispose()
    return url, seen


def test_a_replay_from_a_kept_checkpoint_lives_the_stored_lives(stored):
    url, _ = stored
    store = open_store(url)
    storage = WorldStorage(store, _population_id(store, "whole"))
    replay = replay_run(store, "whole", None, steps=10**6)  # default: the last kept before the end
    start = replay.start_evaluations
    assert 500 <= start < 600 and replay.at == BUDGET - 1
    assert replay.stopped == RUN_ENDED and replay.evaluations == BUDGET

    serial_of = dict(_rows(store, "SELECT id, serial FROM agent"))
    seen = [
        (serial_of[life["agent_id"]], life["fitness"], life["end_step"]) for life in replay.lives
    ]
    lives = _rows(
        store,
        "SELECT a.serial, l.fitness, l.end_step FROM life l JOIN agent a ON a.id = l.agent_id "
        "WHERE a.population_id = :p AND l.evaluation > :e ORDER BY l.evaluation",
        p=storage.population_id,
        e=start,
    )
    assert len(lives) == BUDGET - start and seen == lives
    assert replay.check() == Check(len(lives), len(lives), None)

    # The stretch crosses retirements whose replacements are newborns made after the
    # checkpoint (read back from their rows) that lived in it, and a re-entry.
    retired = _rows(
        store,
        "SELECT count(*) FROM dead_pool WHERE population_id = :p AND entered_at > :e",
        p=storage.population_id,
        e=start,
    )[0][0]
    newborns = {
        serial
        for (serial,) in _rows(
            store,
            "SELECT serial FROM agent WHERE population_id = :p AND born_generation > :e",
            p=storage.population_id,
            e=start,
        )
    }
    assert retired >= 3 and newborns and newborns <= {serial for serial, _, _ in seen}

    # And it ends in the world the run ended in, to the last bit.
    final = storage.kept_checkpoint(BUDGET)
    assert final.evaluations == BUDGET
    assert json.loads(json.dumps(replay.world.state())) == final.state["world"]
    store.dispose()


def test_a_replay_beside_a_live_run_starts_where_it_did_and_disturbs_nothing(stored):
    """At the live run's first checkpoint no kept one exists: the replay starts a new world with
    the seed agents (born with other weights than their rows now hold: those are the best of a
    phase since) and steps until the next newborn the run has not made yet."""
    url, seen = stored
    replay = seen["replay"]
    assert replay.start_evaluations == 0 and replay.start_step == 0
    assert replay.stopped == NOT_STORED
    then = seen["check"]
    assert then.faithful and then.compared == seen["at"] and then.replayed >= seen["at"]
    assert replay.check() == Check(then.replayed, then.replayed, None)  # stored since
    store = open_store(url)
    seeds_retired = _rows(
        store,
        "SELECT count(*) FROM dead_pool d JOIN agent a ON a.id = d.agent_id "
        "WHERE a.population_id = :p AND a.serial < 3 AND d.entered_at <= :e",
        p=_population_id(store, "live"),
        e=seen["at"],
    )[0][0]
    assert seeds_retired >= 1
    assert world_snapshot(store, "live") == world_snapshot(store, "whole")
    store.dispose()


class _Crash(Exception):
    pass


def test_a_crash_before_the_first_checkpoint_resumes_with_the_seeds_as_born(sqlite_store):
    """The start a replay shares with a resume: a seed that retired before the crash holds its
    best weights in its rows; the restart takes those it was born with from the run's seed."""
    make_driver(sqlite_store, _new(sqlite_store, "whole", budget=100)).run()

    def crash(event):
        assert event["event"] != "checkpoint"
        if event["event"] == "replacement" and event["evaluations"] >= 60:
            raise _Crash

    with pytest.raises(_Crash):
        make_driver(sqlite_store, _new(sqlite_store, "crashed", budget=100), on_event=crash).run()
    improved = _rows(
        sqlite_store,
        "SELECT count(*) FROM tuning t JOIN agent a ON a.id = t.agent_id "
        "WHERE a.population_id = :p AND a.serial < 3 AND t.best_evaluation > 1",
        p=_population_id(sqlite_store, "crashed"),
    )[0][0]
    assert improved >= 1  # its rows no longer hold the weights it was born with
    make_driver(sqlite_store, "crashed").run()
    assert world_snapshot(sqlite_store, "crashed") == world_snapshot(sqlite_store, "whole")
