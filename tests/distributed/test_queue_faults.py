"""Faults on a real PostgreSQL server, each ending in the database an uninterrupted local run
writes: a worker SIGKILLed mid-job, a worker stopped with Ctrl-C, the coordinator SIGKILLed, the
server stopped and started mid-run, a worker refusing the jobs of another dxnn_db version."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from run_snapshot import snapshot
from sqlalchemy import text

from dxnn_db.config import resolve
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import new_population
from dxnn_db.store import open_store

pytestmark = [pytest.mark.postgres, pytest.mark.slow]

# One agent per lockstep group, so each agent is a job of its own.
SETS = ["population_size=5", "max_generations=4", "lockstep_group=1"]
RUN = ["--seed", "5", *[a for s in SETS for a in ("--set", s)]]
JOBS = "dxnn_queue.procrastinate_jobs"


def _reference(store, name: str = "whole") -> dict:
    new_population(store, "xor", resolve("xor", sets=SETS), name=name, seed=5)
    GenerationalDriver(store, name).run()
    return snapshot(store, name)


def _coordinator(url: str, env: dict, *arguments: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", *arguments, "--executor", "queue", "--db", url],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **env},
    )


def _jobs(store, where: str = "true") -> list:
    with store.engine.connect() as connection:
        return connection.execute(
            text(f"SELECT id, status, attempts, args FROM {JOBS} WHERE {where} ORDER BY id")
        ).all()


def test_a_worker_killed_mid_job_costs_only_its_job(postgres_url, workers, queue_env, wait_until):
    store = open_store(postgres_url)
    expected = _reference(store)
    slow = workers(postgres_url, env={"DXNN_QUEUE_JOB_PAUSE": "30"}, name="slow")
    slow.wait_ready()
    run = _coordinator(postgres_url, queue_env, "run", "xor", "--name", "killed", *RUN)
    (victim,) = wait_until(lambda: _jobs(store, "status = 'doing'"), what="a running job")
    status = subprocess.run(
        [sys.executable, "-m", "dxnn_db", "status", "killed", "--db", postgres_url],
        capture_output=True,
        text=True,
    )
    assert "1 running" in status.stdout and f"running: job {victim.id} " in status.stdout
    assert re.search(r"workers: 1 live", status.stdout), status.stdout
    slow.process.send_signal(signal.SIGKILL)  # inside its job: tuned, not yet written
    slow.process.wait()
    workers(postgres_url).wait_ready()
    out, err = run.communicate(timeout=120)
    assert run.returncode == 0, err
    assert f"job {victim.id}: its worker stopped answering; handed to another worker" in err
    assert snapshot(store, "killed") == expected
    (retried,) = _jobs(store, f"id = {victim.id}")
    assert retried.status == "succeeded" and retried.attempts == 2
    store.dispose()


def test_ctrl_c_finishes_the_job_and_twice_hands_it_back(
    postgres_url, workers, queue_env, wait_until
):
    store = open_store(postgres_url)
    expected = _reference(store)
    first = workers(postgres_url, env={"DXNN_QUEUE_JOB_PAUSE": "1.5"}, name="first")
    first.wait_ready()
    run = _coordinator(postgres_url, queue_env, "run", "xor", "--name", "stopped", *RUN)
    (job,) = wait_until(lambda: _jobs(store, "status = 'doing'"), what="a running job")
    first.process.send_signal(signal.SIGINT)  # once: finish it, then stop
    assert first.process.wait(30) == 0
    assert re.search(rf"job {job.id}: stopped generation \d+ \[\d+\]: 1 of 1 written", first.text())
    second = workers(postgres_url, env={"DXNN_QUEUE_JOB_PAUSE": "30"}, name="second")
    second.wait_ready()
    (job,) = wait_until(lambda: _jobs(store, "status = 'doing'"), what="a running job")
    second.process.send_signal(signal.SIGINT)
    wait_until(lambda: "press again to hand it back" in second.text())
    second.process.send_signal(signal.SIGINT)  # twice: hand it back now
    assert second.process.wait(10) == 130
    assert f"handed job {job.id} back to the queue" in second.text()
    (handed,) = _jobs(store, f"id = {job.id}")
    assert handed.status == "todo"
    workers(postgres_url).wait_ready()
    out, err = run.communicate(timeout=120)
    assert run.returncode == 0, err
    assert snapshot(store, "stopped") == expected
    store.dispose()


def test_a_killed_coordinator_resumes_deferring_only_the_missing_work(
    postgres_url, workers, queue_env, wait_until
):
    store = open_store(postgres_url)
    expected = _reference(store)
    group = workers(postgres_url, env={"DXNN_QUEUE_JOB_PAUSE": "0.3"})
    group.wait_ready()
    run = _coordinator(
        postgres_url, queue_env, "run", "xor", "--name", "killed", *RUN, "--progress", "jsonl"
    )
    killed_in = None
    for line in run.stdout:
        event = json.loads(line)
        if event["event"] == "tuned" and event["generation"] >= 1:
            os.kill(run.pid, signal.SIGKILL)  # mid-generation: jobs waiting and running
            # Freeze the worker until the new coordinator has deferred its jobs, so that some
            # work is surely missing then (however slow this machine); its job under way then
            # finds the epoch moved and writes nothing.
            os.kill(group.process.pid, signal.SIGSTOP)
            killed_in = event["generation"]
            break
    run.wait(30)
    run.stdout.close()
    run.stderr.close()
    assert killed_in is not None, "the run ended before the kill"
    resumed = _coordinator(postgres_url, queue_env, "resume", "killed", "--progress", "none")
    try:
        wait_until(
            lambda: (
                len({j.args["epoch"] for j in _jobs(store) if j.args["generation"] == killed_in})
                == 2
            ),
            what="the new coordinator's jobs",
        )
    finally:
        os.kill(group.process.pid, signal.SIGCONT)
    out, err = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, err
    assert snapshot(store, "killed") == expected

    # The generation it was killed in: what the first coordinator's jobs wrote (before the
    # take-over) and what the second deferred are disjoint and together the whole generation.
    jobs = [j for j in _jobs(store) if j.args["generation"] == killed_in]
    epochs = sorted({j.args["epoch"] for j in jobs})
    assert len(epochs) == 2, epochs
    written = {
        int(m.group(1))
        for m in re.finditer(r" job (\d+): killed generation \d+ \[\d+\]: 1 of", group.text())
    }
    before = {
        s
        for j in jobs
        if j.args["epoch"] == epochs[0] and j.id in written
        for s in j.args["serials"]
    }
    after = [s for j in jobs if j.args["epoch"] == epochs[1] for s in j.args["serials"]]
    with store.engine.connect() as connection:
        tuned = set(
            connection.execute(
                text(
                    "SELECT a.serial FROM tuning t JOIN agent a ON a.id = t.agent_id "
                    "JOIN population p ON p.id = a.population_id "
                    "WHERE p.name = 'killed' AND t.generation = :g"
                ),
                {"g": killed_in},
            ).scalars()
        )
    assert before and after and not before & set(after) and len(after) == len(set(after))
    assert before | set(after) == tuned
    # Nothing is left waiting or running; the first coordinator's waiting jobs were cancelled.
    assert not _jobs(store, "status IN ('todo', 'doing')")
    store.dispose()


def test_the_server_stopped_and_started_mid_run(private_server, workers, queue_env, wait_until):
    url = private_server.url
    store = open_store(url)
    expected = _reference(store)
    group = workers(url, processes=2, env={"DXNN_QUEUE_JOB_PAUSE": "0.4"})
    group.wait_ready(2)
    run = _coordinator(url, queue_env, "run", "xor", "--name", "restarted", *RUN)
    wait_until(
        lambda: _jobs(store, "status = 'doing' AND (args->>'generation')::int >= 1"),
        what="generation 1 under way",
    )
    store.dispose()  # no connection of ours across the restart
    private_server.stop()
    private_server.start()
    group.wait_ready(4)  # both processes reconnected
    out, err = run.communicate(timeout=120)
    if run.returncode != 0:  # allowed: one line, then resume
        assert run.returncode == 3 and err.count("\n") == 1 and "Traceback" not in err, err
        resumed = subprocess.run(
            [sys.executable, "-m", "dxnn_db", "resume", "restarted", "--executor", "queue"]
            + ["--db", url],
            capture_output=True,
            text=True,
            timeout=120,
            env={**os.environ, **queue_env},
        )
        assert resumed.returncode == 0, resumed.stderr
    else:
        assert "lost the database" in err and "back after" in err, err
    assert "Traceback" not in group.text()
    store = open_store(url)
    assert snapshot(store, "restarted") == expected
    store.dispose()


def test_a_worker_of_another_version_refuses_jobs_in_one_line(postgres_url, workers, queue_env):
    from dxnn_db import __version__
    from dxnn_db.evolution.queue.coordinator import QueueError

    store = open_store(postgres_url)
    group = workers(postgres_url, version="9.9.9")
    group.wait_ready()
    assert "ready: dxnn_db 9.9.9" in group.text()
    new_population(store, "xor", resolve("xor", sets=SETS), name="other", seed=5)
    with pytest.raises(QueueError) as raised:
        GenerationalDriver(store, "other", executor="queue").run()
    line = str(raised.value)
    refusal = (
        rf"refused job \d+: it was deferred by dxnn_db {re.escape(__version__)}, this worker "
        r"runs dxnn_db 9\.9\.9; run one dxnn_db version on every machine"
    )
    assert "\n" not in line and re.search(refusal, line), line
    log = group.text()
    refusals = [entry for entry in log.splitlines() if "refused job" in entry]
    assert refusals and all(re.search(refusal, entry) for entry in refusals), log
    assert "Traceback" not in log and len(log.splitlines()) == 1 + len(refusals), log
    failed = _jobs(store, "status = 'failed'")
    assert failed and all(j.attempts == 1 for j in failed)  # failed at once, not retried
    # The waiting jobs were cancelled when the coordinator stopped; the worker is still up.
    assert not _jobs(store, "status = 'todo'")
    assert group.process.poll() is None
    store.dispose()


def _runs(output: str) -> list[dict]:
    """A bench command's runs without their wall times."""
    return [
        {k: v for k, v in run.items() if "seconds" not in k and "wall" not in k}
        for run in json.loads(output)["runs"]
    ]


