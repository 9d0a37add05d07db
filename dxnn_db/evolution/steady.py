"""The steady-state driver (spec §8, paper §8.1): agents of one or two species live together in one
Flatland world, each life one evaluation, and dead agents compete in a dead pool (Augmented
Competition) for the right to send a mutant — or, one time in ten, themselves — back in.

- A living agent is tuned across its lives: each life runs its tuner's next candidate (the same
  ask/tell strategies as the generational mode); after MaxMistakes consecutive non-improving lives
  it dies for good with its best parameters, which are written to its rows.
- Its species' dead pool keeps the PopulationSize best (the lowest dropped). A replacement's
  parent is drawn from the whole pool by allotment; with probability 0.1 the parent re-enters
  (leaving the pool, tuned anew from its stored weights), else a mutant clone is made by the SQL
  mutation operators and enters. PopulationSize agents of each species are always alive.
- Every life is a `life` row; statistics over the Total Population Set (dead pool + living) are a
  `world_stat` row per species every 500 evaluations; every 100 evaluations a checkpoint stores
  the world's state, every tuner's state and the driver's own (JSON).

Exact resume: randomness comes only from keyed Generators (the world's, each agent's tuning and
mutation streams, one stream per replacement); a retirement and its replacement are one fenced
transaction keyed by the agent's tuning phase, the lives and statistics are written with the
checkpoints. A run restarts from its latest checkpoint and replays: what it finds written already
(a retirement, a newborn's rows) it keeps, so the database ends as an uninterrupted run's.

Read-only (`read_only=True`, for evolution/replay.py): the same restore and the same steps, for
watching a stored stretch again. It takes no lease and writes nothing: a retirement's rows and
a newborn's are read back (they exist: the run made them), checkpoints, lives and statistics
stay in memory.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from ..events import Checkpoint, Period, Replacement
from ..genotype import Genotype
from ..models.convert import fingerprint_of
from ..models.world_storage import WorldStorage, WorldTransaction
from ..mutators.clone import clone_offspring
from ..mutators.phase import plan_mutation, write_mutations
from ..records import Summary, TuningWrite
from ..rng import Purpose, generator
from ..runtime.phenotype import Phenotype, compile_genotype
from ..sims.flatland.world import StepReport, World
from ..sims.registry import scape_spec
from .decision import generation_stat
from .initialize import seed_genotype
from .selection import Candidate, draw_parent, pool_keep, rank
from .shell import RunDriver
from .tuning import Tuner, TuningProblem, TuningResult, restore, start, tuning_write

STAT_EVERY = 500  # evaluations between statistics rows (paper §8)
# Evaluations between checkpoints (a crash loses at most this much work). The checkpoints at
# multiples of STAT_EVERY are kept (a replay can start from any of them), others only until the
# next one.
CHECKPOINT_EVERY = 100
# World steps a run takes in one call when no life ends (World.advance): between two calls it
# looks at its lease and at Ctrl-C, so about every 10 ms of a late food world.
ADVANCE_STEPS = 1000
REENTRY = 0.1  # the chance that a drawn parent re-enters itself (paper §8.1)
SPECIES_KEY = {"prey": 0, "predator": 1}  # part of the replacement streams' keys


class NotStoredYet(Exception):
    """A read-only driver needs a newborn's rows that the run has not written yet (it is still
    running, or stopped before it got there)."""


@dataclass
class Living:
    """An agent in the world, between two of its lives or during one."""

    agent_id: int
    core_id: int
    serial: int
    species: str
    phase: int  # its tuning phases so far: 0, +1 at each re-entry
    genome: Genotype  # as stored: what its tuning started from
    phenotype: Phenotype
    tuner: Tuner
    started: int  # the world step its current life began after


@dataclass(frozen=True)
class Member:
    """A dead agent in its species' pool."""

    agent_id: int
    serial: int
    fitness: float
    genome: Genotype  # with its best parameters, as stored
    params: np.ndarray  # the same parameters in compiled order (for checkpoints)

    @property
    def candidate(self) -> Candidate:
        return Candidate(self.serial, self.fitness, len(self.genome.neurons))


