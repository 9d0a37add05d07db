"""What the evolution loop costs beside its evaluations, measured side by side in one run.

    python benchmarks/overhead.py [--runs 30] [--postgres URL] [--skip SECTION ...]

Sections (each prints its rows as it finishes; all timings are whole wall times on this machine,
runs interleaved so that the machine's noise falls on both sides alike; medians and ratios):

1. xor: 30 seeded runs of DXNN (one process, SQLite) beside 30 of neat-python 2.0 with its own
   example XOR configuration (benchmarks/neat-xor.cfg, as shipped): wall time per evaluation.
   Target: DXNN <= 1.5x neat-python's.
2. dpb-v: DXNN with CMA-ES tuning (the docs/benchmarks.md setting: population 2, BMM 100, sigma 2,
   popsize 6) beside the fixed-topology CMA-ES baseline of benchmarks/peers.py: run wall. Target
   <= 2x; beside it, the evaluations each side performs and counts (DXNN: the lockstep rule),
   and the wall per evaluation inside and outside the episodes (both run the same compiled
   network and physics). And DXNN's paper settings (rim): the loop's own cost per evaluation
   (wall minus the time inside the scape's `evaluate`) against the mean episode. Target <= 0.5x.
   Both without
   the 625-start generalization score of the champion (option generalization = "none"), which
   the baseline does not compute; the run wall with it is shown too.
3. workers: a dpb-nv batch with --workers 2 against --workers 1, beside the machine's ceiling
   (two copies of a CPU-bound loop at once against one after the other). Target >= 1.6x.
4. postgres (with --postgres): the same dpb-nv runs on PostgreSQL and on SQLite, one worker, one
   run at a time on each in turn (which goes first alternates). Target <= 1.3x.
5. list: `dxnn list` on a database of 500 populations, in process. Target <= 0.5 s.
6. commands: what a user pays, against an independent peer written as a pycma user would
   (benchmarks/cmaes_user.py: its own physics and fixed network in plain numba, pycma, no
   dxnn_db import), on seeds 5001 on (no setting was chosen on them), --rounds interleaved rounds
   (which side goes first alternates), medians. Each side computes the solution's 625-start
   generalization score as its command does (DXNN: the champion's, at the run's end). Rows:
   `dxnn bench dpb --task dpb-v --runs N --workers 1` with the cmaes settings against
   `python benchmarks/cmaes_user.py --task dpb-v --runs N`, whole processes (interpreter, imports,
   numba's cache, a new SQLite database on our side), target <= 2x; dpb-nv with the best setting
   of docs/benchmarks.md against the peer's dpb-nv, target <= 2x; beside each, the same runs in
   this process (`dxnn_db.evolve` one run after another, a new database; the peer's `solve`),
   after one untimed run of each to load the compiled code.
"""

from __future__ import annotations

import argparse
import io
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from contextlib import contextmanager, redirect_stdout
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import cmaes_user  # noqa: E402 - benchmarks/cmaes_user.py (the independent peer)
import distributed  # noqa: E402 - benchmarks/distributed.py (the machine's ceiling)
import peers  # noqa: E402 - benchmarks/peers.py
import xor as xor_bench  # noqa: E402 - benchmarks/xor.py

from dxnn_db.config import resolve  # noqa: E402
from dxnn_db.evolution import experiments  # noqa: E402
from dxnn_db.evolution.generational import GenerationalDriver  # noqa: E402
from dxnn_db.evolution.initialize import new_population  # noqa: E402
from dxnn_db.store import open_store  # noqa: E402

# The loop is compared without the champion's generalization score at the end of a run (a report
# the peers do not make; it is timed separately below).
NO_SCORE = "scape.generalization=none"
CMAES_SETTING = [
    NO_SCORE,
    "tuning=cmaes",
    "population_size=2",
    "base_max_mistakes=100",
    "cmaes_sigma=2.0",
    "cmaes_popsize=6",
]


def _scratch() -> str:
    return f"sqlite:///{Path(tempfile.mkdtemp()) / 'overhead.sqlite'}"


