"""The generational driver (spec §6): tune -> select -> mutate, each stage idempotent.

`population.stage` says where the current generation is. Each stage reads what it needs from the
database in bulk, works in memory, and commits what it did in a few short fenced transactions
(models/storage.py holds every statement); every stage starts from what the database holds, so a
run killed at any moment resumes to exactly the result it would have had: the randomness of each
step is keyed by (seed, generation, serial, purpose), never by what happened before in this
process.

- tune: the living agents without a tuning row for this generation (read by the transaction
  that made them, or after a resume in a read of their own) are compiled, tuned in memory in
  lockstep groups (all of a group stop at the tick one of them reaches the goal; in a pool of
  worker processes started once per run, when asked) and written back in batches of whole
  groups. The decision counts the generation (lockstep rule), chooses the champion and plans
  the next selection; the transaction of the last batch records it and makes the next
  generation's offspring (the mutate stage's work) — or, when the run ends and the champion's
  solution is measured first (e.g. the double pole generalization), the record is a
  transaction of its own after it, outside any lock.
- select: the Competition plan (removed agents die, offspring are planned with their serials)
  is stored with the generation's record; this stage of its own remains for a population that
  starts again (stall_generations) and for runs resumed from older versions.
- mutate: the offspring's topological mutation phases are planned in memory from their parents'
  genotypes, and one transaction clones every planned offspring and writes the phases' edits in
  a few batched statements; then the generation advances. A stage of its own after the select
  stage, a queue's tune stage, or a resume between a record and its offspring.

A generation is one write transaction and no read (tests/evolution/test_driver.py).
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from multiprocessing import get_context
from typing import Any

from ..config import Config
from ..genotype import Genotype
from ..models.storage import (
    Decision,
    RunStorage,
    Selection,
    StoredRun,
    TunedAgent,
    TuningWrite,
    stored_run,
)
from ..mutators.clone import clone_offspring
from ..mutators.phase import plan_mutation, write_mutations
from ..rng import Purpose, generator
from ..runtime.phenotype import compile_genotype
from ..sims.registry import make_scape, scape_spec
from ..store import Store
from .initialize import seed_genotype, seed_genotypes
from .lease import Lease
from .lockstep import AgentCount, count_generation
from .processes import interrupts_ignored, stop
from .selection import Candidate, competition, rank
from .tuning import TuningJob, TuningResult, lockstep_groups, run_group

Event = dict[str, Any]
PAUSE_VARIABLE = "DXNN_EVENT_PAUSE"  # test hook: seconds to sleep after in-transaction events
# Tuning results are written back in batches: at most this many, or this many seconds apart (a
# crash loses at most one batch of work, which the resumed run redoes identically).
BATCH_RESULTS = 32
BATCH_SECONDS = 1.0


@dataclass(frozen=True)
class Summary:
    name: str
    outcome: str
    generation: int
    evaluations: int
    champion_serial: int | None
    champion_fitness: float | None
    champion_neurons: int | None


class Driver:
    def __init__(
        self,
        store: Store,
        name: str,
        *,
        workers: int = 1,
        executor: str = "local",
        on_event: Callable[[Event], None] | None = None,
        stored: StoredRun | None = None,
    ):
        self.store = store
        self.name = name
        self.workers = max(1, workers)
        # "local": this process (and `workers - 1` helpers) tunes; "queue": `dxnn worker`
        # processes anywhere do, through the job queue in the database (evolution/queue).
        self.executor = executor
        self.on_event = on_event or (lambda event: None)
        run = stored or stored_run(store, name)
        self.population_id, self.scape, self.seed = run.population_id, run.scape, run.seed
        self.config: Config = run.config
        self.lease = Lease(store, self.population_id, name)
        self.storage = RunStorage(store, self.population_id)
        # The genotypes of the living agents as this process last wrote them (agent id -> (core
        # id, genotype)): a stage reads from the database only what it does not hold already.
        self._genomes: dict[int, tuple[int, Genotype]] = {}
        # What the mutate stage left for the next tune stage to start from, read in its write:
        # (generation, the run's evaluations, pending (agent id, serial)).
        self._ready: tuple[int, int, list[tuple[int, int]]] | None = None
        self._pause = float(os.environ.get(PAUSE_VARIABLE) or 0)

    def _emit(self, event: Event, *, in_transaction: bool = False) -> None:
        self.on_event({"population": self.name, **event})
        if in_transaction and self._pause:
            time.sleep(self._pause)

    def run(self) -> Summary:
        self.storage.fence = self.lease.acquire()
        try:
            if self.executor == "queue":
                from .queue.coordinator import QueueTuning

                group = self.config.lockstep_group
                pool = QueueTuning(self.store, self.name, self.population_id, self.lease, group)
            elif self.workers > 1:
                pool = _ProcessPool(self.workers, self.scape, self.config)
            else:
                pool = None
            with pool or _InlinePool() as self._pool:
                population = self.lease.row or self.storage.population()
                stage, generation = population.stage, population.generation
                stages = {"tune": self.tune, "select": self.select, "mutate": self.mutate}
                while stage != "done":  # each stage says where the run goes next
                    self.lease.check()
                    stage, generation = stages[stage](generation)
        finally:
            self.lease.release()
        summary = self.summary()
        self._emit({"event": "done", **summary.__dict__})
        return summary

    # --- tune ----------------------------------------------------------------------------------

    def tune(self, generation: int) -> tuple[str, int]:
        if self.executor == "queue":
            return self._tune_by_queue(generation)
        ready, self._ready = self._ready, None
        if ready is None or ready[0] != generation:  # not what this process's mutate left
            with self.storage.read() as connection:
                population = self.storage.population(connection)
                self.storage.check_holder(population)  # after a take-over: stop before any work
                pending = self.storage.pending(generation, connection)
                self._genotypes([a for a, _ in pending], connection, dict(pending))  # in this read
                ready = generation, population.evaluations, pending
        _, evaluations, pending = ready
        budget = self.config.max_evaluations - evaluations
        genomes = self._genotypes([a for a, _ in pending])
        jobs: dict[int, tuple[int, int, TuningJob]] = {}  # serial -> (agent, core, job)
        for agent_id, serial in pending:
            core_id, genome = genomes[agent_id]
            phenotype = compile_genotype(genome, self.config.weight_clamp)
            job = TuningJob(
                serial=serial,
                generation=generation,
                seed=self.seed,
                phenotype=phenotype,
                scape=self.scape,
                scape_options=self.config.scape,
                config=self.config,
                budget=budget,
            )
            jobs[serial] = (agent_id, core_id, job)
        self._emit({"event": "tuning", "generation": generation, "agents": len(jobs)})
        batch: list[tuple[TuningResult, TuningWrite]] = []
        flushed, done = time.monotonic(), 0
        ordered = [job for _, _, job in jobs.values()]  # in serial order, as `pending` reads
        for group in self._pool.tune(lockstep_groups(ordered, self.config.lockstep_group)):
            for result in group:  # a group's results go in one batch (lockstep_groups)
                agent_id, core_id, job = jobs[result.serial]
                batch.append((result, tuning_write(agent_id, core_id, job, result)))
            done += len(group)
            full = len(batch) >= BATCH_RESULTS or time.monotonic() - flushed >= BATCH_SECONDS
            if full and done < len(jobs):  # the last batch goes with the generation's read
                self._write_back(generation, batch)
                batch, flushed = [], time.monotonic()
        if not batch:  # nothing was left to tune (a resumed run)
            return self._finish_generation(generation)
        return self._finish_generation(generation, *self._write_last(generation, batch))

    def _tune_by_queue(self, generation: int) -> tuple[str, int]:
        """The agents go out as jobs; workers load, tune and write them (evolution/queue)."""
        with self.storage.read() as connection:
            self.storage.check_holder(self.storage.population(connection))
            pending = self.storage.pending(generation, connection)
        self._emit({"event": "tuning", "generation": generation, "agents": len(pending)})
        for tuned in self._pool.tune_generation(generation, pending):
            self._genomes.pop(tuned.agent_id, None)  # its tuned weights are in the rows only
            self._emit(
                {
                    "event": "tuned",
                    "generation": generation,
                    "serial": tuned.serial,
                    "fitness": tuned.fitness,
                    "evaluations": tuned.evaluations,
                    "goal": tuned.goal_evaluation is not None,
                }
            )
        return self._finish_generation(generation)

    def _genotypes(self, agents, connection=None, serials=None) -> dict[int, tuple[int, Genotype]]:
        """(core id, genotype) of the agents (ids), from what this process holds, else read in
        bulk (labelled POPULATION/SERIAL, from `serials` where the caller has them), in
        `connection`'s transaction or a read of its own."""
        missing = [a for a in agents if a not in self._genomes]
        if missing and connection is None:
            with self.storage.read() as own:
                return self._genotypes(agents, own, serials)
        if missing:
            serials = serials or self.storage.serials(missing, connection)
            self._genomes.update(
                self.storage.genotypes(
                    {a: f"{self.name}/{serials[a]}" for a in missing}, connection
                )
            )
        return {a: self._genomes[a] for a in agents}

    def _write_back(self, generation: int, batch: list) -> None:
        self._written(self.storage.write_tunings(generation, [write for _, write in batch]))
        self._tuned(generation, batch)

    def _write_last(self, generation: int, batch: list):
        """The stage's last batch, with the generation's record when it can be decided at once,
        and then the next generation's offspring (one transaction); returns (recorded, read) as
        storage.write_last_tunings. Its "tuned" events follow the commit, as every batch's do
        (so they come after the "selected" and "offspring" events of that transaction)."""
        bred: list[list[tuple[int, int]]] = []
        finished = self.storage.write_last_tunings(
            generation,
            [write for _, write in batch],
            self._decide_now,
            on_written=self._written,
            retain_genotypes=self.config.retain_dead_genotypes,
            on_selected=lambda selection: self._selected(generation, selection),
            breed=lambda connection, selection: bred.append(
                self._breed(connection, generation, selection.offspring)
            ),
        )
        if bred:  # committed: the next tune stage starts from what this one left
            (_, decision), _ = finished
            self._ready = generation + 1, decision.evaluations, bred[0]
        self._tuned(generation, batch)
        return finished

    def _written(self, writes: list[TuningWrite]) -> None:
        for write in writes:  # the rows now hold the tuned values
            core_id, genome = self._genomes[write.agent_id]
            self._genomes[write.agent_id] = (
                core_id,
                genome.with_values(
                    write.synapse_weights, write.neuron_bias, write.neuron_parameters
                ),
            )

    def _tuned(self, generation: int, batch: list) -> None:
        for result, _ in batch:
            self._emit(
                {
                    "event": "tuned",
                    "generation": generation,
                    "serial": result.serial,
                    "fitness": result.fitness,
                    "evaluations": result.evaluations,
                    "goal": result.goal_evaluation is not None,
                }
            )

    def _decide(self, population, tuned: list[TunedAgent]) -> Decision:
        """Count the generation (lockstep rule), choose its champion, decide whether the run
        ends; the champion of a run that ends here gets its solution report."""
        decision = self._count(population, tuned)
        if decision.outcome:
            return replace(decision, report=self._solution_report(decision.champion))
        return decision

    def _count(self, population, tuned: list[TunedAgent]) -> Decision:
        """`_decide` without the solution report (what can be decided inside a transaction)."""
        generation = population.generation
        counts = [AgentCount(t.serial, t.evaluations, t.goal_evaluation) for t in tuned]
        counted = count_generation(counts, self.config.max_evaluations - population.evaluations)
        best = rank([Candidate(t.serial, t.fitness, t.neurons) for t in tuned])[0].serial
        serial = counted.solver if counted.solver is not None else best
        champion = next(t for t in tuned if t.serial == serial)
        if counted.solver is not None:
            outcome = "solved"
        elif counted.exhausted:
            outcome = "max_evaluations"
        elif generation + 1 >= self.config.max_generations:
            outcome = "max_generations"
        else:
            outcome = None
        return Decision(
            evaluations=population.evaluations + counted.evaluations,
            champion=champion,
            solved=counted.solver is not None,
            outcome=outcome,
        )

    def _decide_now(self, population, tuned: list[TunedAgent]) -> Decision | None:
        """The decision of a run that goes on, with its next selection (stored with the
        generation's record, in the transaction of the last tuning results); None for a run that
        ends here: its champion's report is measured outside any transaction."""
        decision = self._count(population, tuned)
        return None if decision.outcome else self._and_selection(decision, population, tuned)

    def _decide_and_select(self, population, tuned: list[TunedAgent]) -> Decision:
        """`_decide`, and for a run that goes on its next selection."""
        decision = self._decide(population, tuned)
        return decision if decision.outcome else self._and_selection(decision, population, tuned)

    def _and_selection(self, decision: Decision, population, tuned: list[TunedAgent]) -> Decision:
        """With the next selection, unless the population starts again (the select stage does
        that)."""
        if self._stalled(population.generation, max(t.fitness for t in tuned)):
            return decision
        return replace(decision, selection=self._selection(tuned, population.next_serial))

    def _finish_generation(self, generation: int, recorded=None, read=None) -> tuple[str, int]:
        """Record the generation (with the next selection), unless the last tuning results'
        transaction did (`recorded`); `read`: what that transaction read."""
        finished = recorded or self.storage.finish_generation(
            generation,
            self._decide_and_select,
            read=read,
            retain_genotypes=self.config.retain_dead_genotypes,
            on_selected=lambda selection: self._selected(generation, selection),
        )
        if finished is None:  # recorded already (by this run before a restart)
            population = self.storage.population()
            return population.stage, population.generation
        stat, decision = finished
        self._emit(
            {
                "event": "generation",
                "generation": generation,
                "evaluations": decision.evaluations,
                "best_fitness": stat["best_fitness"],
                "mean_fitness": stat["mean_fitness"],
                "champion": decision.champion.serial,
                "champion_neurons": decision.champion.neurons,
                "mean_neurons": stat["mean_neurons"],
                "diversity": stat["diversity"],
                "solved": stat["solved"],
                "outcome": decision.outcome,
            }
        )
        if decision.outcome:
            return "done", generation
        if self._ready is not None and self._ready[0] == generation + 1:
            return "tune", generation + 1  # its offspring were made with the record
        return ("mutate" if decision.selection else "select"), generation

    def _solution_report(self, champion: TunedAgent) -> dict[str, Any] | None:
        """What the scape measures of the run's final champion and not of every evaluation (e.g.
        the 625-start generalization); None if nothing."""
        held = self._genomes.get(champion.agent_id)  # as tuned: written back by this process
        if held is None:
            labels = {champion.agent_id: f"{self.name}/{champion.serial}"}
            held = self.storage.genotypes(labels)[champion.agent_id]
        genome = held[1]
        net = compile_genotype(genome, self.config.weight_clamp).net
        return make_scape(self.scape, self.config.scape).solution_report(net) or None

    # --- select --------------------------------------------------------------------------------

    def select(self, generation: int) -> tuple[str, int]:
        """The select stage, where the generation's record did not store the selection: the
        population starts again (stall_generations), or a run resumed from an older version."""
        if self._stalled(generation):
            return self._reseed(generation)
        self.storage.select(
            generation,
            self._selection,
            retain_genotypes=self.config.retain_dead_genotypes,
            on_stored=lambda selection: self._selected(generation, selection),
        )
        return "mutate", generation

    def _selection(self, tuned: list[TunedAgent], serial: int) -> Selection:
        """The Competition (spec §5): who dies, and the offspring's serials and parents."""
        plan = competition(
            [Candidate(t.serial, t.fitness, t.neurons) for t in tuned],
            self.config.population_size,
            self.config.survival_fraction,
        )
        agents = {t.serial: t.agent_id for t in tuned}
        offspring = []
        for parent, count in plan.offspring:
            for _ in range(count):
                offspring.append((serial, agents[parent]))
                serial += 1
        removed = [agents[s] for s in plan.removed]
        return Selection(removed, offspring, serial, survivors=len(plan.survivors))

    def _selected(self, generation: int, selection: Selection) -> None:
        """Just before the selection's commit."""
        for agent_id in selection.removed:
            self._genomes.pop(agent_id, None)
        self._emit(
            {
                "event": "selected",
                "generation": generation,
                "survivors": selection.survivors,
                "removed": len(selection.removed),
                "offspring": len(selection.offspring),
            },
            in_transaction=True,
        )

    def _stalled(self, generation: int, best_fitness: float | None = None) -> bool:
        """Whether the population starts again from seeds after this generation
        (stall_generations), decided from the recorded best fitness of every generation (and
        this one's, before it is recorded), so a resumed run decides the same."""
        if not self.config.stall_generations:
            return False
        stored = self.storage.best_fitness_history()
        best = stored[:generation] + [stored[generation] if best_fitness is None else best_fitness]
        stalls = stalled_generations(best, self.config.stall_generations, self.config.stall_gain)
        return generation in stalls

    def _reseed(self, generation: int) -> tuple[str, int]:
        """Every agent dies; population_size new seed agents (spec §2), each from its own stream
        (keyed by the next generation and its serial), begin the next generation."""
        spec = scape_spec(self.scape)
        size = self.config.population_size

        def seeds(first: int) -> list[tuple[int, Genotype]]:
            serials = range(first, first + size)
            return seed_genotypes(spec, self.config, self.seed, self.name, generation + 1, serials)

        self._genomes = self.storage.reseed(
            generation,
            seeds,
            retain_genotypes=self.config.retain_dead_genotypes,
            on_stored=lambda: self._emit(
                {"event": "reseeded", "generation": generation, "seeds": size},
                in_transaction=True,
            ),
        )
        return "tune", generation + 1

    # --- mutate --------------------------------------------------------------------------------

    def mutate(self, generation: int) -> tuple[str, int]:
        """The mutate stage, where the generation's record did not make the offspring: after
        the select stage, after a queue's tune stage, or resumed between record and offspring."""
        with self.storage.write_run() as (session, population):
            connection = session.connection()
            planned = self.storage.planned(generation, connection)
            pending = self._breed(connection, generation, planned)
            self.storage.next_generation(connection, generation)
        self._ready = generation + 1, population.evaluations, pending
        return "tune", generation + 1

    def _breed(
        self, connection, generation: int, planned: Sequence[tuple[int, int]]
    ) -> list[tuple[int, int]]:
        """The planned offspring (serial, parent agent id), each a clone of its parent with its
        mutation phase, in the caller's transaction; returns what the next generation tunes
        (pending). The parents are usually held here already."""
        parents = self._genotypes({p for _, p in planned}, connection)
        made = clone_offspring(connection, self.population_id, planned, generation + 1)
        plans = []
        for serial, parent_id in planned:
            child, core = made[serial]
            rng = generator(self.seed, generation, serial, Purpose.MUTATION)
            plans.append(plan_mutation(child, core, parents[parent_id][1], self.config, rng))
        write_mutations(connection, plans)
        for (serial, _), plan in zip(planned, plans, strict=True):
            label = f"{self.name}/{serial}"
            self._genomes[plan.agent_id] = plan.core_id, replace(plan.genome, label=label)
        for (serial, _), plan in zip(planned, plans, strict=True):
            self._emit(
                {
                    "event": "offspring",
                    "generation": generation,
                    "serial": serial,
                    "operators": plan.operators,
                },
                in_transaction=True,
            )
        return self.storage.pending(generation + 1, connection)

    # --- results -------------------------------------------------------------------------------

    def summary(self) -> Summary:
        with self.storage.read() as connection:
            population = self.storage.population(connection)
            champion = self.storage.champion_row(connection)
        return Summary(
            name=self.name,
            outcome=population.outcome or population.stage,
            generation=population.generation,
            evaluations=population.evaluations,
            champion_serial=population.champion_serial,
            champion_fitness=champion.fitness if champion else None,
            champion_neurons=champion.neuron_count if champion else None,
        )


