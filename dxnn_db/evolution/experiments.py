"""Batches of independent seeded runs (benchmarks, ablations): recorded and resumable.

A batch is a scape, a configuration and a list of seeds. Its populations are named
`bench-SCAPE-KEY-SEED`, KEY a digest of the configuration, so running the same batch again
resumes the unfinished runs and reuses the finished ones; runs go to worker processes, each
opening its own connection to the one database.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import queue
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..config import UNKEYED_DEFAULTS, Config, from_stored, resolve
from ..models.populations import populations_named, populations_starting
from ..records import Summary
from ..store import Store, open_store
from .initialize import create_population
from .processes import adopt_environment, helper_context, start, stop
from .runs import make_driver


@dataclass(frozen=True)
class Batch:
    scape: str
    config: Config
    seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        config = self.config.to_dict()
        keyed = {
            k: v for k, v in config.items() if k not in UNKEYED_DEFAULTS or UNKEYED_DEFAULTS[k] != v
        }
        text = json.dumps({"scape": self.scape, **keyed}, sort_keys=True)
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


def recorded_batches(session, scape: str, exclude: str) -> list[tuple[str, list[str]]]:
    """(label, run names) of every other finished batch of `scape` in this database."""
    prefix = f"bench-{scape}-"
    # KEY-SEED exactly: dpb-nv's prefix also starts every dpb-nv-damped name.
    name = re.compile(rf"{re.escape(prefix)}([0-9a-f]{{8}})-\d+")
    groups: dict[str, list[Any]] = {}
    for population in populations_starting(session, prefix):
        match = name.fullmatch(population.name)
        if match and match[1] != exclude:
            groups.setdefault(match[1], []).append(population)
    return [
        (label(scape, from_stored(scape, members[0].config)), [p.name for p in members])
        for members in groups.values()
        if all(p.stage == "done" for p in members)
    ]


def prepare(store: Store, batch: Batch) -> list[str]:
    """Create the batch's missing populations; returns the names of the unfinished runs."""
    with store.transaction() as session:
        existing = populations_named(session, batch.names)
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


def _run_one(store: Store, name: str) -> tuple[Summary, float]:
    started = time.perf_counter()
    summary = make_driver(store, name).run()
    return summary, time.perf_counter() - started


def _helper(url: str, todo, done, environment: dict[str, str]) -> None:
    """A helper process: run the names it takes from `todo` until the end mark, reporting each
    (summary, seconds), or the error that stopped it, on `done`."""
    adopt_environment(environment)
    try:
        store = open_store(url)
    except BaseException as err:  # e.g. the server refused one more connection
        done.put(("error", _picklable(err)))
        return
    try:
        for name in iter(todo.get, None):
            try:
                done.put(("ok", _run_one(store, name)))
            except BaseException as err:  # the parent re-raises it
                done.put(("error", _picklable(err)))
                return
    finally:
        store.dispose()


def _picklable(err: BaseException) -> BaseException:
    try:
        pickle.loads(pickle.dumps(err))
        return err
    except Exception:
        return RuntimeError(f"{type(err).__name__}: {err}")


def run(
    store: Store,
    batches: Batch | Sequence[Batch],
    workers: int = 1,
    on_done: Callable[[Summary, float], None] | None = None,
    executor: str = "local",
    on_idle: Callable[[], None] | None = None,
) -> None:
    """Run every unfinished run of the batches, `workers` at a time: a run is the unit of
    parallel work, and one pool of processes serves all the batches. With the "queue" executor
    each run is one job for the `dxnn worker` processes (evolution/queue), however many.
    `on_idle` is called once, in this process, when it has no run left to take while helpers
    still run theirs (the caller's own after-work can start there: e.g. its imports)."""
    batches = [batches] if isinstance(batches, Batch) else list(batches)
    names = [name for batch in batches for name in prepare(store, batch)]
    if executor == "queue":
        from .queue.coordinator import run_batch

        results = (
            (make_driver(store, name).summary(), seconds)
            for name, seconds in run_batch(store, names)
        )
    else:
        warm = {(batch.scape, batch.key): (batch.scape, batch.config) for batch in batches}
        results = _results(store, names, workers, list(warm.values()), on_idle)
    for summary, seconds in results:
        if on_done is not None:
            on_done(summary, seconds)


def _results(
    store: Store,
    names: list[str],
    workers: int,
    warm: Sequence[tuple[str, Config]] = (),
    on_idle: Callable[[], None] | None = None,
) -> Iterator[tuple[Summary, float]]:
    """Each run's (summary, wall seconds), as they finish. With several workers this process is
    one of them: it and `workers - 1` helper processes take the next run from one shared queue
    whenever they are free, so nobody waits while runs are left (a long run at the end of the
    queue costs only itself). Helpers are forked from a server preloaded with `warm`'s scapes
    (processes.helper_context)."""
    if workers <= 1 or len(names) <= 1:
        for name in names:
            yield _run_one(store, name)
        return
    context = helper_context(warm)
    todo, done = context.Queue(), context.Queue()
    todo.cancel_join_thread()  # names left unsent when the batch stops must not block the exit
    helpers = [
        context.Process(target=_helper, args=(store.url, todo, done, dict(os.environ)), daemon=True)
        for _ in range(min(workers, len(names)) - 1)
    ]
    for name in names:
        todo.put(name)
    for _ in range(len(helpers) + 1):  # one end mark for each taker, this process included
        todo.put(None)
    starter = start(helpers, context)  # this process begins its first run meanwhile
    left, working = len(names), True
    try:
        while left:
            for result in _finished(done, block=not working, helpers=helpers):
                left -= 1
                yield result
            if working and left:
                name = todo.get()
                if name is None:
                    working = False
                    if on_idle is not None and left:
                        on_idle()
                else:
                    left -= 1
                    yield _run_one(store, name)
    finally:
        stop(helpers, starter)


def _finished(done, block: bool, helpers) -> Iterator[tuple[Summary, float]]:
    """The helpers' results that are in; with `block`, wait for at least one."""
    while True:
        try:
            kind, value = done.get(timeout=1.0) if block else done.get_nowait()
        except queue.Empty:
            if not block:
                return
            if not any(helper.is_alive() for helper in helpers) and done.empty():
                raise RuntimeError("a helper process died without its result") from None
            continue
        if kind == "error":
            raise value
        yield value
        block = False
