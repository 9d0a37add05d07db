"""What the job queue costs and buys on this machine, and what that implies for many machines.

    python benchmarks/distributed.py --postgres postgresql://postgres@127.0.0.1:55432/postgres
        [--runs 20] [--population 100] [--generations 10] [--stress-jobs 4000] [--small]

`--postgres` is an account that may CREATE DATABASE: every measurement gets a fresh database.
Sections (a table each; wall times of whole runs, on this machine):

1. ceiling: two copies of a CPU-bound loop at once against one after the other (what two cores
   can give at most).
2. batch: a dpb-nv-damped batch of --runs runs (a run is one job) with the local pool (1 and 2
   processes) against 1, 2 and 4 `dxnn worker` processes.
3. population: one dpb-nv run of population --population (an agent's tuning phase is one job),
   local pool against 1, 2, 4 workers; and with 4 agents per job.
4. per-job overhead: an empty job's round trip (defer -> fetch -> done) with one idle worker,
   from procrastinate's event times; and what a real tuning job of section 3 costs beside its
   tuning (read the genotypes, compile, write the result).
5. stress: --stress-jobs empty jobs drained by 8 worker processes (jobs per second the queue
   sustains), and what that means for 10 and 100 machines (docs/distributed.md).

Empty jobs are real `dxnn.tune` jobs for a generation whose agents are tuned already: a worker
fetches one, reads the run's row, finds nothing to do, and marks it done. `--small` shrinks every
size to check that the script works (a minute or two).
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from dxnn_db import __version__
from dxnn_db.config import resolve
from dxnn_db.evolution import experiments
from dxnn_db.evolution.generational import GenerationalDriver
from dxnn_db.evolution.initialize import new_population
from dxnn_db.store import open_store

JOBS = "dxnn_queue.procrastinate_jobs"
EVENTS = "dxnn_queue.procrastinate_events"


# --- databases and workers -------------------------------------------------------------------


class Databases:
    def __init__(self, admin_url: str):
        url = make_url(admin_url).set(drivername="postgresql+psycopg")
        self.admin = create_engine(url, isolation_level="AUTOCOMMIT")
        self.made: list[str] = []

    def fresh(self) -> str:
        name = f"dxnn_bench_{uuid.uuid4().hex[:12]}"
        with self.admin.connect() as connection:
            connection.execute(text(f'CREATE DATABASE "{name}"'))
        self.made.append(name)
        url = self.admin.url.set(database=name).render_as_string(hide_password=False)
        open_store(url).dispose()  # the schema, queue included, before any worker starts
        return url

    def drop_all(self) -> None:
        with self.admin.connect() as connection:
            for name in self.made:
                connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        self.admin.dispose()


@contextmanager
def workers(url: str, processes: int):
    """`dxnn worker --processes N`, ready (every process registered) when the block starts."""
    log = open(Path(os.environ.get("TMPDIR", "/tmp")) / "dxnn-bench-workers.log", "ab")  # noqa: SIM115
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", "worker", "--processes", str(processes)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env={**os.environ, "DXNN_DB": url},
    )
    engine = create_engine(make_url(url).set(drivername="postgresql+psycopg"))
    try:
        deadline = time.monotonic() + 120
        while True:
            with engine.connect() as connection:
                live = connection.execute(
                    text(
                        "SELECT count(*) FROM dxnn_queue.procrastinate_workers "
                        "WHERE last_heartbeat > now() - interval '30 seconds'"
                    )
                ).scalar()
            if live >= processes:
                break
            if time.monotonic() > deadline or process.poll() is not None:
                raise RuntimeError("the workers did not start: see dxnn-bench-workers.log")
            time.sleep(0.2)
        yield engine
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(60)
        engine.dispose()
        log.close()


# --- 1. ceiling ------------------------------------------------------------------------------


def _spin(n: int) -> float:
    total = 0.0
    for i in range(n):
        total += (i % 7) * 0.5
    return total


def ceiling(n: int) -> float:
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_spin, [1000, 1000]))  # both processes started first
        started = time.perf_counter()
        list(pool.map(_spin, [n]))
        list(pool.map(_spin, [n]))
        one_by_one = time.perf_counter() - started
        started = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        return one_by_one / (time.perf_counter() - started)


# --- 2. and 3. wall times --------------------------------------------------------------------


def batch_wall(url: str, sets: list[str], runs: int, executor: str, processes: int) -> float:
    store = open_store(url)
    batch = experiments.Batch(
        "dpb-nv-damped", resolve("dpb-nv-damped", sets=sets), tuple(range(1, runs + 1))
    )
    started = time.perf_counter()
    if executor == "queue":
        with workers(url, processes):
            started = time.perf_counter()
            experiments.run(store, batch, executor="queue")
    else:
        experiments.run(store, batch, processes)
    wall = time.perf_counter() - started
    store.dispose()
    return wall


def population_wall(
    url: str, sets: list[str], executor: str, processes: int, per_job: int = 1
) -> float:
    store = open_store(url)
    name, _ = new_population(store, "dpb-nv", resolve("dpb-nv", sets=sets), name="big", seed=1)
    os.environ["DXNN_QUEUE_AGENTS_PER_JOB"] = str(per_job)
    try:
        if executor == "queue":
            with workers(url, processes):
                started = time.perf_counter()
                GenerationalDriver(store, name, executor="queue").run()
        else:
            started = time.perf_counter()
            GenerationalDriver(store, name, workers=processes).run()
        wall = time.perf_counter() - started
    finally:
        os.environ.pop("DXNN_QUEUE_AGENTS_PER_JOB")
    store.dispose()
    return wall


def print_walls(title: str, rows: list[tuple[str, float]], ceiling_: float) -> None:
    base = rows[0][1]
    print(f"\n{title}")
    print(f"  {'executor':<34}{'wall s':>10}{'speed-up':>10}")
    for label, wall in rows:
        print(f"  {label:<34}{wall:>10.2f}{base / wall:>9.2f}x")
    print(f"  machine ceiling (2 loops at once vs one after the other): {ceiling_:.2f}x")


# --- 4. and 5. per-job costs -----------------------------------------------------------------


def _finished_population(url: str) -> tuple[int, str, int]:
    """A finished run (its generation 0 tuned): empty jobs name it. (id, name, epoch)."""
    store = open_store(url)
    name, _ = new_population(
        store, "xor", resolve("xor", sets=["max_generations=1"]), name="empty", seed=1
    )
    GenerationalDriver(store, name).run()
    with store.engine.connect() as connection:
        row = connection.execute(
            text("SELECT id, lease_epoch FROM population WHERE name = 'empty'")
        ).one()
    store.dispose()
    return row.id, name, row.lease_epoch


def _defer_empty(app, population: tuple[int, str, int], count: int) -> list[int]:
    from procrastinate.jobs import Job

    from dxnn_db.evolution.queue import QUEUE
    from dxnn_db.evolution.queue.app import TUNE_TASK

    population_id, name, epoch = population
    arguments = {
        "population": population_id,
        "name": name,
        "generation": 0,
        "serials": [0],
        "epoch": epoch,
        "version": __version__,
    }
    jobs = [
        Job(queue=QUEUE, task_name=TUNE_TASK, lock=None, queueing_lock=None, task_kwargs=arguments)
        for _ in range(count)
    ]
    return [job.id for job in app.job_manager.batch_defer_jobs(jobs)]


def _event_times(engine, ids: list[int]) -> dict[int, dict[str, float]]:
    with engine.connect() as connection:
        rows = connection.execute(
            text(
                f"SELECT job_id, type::text, extract(epoch FROM at) FROM {EVENTS} "
                "WHERE job_id = ANY(:ids)"
            ),
            {"ids": ids},
        ).all()
    times: dict[int, dict[str, float]] = {}
    for job, kind, at in rows:
        times.setdefault(job, {})[kind] = float(at)
    return times


def empty_round_trip(url: str, jobs: int) -> dict[str, float]:
    """Median ms of an empty job's defer -> started -> succeeded, one idle worker, one at a time."""
    from dxnn_db.evolution.queue.app import make_app

    population = _finished_population(url)
    app = make_app(url)
    app.open()
    ids = []
    with workers(url, 1) as engine:
        _defer_empty(app, population, 5)  # warm the worker up
        time.sleep(2)
        for _ in range(jobs):
            ids += _defer_empty(app, population, 1)
            time.sleep(0.05)
        deadline = time.monotonic() + 60
        while len(_done(engine, ids)) < len(ids) and time.monotonic() < deadline:
            time.sleep(0.1)
        times = _event_times(engine, ids)
    app.close()
    fetch = [1000 * (t["started"] - t["deferred"]) for t in times.values() if "succeeded" in t]
    run = [1000 * (t["succeeded"] - t["started"]) for t in times.values() if "succeeded" in t]
    return {
        "fetch": statistics.median(fetch),
        "run": statistics.median(run),
        "total": statistics.median(f + r for f, r in zip(fetch, run, strict=True)),
    }