class SteadyDriver(RunDriver):
    kind: ClassVar[str] = "steady"
    storage_class = WorldStorage

    def __init__(self, *args, read_only: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        self.read_only = read_only
        self.spec = scape_spec(self.scape)
        self.simulation = self.spec.make(self.config.scape)
        self.living: dict[int, Living] = {}  # serial -> agent
        self.pools: dict[str, list[Member]] = {s: [] for s in self.spec.species}
        self.evaluations = 0
        self.next_serial = 0
        self.lives: list[dict[str, Any]] = []  # since the last checkpoint
        self.stats: list[dict[str, Any]] = []
        self.period: dict[str, list[float]] = {s: [] for s in self.spec.species}
        self._period_started = time.perf_counter()
        self._phases: dict[int, int] = {}  # serial -> its latest tuning phase, after re-entries
        self._cores: dict[int, int] = {}  # agent id -> core id
        self._prunable: int | None = None  # the last checkpoint, when the next one replaces it
        self._running = False
        self.world: World

    # --- the run --------------------------------------------------------------------------------

    def run(self) -> Summary:
        if self.read_only:
            raise RuntimeError("a read-only driver replays (evolution/replay.py); it cannot run")
        if self.executor == "queue":
            return self._run_as_job()
        return super().run()

    def _run_as_job(self) -> Summary:
        """Through the queue, a steady-state run is one job (its world is one process): a
        `dxnn worker` takes it; this process waits for it."""
        from .queue.coordinator import run_batch, say

        say(f"{self.name} runs as one job (its world is one process): a `dxnn worker` takes it")
        for _ in run_batch(self.store, [self.name]):
            pass
        return self.summary()

    def _begin(self) -> None:
        self._running = self.storage.population().stage != "done"
        if self._running:
            self._restore()

    def _finished(self) -> bool:
        return not self._running or self.evaluations >= self.config.max_evaluations

    def _step(self) -> None:
        self.step(ADVANCE_STEPS)

    def _end(self) -> None:
        if self._running:
            self._finish()

    def step(self, max_steps: int = 1) -> StepReport:
        """World steps until one ends a life (at most `max_steps`) and what that step ends:
        lives, retirements and their replacements, the statistics and checkpoint that fall due.
        Only deaths move the run, so a run steps on to the next death in one call."""
        report = self.world.advance(max_steps)
        before = self.evaluations
        for life in report.deaths:
            if self.evaluations >= self.config.max_evaluations:
                break  # the budget ends the run at its last counted life
            self.evaluations += 1
            self._life_ended(life, report.step)
            if self.evaluations % STAT_EVERY == 0:
                self._record_period(report.step)
        # Checkpoints fall between steps (every death of the step handled), the first one after
        # every CHECKPOINT_EVERY evaluations; the final one is _finish's.
        if before // CHECKPOINT_EVERY < self.evaluations // CHECKPOINT_EVERY and (
            self.evaluations < self.config.max_evaluations
        ):
            self._checkpoint(
                report.step, keep=before // STAT_EVERY < self.evaluations // STAT_EVERY
            )
        return report

    def _life_ended(self, life, step: int) -> None:
        agent = self.living[life.serial]
        agent.tuner.tell(life.fitness)
        self.period[agent.species].append(life.fitness)
        self.lives.append(
            {
                "agent_id": agent.agent_id,
                "species": agent.species,
                "evaluation": self.evaluations,
                "phase": agent.phase,
                "start_step": agent.started,
                "end_step": step,
                "fitness": life.fitness,
                "plants": life.plants,
                "poison": life.poison,
                "prey": life.prey,
                "cause": life.cause,
            }
        )
        if agent.tuner.done:
            del self.living[life.serial]
            self._retire_and_replace(agent, step)
        else:
            self._enter(agent, step)

    def _enter(self, agent: Living, step: int) -> None:
        """The agent's next life: its tuner's next candidate enters the world (at the end of the
        step, where the world spawns it)."""
        agent.started = step
        net = agent.phenotype.with_params(agent.tuner.ask())
        sensors = [s.name for s in agent.genome.scape_sensors]
        self.world.add_robot(agent.species, agent.serial, net, sensors=sensors)
        self.living[agent.serial] = agent

    # --- dying for good, and what replaces it ---------------------------------------------------

    def _retire_and_replace(self, agent: Living, step: int) -> None:
        """One fenced transaction: the agent's best parameters, tuning row and death; its pool
        entry (and who it pushes out); the replacement its species' pool sends in."""
        best = agent.tuner.best_params
        genome = agent.genome.with_values(*_changes(agent.phenotype, best))
        member = Member(agent.agent_id, agent.serial, agent.tuner.best_fitness, genome, best.copy())
        pool = self.pools[agent.species]
        kept, dropped = pool_keep(
            [m.candidate for m in [*pool, member]], self.config.population_size
        )
        by_serial = {m.serial: m for m in [*pool, member]}
        pool[:] = [by_serial[c.serial] for c in sorted(kept, key=lambda c: c.serial)]
        rng = generator(
            self.seed, self.evaluations, SPECIES_KEY[agent.species], Purpose.REPLACEMENT
        )
        parent = by_serial[draw_parent([m.candidate for m in pool], rng).serial]
        reenters = rng.random() < REENTRY
        with self._retirement() as tx:
            # Read-only: the run wrote this retirement (a newborn's rows are checked in _mutant).
            written = self.read_only or tx.phase_done(agent.agent_id, agent.phase)
            if not written:
                tx.write_tunings([_tuning_write(agent)], generation=agent.phase)
                tx.retire(agent.agent_id, self.evaluations)
                tx.enter_pool(agent.agent_id, agent.species, member.fitness, self.evaluations)
                for candidate in dropped:
                    gone = by_serial[candidate.serial]
                    tx.leave_pool(gone.agent_id, self.evaluations, "dropped")
            if reenters:
                pool.remove(parent)
                if not written:
                    tx.revive(parent.agent_id, self.evaluations)
                newcomer = self._reentry(parent, agent.species)
            else:
                newcomer = self._mutant(tx, parent, agent.species, written)
            self.event(
                Replacement,
                evaluations=self.evaluations,
                died=agent.serial,
                fitness=member.fitness,
                parent=parent.serial,
                serial=newcomer.serial,
                reentry=reenters,
            )
        self._enter(newcomer, step)

    @contextmanager
    def _retirement(self) -> Iterator[WorldTransaction]:
        """A retirement's fenced write transaction; a read-only driver's reads in its place."""
        if self.read_only:
            with self.storage.reading() as tx:
                yield tx
        else:
            with self.storage.transaction() as tx:
                yield tx

    def _reentry(self, parent: Member, species: str) -> Living:
        phases = self._phases.get(parent.serial, 0) + 1
        self._phases[parent.serial] = phases
        core_id = self._cores[parent.agent_id]
        return self._living(parent.agent_id, core_id, parent.serial, species, phases, parent.genome)

    def _mutant(self, tx: WorldTransaction, parent: Member, species: str, written: bool) -> Living:
        serial = self.next_serial
        self.next_serial += 1
        existing = tx.agent_of_serial(serial) if written else None
        if existing is None and self.read_only:
            raise NotStoredYet(f"{self.name} has not made its agent {serial} yet")
        if existing is None:
            made = clone_offspring(
                tx.connection,
                self.population_id,
                [(serial, parent.agent_id)],
                self.evaluations,
                species,
            )
            agent_id, core_id = made[serial]
        else:  # made before a restart: the same rows, read back
            agent_id, core_id = existing
        rng = generator(self.seed, 0, serial, Purpose.MUTATION)
        plan = plan_mutation(agent_id, core_id, parent.genome, self.config, rng)
        if existing is None:
            write_mutations(tx.connection, [plan])
        self._cores[agent_id] = core_id
        genome = replace(plan.genome, label=f"{self.name}/{serial}")
        return self._living(agent_id, core_id, serial, species, 0, genome)

    def _living(self, agent_id, core_id, serial, species, phase, genome: Genotype) -> Living:
        phenotype = compile_genotype(genome, self.config.weight_clamp)
        problem = TuningProblem.of(phenotype, self.config, self.config.max_evaluations)
        tuner = start(problem, generator(self.seed, phase, serial, Purpose.TUNING))
        return Living(agent_id, core_id, serial, species, phase, genome, phenotype, tuner, 0)

    # --- statistics and checkpoints -------------------------------------------------------------

    def _record_period(self, step: int) -> None:
        """A statistics row per species over the Total Population Set (dead pool + living)."""
        now = time.perf_counter()
        for species in self.spec.species:
            living = [a for a in self.living.values() if a.species == species]
            pool = self.pools[species]
            fitness = [m.fitness for m in pool] + [
                a.tuner.best_fitness for a in living if a.tuner.evaluations
            ]
            genomes = [m.genome for m in pool] + [a.genome for a in living]
            stat = generation_stat(
                fitness, [len(g.neurons) for g in genomes], [fingerprint_of(g) for g in genomes]
            )
            lives = self.period[species]
            row = {
                "species": species,
                "evaluations": self.evaluations,
                "step": step,
                "living": len(living),
                "pool_size": len(pool),
                "mean_fitness": stat.mean,
                "max_fitness": stat.best,
                "pool_best": max((m.fitness for m in pool), default=None),
                "mean_neurons": stat.mean_neurons,
                "diversity": stat.diversity,
                "mean_life_fitness": sum(lives) / len(lives) if lives else None,
                "wall_time": now - self._period_started,
            }
            self.stats.append(row)
            lives.clear()
            self.event(Period, **row)
        self._period_started = now

    def _state(self) -> dict[str, Any]:
        return {
            "world": self.world.state(),
            "evaluations": self.evaluations,
            "next_serial": self.next_serial,
            "living": [  # by serial: a checkpoint holds no database id
                {
                    "serial": a.serial,
                    "species": a.species,
                    "phase": a.phase,
                    "started": a.started,
                    "tuner": a.tuner.state(),
                }
                for a in sorted(self.living.values(), key=lambda a: a.serial)
            ],
            "pools": {
                species: [[m.serial, m.fitness] for m in pool]
                for species, pool in self.pools.items()
            },
            # The parameters each one's rows held at this checkpoint: a retirement after it may
            # rewrite them (a living agent's, a re-entered one's); a restart must not see that.
            "values": {
                str(serial): params.tolist()
                for serial, params in sorted(
                    [(a.serial, a.phenotype.net.params) for a in self.living.values()]
                    + [(m.serial, m.params) for pool in self.pools.values() for m in pool]
                )
            },
            "phases": {str(serial): phase for serial, phase in self._phases.items()},
            "period": self.period,
            "prunable": self._prunable,
        }

    def _progress(self) -> dict[str, Any]:
        champion = self._champion()
        return {
            "evaluations": self.evaluations,
            "next_serial": self.next_serial,
            "champion_serial": champion,
        }

    def _champion(self) -> int | None:
        """The best agent of the first species in the Total Population Set (fitness, then fewer
        neurons, then serial)."""
        species = self.spec.species[0]
        candidates = [m.candidate for m in self.pools[species]] + [
            Candidate(a.serial, a.tuner.best_fitness, len(a.genome.neurons))
            for a in self.living.values()
            if a.species == species and a.tuner.evaluations
        ]
        return rank(candidates)[0].serial if candidates else None

    def _checkpoint(self, step: int, keep: bool) -> None:
        """`keep`: the first checkpoint after a statistics row stays for replays; any other is
        deleted when the next one is written. A read-only driver keeps the lives and statistics
        for its caller to take."""
        if self.read_only:
            return
        drop, self._prunable = self._prunable, None if keep else self.evaluations
        self.storage.checkpoint(
            self.evaluations, step, self._state(), self.lives, self.stats, self._progress(), drop
        )
        self.lives, self.stats = [], []
        self.event(Checkpoint, evaluations=self.evaluations, step=step)

    def _finish(self) -> None:
        """The budget is spent: the lives and statistics since the last checkpoint, the living
        agents' best parameters so far (a tuning row each, still alive), and the outcome."""
        with self.storage.transaction() as tx:
            ongoing = [a for a in self.living.values() if a.tuner.evaluations]
            for agent in ongoing:
                if not tx.phase_done(agent.agent_id, agent.phase):
                    tx.write_tunings([_tuning_write(agent)], generation=agent.phase)
        step = self.world.step_count
        if self.evaluations % STAT_EVERY:
            self._record_period(step)
        drop, self._prunable = self._prunable, None
        self.storage.checkpoint(
            self.evaluations,
            step,
            self._state(),
            self.lives,
            self.stats,
            {**self._progress(), "stage": "done", "outcome": "max_evaluations"},
            drop,
        )
        self.lives, self.stats = [], []

    # --- starting or continuing ---------------------------------------------------------------

    def _restore(self) -> None:
        """The world and every agent as the last checkpoint left them, or a new world."""
        self.restore_from(self.storage.latest_checkpoint())

    def restore_from(self, checkpoint: Any) -> None:
        """The world and every agent as `checkpoint` (a world_checkpoint row) left them; None:
        the world at the start of the run."""
        if checkpoint is None:
            self._start()
            return
        state = checkpoint.state
        self.evaluations = state["evaluations"]
        self.next_serial = state["next_serial"]
        self._phases = {int(k): v for k, v in state["phases"].items()}
        self._prunable = state["prunable"]
        self.period = {s: list(v) for s, v in state["period"].items()}
        serials = [entry["serial"] for entry in state["living"]]
        serials += [serial for members in state["pools"].values() for serial, _ in members]
        with self.storage.reading() as tx:
            ids = tx.agents_of_serials(serials)
            stored = tx.genotypes({ids[s]: f"{self.name}/{s}" for s in serials})
        self._cores = {agent: core for agent, (core, _) in stored.items()}
        genomes, phenotypes = {}, {}
        values = state.get("values", {})  # absent in checkpoints written before it was kept
        for serial in serials:
            genome = stored[ids[serial]][1]
            compiled = compile_genotype(genome, self.config.weight_clamp)
            if str(serial) not in values:
                genomes[serial], phenotypes[serial] = genome, compiled
                continue
            params = np.array(values[str(serial)], dtype=compiled.net.params.dtype)
            if not np.array_equal(params, compiled.net.params):  # rewritten after the checkpoint
                genome = genome.with_values(*_changes(compiled, params))
                compiled = compile_genotype(genome, self.config.weight_clamp)
            genomes[serial], phenotypes[serial] = genome, compiled
        for species, members in state["pools"].items():
            self.pools[species] = [
                Member(ids[serial], serial, fitness, genomes[serial], phenotypes[serial].net.params)
                for serial, fitness in members
            ]
        controllers = {}
        for entry in state["living"]:
            serial = entry["serial"]
            phenotype = phenotypes[serial]
            problem = TuningProblem.of(phenotype, self.config, self.config.max_evaluations)
            tuner = restore(problem, entry["tuner"])
            agent = Living(
                ids[serial],
                self._cores[ids[serial]],
                serial,
                entry["species"],
                entry["phase"],
                genomes[serial],
                phenotype,
                tuner,
                entry["started"],
            )
            self.living[serial] = agent
            controllers[(agent.species, serial)] = phenotype.with_params(tuner.ask())
        self.world = World.from_state(state["world"], controllers)

    def _start(self) -> None:
        """A new world with the seed agents (serials below the population's first next_serial;
        a run that died before its first checkpoint may have made mutants already: they wait
        to be read back when the replay makes them)."""
        if self.read_only:  # the population's next_serial has moved on with the checkpoints
            self.next_serial = self.config.population_size * len(self.spec.species)
        else:
            self.next_serial = self.storage.population().next_serial
        seeds = range(self.next_serial)
        with self.storage.reading() as tx:
            ids = tx.agents_of_serials(seeds)
            genomes = tx.genotypes({ids[s]: f"{self.name}/{s}" for s in seeds})
            for serial in seeds:
                if tx.phase_done(ids[serial], 0):
                    # It retired since: its rows hold its best parameters, not those it was
                    # born with. Those come from the seed, as create_population made them.
                    rng = generator(self.seed, 0, serial, Purpose.SEED_AGENT)
                    label = f"{self.name}/{serial}"
                    core_id = genomes[ids[serial]][0]
                    genomes[ids[serial]] = (
                        core_id,
                        seed_genotype(self.spec, self.config, rng, label),
                    )
        self.world = World(
            self.simulation.world_config, rng=generator(self.seed, 0, 0, Purpose.WORLD)
        )
        for serial in seeds:
            core_id, genome = genomes[ids[serial]]
            self._cores[ids[serial]] = core_id
            species = self.spec.species[serial // self.config.population_size]
            self._enter(self._living(ids[serial], core_id, serial, species, 0, genome), 0)


def _changes(phenotype: Phenotype, params):
    changes = phenotype.changes(params)
    return changes.synapse_weights, changes.neuron_bias, changes.neuron_parameters


def _tuning_write(agent: Living) -> TuningWrite:
    """The agent's tuning phase so far (its best parameters), as the rows to write."""
    tuner = agent.tuner
    result = TuningResult(
        serial=agent.serial,
        params=tuner.best_params,
        fitness=tuner.best_fitness,
        evaluations=tuner.evaluations,
        goal_evaluation=None,
        best_evaluation=tuner.best_evaluation,
        max_mistakes=tuner.problem.max_mistakes,
        champion_test=None,
        wall_time=0.0,  # lives interleave in one world: no phase has a wall time of its own
    )
    return tuning_write(agent.agent_id, agent.core_id, agent.phenotype, result)