def _row(
    label: str, ours: float, theirs: float, unit: str = "", target: str = "-", ok: bool = True
) -> None:
    ratio = ours / theirs if theirs else float("nan")
    print(
        f"  {label:<44}{ours:>12.4g}{theirs:>12.4g} {unit:<8}{ratio:>8.2f}x  target {target:<8}"
        f"{'ok' if ok else 'MISSED'}"
    )


def _header(title: str, ours: str, theirs: str) -> None:
    print(f"\n{title}")
    print(f"  {'':<44}{ours:>12}{theirs:>12} {'unit':<8}{'ratio':>9}")


def xor_section(runs: int) -> None:
    store = open_store(_scratch())
    ours, theirs = [], []  # (seconds, evaluations) per run
    for seed in range(1, runs + 1):  # interleaved: one DXNN run, one neat-python run
        name, _ = new_population(store, "xor", resolve("xor"), name=f"xor-{seed}", seed=seed)
        started = time.perf_counter()
        summary = GenerationalDriver(store, name).run()
        ours.append((time.perf_counter() - started, summary.evaluations))
        started = time.perf_counter()
        _, evaluations, _ = xor_bench.neat_run(seed)
        theirs.append((time.perf_counter() - started, evaluations))
    store.dispose()
    per_eval = [1e6 * s / e for s, e in ours]
    per_eval_neat = [1e6 * s / e for s, e in theirs]
    _header(f"1. xor, {runs} runs each (one process)", "DXNN", "neat-python")
    us, them = statistics.median(per_eval), statistics.median(per_eval_neat)
    _row("wall per evaluation (median over runs)", us, them, "us", "<= 1.5x", us <= 1.5 * them)
    _row(
        "evaluations per run (median)",
        statistics.median(e for _, e in ours),
        statistics.median(e for _, e in theirs),
        "",
        "-",
        True,
    )
    _row(
        "run wall (median)",
        statistics.median(s for s, _ in ours),
        statistics.median(s for s, _ in theirs),
        "s",
        "-",
        True,
    )


@contextmanager
def _episodes_timed():
    """Seconds inside the double pole's `evaluate` (the episodes), on both sides alike."""
    from dxnn_db.sims.dpb.scape import DoublePole

    inside = [0.0]
    original = DoublePole.evaluate

    def evaluate(self, net, episode_seed):
        started = time.perf_counter()
        try:
            return original(self, net, episode_seed)
        finally:
            inside[0] += time.perf_counter() - started

    DoublePole.evaluate = evaluate
    try:
        yield inside
    finally:
        DoublePole.evaluate = original


def _dpb_run(store, name: str, sets: list[str], seed: int):
    """One DXNN run in this process, on the section's open store as a batch's runs share theirs:
    (wall, evaluations performed, seconds inside the episodes, evaluations counted)."""
    name, _ = new_population(store, "dpb-v", resolve("dpb-v", sets=sets), name=name, seed=seed)
    with _episodes_timed() as inside:
        started = time.perf_counter()
        summary = GenerationalDriver(store, name).run()
        wall = time.perf_counter() - started
    with store.read() as session:
        from sqlalchemy import text

        performed = session.execute(
            text(
                "SELECT sum(t.evaluations) FROM tuning t JOIN agent a ON a.id = t.agent_id "
                "JOIN population p ON p.id = a.population_id WHERE p.name = :n"
            ),
            {"n": name},
        ).scalar()
    return wall, performed, inside[0], summary.evaluations


def _peer_run(seed: int) -> tuple[float, int, float]:
    """The fixed-topology CMA-ES baseline: (wall, evaluations, seconds inside the episodes)."""
    with _episodes_timed() as inside:
        started = time.perf_counter()
        peer = peers.cmaes_run("dpb-v", seed, 1, False, False, 1.0, None, peers.MAX_EVALUATIONS)
        wall = time.perf_counter() - started
    return wall, peer.evaluations, inside[0]


