"""What `--workers 2` buys on a batch of runs, beside what this machine can give at most.

    python benchmarks/workers.py [--runs 20] [--task dpb-nv] [--rounds 3] [--skip-start]

1. start: seconds from a helper's `start()` until it has evaluated its first agent (a seed
   network of the task, as a helper's warm-up does), each in a fresh interpreter: spawned
   (imports and numba's cache loads in the helper); forked from a fork server started with it
   (the server's preload is on the helper's path); forked from a fork server already running
   (as every helper after the first, and the first when the parent's own first run outlasts the
   server's preload).
2. batch: `dxnn bench dpb --task TASK --runs N --workers W --db NEW.sqlite` as a user runs it
   (whole processes, a new SQLite database each), and the same batch's `experiments.run` timed
   inside a fresh process (the command's fixed cost left out, the helpers' start counted),
   W = 1 and 2 interleaved for --rounds rounds
   (which goes first alternates), beside the machine's ceiling measured in the same rounds: two
   copies of a pure CPU loop in two processes at once against one copy alone, and the same on
   the batch's own kind of work (copies of a dpb-nv episode loop, compiled). Medians. Target:
   workers 2 >= 1.7x workers 1; the ceiling should be >= 1.9x for the target to be fair (a
   shared machine: the load average is printed; below 1.9x, repeat when it is quieter). The
   runs' evaluation counts must be the same with either number of workers (checked).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LOOP = 12_000_000  # the pure CPU loop's iterations (about 0.5-1 s of one core)


# --- the machine's ceiling ------------------------------------------------------------------


def _spin(n: int) -> None:
    total = 0
    for i in range(n):
        total += i & 7


def _copies(count: int) -> float:
    """Wall seconds of `count` copies of the loop, one per fresh process, all at once."""
    context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    processes = [context.Process(target=_spin, args=(LOOP,)) for _ in range(count)]
    started = time.perf_counter()
    for process in processes:
        process.start()
    for process in processes:
        process.join()
    return time.perf_counter() - started


def ceiling() -> float:
    """How much more work two cores do at once than one: 2 x one copy's wall / two copies'."""
    return 2 * _copies(1) / _copies(2)


EPISODE_SECONDS = 1.0  # how long each copy of the episode loop runs


def _episode_loop(task: str, barrier, report) -> None:
    """The batch's own kind of work, without its bookkeeping: after loading the compiled code
    (untimed), as many episodes of a seed network of `task` as fit in EPISODE_SECONDS once every
    copy is ready; reports how many it did."""
    import numpy as np

    from dxnn_db.config import resolve
    from dxnn_db.evolution.initialize import seed_genotype
    from dxnn_db.runtime.phenotype import compile_genotype
    from dxnn_db.sims.registry import make_scape, scape_spec

    config = resolve(task)
    genome = seed_genotype(scape_spec(task), config, np.random.default_rng(0), "ceiling/0")
    net = compile_genotype(genome).agent_net
    world = make_scape(task, config.scape)
    world.evaluate(net, 0)
    barrier.wait()
    done, until = 0, time.perf_counter() + EPISODE_SECONDS
    while time.perf_counter() < until:
        world.evaluate(net, done)
        done += 1
    report.put(done)


def episode_ceiling(task: str) -> float:
    """The same ceiling on the batch's own work: episodes two copies do at once against one
    copy's, over the same time (numerical work shares more of a core than a Python loop does)."""
    context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    done = {}
    for count in (1, 2):
        barrier, report = context.Barrier(count), context.Queue()
        processes = [
            context.Process(target=_episode_loop, args=(task, barrier, report))
            for _ in range(count)
        ]
        for process in processes:
            process.start()
        done[count] = sum(report.get() for _ in processes)
        for process in processes:
            process.join()
    return done[2] / done[1]


# --- 1. a helper's start ----------------------------------------------------------------------


