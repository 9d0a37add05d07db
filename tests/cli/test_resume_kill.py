"""A real `dxnn run` killed with SIGKILL at seeded moments — inside tuning, inside the selection
transaction, inside an offspring's mutation transaction — and resumed, ends exactly as an
uninterrupted run with the same seed. On SQLite and PostgreSQL."""

from __future__ import annotations

import interrupting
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


def _run_until(arguments: list[str], kind: str, n: int) -> bool:
    """Start `dxnn …`; SIGKILL it at the nth `kind` event of generation >= 1. True if killed."""
    process = interrupting.start(arguments, pause=PAUSE)
    later = interrupting.nth(kind, n, where=lambda event: event.get("generation", 0) >= 1)
    watched = interrupting.watch(process, interrupting.kill(process), at=later)
    if not watched.fired:
        assert watched.returncode == 0, watched.stderr
    return watched.killed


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
    for kind, n in kills:
        assert _run_until(command, kind, n), f"the run finished before the {kind} kill"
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
    process = interrupting.start(
        ["run", "xor", "--name", "busy", *RUN, "--db", sqlite_url], pause="3"
    )
    results = []

    def resume_then_kill() -> None:  # the run is paused inside its selection transaction
        results.append(dxnn("resume", "busy", "--db", sqlite_url))
        interrupting.kill(process)()

    assert interrupting.watch(process, resume_then_kill, at=interrupting.nth("selected", 1)).fired
    (result,) = results
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert f"'busy' is already running (pid {process.pid} on" in result.stderr