def dpb_section(runs: int) -> None:
    store = open_store(_scratch())
    ours, theirs, scored, rim = [], [], [], []
    for seed in range(1, runs + 1):
        ours.append(_dpb_run(store, f"cmaes-{seed}", CMAES_SETTING, seed))
        scored.append(_dpb_run(store, f"cmaes-scored-{seed}", CMAES_SETTING[1:], seed)[0])
        theirs.append(_peer_run(seed))
        rim.append(_dpb_run(store, f"rim-{seed}", [NO_SCORE], seed))
    store.dispose()

    def median(rows, f):
        return statistics.median(f(*row) for row in rows)

    _header(f"2. dpb-v, {runs} runs each (one process)", "DXNN", "baseline")
    us, them = median(ours, lambda w, *_: w), median(theirs, lambda w, *_: w)
    _row("cmaes tuning vs fixed-topology CMA-ES, run wall", us, them, "s", "<= 2x", us <= 2 * them)
    _row(
        "  evaluations performed per run (median)",
        median(ours, lambda w, performed, *_: performed),
        median(theirs, lambda w, evaluations, _: evaluations),
    )
    _row(
        "  evaluations counted per run (median)",
        median(ours, lambda *row: row[3]),
        median(theirs, lambda w, evaluations, _: evaluations),
    )
    _row(
        "  wall per evaluation performed (median)",
        median(ours, lambda w, performed, *_: 1e6 * w / performed),
        median(theirs, lambda w, evaluations, _: 1e6 * w / evaluations),
        "us",
    )
    _row(
        "    of which outside the episodes",
        median(ours, lambda w, performed, inside, _: 1e6 * (w - inside) / performed),
        median(theirs, lambda w, evaluations, inside: 1e6 * (w - inside) / evaluations),
        "us",
    )
    _row("  run wall with the champion's generalization", statistics.median(scored), them, "s")
    over = median(rim, lambda w, performed, inside, _: (w - inside) / performed)
    episode = median(rim, lambda w, performed, inside, _: inside / performed)
    _row(
        "rim: loop cost vs mean episode, per evaluation",
        1e6 * over,
        1e6 * episode,
        "us",
        "<= 0.5x",
        over <= 0.5 * episode,
    )


def _ceiling() -> float:
    """Two copies of a CPU-bound loop at once, against one after the other."""
    return distributed.ceiling(6_000_000)


def _batch_wall(url: str, runs: int, workers: int) -> float:
    store = open_store(url)
    batch = experiments.Batch("dpb-nv", resolve("dpb-nv"), tuple(range(1, runs + 1)))
    started = time.perf_counter()
    experiments.run(store, batch, workers)
    wall = time.perf_counter() - started
    store.dispose()
    return wall


def workers_section(runs: int) -> None:
    ceiling = _ceiling()
    one = _batch_wall(_scratch(), runs, 1)
    two = _batch_wall(_scratch(), runs, 2)
    _header(f"3. dpb-nv batch of {runs} runs", "workers 1", "workers 2")
    _row("batch wall (speed-up = ratio)", one, two, "s", ">= 1.6x", one / two >= 1.6)
    print(f"  machine ceiling (2 CPU-bound loops at once vs one after the other): {ceiling:.2f}x")