def _first_agent(task: str, report) -> None:
    """A helper's first job: evaluate a seed network of the task; report the wall clock then."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.generational import _warm_up

    _warm_up(task, resolve(task))
    report.put(time.time())


def _start_probe(method: str, task: str) -> None:
    """In a fresh interpreter: seconds until a helper made by `method` evaluated its agent."""
    from dxnn_db.config import resolve
    from dxnn_db.evolution.processes import helper_context

    if method == "spawn":
        context = multiprocessing.get_context("spawn")
    else:
        context = helper_context([(task, resolve(task))])
        if method == "forkserver-running":  # a first helper waits for the server's preload
            _helper(context, task)
            print(json.dumps(statistics.median(_helper(context, task) for _ in range(3))))
            return
    print(json.dumps(_helper(context, task)))


def _helper(context, task: str) -> float:
    report = context.Queue()
    process = context.Process(target=_first_agent, args=(task, report))
    started = time.time()
    process.start()
    seconds = report.get() - started
    process.join()
    return seconds


def start_section(task: str, rounds: int) -> None:
    methods = ["spawn", "forkserver-new", "forkserver-running"]
    times: dict[str, list[float]] = {method: [] for method in methods}
    for _ in range(rounds):
        for method in methods:
            out = subprocess.run(
                [sys.executable, __file__, "--start-probe", method, "--task", task],
                check=True,
                capture_output=True,
                text=True,
            ).stdout
            times[method].append(json.loads(out.splitlines()[-1]))
    print(f"\n1. a helper's start to its first evaluated {task} agent (median of {rounds}, s)")
    labels = {
        "spawn": "spawned (as before)",
        "forkserver-new": "forked, server started with it",
        "forkserver-running": "forked, server running",
    }
    for method in methods:
        print(f"  {labels[method]:<34} {statistics.median(times[method]):8.3f}")


# --- 2. the batch -------------------------------------------------------------------------------


def _dxnn() -> list[str]:
    script = Path(sys.executable).with_name("dxnn")
    return [str(script)] if script.exists() else [sys.executable, "-m", "dxnn_db.cli.main"]


def _batch(task: str, runs: int, workers: int, folder: str) -> tuple[float, list]:
    """Whole-command wall seconds and the runs' (seed, evaluations)."""
    db = Path(folder) / f"w{workers}-{time.monotonic_ns()}.sqlite"
    command = [*_dxnn(), "bench", "dpb", "--task", task, "--runs", str(runs)]
    command += ["--workers", str(workers), "--format", "json", "--db", f"sqlite:///{db}"]
    started = time.perf_counter()
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    wall = time.perf_counter() - started
    db.unlink()
    return wall, _counts(json.loads(out))


_IN_PROCESS = """
import json, sys, time
from dxnn_db.config import resolve
from dxnn_db.evolution import experiments
from dxnn_db.store import open_store
task, runs, workers, url = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
store = open_store(url)
batch = experiments.Batch(task, resolve(task), tuple(range(1, runs + 1)))
started = time.perf_counter()
experiments.run(store, batch, workers)
wall = time.perf_counter() - started
print(json.dumps(wall))
"""


def _batch_in_process(task: str, runs: int, workers: int, folder: str) -> float:
    """`experiments.run` of the same batch in a fresh process, timed inside it: the command's
    fixed cost (interpreter, imports, a new database) left out; its helpers' start counted."""
    db = Path(folder) / f"p{workers}-{time.monotonic_ns()}.sqlite"
    command = [sys.executable, "-c", _IN_PROCESS, task, str(runs), str(workers), f"sqlite:///{db}"]
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    db.unlink()
    return json.loads(out.splitlines()[-1])


def _counts(report) -> list:
    runs = report["runs"] if isinstance(report, dict) else report
    return sorted((run["seed"], run["evaluations"]) for run in runs)


