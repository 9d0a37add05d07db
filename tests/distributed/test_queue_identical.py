"""Exactly once, same result: a seeded run through the job queue leaves the database row for row
as the local pool does, with one `dxnn worker` process and with four, one agent per job or
several, in lockstep groups of one agent or more."""

from __future__ import annotations

import re

import pytest
from run_snapshot import snapshot
from sqlalchemy import text

from dxnn_db.config import resolve
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import new_population
from dxnn_db.store import open_store

pytestmark = [pytest.mark.postgres, pytest.mark.slow]

# (scape, settings, agents per job): one agent per job; jobs of two lockstep groups of two;
# a solved run whose generation is one lockstep group (and one job); a population of neural and
# substrate agents.
CASES = [
    ("xor", ["population_size=6", "max_generations=5", "lockstep_group=1"], 1),
    ("dpb-nv", ["population_size=5", "max_generations=3", "lockstep_group=2"], 3),
    ("xor", ["population_size=6", "max_generations=30"], 1),
    ("dpb-nv", ["population_size=6", "max_generations=3", 'core=["neural", "substrate"]'], 2),
]
SEED = 11


def _run(store, name: str, case: tuple, executor: str, monkeypatch) -> None:
    scape, sets, per_job = case
    monkeypatch.setenv("DXNN_QUEUE_AGENTS_PER_JOB", str(per_job))
    new_population(store, scape, resolve(scape, sets=sets), name=name, seed=SEED)
    GenerationalDriver(store, name, executor=executor).run()


def test_local_pool_one_worker_and_four_workers_write_the_same_rows(
    module_postgres_url, workers, queue_env, monkeypatch
):
    store = open_store(module_postgres_url)
    for i, case in enumerate(CASES):
        _run(store, f"local-{i}", case, "local", monkeypatch)
    logs = []
    for count in (1, 4):
        group = workers(module_postgres_url, processes=count)
        group.wait_ready(count)
        for i, case in enumerate(CASES):
            _run(store, f"queue{count}-{i}", case, "queue", monkeypatch)
        assert group.stop() == 0
        logs.append(group.text())
    for i in range(len(CASES)):
        expected = snapshot(store, f"local-{i}")
        assert snapshot(store, f"queue1-{i}") == expected
        assert snapshot(store, f"queue4-{i}") == expected

    # Every job did its work once: none failed, none had to be retried, and the tuning rows
    # are exactly what the jobs were for (chunks of `per_job` agents).
    with store.engine.connect() as connection:
        statuses = dict(
            connection.execute(
                text("SELECT status, count(*) FROM dxnn_queue.procrastinate_jobs GROUP BY 1")
            ).all()
        )
        assert set(statuses) == {"succeeded"}, statuses
        retried = connection.execute(
            text("SELECT count(*) FROM dxnn_queue.procrastinate_jobs WHERE attempts <> 1")
        ).scalar()
        assert retried == 0
    # The four processes shared the work.
    four = {m.group(1) for m in re.finditer(r" (\S+:\d+) job \d+: ", logs[1])}
    assert len(four) >= 2, logs[1]
    store.dispose()