def postgres_section(runs: int, admin_url: str) -> None:
    """The same runs on both back ends, one run at a time, alternating which goes first."""
    from sqlalchemy import create_engine, event, text
    from sqlalchemy.engine import make_url

    url = make_url(admin_url).set(drivername="postgresql+psycopg")
    admin = create_engine(url, isolation_level="AUTOCOMMIT")
    name = f"dxnn_overhead_{uuid.uuid4().hex[:8]}"
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    stores = {
        "postgresql": open_store(url.set(database=name).render_as_string(hide_password=False)),
        "sqlite": open_store(_scratch()),
    }
    walls = {backend: 0.0 for backend in stores}
    sent = {backend: 0 for backend in stores}
    for backend, store in stores.items():

        def count(_connection, _cursor, statement, *_args, backend=backend) -> None:
            sent[backend] += not statement.startswith("BEGIN")  # psycopg's BEGINs go unseen

        event.listen(store.engine, "before_cursor_execute", count)
    try:
        # Untimed: the first run of a process loads the compiled kernels.
        experiments.run(stores["sqlite"], experiments.Batch("dpb-nv", resolve("dpb-nv"), (0,)), 1)
        sent["sqlite"] = 0
        for seed in range(1, runs + 1):
            for backend in sorted(stores, reverse=seed % 2 == 0):
                batch = experiments.Batch("dpb-nv", resolve("dpb-nv"), (seed,))
                started = time.perf_counter()
                experiments.run(stores[backend], batch, 1)
                walls[backend] += time.perf_counter() - started
        pg, lite = walls["postgresql"], walls["sqlite"]
        _header(f"4. dpb-nv, {runs} runs on each back end, alternating", "PostgreSQL", "SQLite")
        _row("wall of all runs", pg, lite, "s", "<= 1.3x", pg <= 1.3 * lite)
        _row("  statements per run", sent["postgresql"] / runs, sent["sqlite"] / runs)
    finally:
        for store in stores.values():
            store.dispose()
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def list_section(populations: int = 500) -> None:
    from dxnn_db.cli.main import main

    url = _scratch()
    store = open_store(url)
    for i in range(populations):
        new_population(store, "xor", resolve("xor"), name=f"p{i}", seed=i)
    store.dispose()
    times = []
    for _ in range(5):
        started = time.perf_counter()
        with redirect_stdout(io.StringIO()):
            main(["list", "--db", url])
        times.append(time.perf_counter() - started)
    median = statistics.median(times)
    _header(f"5. dxnn list, {populations} populations, in process (median of 5)", "ours", "target")
    _row("wall", median, 0.5, "s", "<= 0.5 s", median <= 0.5)


# ---- 6. whole commands against an independent peer ---------------------------------------------
# Seeds 5001 on: no setting of this project was chosen on them (docs/benchmarks.md: seeds 1-150,
# 1001-1100 chose settings; 2001-2100 were held out and reported).
COMMAND_SEED = 5001
DPB_V_CMAES = {
    "tuning": "cmaes",
    "population_size": 2,
    "base_max_mistakes": 100,
    "cmaes_sigma": 2.0,
    "cmaes_popsize": 6,
}
DPB_NV_BEST = {  # docs/benchmarks.md, third pass: recurrent seed, DXNN2, restart, population 5
    "seed_recurrent": True,
    "perturbation": "dxnn2",
    "base_max_mistakes": 5,
    "stall_generations": 5,
    "stall_gain": 0.05,
    "population_size": 5,
}
COMMAND_CASES = {"dpb-v": DPB_V_CMAES, "dpb-nv": DPB_NV_BEST}


def _sets(settings: dict) -> list[str]:
    """`--set KEY=VALUE` for each setting, its value as TOML writes it (true, not True)."""
    return [
        part
        for key, value in settings.items()
        for part in ("--set", f"{key}={json.dumps(value) if isinstance(value, bool) else value}")
    ]


def _timed_command(argv: list[str]) -> tuple[float, dict]:
    started = time.perf_counter()
    done = subprocess.run(argv, check=True, capture_output=True, text=True)
    return time.perf_counter() - started, json.loads(done.stdout)


def _dxnn_command(task: str, runs: int) -> list[str]:
    dxnn = shutil.which("dxnn")
    command = [dxnn] if dxnn else [sys.executable, "-m", "dxnn_db"]
    return [
        *command, "bench", "dpb", "--task", task, "--runs", str(runs), "--workers", "1",
        "--seed", str(COMMAND_SEED), *_sets(COMMAND_CASES[task]), "--format", "json",
        "--db", _scratch(),
    ]  # fmt: skip


def _peer_command(task: str, runs: int) -> list[str]:
    return [
        sys.executable, str(HERE / "cmaes_user.py"), "--task", task, "--runs", str(runs),
        "--seed", str(COMMAND_SEED), "--format", "json",
    ]  # fmt: skip


