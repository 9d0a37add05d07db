"""A real `dxnn run` killed with SIGKILL at seeded moments — inside tuning, inside the selection
transaction, inside an offspring's mutation transaction — and resumed, ends exactly as an
uninterrupted run with the same seed. On SQLite and PostgreSQL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from run_snapshot import snapshot
from sqlalchemy import func, select

from dxnn_db.models import GenerationStat, Population
from dxnn_db.store import open_store

RUN = ["--seed", "3", "--set", "population_size=6", "--max-generations", "6"]
# Seconds the killed process sleeps inside its selection and mutation transactions after saying
# where it is, so the kill lands inside the open transaction.
PAUSE = "0.4"


def _run_until(arguments: list[str], kind: str, nth: int) -> bool:
    """Start `dxnn …`; SIGKILL it at the nth `kind` event of generation >= 1. True if killed."""
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", *arguments, "--progress", "jsonl"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "DXNN_EVENT_PAUSE": PAUSE},
    )
    seen = 0
    try:
        for line in process.stdout:
            event = json.loads(line)
            if event["event"] == kind and event.get("generation", 0) >= 1:
                seen += 1
                if seen == nth:
                    os.kill(process.pid, signal.SIGKILL)
                    process.wait(timeout=30)
                    return True
        process.wait(timeout=300)
        assert process.returncode == 0, process.stderr.read()
        return False
    finally:
        if process.poll() is None:
            process.kill()
        process.stdout.close()
        process.stderr.close()


def _unfinished_with_a_committed_generation(url: str, name: str) -> None:
    store = open_store(url)
    with store.read() as session:
        population = session.scalars(select(Population).where(Population.name == name)).one()
        generations = session.scalar(
            select(func.count()).where(GenerationStat.population_id == population.id)
        )
    store.dispose()
    assert population.stage != "done", "the kill came after the end of the run"
    assert generations >= 1


# A neural population, one whose agents draw their core type (neural or substrate), and a
# substrate that learns as it runs and remembers its last outputs.
MIXED = ["--set", 'core=["neural", "substrate"]']
PLASTIC = [
    *("--set", "core=substrate", "--set", "substrate_plasticity=iterative"),
    *("--set", "substrate_link_form=jordan_recurrent"),
]


@pytest.mark.parametrize("cores", [[], MIXED, PLASTIC], ids=["neural", "mixed", "plastic"])
def test_killed_runs_resume_to_the_uninterrupted_result(db_url, dxnn, cores):
    whole = dxnn(
        "run", "xor", "--name", "whole", *RUN, *cores, "--progress", "none", "--db", db_url
    )
    assert whole.returncode == 0, whole.stderr
    rng = np.random.default_rng(20261212)
    kills = [
        ("tuned", int(rng.integers(1, 6))),
        ("selected", 1),
        ("offspring", int(rng.integers(1, 4))),
        ("tuned", int(rng.integers(1, 6))),
    ]
    command = ["run", "xor", "--name", "killed", *RUN, *cores, "--db", db_url]
    for kind, nth in kills:
        assert _run_until(command, kind, nth), f"the run finished before the {kind} kill"
        _unfinished_with_a_committed_generation(db_url, "killed")
        command = ["resume", "killed", "--db", db_url]
    result = dxnn(*command, "--progress", "none")
    assert result.returncode == 0, result.stderr
    store = open_store(db_url)
    killed = snapshot(store, "killed")
    assert killed == snapshot(store, "whole")
    if cores == MIXED:
        kinds = {genotype.kind for genotype in killed["genotypes"].values()}
        assert kinds == {"neural", "substrate"}, kinds
    store.dispose()


def test_a_second_run_of_a_running_population_is_refused(sqlite_url, dxnn):
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dxnn_db",
            "run",
            "xor",
            "--name",
            "busy",
            *RUN,
            "--progress",
            "jsonl",
            "--db",
            sqlite_url,
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "DXNN_EVENT_PAUSE": "3"},
    )
    try:
        for line in process.stdout:
            if json.loads(line)["event"] == "selected":  # now paused inside the transaction
                break
        result = dxnn("resume", "busy", "--db", sqlite_url)
        assert result.returncode == 2
        assert result.stderr.count("\n") == 1
        assert f"'busy' is already running (pid {process.pid} on" in result.stderr
    finally:
        process.kill()
        process.wait()
        process.stdout.close()
