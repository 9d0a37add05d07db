"""A run's lease rule on plain values, and the stored form of time it compares with.

A lease is free when nobody holds it, when its holder ran on this host and its process is gone,
or when it expired. The rule reads any row with the population's lease columns (an ORM row or a
plain one), so the listing commands apply it without the ORM (analysis/listing.py);
models/leases.py takes and gives leases back.
"""

from __future__ import annotations

import os
from datetime import UTC, datetime


def utcnow() -> datetime:
    """Naive UTC: SQLite has no time zones, so every timestamp is stored as naive UTC."""
    return datetime.now(UTC).replace(tzinfo=None)


def process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def lease_is_free(population, host: str) -> bool:
    if population.lease_token is None:
        return True
    if population.lease_host == host and not process_alive(population.lease_pid or -1):
        return True
    return population.lease_expires_at is None or population.lease_expires_at <= utcnow()


def holder_description(population) -> str:
    return f"pid {population.lease_pid} on {population.lease_host}"
