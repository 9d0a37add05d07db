"""The driver a population's scape asks for: generational (private scapes) or steady-state
(a shared world) — what `dxnn run`, `dxnn resume`, benchmark batches and the API call."""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ..config import Config, from_stored
from ..errors import UserError
from ..events import Event
from ..models.populations import population_named, stored_run
from ..sims.registry import scape_spec
from ..store import Store
from .initialize import new_population
from .shell import RunDriver


def make_driver(
    store: Store,
    name: str,
    *,
    workers: int = 1,
    executor: str = "local",
    on_event: Callable[[Event], None] | None = None,
) -> RunDriver:
    """The driver of population `name`. `executor` "queue": a generational run's agents go out
    as jobs of the job queue in the database; a steady-state run (one shared world) is one job."""
    stored = stored_run(store, name)
    if scape_spec(stored.scape).driver == "steady":
        from .steady import SteadyDriver as Driver
    else:
        from .generational import GenerationalDriver as Driver
    return Driver(store, name, workers=workers, executor=executor, on_event=on_event, stored=stored)


def start_or_resume(
    store: Store,
    scape: str,
    config: Config,
    *,
    name: str | None = None,
    seed: int | None = None,
    given: Iterable[str] = (),
) -> tuple[str, int]:
    """The population a run of `scape` continues, or a new one; returns its (name, seed).

    A population named `name` that exists is resumed, if it is one that this call would have
    made: the same scape, the seed (when given) and every configuration key in `given` ("key" or
    "scape.option") equal to `config`'s; otherwise UserError, nothing changed."""
    if name is not None:
        with store.read() as session:
            existing = population_named(session, name)
            if existing is not None:
                _check_resumable(existing, scape, seed, config, given)
                return existing.name, existing.seed
    return new_population(store, scape, config, name=name, seed=seed)


def _check_resumable(population, scape: str, seed: int | None, config: Config, given) -> None:
    if population.scape != scape:
        raise UserError(
            f"population {population.name!r} runs {population.scape!r}, not {scape!r}: "
            "choose another name"
        )
    if seed is not None and seed != population.seed:
        raise UserError(
            f"population {population.name!r} has seed {population.seed}, not {seed}: omit "
            "seed= to resume it, or choose another name"
        )
    stored, wanted = from_stored(scape, population.config).to_dict(), config.to_dict()

    def value(options: dict, key: str):
        return options["scape"].get(key[6:]) if key.startswith("scape.") else options.get(key)

    differ = sorted(key for key in set(given) if value(stored, key) != value(wanted, key))
    if differ:
        raise UserError(
            f"population {population.name!r} exists with another {', '.join(differ)}: omit "
            "them to resume it (`dxnn status` shows its configuration), or choose another name"
        )