def _done(engine, ids: list[int]) -> list[int]:
    with engine.connect() as connection:
        return list(
            connection.execute(
                text(f"SELECT id FROM {JOBS} WHERE id = ANY(:ids) AND status = 'succeeded'"),
                {"ids": ids},
            ).scalars()
        )


def tuning_job_overhead(url: str) -> dict[str, float]:
    """From a queued population run (section 3's database): per job, the worker's time beside
    the tuning itself (median ms), and the tuning itself."""
    engine = create_engine(make_url(url).set(drivername="postgresql+psycopg"))
    with engine.connect() as connection:
        rows = connection.execute(
            text(
                f"""SELECT j.id, t.wall_time,
                       extract(epoch FROM max(e.at) FILTER (WHERE e.type = 'succeeded')
                                        - max(e.at) FILTER (WHERE e.type = 'started')) AS busy
                    FROM {JOBS} j
                    JOIN {EVENTS} e ON e.job_id = j.id
                    JOIN agent a ON a.population_id = (j.args->>'population')::int
                                AND a.serial = (j.args->'serials'->>0)::int
                    JOIN tuning t ON t.agent_id = a.id
                                 AND t.generation = (j.args->>'generation')::int
                    WHERE j.status = 'succeeded' AND jsonb_array_length(j.args->'serials') = 1
                    GROUP BY j.id, t.wall_time"""
            )
        ).all()
    engine.dispose()
    if not rows:
        return {"jobs": 0, "overhead": float("nan"), "tuning": float("nan")}
    return {
        "jobs": len(rows),
        "overhead": statistics.median(1000 * (float(r.busy) - r.wall_time) for r in rows),
        "tuning": statistics.median(1000 * r.wall_time for r in rows),
    }