def batch_section(task: str, runs: int, rounds: int) -> None:
    walls: dict[str, list[float]] = {"1": [], "2": [], "p1": [], "p2": [], "ceiling": []}
    episodes: list[float] = []
    loads = [os.getloadavg()[0]]
    counts = {}
    with tempfile.TemporaryDirectory() as folder:
        for round_ in range(rounds):
            order = [1, 2] if round_ % 2 == 0 else [2, 1]
            walls["ceiling"].append(ceiling())
            for workers in order:
                wall, counts[workers] = _batch(task, runs, workers, folder)
                walls[str(workers)].append(wall)
            for workers in order:
                walls[f"p{workers}"].append(_batch_in_process(task, runs, workers, folder))
            walls["ceiling"].append(ceiling())
            episodes.append(episode_ceiling(task))
            loads.append(os.getloadavg()[0])
            print(
                f"  round {round_ + 1}: workers 1 {walls['1'][-1]:.1f} s, workers 2 "
                f"{walls['2'][-1]:.1f} s, in process {walls['p1'][-1]:.1f} / "
                f"{walls['p2'][-1]:.1f} s, ceiling {walls['ceiling'][-2]:.2f}x / "
                f"{walls['ceiling'][-1]:.2f}x, episodes {episodes[-1]:.2f}x, "
                f"load {loads[-1]:.1f}",
                flush=True,
            )
            if counts[1] != counts[2]:
                raise SystemExit("the evaluation counts differ between 1 and 2 workers")
    one, two = statistics.median(walls["1"]), statistics.median(walls["2"])
    top = statistics.median(walls["ceiling"])
    speedup = one / two
    print(f"\n2. `dxnn bench dpb --task {task} --runs {runs}` (median of {rounds} rounds)")
    print(f"  {'':<34} {'value':>8}   target")
    print(f"  {'workers 1 wall (s)':<34} {one:8.1f}")
    print(f"  {'workers 2 wall (s)':<34} {two:8.1f}")
    verdict = "met" if speedup >= 1.7 else "MISSED"
    print(f"  {'workers 2 speed-up':<34} {speedup:7.2f}x   >= 1.7x  {verdict}")
    inside = statistics.median(walls["p1"]) / statistics.median(walls["p2"])
    verdict = "met" if inside >= 1.7 else "MISSED"
    print(f"  {'in process: workers 1 wall (s)':<34} {statistics.median(walls['p1']):8.1f}")
    print(f"  {'in process: workers 2 wall (s)':<34} {statistics.median(walls['p2']):8.1f}")
    print(f"  {'in process: workers 2 speed-up':<34} {inside:7.2f}x   >= 1.7x  {verdict}")
    print(f"  {'ceiling (2 CPU loops vs 1)':<34} {top:7.2f}x   >= 1.9x to judge")
    print(f"  {'speed-up / ceiling':<34} {speedup / top:8.2f}")
    on_work = statistics.median(episodes)
    print(f"  {'ceiling on its episodes (2 vs 1)':<34} {on_work:7.2f}x")
    print(f"  {'in process / that ceiling':<34} {inside / on_work:8.2f}")
    low, high = min(loads), max(loads)
    print(f"  load average (1 min) during: {low:.1f}-{high:.1f} on {os.cpu_count()} CPUs")
    print(f"  evaluation counts identical with 1 and 2 workers: {len(counts[1])} runs")
    if top < 1.9:
        print(f"  the ceiling is {top:.2f}x (< 1.9x): the machine is busy; repeat when quieter")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--task", default="dpb-nv", choices=["dpb-v", "dpb-nv"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--skip-start", action="store_true")
    parser.add_argument("--skip-batch", action="store_true")
    parser.add_argument("--start-probe", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.start_probe:
        _start_probe(args.start_probe, args.task)
        return
    print(f"load average {os.getloadavg()} on {os.cpu_count()} CPUs")
    if not args.skip_start:
        start_section(args.task, args.rounds)
    if not args.skip_batch:
        batch_section(args.task, args.runs, args.rounds)


if __name__ == "__main__":
    main()
