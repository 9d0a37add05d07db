"""The driver a population's scape asks for: generational (private scapes) or steady-state
(a shared world) — what `dxnn run`, `dxnn resume`, benchmark batches and the API call."""

from __future__ import annotations

from collections.abc import Callable

from ..models.storage import stored_run
from ..sims.registry import scape_spec
from ..store import Store


def make_driver(
    store: Store, name: str, *, workers: int = 1, on_event: Callable[[dict], None] | None = None
):
    stored = stored_run(store, name)
    if scape_spec(stored.scape).driver == "steady":
        from .steady import SteadyDriver as Driver
    else:
        from .driver import Driver
    return Driver(store, name, workers=workers, on_event=on_event, stored=stored)
