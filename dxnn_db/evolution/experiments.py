"""Batches of independent seeded runs (benchmarks, ablations): recorded and resumable.

A batch is a scape, a configuration and a list of seeds. Its populations are named
`bench-SCAPE-KEY-SEED`, KEY a digest of the configuration, so running the same batch again
resumes the unfinished runs and reuses the finished ones; runs go to worker processes, each
opening its own connection to the one database.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from multiprocessing import get_context

from sqlalchemy import select
from sqlalchemy.orm import Session

from ..config import Config, from_stored, resolve
from ..models import Population
from ..store import Store, open_store
from .driver import Summary
from .initialize import create_population
from .runs import make_driver


@dataclass(frozen=True)
class Batch:
    scape: str
    config: Config
    seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        text = json.dumps({"scape": self.scape, **self.config.to_dict()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:8]

    def name(self, seed: int) -> str:
        return f"bench-{self.scape}-{self.key}-{seed}"

    @property
    def names(self) -> list[str]:
        return [self.name(seed) for seed in self.seeds]


def label(scape: str, config: Config) -> str:
    """What a configuration changes from the scape's defaults, e.g. 'tuning="cmaes"'."""
    default = resolve(scape).to_dict()
    changed = [f"{k}={json.dumps(v)}" for k, v in config.to_dict().items() if default.get(k) != v]
    return " ".join(changed) or "defaults"


def recorded_batches(session: Session, scape: str, exclude: str) -> list[tuple[str, list[str]]]:
    """(label, run names) of every other finished batch of `scape` in this database."""
    prefix = f"bench-{scape}-"
    groups: dict[str, list[Population]] = {}
    for population in session.scalars(select(Population).where(Population.name.like(f"{prefix}%"))):
        key = population.name.removeprefix(prefix).rsplit("-", 1)[0]
        if key != exclude:
            groups.setdefault(key, []).append(population)
    return [
        (label(scape, from_stored(scape, members[0].config)), [p.name for p in members])
        for members in groups.values()
        if all(p.stage == "done" for p in members)
    ]


def prepare(store: Store, batch: Batch) -> list[str]:
    """Create the batch's missing populations; returns the names of the unfinished runs."""
    with store.transaction() as session:
        existing = {
            p.name: p
            for p in session.scalars(select(Population).where(Population.name.in_(batch.names)))
        }
        for seed in batch.seeds:
            if batch.name(seed) not in existing:
                create_population(
                    session,
                    name=batch.name(seed),
                    scape=batch.scape,
                    config=batch.config,
                    seed=seed,
                )
        return [
            name for name in batch.names if name not in existing or existing[name].stage != "done"
        ]


_stores: dict[str, Store] = {}  # a worker process's open store, one per database


def _run_one(store: Store, name: str) -> tuple[Summary, float]:
    started = time.perf_counter()
    summary = make_driver(store, name).run()
    return summary, time.perf_counter() - started


def _run_in_worker(url: str, name: str) -> tuple[Summary, float]:
    if url not in _stores:
        _stores[url] = open_store(url)
    return _run_one(_stores[url], name)


def run(
    store: Store,
    batches: Batch | Sequence[Batch],
    workers: int = 1,
    on_done: Callable[[Summary, float], None] | None = None,
    executor: str = "local",
) -> None:
    """Run every unfinished run of the batches, `workers` at a time: a run is the unit of
    parallel work, and one pool of processes serves all the batches. With the "queue" executor
    each run is one job for the `dxnn worker` processes (evolution/queue), however many."""
    batches = [batches] if isinstance(batches, Batch) else list(batches)
    names = [name for batch in batches for name in prepare(store, batch)]
    if executor == "queue":
        from .queue.coordinator import run_batch

        results = (
            (make_driver(store, name).summary(), seconds)
            for name, seconds in run_batch(store, names)
        )
    else:
        results = _results(store, names, workers)
    for summary, seconds in results:
        if on_done is not None:
            on_done(summary, seconds)


def _results(store: Store, names: list[str], workers: int) -> Iterator[tuple[Summary, float]]:
    """Each run's (summary, wall seconds), as they finish. With several workers this process is
    one of them: it runs from the same queue while `workers - 1` helper processes start up and
    work, each kept two runs ahead so it never waits for this one."""
    queue = deque(names)
    if workers <= 1 or len(names) <= 1:
        while queue:
            yield _run_one(store, queue.popleft())
        return
    helpers = min(workers, len(names)) - 1
    with ProcessPoolExecutor(helpers, mp_context=get_context("spawn")) as pool:
        running: set = set()
        while queue or running:
            while queue and len(running) < 2 * helpers:
                running.add(pool.submit(_run_in_worker, store.url, queue.popleft()))
            finished = {future for future in running if future.done()}
            running -= finished
            for future in finished:
                yield future.result()
            if queue:
                yield _run_one(store, queue.popleft())
            elif running:
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield future.result()
