"""Thirty SIGKILLs at seeded random moments of one long dpb-nv-damped run, alternating between a
SQLite and a PostgreSQL copy of the run and resuming each time: both end row for row as the
uninterrupted run with the same seed (and so as each other).

A moment is drawn from the suite's seed: the nth event of a kind (a tuning phase written, inside
the selection transaction, inside an offspring's mutation transaction, the generation record —
the events pause inside their transactions so the kill lands there), or a random delay after the
process said anything, which lands wherever the run happens to be (tuning, the damped champion
test, start-up, a commit)."""

from __future__ import annotations

import interrupting
import numpy as np
from run_snapshot import snapshot

from dxnn_db.store import open_store

RUN = ["--seed", "5", "--set", "population_size=6", "--max-generations", "24"]
KILLS = 30
PAUSE = "0.15"  # seconds each event sleeps inside its transaction
KINDS = ("tuned", "selected", "offspring", "generation", "delay")


def _moments(count: int) -> list[tuple[str, float]]:
    rng = np.random.default_rng(20261216)
    moments = []
    for _ in range(count):
        kind = KINDS[int(rng.integers(len(KINDS)))]
        if kind == "delay":
            moments.append((kind, float(rng.uniform(0.0, 1.5))))
        else:
            moments.append((kind, float(rng.integers(1, 4 if kind == "tuned" else 2))))
    return moments


def _run_until(arguments: list[str], kind: str, amount: float) -> bool:
    """Start `dxnn …` and SIGKILL it at the moment; True if it was killed before finishing."""
    process = interrupting.start(arguments, pause=PAUSE)
    if kind == "delay":
        moment = {"after_seconds": amount}
    else:
        moment = {"at": interrupting.nth(kind, int(amount))}
    return interrupting.watch(process, interrupting.kill(process), **moment).killed


def test_thirty_kills_alternating_backends_end_as_the_uninterrupted_run(
    sqlite_url, postgres_url, dxnn, dxnn_inprocess
):
    urls = (sqlite_url, postgres_url)
    for url in urls:
        result = dxnn(
            "run", "dpb-nv-damped", "--name", "whole", *RUN, "--progress", "none", "--db", url
        )
        assert result.returncode == 0, result.stderr
    commands = {
        url: ["run", "dpb-nv-damped", "--name", "killed", *RUN, "--db", url] for url in urls
    }
    killed = {url: 0 for url in urls}
    for number, (kind, amount) in enumerate(_moments(KILLS)):
        url = urls[number % 2]
        if _run_until(commands[url], kind, amount):
            killed[url] += 1
        commands[url] = ["resume", "killed", "--db", url]
        check = dxnn_inprocess("db", "check", "--db", url)
        assert check.returncode == 0, check.stdout + check.stderr
    # Almost every moment falls inside the run (a late one may come after its end).
    assert min(killed.values()) >= KILLS // 2 - 2, killed
    snapshots = []
    for url in urls:
        result = dxnn(*commands[url], "--progress", "none")
        assert result.returncode == 0, result.stderr
        store = open_store(url)
        snapshots += [snapshot(store, "killed"), snapshot(store, "whole")]
        store.dispose()
    assert snapshots[0] == snapshots[1], "SQLite: the killed run differs from the uninterrupted"
    assert snapshots[2] == snapshots[3], "PostgreSQL: the killed run differs"
    assert snapshots[0] == snapshots[2], "SQLite and PostgreSQL runs differ"
