"""Competition selection (spec §4): who survives and how many mutant clones each survivor gets.

A pure function of (serial, fitness, neurons) triples, so it is tested on its own and the driver
only stores its plan. Degenerate cases, decided here and documented in docs/algorithm.md:
- negative fitness: every fitness is shifted by the minimum first, so the worst is 0;
- all fitness 0, or allotments that all round to 0: the survivors are kept (at most
  PopulationLimit of them) and the best-ranked get one offspring each, round robin, until the
  population reaches its limit;
- at least one agent always survives (the best-ranked), so a population never dies out;
- size bound: each NAO_i is rounded from an exact share of PopulationLimit, so the next
  population has at most PopulationLimit + floor(S / 2) agents (S = survivors), never fewer than 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from ..rng import round_half_away


@dataclass(frozen=True)
class Candidate:
    serial: int
    fitness: float
    neurons: int


@dataclass(frozen=True)
class Plan:
    ranked: tuple[int, ...]  # serials, best first
    survivors: tuple[int, ...]  # in rank order
    removed: tuple[int, ...]
    offspring: tuple[tuple[int, int], ...]  # (parent serial, offspring count), in rank order

    @property
    def offspring_total(self) -> int:
        return sum(count for _, count in self.offspring)


def rank(candidates: Sequence[Candidate]) -> list[Candidate]:
    """Fitness descending; ties by fewer neurons, then by serial."""
    return sorted(candidates, key=lambda c: (-c.fitness, c.neurons, c.serial))


def competition(
    candidates: Sequence[Candidate], population_limit: int, survival_fraction: float = 0.5
) -> Plan:
    if not candidates:
        raise ValueError("selection needs at least one agent")
    lowest = min(c.fitness for c in candidates)
    shift = -lowest if lowest < 0 else 0.0
    shifted = [Candidate(c.serial, c.fitness + shift, max(1, c.neurons)) for c in candidates]
    ranked = rank(shifted)
    # Exact decimal arithmetic: 50 * 0.14 is 7.000000000000001 in floating point.
    kept = ranked[: max(1, math.ceil(len(ranked) * Fraction(str(survival_fraction))))]
    total_fitness = math.fsum(c.fitness for c in shifted)  # exactly rounded: order-independent
    total_neurons = sum(c.neurons for c in shifted)
    allotted: list[int] = []
    if total_fitness > 0:
        energy_cost = total_fitness / total_neurons  # AverageEnergyCost
        allotted = [round_half_away((c.fitness / energy_cost) / c.neurons) for c in kept]
    if sum(allotted) == 0:
        return _degenerate(ranked, kept, population_limit)
    normalizer = sum(allotted) / population_limit  # PopulationNormalizer
    nao = [round_half_away(a / normalizer) for a in allotted]
    if not any(nao):
        nao[0] = 1  # never let the population die out
    survivors = [c.serial for c, n in zip(kept, nao, strict=True) if n >= 1]
    return Plan(
        ranked=tuple(c.serial for c in ranked),
        survivors=tuple(survivors),
        removed=tuple(c.serial for c in ranked if c.serial not in survivors),
        offspring=tuple((c.serial, n - 1) for c, n in zip(kept, nao, strict=True) if n > 1),
    )


def _degenerate(ranked: list[Candidate], kept: list[Candidate], population_limit: int) -> Plan:
    kept = kept[:population_limit]  # no information to rank by: never grow past the limit
    counts = [0] * len(kept)
    for i in range(max(0, population_limit - len(kept))):
        counts[i % len(kept)] += 1
    return Plan(
        ranked=tuple(c.serial for c in ranked),
        survivors=tuple(c.serial for c in kept),
        removed=tuple(c.serial for c in ranked[len(kept) :]),
        offspring=tuple((c.serial, n) for c, n in zip(kept, counts, strict=True) if n),
    )


# --- Augmented Competition (spec §8, steady-state mode) ---------------------------------------


def pool_keep(pool: Sequence[Candidate], size: int) -> tuple[list[Candidate], list[Candidate]]:
    """(kept, dropped): the dead pool keeps its `size` best (fitness descending; ties by fewer
    neurons, then lower serial), the rest is dropped."""
    ranked = rank(pool)
    return ranked[:size], ranked[size:]


def allotment_weights(pool: Sequence[Candidate]) -> list[float]:
    """The draw weights of the dead pool's members: spec §4 step 4's AllotedOffspring over the
    whole pool, AverageEnergyCost = sum f / sum n, fitness shifted to be >= 0 first. When every
    allotment rounds to 0 (or all fitness is 0), every member weighs the same."""
    lowest = min(c.fitness for c in pool)
    shift = -lowest if lowest < 0 else 0.0
    fitness = [c.fitness + shift for c in pool]
    neurons = [max(1, c.neurons) for c in pool]
    total = math.fsum(fitness)
    if total <= 0:
        return [1.0] * len(pool)
    energy_cost = total / sum(neurons)
    allotted = [
        round_half_away((f / energy_cost) / n) for f, n in zip(fitness, neurons, strict=True)
    ]
    if sum(allotted) == 0:
        return [1.0] * len(pool)
    return [float(a) for a in allotted]


def draw_parent(pool: Sequence[Candidate], rng) -> Candidate:
    """A parent from the dead pool, with probability proportional to its allotment (members in
    serial order, so the draw depends on nothing but the pool)."""
    members = sorted(pool, key=lambda c: c.serial)
    weights = allotment_weights(members)
    total = math.fsum(weights)
    point = rng.random() * total
    running = 0.0
    for member, weight in zip(members, weights, strict=True):
        running += weight
        if point < running:
            return member
    return members[-1]
