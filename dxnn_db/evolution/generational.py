"""The generational driver (spec §6): tune -> select -> mutate, each stage idempotent.

`population.stage` says where the current generation is. Each stage reads what it needs from the
database in bulk, works in memory, and commits what it did in a few short fenced transactions
(models/storage.py holds every statement, evolution/decision.py every rule of the generation's
end); every stage starts from what the database holds, so a run killed at any moment resumes
to exactly the result it would have had: the randomness of each step is keyed by (seed,
generation, serial, purpose), never by what happened before in this process.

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
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import AbstractContextManager
from dataclasses import replace
from typing import Any, ClassVar

from ..config import Config
from ..events import Generation, Offspring, Reseeded, Selected, Tuned, Tuning
from ..genotype import Genotype
from ..models.storage import RunTransaction
from ..mutators.clone import clone_offspring
from ..mutators.phase import plan_mutation, write_mutations
from ..records import Decision, GenerationStatistics, Selection, TunedAgent, TuningWrite
from ..rng import Purpose, generator
from ..runtime.phenotype import compile_genotype
from ..sims.registry import make_scape, scape_spec
from .decision import decide, generation_stat, plan_selection, stalled
from .initialize import seed_genotype, seed_genotypes
from .processes import adopt_environment, helper_context, starting, stop
from .shell import RunDriver
from .tuning import TuningJob, TuningResult, lockstep_groups, run_group, tuning_write

# Tuning results are written back in batches: at most this many, or this many seconds apart (a
# crash loses at most one batch of work, which the resumed run redoes identically).
BATCH_RESULTS = 32
BATCH_SECONDS = 1.0


class GenerationalDriver(RunDriver):
    kind: ClassVar[str] = "generational"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # The genotypes of the living agents as this process last wrote them (agent id -> (core
        # id, genotype)): a stage reads from the database only what it does not hold already.
        self._genomes: dict[int, tuple[int, Genotype]] = {}
        # What the mutate stage left for the next tune stage to start from, read in its write:
        # (generation, the run's evaluations, pending (agent id, serial)).
        self._ready: tuple[int, int, list[tuple[int, int]]] | None = None
        self.stage, self.generation = "tune", 0

    # --- the shell's steps ------------------------------------------------------------------------

    def _executing(self) -> AbstractContextManager:
        if self.executor == "queue":
            from .queue.coordinator import QueueTuning

            group = self.config.lockstep_group
            self._pool = QueueTuning(self.store, self.name, self.population_id, self.lease, group)
        elif self.workers > 1:
            self._pool = _ProcessPool(self.workers, self.scape, self.config)
        else:
            self._pool = _InlinePool()
        return self._pool

    def _begin(self) -> None:
        population = self.lease.row or self.storage.population()
        self.stage, self.generation = population.stage, population.generation

    def _finished(self) -> bool:
        return self.stage == "done"

    def _step(self) -> None:
        """One stage; each says where the run goes next."""
        stages = {"tune": self.tune, "select": self.select, "mutate": self.mutate}
        self.stage, self.generation = stages[self.stage](self.generation)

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
        self.event(Tuning, generation=generation, agents=len(jobs))
        batch: list[tuple[TuningResult, TuningWrite]] = []
        flushed, done = time.monotonic(), 0
        ordered = [job for _, _, job in jobs.values()]  # in serial order, as `pending` reads
        for group in self._pool.tune(lockstep_groups(ordered, self.config.lockstep_group)):
            for result in group:  # a group's results go in one batch (lockstep_groups)
                agent_id, core_id, job = jobs[result.serial]
                batch.append((result, tuning_write(agent_id, core_id, job.phenotype, result)))
            done += len(group)
            full = len(batch) >= BATCH_RESULTS or time.monotonic() - flushed >= BATCH_SECONDS
            if full and done < len(jobs):  # the last batch goes with the generation's record
                self._written(self.storage.write_tunings(generation, [w for _, w in batch]))
                self._tuned(generation, batch)
                batch, flushed = [], time.monotonic()
        return self._end_generation(generation, batch)

    def _tune_by_queue(self, generation: int) -> tuple[str, int]:
        """The agents go out as jobs; workers load, tune and write them (evolution/queue)."""
        with self.storage.read() as connection:
            self.storage.check_holder(self.storage.population(connection))
            pending = self.storage.pending(generation, connection)
        self.event(Tuning, generation=generation, agents=len(pending))
        for tuned in self._pool.tune_generation(generation, pending):
            self._genomes.pop(tuned.agent_id, None)  # its tuned weights are in the rows only
            self._tuned_event(generation, tuned)
        return self._end_generation(generation, [])

    def _end_generation(self, generation: int, batch: list) -> tuple[str, int]:
        """The stage's last batch of tuning results (if any), and in the same transaction the
        generation's record when it can be decided at once: a run that goes on also stores its
        next selection and makes the next generation's offspring there. A run that ends here is
        recorded in a transaction of its own, after its champion's solution report (which may
        take a while) is measured outside any transaction."""
        recorded, read = None, None
        if batch:
            with self.storage.generation(generation) as tx:
                self._written(tx.write_tunings([write for _, write in batch]))
                if tx.at_tune_stage():
                    tuned = tx.tuned()
                    read = tx.run, tuned
                    decision = decide(generation, tx.run.evaluations, tuned, self.config)
                    if decision.outcome is None:
                        recorded = self._record(tx, tuned, decision, breed=True)
            self._tuned(generation, batch)  # its events follow the commit, as every batch's do
        if recorded is None:
            recorded = self._record_last(generation, read)
        if recorded is None:  # recorded already (by this run before a restart)
            population = self.storage.population()
            return population.stage, population.generation
        stat, decision = recorded
        self.event(
            Generation,
            generation=generation,
            evaluations=decision.evaluations,
            best_fitness=stat.best_fitness,
            mean_fitness=stat.mean_fitness,
            champion=decision.champion.serial,
            champion_neurons=decision.champion.neurons,
            mean_neurons=stat.mean_neurons,
            diversity=stat.diversity,
            solved=stat.solved,
            outcome=decision.outcome,
        )
        if decision.outcome:
            return "done", generation
        if self._ready is not None and self._ready[0] == generation + 1:
            return "tune", generation + 1  # its offspring were made with the record
        return self.population_stage()

    def population_stage(self) -> tuple[str, int]:
        population = self.storage.population()
        return population.stage, population.generation

    def _record_last(
        self, generation: int, read: tuple[Any, list[TunedAgent]] | None
    ) -> tuple[GenerationStatistics, Decision] | None:
        """The record of a generation decided outside the tuning transaction: read (unless
        `read`: the run's row and tuned agents as a transaction of this holder read them),
        decide (with the solution report of a run that ends), write — None if recorded."""
        if read is None:
            with self.storage.read() as connection:
                population = self.storage.population(connection)
                self.storage.check_holder(population)  # taken over: stop, as the write would
                read = population, self.storage.tuned(generation, connection)
        population, tuned = read
        if not (population.stage == "tune" and population.generation == generation):
            return None
        decision = decide(generation, population.evaluations, tuned, self.config)
        if decision.outcome:
            decision = replace(decision, report=self._solution_report(decision.champion))
        with self.storage.generation(generation) as tx:
            if not tx.at_tune_stage():
                return None
            return self._record(tx, tuned, decision, breed=False)

    def _record(
        self, tx: RunTransaction, tuned: list[TunedAgent], decision: Decision, *, breed: bool
    ) -> tuple[GenerationStatistics, Decision]:
        """The generation's record in `tx`: its statistics, the run's count and champion, and
        where the run goes — done; or its next selection, and with `breed` the offspring too;
        or the select stage, when the population starts again (stall_generations)."""
        generation = tx.generation
        stat = _statistics(generation, tuned, decision)
        tx.record(stat, decision)
        if decision.outcome:
            return stat, decision
        if self.config.stall_generations and stalled(
            [*self.storage.best_fitness_history(tx.connection)[:generation], stat.best_fitness],
            generation,
            self.config,
        ):
            tx.advance(stage="select")
            return stat, decision
        selection = plan_selection(tuned, tx.run.next_serial, self.config)
        tx.store_selection(selection, retain_genotypes=self.config.retain_dead_genotypes)
        self._selected(generation, selection)
        if breed:
            pending = self._breed(tx, selection.offspring)
            tx.next_generation()
            self._ready = generation + 1, decision.evaluations, pending
        return stat, decision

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
            self._tuned_event(generation, result)

    def _tuned_event(self, generation: int, phase: TuningResult | TunedAgent) -> None:
        self.event(
            Tuned,
            generation=generation,
            serial=phase.serial,
            fitness=phase.fitness,
            evaluations=phase.evaluations,
            goal=phase.goal_evaluation is not None,
        )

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

    def _solution_report(self, champion: TunedAgent) -> dict[str, Any] | None:
        """What the scape measures of the run's final champion and not of every evaluation (e.g.
        the 625-start generalization); None if nothing."""
        held = self._genomes.get(champion.agent_id)  # as tuned: written back by this process
        if held is None:
            labels = {champion.agent_id: f"{self.name}/{champion.serial}"}
            held = self.storage.genotypes(labels)[champion.agent_id]
        return solution_report(self.scape, self.config, held[1])

    # --- select --------------------------------------------------------------------------------

    def select(self, generation: int) -> tuple[str, int]:
        """The select stage, where the generation's record did not store the selection: the
        population starts again (stall_generations), or a run resumed from an older version."""
        history = self.storage.best_fitness_history() if self.config.stall_generations else []
        if stalled(history, generation, self.config):
            return self._reseed(generation)
        with self.storage.generation(generation) as tx:
            selection = plan_selection(tx.tuned(), tx.run.next_serial, self.config)
            tx.store_selection(selection, retain_genotypes=self.config.retain_dead_genotypes)
            self._selected(generation, selection)
        return "mutate", generation

    def _selected(self, generation: int, selection: Selection) -> None:
        """Just before the selection's commit."""
        for agent_id in selection.removed:
            self._genomes.pop(agent_id, None)
        self.event(
            Selected,
            generation=generation,
            survivors=selection.survivors,
            removed=len(selection.removed),
            offspring=len(selection.offspring),
        )

    def _reseed(self, generation: int) -> tuple[str, int]:
        """Every agent dies; population_size new seed agents (spec §2), each from its own stream
        (keyed by the next generation and its serial), begin the next generation."""
        spec = scape_spec(self.scape)
        size = self.config.population_size
        with self.storage.generation(generation) as tx:
            first = tx.run.next_serial
            seeds = seed_genotypes(
                spec, self.config, self.seed, self.name, generation + 1, range(first, first + size)
            )
            self._genomes = tx.reseed(seeds, retain_genotypes=self.config.retain_dead_genotypes)
            self.event(Reseeded, generation=generation, seeds=size)
        return "tune", generation + 1

    # --- mutate --------------------------------------------------------------------------------

    def mutate(self, generation: int) -> tuple[str, int]:
        """The mutate stage, where the generation's record did not make the offspring: after
        the select stage, after a queue's tune stage, or resumed between record and offspring."""
        with self.storage.generation(generation) as tx:
            pending = self._breed(tx, tx.planned())
            tx.next_generation()
        self._ready = generation + 1, tx.run.evaluations, pending
        return "tune", generation + 1

    def _breed(
        self, tx: RunTransaction, planned: Sequence[tuple[int, int]]
    ) -> list[tuple[int, int]]:
        """The planned offspring (serial, parent agent id), each a clone of its parent with its
        mutation phase, in `tx`; returns what the next generation tunes (pending). The parents
        are usually held here already."""
        generation = tx.generation
        parents = self._genotypes({p for _, p in planned}, tx.connection)
        made = clone_offspring(tx.connection, self.population_id, planned, generation + 1)
        plans = []
        for serial, parent_id in planned:
            child, core = made[serial]
            rng = generator(self.seed, generation, serial, Purpose.MUTATION)
            plans.append(plan_mutation(child, core, parents[parent_id][1], self.config, rng))
        write_mutations(tx.connection, plans)
        for (serial, _), plan in zip(planned, plans, strict=True):
            label = f"{self.name}/{serial}"
            self._genomes[plan.agent_id] = plan.core_id, replace(plan.genome, label=label)
        for (serial, _), plan in zip(planned, plans, strict=True):
            self.event(Offspring, generation=generation, serial=serial, operators=plan.operators)
        return tx.pending(generation + 1)