def _evolve_in_process(task: str, runs: int) -> tuple[float, list[int]]:
    import dxnn_db

    db = _scratch()
    started = time.perf_counter()
    evaluations = [
        dxnn_db.evolve(task, db=db, seed=seed, **COMMAND_CASES[task]).evaluations
        for seed in range(COMMAND_SEED, COMMAND_SEED + runs)
    ]
    return time.perf_counter() - started, evaluations


def _peer_in_process(task: str, runs: int) -> tuple[float, list[int]]:
    started = time.perf_counter()
    evaluations = [
        cmaes_user.solve(task, seed)["evaluations"]
        for seed in range(COMMAND_SEED, COMMAND_SEED + runs)
    ]
    return time.perf_counter() - started, evaluations


def commands_section(runs: int, rounds: int) -> None:
    """Whole commands as a user types them, and the same runs in process, against the peer."""
    # Untimed: compile the peer's numba functions into its cache once, as a user's first run.
    subprocess.run(_peer_command("dpb-nv", 1), check=True, capture_output=True)
    for task in COMMAND_CASES:  # and load each task's compiled code into this process, each side
        _peer_in_process(task, 1)
        _evolve_in_process(task, 1)
    for task in COMMAND_CASES:
        walls: dict[str, list[float]] = {"ours": [], "peer": [], "ours in": [], "peer in": []}
        counts: dict[str, list[int]] = {"ours": [], "peer": []}
        for r in range(rounds):  # which side goes first alternates
            for side in ("ours", "peer") if r % 2 == 0 else ("peer", "ours"):
                if side == "ours":
                    wall, report = _timed_command(_dxnn_command(task, runs))
                    evaluations = [run["evaluations"] for run in report["runs"] if run["solved"]]
                    wall_in, _ = _evolve_in_process(task, runs)
                else:
                    wall, report = _timed_command(_peer_command(task, runs))
                    evaluations = [run["evaluations"] for run in report["runs"] if run["solved"]]
                    wall_in, _ = _peer_in_process(task, runs)
                walls[side].append(wall)
                walls[f"{side} in"].append(wall_in)
                if r == 0:
                    counts[side] = evaluations
        settings = " ".join(_sets(COMMAND_CASES[task])[1::2])
        _header(
            f"6. {task}, {runs} runs (seeds {COMMAND_SEED}-{COMMAND_SEED + runs - 1}), "
            f"median of {rounds} interleaved rounds; ours: {settings}",
            "DXNN",
            "peer",
        )
        us, them = statistics.median(walls["ours"]), statistics.median(walls["peer"])
        _row("whole command wall", us, them, "s", "<= 2x", us <= 2 * them)
        us_in, them_in = statistics.median(walls["ours in"]), statistics.median(walls["peer in"])
        _row("  the same runs in process (evolve / solve)", us_in, them_in, "s")
        _row("  runs solved", len(counts["ours"]), len(counts["peer"]))
        _row(
            "  evaluations per solved run (median)",
            statistics.median(counts["ours"]) if counts["ours"] else float("nan"),
            statistics.median(counts["peer"]) if counts["peer"] else float("nan"),
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--command-runs", type=int, default=10, help="runs per command (6)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (6)")
    parser.add_argument("--postgres", help="an account that may CREATE DATABASE")
    parser.add_argument(
        "--skip",
        nargs="*",
        default=[],
        choices=["xor", "dpb", "workers", "postgres", "list", "commands"],
    )
    args = parser.parse_args()
    print(f"loop overhead, {args.runs} runs per row; ratios are ours / theirs")
    if "xor" not in args.skip:
        xor_section(args.runs)
    if "dpb" not in args.skip:
        dpb_section(args.runs)
    if "workers" not in args.skip:
        workers_section(args.runs)
    if args.postgres and "postgres" not in args.skip:
        postgres_section(args.runs, args.postgres)
    if "list" not in args.skip:
        list_section()
    if "commands" not in args.skip:
        commands_section(args.command_runs, args.rounds)


if __name__ == "__main__":
    main()