def _stall_bench(seed: int) -> list[str]:
    bench = ["bench", "dpb", "--task", "dpb-v", "--runs", "1", "--seed", str(seed)]
    return [*bench, "--format", "json", "--set", "population_size=3", "--set", "max_generations=4"]


def _one_process(bench: list[str], tmp_path) -> str:
    """The batch's JSON as one local process makes it (what the queue must end as)."""
    local = subprocess.run(
        [sys.executable, "-m", "dxnn_db", *bench, "--workers", "1"]
        + ["--db", f"sqlite:///{tmp_path / 'local.sqlite'}"],
        capture_output=True,
        text=True,
    )
    assert local.returncode == 0, local.stderr
    return local.stdout


def _storm(
    store,
    url,
    workers,
    wait_until,
    seed: int,
    before_last_kill=lambda: None,
    before_last_start=lambda: None,
):
    """MAX_STARTS workers, each SIGKILLed at a seeded moment while it runs the batch's run job
    (its events pause in its transactions, so a kill lands mid-run); the job's last row."""
    import random

    from dxnn_db.evolution.queue.coordinator import MAX_STARTS

    rng = random.Random(seed)
    for attempt in range(MAX_STARTS):
        if attempt == MAX_STARTS - 1:
            before_last_start()
        worker = workers(url, env={"DXNN_EVENT_PAUSE": "0.5"}, name=f"storm{attempt}")
        (job,) = wait_until(
            lambda a=attempt: _jobs(store, f"status = 'doing' AND attempts = {a}"),
            what=f"the run job's start {attempt + 1}",
        )
        if attempt == MAX_STARTS - 1:
            before_last_kill()
        time.sleep(rng.uniform(0.1, 0.6))
        worker.process.send_signal(signal.SIGKILL)
        worker.process.wait()
    return job


