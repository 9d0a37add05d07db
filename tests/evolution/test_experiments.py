"""Batches: this process and its helpers take runs from one queue; any worker count gives the same
runs, and an error in any of them stops the batch with that error."""

from __future__ import annotations

import time

import pytest
from run_snapshot import snapshot
from sqlalchemy import text

from dxnn_db.config import resolve
from dxnn_db.errors import UserError
from dxnn_db.evolution import experiments
from dxnn_db.store import open_store

BATCH = experiments.Batch("xor", resolve("xor", sets=["max_generations=4"]), (1, 2, 3, 4, 5))


def _run(url: str, workers: int) -> dict:
    store = open_store(url)
    done = []
    experiments.run(store, BATCH, workers=workers, on_done=lambda s, _: done.append(s.name))
    assert sorted(done) == sorted(BATCH.names)  # each run reported once
    rows = {name: snapshot(store, name) for name in BATCH.names}
    store.dispose()
    return rows


def test_two_workers_give_the_runs_of_one(tmp_path):
    one = _run(f"sqlite:///{tmp_path / 'one.sqlite'}", 1)
    two = _run(f"sqlite:///{tmp_path / 'two.sqlite'}", 2)
    assert one == two


def test_an_error_in_any_run_stops_the_batch_with_it(tmp_path):
    url = f"sqlite:///{tmp_path / 'bad.sqlite'}"
    store = open_store(url)
    experiments.prepare(store, BATCH)
    with store.transaction() as session:  # a stored configuration edited into nonsense
        session.execute(
            text("UPDATE population SET config = :c WHERE name = :n"),
            {"c": '{"population_size": "many"}', "n": BATCH.name(4)},
        )
    with pytest.raises(UserError, match="population_size"):
        experiments.run(store, BATCH, workers=2)
    store.dispose()


def test_the_recorded_batches_of_a_task_are_its_own(tmp_path):
    """dpb-nv's name prefix also starts every dpb-nv-damped run's name."""
    store = open_store(f"sqlite:///{tmp_path / 'b.sqlite'}")
    nv = experiments.Batch("dpb-nv", resolve("dpb-nv"), (1, 2))
    damped = experiments.Batch("dpb-nv-damped", resolve("dpb-nv-damped"), (1, 2))
    for batch in (nv, damped):
        experiments.prepare(store, batch)
    with store.transaction() as session:
        session.execute(text("UPDATE population SET stage = 'done', outcome = 'solved'"))
    with store.read() as session:
        assert experiments.recorded_batches(session, "dpb-nv", "none") == [("defaults", nv.names)]
        assert [
            names for _, names in experiments.recorded_batches(session, "dpb-nv-damped", "x")
        ] == [damped.names]
        assert experiments.recorded_batches(session, "dpb-nv", nv.key) == []
    store.dispose()


def test_this_process_calls_on_idle_once_when_it_has_no_run_left_and_a_helper_has(
    tmp_path, monkeypatch
):
    """The caller's after-work (the plots' imports) can start while the last runs end."""
    from dxnn_db.models.populations import evaluations_of

    batch = experiments.Batch("xor", resolve("xor", sets=["max_generations=40"]), (1, 2, 3, 4))
    store = open_store(f"sqlite:///{tmp_path / 'idle.sqlite'}")
    experiments.prepare(store, batch)
    taken = []

    def first_waits_for_the_helper(store, name):
        # this process's runs are instant, but its first waits until a helper has begun one
        if not taken:
            deadline = time.monotonic() + 120
            while not evaluations_of(store, batch.names) and time.monotonic() < deadline:
                time.sleep(0.05)
        taken.append(name)
        return None, 0.0  # a stand-in (summary, seconds): only counted

    monkeypatch.setattr(experiments, "_run_one", first_waits_for_the_helper)
    idle = []
    results = list(experiments._results(store, batch.names, 2, (), lambda: idle.append(taken[:])))
    store.dispose()
    assert len(results) == len(batch.names)
    assert len(idle) == 1 and idle[0] == taken  # once, after this process's last run
    assert 1 <= len(taken) < len(batch.names)  # the helper still had one


def test_a_key_added_later_at_its_old_behaviour_leaves_stored_batch_names_as_they_were():
    """Batch names are a hash of the whole configuration; `mutation_operators` came after
    databases held batches, so at "paper" (what every run did before it) it is left out of the
    hash and the same command finds them again. The keys are those the code before the key
    gave (commit 3a04c41); another value is a batch of its own."""
    before = {"xor": "b6ddcc51", "dpb-v": "f793ff55", "boxes": "5b77d92e", "tmaze": "f135edd0"}
    assert {s: experiments.Batch(s, resolve(s), (1,)).key for s in before} == before
    book = resolve("xor", sets=['mutation_operators="book"'])
    assert experiments.Batch("xor", book, (1,)).key not in before.values()