def tuning_write(agent_id: int, core_id: int, job: TuningJob, result: TuningResult) -> TuningWrite:
    """A tuning phase's result as the rows to write (the queue's workers write it too)."""
    changes = job.phenotype.changes(result.params)
    return TuningWrite(
        agent_id=agent_id,
        core_id=core_id,
        fitness=result.fitness,
        evaluations=result.evaluations,
        goal_evaluation=result.goal_evaluation,
        best_evaluation=result.best_evaluation,
        max_mistakes=result.max_mistakes,
        champion_test=result.champion_test,
        wall_time=result.wall_time,
        synapse_weights=changes.synapse_weights,
        neuron_bias=changes.neuron_bias,
        neuron_parameters=changes.neuron_parameters,
    )


def stalled_generations(best: Sequence[float], window: int, gain: float) -> list[int]:
    """The generations after which a population with this best-fitness history starts again:
    those whose best gained at most `gain` (relative) over the `window` generations before,
    counted since the last restart."""
    stalls: list[int] = []
    start = 0
    for g, fitness in enumerate(best):
        if g - window >= start:
            before = best[g - window]
            if fitness <= before + gain * abs(before):
                stalls.append(g)
                start = g + 1
    return stalls


class _InlinePool:
    """The tuning 'pool' of a single worker: this process, group by group in serial order."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def tune(self, groups: list[Sequence[TuningJob]]) -> Iterator[list[TuningResult]]:
        for group in groups:
            yield run_group(group)


def _warm_up(scape: str, config: Config) -> None:
    """Load the compiled kernels in a new worker before its first job arrives."""
    import numpy as np

    genome = seed_genotype(scape_spec(scape), config, np.random.default_rng(0), "warm-up/0")
    make_scape(scape, config.scape).evaluate(compile_genotype(genome).net, 0)


def _tune_chunk(groups: list[Sequence[TuningJob]]) -> list[list[TuningResult]]:
    return [run_group(group) for group in groups]


class _ProcessPool:
    """Tuning in worker processes, started once per run (spawned: no inherited engine or numba
    state) and warmed up while the parent loads the first generation; this process is one of the
    workers too. Lockstep groups go in chunks, a few per worker; results are written back as
    they arrive — their order does not change the run."""

    def __init__(self, workers: int, scape: str, config: Config):
        self.workers = workers
        self.executor = ProcessPoolExecutor(
            workers - 1,
            mp_context=get_context("spawn"),
            initializer=_warm_up,
            initargs=(scape, config),
        )
        with interrupts_ignored():  # spawned at submit: start them all now, Ctrl-C left to us
            for _ in range(workers - 1):
                self.executor.submit(int)

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.executor.shutdown(cancel_futures=True)
            return
        # Interrupted or failed: do not wait for the helpers' chunks (nothing of them is kept).
        processes = list(getattr(self.executor, "_processes", {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        stop(processes)

    def tune(self, groups: list[Sequence[TuningJob]]) -> Iterator[list[TuningResult]]:
        """The groups' results, group by group, in the order they arrive."""
        size = max(1, math.ceil(len(groups) / (2 * self.workers)))
        chunks = deque(groups[i : i + size] for i in range(0, len(groups), size))
        running: set = set()
        while chunks or running:
            while chunks and len(running) < 2 * (self.workers - 1):
                running.add(self.executor.submit(_tune_chunk, chunks.pop()))
            finished = {future for future in running if future.done()}
            running -= finished
            for future in finished:
                yield from future.result()
            if chunks:  # this process takes the next chunk itself
                yield from _tune_chunk(chunks.popleft())
            elif running:
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    yield from future.result()