def stress(url: str, jobs: int, processes: int = 8) -> float:
    """Jobs per second that `processes` workers drain from a backlog of empty jobs."""
    from dxnn_db.evolution.queue.app import make_app

    population = _finished_population(url)
    app = make_app(url)
    app.open()
    with workers(url, processes) as engine:
        ids = _defer_empty(app, population, jobs)
        deadline = time.monotonic() + 600
        while len(_done(engine, ids)) < len(ids) and time.monotonic() < deadline:
            time.sleep(0.5)
        times = _event_times(engine, ids)
    app.close()
    started = min(t["started"] for t in times.values())
    finished = max(t["succeeded"] for t in times.values() if "succeeded" in t)
    return len(ids) / (finished - started)


def scaling_note(rate: float, tuning_ms: float, overhead_ms: float) -> None:
    """A job should last at least W / rate seconds (W workers), or the queue is the bottleneck,
    and several times its overhead, or the overhead is: agents per job = that / tuning phase."""
    print("\n6. what it means for many machines (8 worker processes each)")
    print(
        f"  queue rate R ~{rate:.0f} jobs/s; overhead beside the tuning ~{overhead_ms:.0f} ms per "
        "job; a job should last >= max(W / R, 4 x overhead)"
    )
    header = f"  {'machines':<10}{'workers W':>10}{'job >= s':>10}"
    phases = [(tuning_ms, "measured"), (100.0, "100 ms"), (1000.0, "1 s")]
    print(header + "".join(f"{'agents/job, phase ' + label:>30}" for _, label in phases))
    for machines in (1, 10, 100):
        workers_ = 8 * machines
        seconds = max(workers_ / rate, 4 * overhead_ms / 1000)
        cells = "".join(f"{max(1, -int(-seconds * 1000 // t)):>30}" for t, _ in phases)
        print(f"  {machines:<10}{workers_:>10}{seconds:>10.2f}{cells}")
    print(f"  (measured phase: {tuning_ms:.1f} ms, section 3's median)")


