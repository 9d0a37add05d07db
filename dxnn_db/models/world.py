"""The rows of steady-state runs (Flatland): lives, the dead pool over time, statistics every 500
evaluations, and checkpoints of the shared world.

A steady-state run has no generations: each life of an agent in the world is one evaluation,
numbered by the run (`evaluation`, 1-based). An agent's `born_generation` / `died_generation` hold
the run's evaluation count at its birth and death (docs/flatland.md).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import BigInteger, CheckConstraint, ForeignKey, Index, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from .base import Base, one_of, utcnow

SPECIES = ("prey", "predator")
DEATH_CAUSES = ("energy", "age", "eaten")
POOL_EXITS = ("dropped", "reentered")


class Life(Base):
    """One life of an agent in the world: one evaluation of its current tuning candidate."""

    __tablename__ = "life"
    __table_args__ = (
        UniqueConstraint("population_id", "evaluation"),
        CheckConstraint(one_of("species", SPECIES), name="species"),
        CheckConstraint(one_of("cause", DEATH_CAUSES), name="cause"),
        Index(None, "agent_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    population_id: Mapped[int] = mapped_column(ForeignKey("population.id", ondelete="CASCADE"))
    agent_id: Mapped[int] = mapped_column(ForeignKey("agent.id", ondelete="CASCADE"))
    species: Mapped[str] = mapped_column(String(16))
    evaluation: Mapped[int]  # the run's evaluation count this life made (1-based)
    phase: Mapped[int]  # the agent's tuning phase (0 first; +1 at each re-entry)
    start_step: Mapped[int]  # world step in which it entered (0: before the first step)
    end_step: Mapped[int]  # world step in which it died
    fitness: Mapped[float]
    plants: Mapped[int]
    poison: Mapped[int]
    prey: Mapped[int]
    cause: Mapped[str] = mapped_column(String(16))


class PoolEntry(Base):
    """A stay of an agent in its species' dead pool: from `entered_at` until it was dropped
    (a better one pushed it out) or re-entered the world (evaluation counts)."""

    __tablename__ = "dead_pool"
    __table_args__ = (
        UniqueConstraint("population_id", "agent_id", "entered_at"),
        CheckConstraint(one_of("species", SPECIES), name="species"),
        CheckConstraint(f"left_reason IS NULL OR {one_of('left_reason', POOL_EXITS)}", name="exit"),
        CheckConstraint("(left_at IS NULL) = (left_reason IS NULL)", name="left_has_reason"),
        Index(None, "agent_id"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    population_id: Mapped[int] = mapped_column(ForeignKey("population.id", ondelete="CASCADE"))
    agent_id: Mapped[int] = mapped_column(ForeignKey("agent.id", ondelete="CASCADE"))
    species: Mapped[str] = mapped_column(String(16))
    fitness: Mapped[float]
    entered_at: Mapped[int]
    left_at: Mapped[int | None]
    left_reason: Mapped[str | None] = mapped_column(String(16))


class WorldStat(Base):
    """Statistics of one species over the Total Population Set (dead pool + living), taken every
    500 evaluations (paper §8)."""

    __tablename__ = "world_stat"
    __table_args__ = (
        UniqueConstraint("population_id", "species", "evaluations"),
        CheckConstraint(one_of("species", SPECIES), name="species"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    population_id: Mapped[int] = mapped_column(ForeignKey("population.id", ondelete="CASCADE"))
    species: Mapped[str] = mapped_column(String(16))
    evaluations: Mapped[int] = mapped_column(BigInteger)
    step: Mapped[int] = mapped_column(BigInteger)  # the world step when it was taken
    living: Mapped[int]
    pool_size: Mapped[int]
    mean_fitness: Mapped[float]
    max_fitness: Mapped[float]
    pool_best: Mapped[float | None]
    mean_neurons: Mapped[float]
    diversity: Mapped[int]  # distinct fingerprints in the Total Population Set
    mean_life_fitness: Mapped[float | None]  # of the lives since the previous row
    wall_time: Mapped[float]  # seconds since the previous row (this process)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class WorldCheckpoint(Base):
    """Everything a steady-state run needs to continue exactly: the world's state (World.state),
    every living agent's tuner state and the driver's own (JSON; never a pickle)."""

    __tablename__ = "world_checkpoint"
    __table_args__ = (UniqueConstraint("population_id", "evaluations"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    population_id: Mapped[int] = mapped_column(ForeignKey("population.id", ondelete="CASCADE"))
    evaluations: Mapped[int] = mapped_column(BigInteger)
    step: Mapped[int] = mapped_column(BigInteger)
    state: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
