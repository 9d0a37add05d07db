"""One row per population (`dxnn list`, `dxnn status`, `dxnn_db.populations`), in plain SQL that
any connection runs: a SQLAlchemy session on every database (analysis/status.py), and on a
SQLite file the standard library's sqlite3 alone (`quick_rows`), so that `dxnn list` costs no
SQLAlchemy import — half a second, most of the command. Three queries, whatever the number of
populations.

The fast path takes only the common case (a `sqlite:///` file that opens read-only at the
schema's head revision) and answers None for anything else, which the caller then opens as every
command does, with every check and every error message the store has: this module never refuses.
"""

from __future__ import annotations

import json
import socket
import sqlite3
from collections.abc import Callable, Iterable, Sequence
from datetime import datetime
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from ..leasing import holder_description, lease_is_free
from ..store_names import SCHEMA_HEAD, VERSION_TABLE, resolve_url

Execute = Callable[[str, dict[str, Any]], Iterable[Sequence[Any]]]


_POPULATIONS = """
SELECT p.id, p.name, p.scape, p.seed, p.generation, p.stage, p.outcome, p.evaluations,
       p.champion_serial, p.created_at, p.lease_token, p.lease_host, p.lease_pid,
       p.lease_expires_at, g.best_fitness, g.diversity, alive.n, champion.fitness,
       p.config, p.updated_at, p.next_serial, p.lease_epoch
FROM population p
LEFT JOIN (SELECT population_id, max(generation) AS latest FROM generation_stat
           GROUP BY population_id) last ON last.population_id = p.id
LEFT JOIN generation_stat g ON g.population_id = p.id AND g.generation = last.latest
LEFT JOIN (SELECT population_id, count(*) AS n FROM agent WHERE status = 'alive'
           GROUP BY population_id) alive ON alive.population_id = p.id
LEFT JOIN agent champion ON champion.population_id = p.id
                        AND champion.serial = p.champion_serial
{where}ORDER BY p.id
"""
# A steady-state run's champion candidates per species: its dead pool and its living agents.
_POOLED = """
SELECT d.population_id, d.species, a.serial, d.fitness, a.neuron_count
FROM dead_pool d JOIN agent a ON a.id = d.agent_id
WHERE d.left_at IS NULL
"""
_LIVING = """
SELECT population_id, species, serial, fitness, neuron_count FROM agent
WHERE species IS NOT NULL AND status = 'alive' AND fitness IS NOT NULL
"""
_SPECIES_ORDER = {"prey": 0, "predator": 1}


def fittest(candidates: list[tuple[int, float, int]]) -> tuple[int, float, int] | None:
    """The champion of (serial, fitness, neurons) candidates: the fittest, ties to fewer neurons,
    then the lower serial (the steady-state driver's rule for a species' champion)."""
    return min(candidates, key=lambda c: (-c[1], c[2], c[0])) if candidates else None


def species_champions(execute: Execute) -> dict[int, list[tuple[str, int, float, int]]]:
    """Population id -> (species, serial, fitness, neurons) of each species' champion (prey
    first), for every steady-state run at once."""
    candidates: dict[tuple[int, str], list[tuple[int, float, int]]] = {}
    for query in (_POOLED, _LIVING):
        for pid, species, serial, fitness, neurons in execute(query, {}):
            candidates.setdefault((pid, species), []).append((serial, fitness, neurons))
    champions: dict[int, list[tuple[str, int, float, int]]] = {}
    for (pid, species), found in sorted(
        candidates.items(), key=lambda i: (i[0][0], _SPECIES_ORDER.get(i[0][1], 2), i[0][1])
    ):
        serial, fitness, neurons = fittest(found)
        champions.setdefault(pid, []).append((species, serial, fitness, neurons))
    return champions


def _stamp(value: datetime | str | None) -> datetime | None:
    """A stored timestamp: sqlite3 hands SQLite's text back as it is stored (naive UTC)."""
    return datetime.fromisoformat(value) if isinstance(value, str) else value


def _readable(config: str | dict, updated_at: datetime | str) -> None:
    """Read the columns the listing does not show as well, so that a damaged row fails here as
    it fails every other command (a stored JSON value that is not JSON: JSONDecodeError, which
    the command names as damage; sqlite3 hands JSON back as text, PostgreSQL as a dict)."""
    if isinstance(config, str):
        json.loads(config)
    _stamp(updated_at)


def population_rows(execute: Execute, name: str | None = None) -> list[dict[str, Any]]:
    """Every population (or the one named), oldest first, with its latest generation's figures."""
    where, params = ("WHERE p.name = :name ", {"name": name}) if name is not None else ("", {})
    host = socket.gethostname()
    by_species = species_champions(execute)
    rows = []
    for row in execute(_POPULATIONS.format(where=where), params):
        (pid, name_, scape, seed, generation, stage, outcome, evaluations, champion_serial,
         created_at, token, lease_host, lease_pid, expires_at, best, diversity, alive,
         champion_fitness, config, updated_at, *_) = row  # fmt: skip
        _readable(config, updated_at)
        lease = SimpleNamespace(
            lease_token=token,
            lease_host=lease_host,
            lease_pid=lease_pid,
            lease_expires_at=_stamp(expires_at),
        )
        rows.append(
            {
                "name": name_,
                "scape": scape,
                "seed": seed,
                "generation": generation,
                "stage": stage,
                "outcome": outcome,
                "evaluations": evaluations,
                "alive": alive or 0,
                "champion": f"{name_}/{champion_serial}" if champion_serial is not None else None,
                "champion_fitness": champion_fitness,
                # a steady-state run: each species' champion (the first species' is the run's)
                "species_champions": [
                    {
                        "species": species,
                        "champion": f"{name_}/{serial}",
                        "fitness": fitness,
                        "neurons": neurons,
                    }
                    for species, serial, fitness, neurons in by_species.get(pid, [])
                ],
                # the best fitness of the latest generation (a solved run's champion, the first
                # to reach the goal, may be less fit: see status.champion_account)
                "best_fitness": best,
                "diversity": diversity,
                "running": None if lease_is_free(lease, host) else holder_description(lease),
                "created_at": _stamp(created_at).isoformat(timespec="seconds"),
            }
        )
    return rows


def _sqlite_file(db_url: str | None) -> Path | None:
    """The file of a plain `sqlite:///PATH` URL as the store resolves it; None for any other."""
    url = resolve_url(db_url)
    prefix = "sqlite:///"
    if not url.startswith(prefix) or "?" in url or url == prefix:
        return None
    return Path(url[len(prefix) :])


def quick_rows(db_url: str | None) -> list[dict[str, Any]] | None:
    """`population_rows` of a SQLite file read with sqlite3 alone (read-only: SQLite itself
    keeps it from writing), or None where that is not the common case — another database, a
    missing, foreign, damaged or locked file, a schema not at head — for the store to open."""
    path = _sqlite_file(db_url)
    if path is None or not path.is_file():
        return None
    try:
        connection = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    except sqlite3.Error:
        return None
    try:
        revision = connection.execute(f"SELECT version_num FROM {VERSION_TABLE}").fetchall()
        if revision != [(SCHEMA_HEAD,)]:
            return None
        with connection:  # one read transaction: the three queries see one state
            connection.execute("BEGIN")
            return population_rows(lambda sql, params: connection.execute(sql, params))
    except (sqlite3.Error, ValueError):  # e.g. a damaged row: the store names it
        return None
    finally:
        connection.close()