# --- main ------------------------------------------------------------------------------------


def batch_section(databases: Databases, batch_sets: list[str], runs: int, limit: float) -> None:
    rows = [
        (
            f"local pool, {p} process{'es' if p > 1 else ''}",
            batch_wall(databases.fresh(), batch_sets, runs, "local", p),
        )
        for p in (1, 2)
    ]
    rows += [
        (
            f"queue, {p} worker{'s' if p > 1 else ''}",
            batch_wall(databases.fresh(), batch_sets, runs, "queue", p),
        )
        for p in (1, 2, 4)
    ]
    print_walls(f"2. dpb-nv-damped batch of {runs} runs (one job per run)", rows, limit)


def population_section(databases: Databases, pop_sets: list[str], args, limit: float) -> dict:
    rows = [
        (
            f"local pool, {p} process{'es' if p > 1 else ''}",
            population_wall(databases.fresh(), pop_sets, "local", p),
        )
        for p in (1, 2)
    ]
    queued = {}
    for p in (1, 2, 4):
        queued[p] = databases.fresh()
        rows.append(
            (
                f"queue, {p} worker{'s' if p > 1 else ''}",
                population_wall(queued[p], pop_sets, "queue", p),
            )
        )
    rows.append(
        (
            "queue, 2 workers, 4 agents per job",
            population_wall(databases.fresh(), pop_sets, "queue", 2, 4),
        )
    )
    print_walls(
        f"3. one dpb-nv run, population {args.population}, {args.generations} generations "
        "(one job per agent)",
        rows,
        limit,
    )
    return queued


def overhead_and_stress(databases: Databases, queued_url: str, args) -> None:
    trip = empty_round_trip(databases.fresh(), 40 if args.small else 200)
    real = tuning_job_overhead(queued_url)
    print("\n4. per-job overhead (median ms)")
    print(
        f"  empty job, one idle worker: defer -> fetched {trip['fetch']:.1f}, "
        f"fetched -> done {trip['run']:.1f}, defer -> done {trip['total']:.1f}"
    )
    print(
        f"  tuning job ({real['jobs']} jobs of section 3, 1 worker): tuning "
        f"{real['tuning']:.1f}, beside it (read, compile, write, bookkeeping) "
        f"{real['overhead']:.1f}"
    )

    rate = stress(databases.fresh(), args.stress_jobs)
    print(f"\n5. stress: {args.stress_jobs} empty jobs, 8 worker processes: {rate:.0f} jobs/s")
    scaling_note(rate, real["tuning"], real["overhead"] + trip["fetch"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--postgres", required=True, help="account URL that may CREATE DATABASE")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--population", type=int, default=100)
    parser.add_argument("--generations", type=int, default=10)
    parser.add_argument("--stress-jobs", type=int, default=4000)
    parser.add_argument("--small", action="store_true", help="tiny sizes: check that it works")
    parser.add_argument("--sections", default="1,2,3,4,5", help="which, e.g. 4,5")
    args = parser.parse_args()
    sections = {int(s) for s in args.sections.split(",")}
    if args.small:
        args.runs, args.population, args.generations, args.stress_jobs = 4, 12, 2, 400
    batch_sets = ["max_generations=4", "population_size=6"] if args.small else []
    pop_sets = [
        f"population_size={args.population}",
        f"max_generations={args.generations}",
        "lockstep_group=1",  # an agent's tuning phase is one job
    ]
    databases = Databases(args.postgres)
    try:
        print(f"dxnn_db {__version__}, {os.cpu_count()} cores")
        spin = 2_000_000 if args.small else 20_000_000
        limit = ceiling(spin)
        print(f"\n1. ceiling: 2 CPU-bound loops at once vs one after the other: {limit:.2f}x")
        if 2 in sections:
            batch_section(databases, batch_sets, args.runs, limit)
        queued = {}
        if 3 in sections:
            queued = population_section(databases, pop_sets, args, limit)
        if 4 in sections or 5 in sections:
            if 1 not in queued:  # a queued population run to read tuning jobs from
                queued[1] = databases.fresh()
                population_wall(queued[1], pop_sets, "queue", 1)
            overhead_and_stress(databases, queued[1], args)
    finally:
        databases.drop_all()


if __name__ == "__main__":
    main()
