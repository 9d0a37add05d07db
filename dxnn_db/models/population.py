"""Population {Id, DXNN_Id_List} and DXNN {Id, Core_Id, ElementList}: the run and its agents."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import BigInteger, CheckConstraint, ForeignKey, String, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from .base import Base, one_of, utcnow

STAGES = ("tune", "select", "mutate", "done")
OUTCOMES = ("solved", "max_evaluations", "max_generations")
AGENT_STATUSES = ("alive", "dead")


class Population(Base):
    """One experiment: its scape, resolved configuration, seed, progress and run lease."""

    __tablename__ = "population"
    __table_args__ = (
        CheckConstraint(one_of("stage", STAGES), name="stage"),
        CheckConstraint(f"outcome IS NULL OR {one_of('outcome', OUTCOMES)}", name="outcome"),
        CheckConstraint("(stage = 'done') = (outcome IS NOT NULL)", name="done_has_outcome"),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    scape: Mapped[str] = mapped_column(String(200))
    config: Mapped[dict[str, Any]]
    seed: Mapped[int] = mapped_column(BigInteger)
    # The generation in progress and how far it got: tune -> select -> mutate -> next generation.
    generation: Mapped[int] = mapped_column(default=0)
    stage: Mapped[str] = mapped_column(String(16), default="tune")
    outcome: Mapped[str | None] = mapped_column(String(32))
    evaluations: Mapped[int] = mapped_column(BigInteger, default=0)  # cumulative, lockstep rule
    next_serial: Mapped[int] = mapped_column(default=0)
    champion_serial: Mapped[int | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    # Run lease: which process is running this population, and until when the claim holds.
    lease_host: Mapped[str | None] = mapped_column(String(255))
    lease_pid: Mapped[int | None]
    lease_token: Mapped[str | None] = mapped_column(String(64))
    lease_expires_at: Mapped[datetime | None]
    # Bumped each time a process takes the run: a write carrying an older epoch changes nothing.
    lease_epoch: Mapped[int] = mapped_column(server_default="0")


class Agent(Base):
    """A DXNN agent. Its genotype is its core; the agent row outlives the core for lineage."""

    __tablename__ = "agent"
    __table_args__ = (
        UniqueConstraint("population_id", "serial"),
        CheckConstraint(one_of("status", AGENT_STATUSES), name="status"),
        CheckConstraint(
            "(status = 'alive') = (died_generation IS NULL)", name="dead_has_generation"
        ),
    )

    id: Mapped[int] = mapped_column(primary_key=True)
    population_id: Mapped[int] = mapped_column(
        ForeignKey("population.id", ondelete="CASCADE"), index=True
    )
    # Unique within the population and assigned deterministically: RNG keys and tie-breaks use it.
    serial: Mapped[int]
    parent_id: Mapped[int | None] = mapped_column(
        ForeignKey("agent.id", ondelete="SET NULL"), index=True
    )
    born_generation: Mapped[int] = mapped_column(default=0)
    died_generation: Mapped[int | None]
    status: Mapped[str] = mapped_column(String(16), default="alive")
    species: Mapped[str | None] = mapped_column(String(16))  # steady-state runs: prey, predator
    fitness: Mapped[float | None]  # of its latest tuning phase
    evaluations: Mapped[int] = mapped_column(default=0)  # over all its tuning phases
    neuron_count: Mapped[int] = mapped_column(default=0)
    # Topological signature for Minimum Diversity (spec §7).
    fingerprint: Mapped[str | None] = mapped_column(String(255))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
