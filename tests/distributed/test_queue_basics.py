"""The job queue's edges: its schema (migration 0007), one-line refusals on SQLite, SQLite
commands that never load procrastinate, `dxnn status` on the queue, and benchmark batches as one
job per run with the same rows as the local pool (a Flatland run too)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from run_snapshot import snapshot, world_snapshot
from sqlalchemy import inspect, text

from dxnn_db.store import VERSION_TABLE, open_store


@pytest.mark.parametrize(
    "command",
    [
        ["run", "xor", "--executor", "queue"],
        ["bench", "dpb", "--task", "dpb-nv", "--runs", "1", "--executor", "queue"],
        ["worker"],
    ],
)
def test_the_queue_on_sqlite_is_refused_in_one_line(dxnn, sqlite_url, command):
    result = dxnn(*command, "--db", sqlite_url)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "needs a PostgreSQL database" in result.stderr


def test_sqlite_commands_never_import_procrastinate(sqlite_url):
    script = textwrap.dedent(
        f"""
        import sys
        import dxnn_db, dxnn_db.evolution.generational, dxnn_db.evolution.experiments
        import dxnn_db.evolution.queue, dxnn_db.evolution.queue.status
        from dxnn_db.cli.main import main
        assert main(["run", "xor", "--name", "x", "--max-generations", "2", "--progress", "none",
                     "--db", "{sqlite_url}"]) == 0
        assert main(["status", "x", "--db", "{sqlite_url}"]) == 0
        loaded = [m for m in ("procrastinate", "psycopg") if m in sys.modules]
        print(loaded)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.postgres
def test_the_queue_schema_is_its_own_and_installed_once(postgres_url):
    store = open_store(postgres_url)
    tables = set(inspect(store.engine).get_table_names(schema="dxnn_queue"))
    assert tables == {
        "procrastinate_jobs",
        "procrastinate_events",
        "procrastinate_workers",
        "procrastinate_periodic_defers",
    }
    assert not [t for t in inspect(store.engine).get_table_names() if "procrastinate" in t]
    # Run again over an installed schema (as after a hand-made install): skipped, not failed.
    # (The later migrations go first, so that the upgrade after the downgrade makes them anew.)
    store.downgrade("0007")
    with store.engine.begin() as connection:
        connection.execute(text(f"UPDATE {VERSION_TABLE} SET version_num = '0006'"))
    assert store.upgrade("0007") == ("0006", "0007")
    # Down, the schema goes with its rows; up, it is back.
    store.downgrade("0006")
    assert not inspect(store.engine).get_table_names(schema="dxnn_queue")
    store.upgrade()
    assert len(inspect(store.engine).get_table_names(schema="dxnn_queue")) == 4
    store.dispose()


@pytest.mark.postgres
def test_status_on_the_queue_without_workers(dxnn, postgres_url):
    assert dxnn("init", "xor", "--name", "idle", "--db", postgres_url).returncode == 0
    result = dxnn("status", "idle", "--db", postgres_url)
    assert result.returncode == 0, result.stderr
    assert "queue: no jobs of this population" in result.stdout
    assert "workers: 0 live on this database" in result.stdout


@pytest.mark.postgres
@pytest.mark.slow
def test_a_batch_runs_one_job_per_run_with_the_local_rows(
    dxnn, postgres_url, module_postgres_url, workers, queue_env
):
    bench = ["bench", "dpb", "--task", "dpb-nv", "--runs", "3", "--seed", "2"]
    bench += ["--set", "population_size=4", "--set", "max_generations=2"]
    local = dxnn(*bench, "--workers", "1", "--db", module_postgres_url)
    assert local.returncode == 0, local.stderr
    group = workers(postgres_url, processes=2)
    group.wait_ready(2)
    queued = dxnn(*bench, "--executor", "queue", "--db", postgres_url, env=queue_env)
    assert queued.returncode == 0, queued.stderr
    assert "3 runs from seed 2" in queued.stdout
    ours, theirs = open_store(postgres_url), open_store(module_postgres_url)
    with ours.engine.connect() as connection:
        names = connection.execute(text("SELECT name FROM population ORDER BY name")).scalars()
        names = list(names)
        jobs = connection.execute(
            text("SELECT task_name, status FROM dxnn_queue.procrastinate_jobs")
        ).all()
    assert len(names) == 3
    assert sorted(jobs) == [("dxnn.run", "succeeded")] * 3
    for name in names:
        assert snapshot(ours, name) == snapshot(theirs, name)
    status = dxnn("status", names[0], "--db", postgres_url)
    assert "queue: 1 done" in status.stdout
    ours.dispose()
    theirs.dispose()


@pytest.mark.postgres
def test_a_steady_state_run_is_one_job_with_the_local_rows(
    dxnn, postgres_url, module_postgres_url, workers, queue_env
):
    run = ["run", "flatland-food", "--name", "world", "--seed", "3", "--progress", "none"]
    run += ["--set", "population_size=3", "--set", "max_evaluations=300"]
    local = dxnn(*run, "--db", module_postgres_url)
    assert local.returncode == 0, local.stderr
    workers(postgres_url).wait_ready()
    queued = dxnn(*run, "--executor", "queue", "--db", postgres_url, env=queue_env)
    assert queued.returncode == 0, queued.stderr
    assert "world runs as one job" in queued.stderr
    assert "world: stopped at the evaluation limit after 300 evaluations" in queued.stdout
    ours, theirs = open_store(postgres_url), open_store(module_postgres_url)
    with ours.engine.connect() as connection:
        jobs = connection.execute(
            text("SELECT task_name, status FROM dxnn_queue.procrastinate_jobs")
        ).all()
    assert jobs == [("dxnn.run", "succeeded")]
    assert world_snapshot(ours, "world") == world_snapshot(theirs, "world")
    ours.dispose()
    theirs.dispose()


@pytest.mark.postgres
def test_a_lost_server_outside_the_wait_ends_in_one_line(dxnn_inprocess, postgres_url, monkeypatch):
    """Between the waits (selection, mutation), a lost connection stops the run with one line
    naming the command that continues it."""
    from sqlalchemy.exc import OperationalError

    from dxnn_db.evolution import runs

    class Lost:
        def __init__(self, *args, **kwargs):
            self.name = "gone"

        def run(self):
            raise OperationalError("SELECT 1", {}, Exception("server closed the connection"))

    assert dxnn_inprocess("init", "xor", "--name", "gone", "--db", postgres_url).returncode == 0
    monkeypatch.setattr(runs, "make_driver", Lost)
    result = dxnn_inprocess("resume", "gone", "--progress", "none", "--db", postgres_url)
    assert result.returncode == 3  # a fault of the machine (docs/reliability.md)
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: lost the database ")
    assert (
        " (server closed the connection); nothing committed is lost: when it is back, continue "
        "with `dxnn resume gone" in result.stderr
    )