def _failed_in_one_line(coordinator, store, url: str, job) -> tuple[dict, str]:
    """The command a storm stalled stops in one line, exit 2, naming the job; the job ends failed
    with its reason in `dxnn status`, the population not shown running. Its arguments, and what
    the command said."""
    from dxnn_db.evolution.queue.coordinator import MAX_STARTS

    out, err = coordinator.communicate(timeout=180)
    assert coordinator.returncode == 2, err
    lines = [line for line in err.splitlines() if not line.startswith("dxnn: ")]
    assert len(lines) == 1 and f"job {job.id}" in lines[0] and "marked failed" in lines[0], err
    assert "give the same command again" in lines[0], err
    (failed,) = _jobs(store, f"id = {job.id}")
    assert failed.status == "failed"
    status = subprocess.run(
        [sys.executable, "-m", "dxnn_db", "status", "--db", url, failed.args["name"]],
        capture_output=True,
        text=True,
    )
    assert f"failed: job {job.id}: started {MAX_STARTS} times" in status.stdout, status.stdout
    assert "running" not in status.stdout.split("\n", 1)[0]  # the population line: not running
    return failed.args, err


def _the_same_command_finishes(url: str, queue_env, workers, bench: list[str], local: str) -> str:
    workers(url).wait_ready()
    again = _coordinator(url, queue_env, *bench)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert _runs(out) == _runs(local)
    return err


def test_a_run_job_that_keeps_stalling_fails_with_its_reason_and_the_same_command_finishes(
    postgres_url, workers, queue_env, wait_until, tmp_path
):
    """A storm of worker kills (seeded moments) stalls a batch's run job MAX_STARTS times: the
    command stops in one line, the job ends failed with its reason in `dxnn status`, and the
    same command, given again as the line says (nothing else first), finishes the batch as the
    one-process batch does."""
    bench = _stall_bench(3)
    local = _one_process(bench, tmp_path)
    store = open_store(postgres_url)
    coordinator = _coordinator(postgres_url, queue_env, *bench)
    job = _storm(store, postgres_url, workers, wait_until, 20261224)
    _failed_in_one_line(coordinator, store, postgres_url, job)
    _the_same_command_finishes(postgres_url, queue_env, workers, bench, local)
    store.dispose()


