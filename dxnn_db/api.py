"""The Python face of dxnn_db: `evolve` a network for a problem, `resume` a run (with new
limits), `load` an agent back, `sql`, `populations` and `delete` (docs/api.md).

`evolve` goes through exactly what `dxnn run` and `dxnn resume` go through (the same population
rows, the same driver), so a seeded run is the same from Python and from the command line, and a
run interrupted in either can be continued in either.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import UserError
from .events import Event
from .runtime.network import Network


@dataclass(frozen=True)
class Champion:
    reference: str  # "POPULATION/SERIAL", for `dxnn show` and `load`
    serial: int
    fitness: float | None
    neurons: int | None
    network: Network


@dataclass(frozen=True)
class Result:
    population: str
    db: str  # the database URL (password hidden)
    scape: str
    seed: int
    outcome: str  # solved, max_evaluations or max_generations
    evaluations: int  # counted by the lockstep rule
    generation: int  # the last generation
    champion: Champion | None

    @property
    def solved(self) -> bool:
        return self.outcome == "solved"


def evolve(
    problem: str | type | Callable,
    *,
    db: str | None = None,
    name: str | None = None,
    seed: int | None = None,
    config: str | Path | Mapping[str, Any] | None = None,
    workers: int = 1,
    on_event: Callable[[Event], None] | None = None,
    **overrides: Any,
) -> Result:
    """Evolve a population on `problem` until solved or out of budget; resume it if `name` exists.

    problem: a scape name ("xor", "dpb-v", "gym:CartPole-v1", "module:Class"), a Scape subclass,
    or a fitness function `def fitness(net) -> float | (float, bool)` defined at module level,
    with `sensors=` and `actuators=` vector lengths (an int or a list). `config` is a TOML file or
    a mapping of configuration keys; keyword arguments override single keys (docs/configuration.md).
    """
    from .config import refuse_generation_limit, validate
    from .evolution.runs import make_driver, start_or_resume
    from .store import open_store

    scape, scape_options = _scape_of(problem, overrides)
    layers: list[tuple[str, Mapping[str, Any]]] = []
    if isinstance(config, str | Path):
        from .config import load_file

        layers.append((f"config file {config}", load_file(Path(config))))
    elif config is not None:
        layers.append(("config", config))
    if scape_options:
        overrides = {**overrides, "scape": {**overrides.get("scape", {}), **scape_options}}
    if overrides:
        layers.append(("evolve() argument", overrides))
    resolved = validate(scape, layers)
    for origin, layer in layers:
        if "max_generations" in layer:
            refuse_generation_limit(
                scape,
                resolved.max_generations,
                f"max_generations = {layer['max_generations']!r} ({origin})",
                instead="max_evaluations=N",
            )
    given = {key for _, layer in layers for key in layer if key != "scape"}
    given |= {f"scape.{key}" for _, layer in layers for key in layer.get("scape", {})}
    store = open_store(db)
    try:
        name, _ = start_or_resume(store, scape, resolved, name=name, seed=seed, given=given)
        summary = make_driver(store, name, workers=workers, on_event=on_event).run()
        return _result(store, name, summary)
    finally:
        store.dispose()


def resume(
    name: str,
    *,
    db: str | None = None,
    max_evaluations: int | None = None,
    max_generations: int | None = None,
    recompute: bool = False,
    workers: int = 1,
    on_event: Callable[[Event], None] | None = None,
) -> Result:
    """Continue population `name` where it stopped, as `dxnn resume NAME` does; with new limits
    (a finished run too), as `dxnn resume NAME --max-evaluations N --max-generations G
    [--recompute]` does: the run then ends as one started with them (docs/commands.md)."""
    from .evolution.runs import make_driver
    from .store import open_store

    store = open_store(db)
    try:
        if max_evaluations is not None or max_generations is not None:
            from .evolution.extend import extend

            extend(store, name, max_evaluations, max_generations, recompute=recompute)
        elif recompute:
            raise UserError("recompute= goes with new limits: max_evaluations= or max_generations=")
        summary = make_driver(store, name, workers=workers, on_event=on_event).run()
        return _result(store, name, summary)
    finally:
        store.dispose()


def sql(
    query: str,
    *,
    db: str | None = None,
    params: Mapping[str, Any] | None = None,
    dataframe: bool = False,
) -> Any:
    """One read-only SQL statement, or a ready query by name with `params` (as `dxnn sql`:
    docs/queries.md): a list of rows as dicts, or with `dataframe=True` a pandas DataFrame."""
    from .analysis.ready import QUERIES
    from .analysis.sql import run_ready_query, run_sql

    name = query.strip()
    if name in QUERIES:
        result = run_ready_query(db, name, dict(params or {}))
    elif params:
        raise UserError(f"params= sets a ready query's parameters; {name[:40]!r} is not one")
    else:
        result = run_sql(db, query)
    if dataframe:
        try:
            import pandas
        except ImportError:
            raise UserError("dataframe=True needs pandas: pip install pandas") from None
        return pandas.DataFrame.from_records(result.rows, columns=result.columns)
    return [dict(zip(result.columns, row, strict=True)) for row in result.rows]


def populations(*, db: str | None = None) -> list[dict[str, Any]]:
    """Every population of the database, as `dxnn list --format json` lists them."""
    from .analysis.status import population_rows
    from .store import READ, open_store

    store = open_store(db, READ)
    try:
        with store.read() as session:
            return population_rows(session)
    finally:
        store.dispose()


def delete(name: str, *, db: str | None = None) -> dict[str, int]:
    """Delete population `name` and every row of it (refused while it runs), as `dxnn delete
    NAME --yes`; returns the rows deleted per table."""
    from .models.housekeeping import delete_population
    from .store import open_store

    store = open_store(db)
    try:
        return delete_population(store, name).rows
    finally:
        store.dispose()


def print_progress(event: Event) -> None:
    """An `on_event` that prints what `--progress lines` prints: a line per generation (per
    statistics row of a steady-state run), and the end — for notebooks and scripts."""
    from .events import describe

    line = describe(event)
    if line is not None:
        print(line, flush=True)


def _result(store, name: str, summary) -> Result:
    from .models.populations import stored_run

    run = stored_run(store, name)
    champion = None
    if summary.champion_serial is not None:
        reference = f"{name}/{summary.champion_serial}"
        champion = Champion(
            reference=reference,
            serial=summary.champion_serial,
            fitness=summary.champion_fitness,
            neurons=summary.champion_neurons,
            network=_load_from_store(store, reference, run.config.weight_clamp),
        )
    return Result(
        population=name,
        db=store.display_url,
        scape=run.scape,
        seed=run.seed,
        outcome=summary.outcome,
        evaluations=summary.evaluations,
        generation=summary.generation,
        champion=champion,
    )


def load(agent: str | Path, *, db: str | None = None) -> Network:
    """A stored agent ("POPULATION/SERIAL", or "POPULATION" for its champion) or an exported
    genotype file (FILE.json, no database needed) as a Network you can `reset()` and `step()`."""
    path = Path(agent)
    if isinstance(agent, Path) or path.suffix == ".json":
        from .portable import genotype_from_dict, read_file

        file = read_file(path)
        genotype = genotype_from_dict(file, path.stem, str(path))
        return Network.from_genotype(genotype, file.get("weight_clamp", 10 * 3.141592653589793))
    from .store import open_store

    store = open_store(db)
    try:
        return _load_from_store(store, str(agent), None)
    finally:
        store.dispose()


def _load_from_store(store, reference: str, weight_clamp: float | None) -> Network:
    from .analysis.queries import find_agent
    from .models.convert import load_genotype

    with store.read() as session:
        population, agent = find_agent(session, reference)
        genotype = load_genotype(session, agent.id, f"{population.name}/{agent.serial}")
        clamp = weight_clamp or population.config.get("weight_clamp")
    return Network.from_genotype(genotype, clamp) if clamp else Network.from_genotype(genotype)


def _scape_of(problem, overrides: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(scape name, scape options the problem implies); takes sensors/actuators out of
    `overrides` for a fitness function."""
    from .sims.function import reference_of
    from .sims.registry import spec_of_class

    if isinstance(problem, str):
        return problem, {}
    if isinstance(problem, type):
        name = f"{problem.__module__}:{problem.__qualname__}"
        spec_of_class(name, problem)  # a clear line when it is not a usable Scape subclass
        return name, {}
    if callable(problem):
        morphology = {}
        for key in ("sensors", "actuators"):
            if key not in overrides:
                raise UserError(
                    f"a fitness function needs its morphology: give {key}= (vector lengths, "
                    "e.g. sensors=2, actuators=1)"
                )
            value = overrides.pop(key)
            morphology[key] = [value] if isinstance(value, int) else list(value)
        return reference_of(problem), morphology
    raise UserError(
        f"problem must be a scape name, a Scape subclass or a fitness function, got {problem!r}"
    )