def _statistics(
    generation: int, tuned: list[TunedAgent], decision: Decision
) -> GenerationStatistics:
    stat = generation_stat(
        [t.fitness for t in tuned], [t.neurons for t in tuned], [t.fingerprint for t in tuned]
    )
    return GenerationStatistics(
        generation=generation,
        evaluations=decision.evaluations,
        population_size=len(tuned),
        best_fitness=stat.best,
        mean_fitness=stat.mean,
        min_fitness=stat.least,
        mean_neurons=stat.mean_neurons,
        diversity=stat.diversity,
        champion_serial=decision.champion.serial,
        solved=decision.solved,
        wall_time=sum(t.wall_time for t in tuned),
    )


def solution_report(scape: str, config: Config, genome: Genotype) -> dict[str, Any] | None:
    """What the scape measures of a run's final champion and not of every evaluation (e.g. the
    625-start generalization); None if nothing."""
    net = compile_genotype(genome, config.weight_clamp).agent_net
    return make_scape(scape, config.scape).solution_report(net) or None


class _InlinePool:
    """The tuning 'pool' of a single worker: this process, group by group in serial order."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def tune(self, groups: list[Sequence[TuningJob]]) -> Iterator[list[TuningResult]]:
        for group in groups:
            yield run_group(group)


def _warm_up(scape: str, config: Config, environment: dict[str, str] | None = None) -> None:
    """Load the compiled kernels in a new worker before its first job arrives (at once when it
    was forked from a server that loaded them); a helper takes its parent's `environment`."""
    import numpy as np

    if environment is not None:
        adopt_environment(environment)
    genome = seed_genotype(scape_spec(scape), config, np.random.default_rng(0), "warm-up/0")
    make_scape(scape, config.scape).evaluate(compile_genotype(genome).agent_net, 0)


def _tune_chunk(groups: list[Sequence[TuningJob]]) -> list[list[TuningResult]]:
    return [run_group(group) for group in groups]


class _ProcessPool:
    """Tuning in worker processes, started once per run (forked from a preloaded server, or
    spawned: no inherited engine) and warmed up while the parent loads the first generation;
    this process is one of the workers too. Lockstep groups go in chunks, a few per worker;
    results are written back as they arrive — their order does not change the run."""

    def __init__(self, workers: int, scape: str, config: Config):
        self.workers = workers
        context = helper_context([(scape, config)])
        self.executor = ProcessPoolExecutor(
            workers - 1,
            mp_context=context,
            initializer=_warm_up,
            initargs=(scape, config, dict(os.environ)),
        )

        def start_all() -> None:  # started at submit: start them all now, Ctrl-C left to us
            for _ in range(workers - 1):
                self.executor.submit(int)

        self.starter = starting(start_all, context)

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc) -> None:
        if self.starter is not None:  # every helper started (or failed to) before the shutdown
            self.starter.join()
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