def test_a_storm_with_the_server_restarted_ends_as_the_one_process_batch(
    private_server, workers, queue_env, wait_until, tmp_path
):
    """The same storm with the server stopped and started before the last start (the fourth
    worker killed, its job not yet handed back): the command says it lost the server and got it
    back, then stops in one line as above; nothing holds the population, so it can be deleted
    (the batch makes it anew), and the same command finishes the batch as the one-process batch
    does. (A restart while a worker runs the job may instead end that start as a lost database,
    which procrastinate retries: the job then waits for a worker, the next test's story.)"""
    url = private_server.url
    bench = _stall_bench(4)
    local = _one_process(bench, tmp_path)
    store = open_store(url)
    coordinator = _coordinator(url, queue_env, *bench)

    def restart() -> None:
        store.dispose()  # no connection of ours across the restart
        private_server.stop()
        private_server.start()

    job = _storm(store, url, workers, wait_until, 4242, before_last_start=restart)
    arguments, said = _failed_in_one_line(coordinator, store, url, job)
    assert "lost the database" in said and "back after" in said, said
    deleted = subprocess.run(
        [sys.executable, "-m", "dxnn_db", "delete", arguments["name"], "--yes", "--db", url],
        capture_output=True,
        text=True,
    )
    assert deleted.returncode == 0, deleted.stderr
    _the_same_command_finishes(url, queue_env, workers, bench, local)
    store.dispose()


def test_work_left_without_a_live_worker_is_announced_and_finished_by_the_next_one(
    postgres_url, workers, queue_env, wait_until, tmp_path
):
    """The only worker, alive when the coordinator first looked for workers, is SIGKILLed mid-run
    (past IDLE_HINT_SECONDS): its job goes back to the queue and waits; the command says it waits
    for workers (it used to look only once, and stayed silent), and when one starts the batch
    ends as the one-process batch does."""
    from dxnn_db.evolution.queue.coordinator import IDLE_HINT_SECONDS

    bench = [*_stall_bench(6)[:-2], "--set", "max_generations=40"]
    local = _one_process(bench, tmp_path)
    store = open_store(postgres_url)
    said = tmp_path / "coordinator.err"
    with open(said, "w") as err:
        coordinator = subprocess.Popen(
            [sys.executable, "-m", "dxnn_db", *bench, "--executor", "queue"]
            + ["--db", postgres_url],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
            env={**os.environ, **queue_env},
        )
    started = time.monotonic()
    first = workers(postgres_url, env={"DXNN_EVENT_PAUSE": "0.5"}, name="first")
    wait_until(lambda: _jobs(store, "status = 'doing'"), what="the run job under way")
    time.sleep(max(0.0, IDLE_HINT_SECONDS + 2 - (time.monotonic() - started)))
    assert _jobs(store, "status = 'doing'"), "the run ended before the kill: make it longer"
    first.process.send_signal(signal.SIGKILL)
    first.process.wait()
    wait_until(lambda: "waiting for workers" in said.read_text(), what="the hint", timeout=90)
    assert coordinator.poll() is None  # it waits, it does not stop
    workers(postgres_url).wait_ready()
    out, _ = coordinator.communicate(timeout=300)
    log = said.read_text()
    assert coordinator.returncode == 0, log
    assert log.index("handed to another worker") < log.index("waiting for workers"), log
    assert _runs(out) == _runs(local)
    store.dispose()


def test_a_dead_job_an_earlier_command_left_is_started_afresh_by_the_same_command(
    postgres_url, workers, queue_env, wait_until, tmp_path
):
    """The coordinator is killed too during the storm, so nobody failed the job: the same command,
    given again, finds it dead past MAX_STARTS, marks it failed and defers the run afresh — and
    finishes the batch as the one-process batch does (it used to fail within seconds, forever)."""
    from dxnn_db.evolution.queue.coordinator import MAX_STARTS

    bench = _stall_bench(5)
    local = _one_process(bench, tmp_path)
    store = open_store(postgres_url)
    coordinator = _coordinator(postgres_url, queue_env, *bench)

    def kill_the_coordinator() -> None:  # before it sees the last stall
        coordinator.send_signal(signal.SIGKILL)
        coordinator.wait()

    job = _storm(store, postgres_url, workers, wait_until, 1224, kill_the_coordinator)
    (dead,) = _jobs(store, f"id = {job.id}")
    assert dead.status == "doing"  # nobody is left to hand it back
    workers(postgres_url).wait_ready()
    again = _coordinator(postgres_url, queue_env, *bench)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    assert f"job {job.id}: started {MAX_STARTS} times" in err and "deferred again" in err, err
    assert _runs(out) == _runs(local)
    (failed,) = _jobs(store, f"id = {job.id}")
    assert failed.status == "failed"
    store.dispose()
