"""The end of a generation, decided: plain data in, plain data out, no database (spec §5, §6).

- `decide`: the generation is counted by the lockstep rule (evolution/lockstep.py) against the
  evaluations the run has left; its champion is the agent that reached the goal first (the
  solver), else the best by fitness, fewer neurons, then serial (selection.rank). The run ends
  here when the generation was solved, its count used the budget up, or it was the last the
  generation limit allows — in that order.
- `plan_selection`: the Competition (selection.competition) on the generation's tuned agents:
  the removed agents by id, and the offspring, each with the next serial in order and its
  parent's agent id.
- `stalled`: whether the population starts again from seeds after this generation
  (stall_generations): its best fitness gained at most `stall_gain` (relative) over the
  `stall_generations` generations before it, counted since the last restart — from the recorded
  history, so a resumed run decides the same.
- `generation_stat`: the statistics of a set of agents (best, mean and least fitness, mean
  neurons, diversity = distinct fingerprints); both drivers record theirs with it.

The generational driver (evolution/generational.py) and new limits for a stored run
(evolution/extend.py) decide with these same functions.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from ..config import Config
from ..records import Decision, Selection, TunedAgent
from .lockstep import AgentCount, count_generation
from .selection import Candidate, competition, rank


def decide(
    generation: int, evaluations: int, tuned: Sequence[TunedAgent], config: Config
) -> Decision:
    """The decision of `generation`, the run having counted `evaluations` before it."""
    counts = [AgentCount(t.serial, t.evaluations, t.goal_evaluation) for t in tuned]
    counted = count_generation(counts, config.max_evaluations - evaluations)
    best = rank([Candidate(t.serial, t.fitness, t.neurons) for t in tuned])[0].serial
    serial = counted.solver if counted.solver is not None else best
    champion = next(t for t in tuned if t.serial == serial)
    if counted.solver is not None:
        outcome = "solved"
    elif counted.exhausted:
        outcome = "max_evaluations"
    elif generation + 1 >= config.max_generations:
        outcome = "max_generations"
    else:
        outcome = None
    return Decision(
        evaluations=evaluations + counted.evaluations,
        champion=champion,
        solved=counted.solver is not None,
        outcome=outcome,
    )


def plan_selection(tuned: Sequence[TunedAgent], next_serial: int, config: Config) -> Selection:
    """The Competition (spec §5): who dies, and the offspring's serials and parents."""
    plan = competition(
        [Candidate(t.serial, t.fitness, t.neurons) for t in tuned],
        config.population_size,
        config.survival_fraction,
    )
    agents = {t.serial: t.agent_id for t in tuned}
    offspring = []
    serial = next_serial
    for parent, count in plan.offspring:
        for _ in range(count):
            offspring.append((serial, agents[parent]))
            serial += 1
    removed = [agents[s] for s in plan.removed]
    return Selection(removed, offspring, serial, survivors=len(plan.survivors))


def stalled(best_history: Sequence[float], generation: int, config: Config) -> bool:
    """Whether the population starts again after `generation`; `best_history`: the best fitness
    of every generation through this one."""
    if not config.stall_generations:
        return False
    best = list(best_history[: generation + 1])
    return generation in stalled_generations(best, config.stall_generations, config.stall_gain)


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


@dataclass(frozen=True)
class Stat:
    best: float
    mean: float
    least: float
    mean_neurons: float
    diversity: int


def generation_stat(
    fitness: Sequence[float], neurons: Sequence[int], fingerprints: Sequence[str | None]
) -> Stat:
    """The statistics of a set of agents: their fitness (those that have one), their neuron
    counts and fingerprints (all of them). Means are exact sums (statistics.fmean)."""
    return Stat(
        best=max(fitness, default=0.0),
        mean=statistics.fmean(fitness) if fitness else 0.0,
        least=min(fitness, default=0.0),
        mean_neurons=statistics.fmean(neurons),
        diversity=len(set(fingerprints)),
    )
