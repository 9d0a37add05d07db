"""New limits for a stored run (`dxnn resume NAME --max-evaluations N --max-generations G`).

The population's stored configuration is the one place the limits live; changing them is one
transaction, under the run's lease (so no process runs it meanwhile), and the promise is the
resume promise: the run then ends exactly as a run started with the new limits would have, row
for row. That decides what may change:

- The limits only ever matter at the end of a generation (the lockstep count against the budget,
  the generation count) and as each tuning phase's budget (the evaluations left in the run). A
  generation that was not the run's last was not cut by either, and a larger budget does not
  change a phase that stopped on its own. So new limits at least as large as what the run has
  done leave every recorded generation as it is, except the one the old limits ended the run in:
  that generation's decision (its count, champion, outcome and the champion's solution report)
  is taken again under the new limits, from its stored tuning phases.
- Unless a tuning phase of that generation used every evaluation its budget left it: it was cut
  by the old limit, a run with a larger one would have tuned that agent further, and no row
  edit can tell what it would have found. Then the change is refused, naming the two ways to
  those rows: `--recompute` (the population is run again from its seed, under its name, with
  the new limits) or the `dxnn run` command that starts a new population that way.
- A solved run stays solved: the goal was reached within the old limits, so within any larger
  ones too, at the same lockstep tick. New limits on a solved run only change its stored
  configuration (it then equals a run started with them) and there is nothing to continue.
- Limits below what the run did are refused (one line, nothing changed).
- A steady-state (Flatland) run can be extended while it is unfinished (its limit only stops it);
  a finished one only with `--recompute`: its end wrote the living agents' best parameters and
  a partial statistics period, which a longer run would not have (docs/commands.md).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from typing import Any

from ..config import Config, check_new_values, from_stored, resolve
from ..errors import UserError
from ..models.base import utcnow
from ..models.populations import (
    find_population,
    population_by_id,
    serials_tuned_at_least,
    stat_row,
    tuning_row,
)
from ..sims.registry import scape_spec
from .decision import decide
from .generational import solution_report


@dataclass(frozen=True)
class Extension:
    name: str
    limits_before: tuple[int, int]  # (max_evaluations, max_generations)
    limits_after: tuple[int, int]
    outcome_before: str | None
    outcome_after: str | None  # None: the run goes on
    stage_after: str
    recomputed: bool = False  # started again from its seed


def rerun_command(population: Any, max_evaluations: int, max_generations: int, db: str = "") -> str:
    """The `dxnn run` that repeats `population` from its seed with these limits: every stored
    configuration value that differs from the scape's defaults as a --set."""
    stored = dict(population.config)
    stored["max_evaluations"], stored["max_generations"] = max_evaluations, max_generations
    defaults = resolve(population.scape).to_dict()
    sets = []
    for key, value in stored.items():
        if key == "scape":
            for option, chosen in value.items():
                if defaults["scape"].get(option) != chosen:
                    sets.append(f"scape.{option}={_toml(chosen)}")
        elif key not in ("max_evaluations", "max_generations") and defaults.get(key) != value:
            sets.append(f"{key}={_toml(value)}")
    options = " ".join(f"--set '{s}'" for s in sets)
    return (
        f"dxnn run {population.scape} --name NEW_NAME --seed {population.seed} "
        f"--max-evaluations {max_evaluations} --max-generations {max_generations}"
        + (f" {options}" if options else "")
        + db
    )


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return json.dumps(value)  # numbers, strings and lists of them are TOML as JSON writes them


def extend(
    store,
    name: str,
    max_evaluations: int | None = None,
    max_generations: int | None = None,
    *,
    recompute: bool = False,
    db: str = "",
) -> Extension:
    """Store new limits for population `name` (None: keep that one) and, for a finished run,
    take its last generation's decision again under them. One transaction, under the lease;
    UserError (nothing changed) when the new limits cannot give the run a larger one would —
    unless `recompute`, when a phase cut by the old limit makes it start again from its seed
    (generation 0, the same name, seed and configuration but the new limits). `db`: the
    ` --db URL` the commands in its messages carry."""
    from .lease import Lease

    with store.read() as session:
        population = find_population(session, name)
        old = from_stored(population.scape, population.config)
        new = _new_config(population, old, max_evaluations, max_generations)
        _check(session, population, old, new, recompute, db)  # refuse before taking the lease
        population_id = population.id
    lease = Lease(store, population_id, name)
    fence = lease.acquire()
    try:
        from ..models.storage import RunStorage

        storage = RunStorage(store, population_id, fence)
        with storage.write() as session:
            population = population_by_id(session, population_id)
            outcome_before = population.outcome
            # again with what the run holds now, under the lease
            old = from_stored(population.scape, population.config)
            new = _new_config(population, old, max_evaluations, max_generations)
            again = _check(session, population, old, new, recompute, db) == "recompute"
            if again:
                population = _start_again(session, population, new)
            elif population.stage == "done":
                _decide_again(store, session, population, new)
            population.config = new.to_dict()
            population.updated_at = utcnow()
            session.flush()
            result = Extension(
                name=name,
                limits_before=(old.max_evaluations, old.max_generations),
                limits_after=(new.max_evaluations, new.max_generations),
                outcome_before=outcome_before,
                outcome_after=population.outcome,
                stage_after=population.stage,
                recomputed=again,
            )
    finally:
        lease.release()
    return result


def _start_again(session, population: Any, new: Config) -> Any:
    """The run from its seed under the new limits, in the caller's transaction: every row of
    the old one deleted, the population made again as `dxnn run` makes it (a new id)."""
    from ..models.housekeeping import delete_rows
    from .initialize import create_population

    name, scape, seed = population.name, population.scape, population.seed
    session.expunge(population)
    delete_rows(session.connection(), population.id, name)
    return create_population(session, name=name, scape=scape, config=new, seed=seed)


def _new_config(
    population: Any, old: Config, max_evaluations: int | None, max_generations: int | None
) -> Config:
    given = {"max_evaluations": max_evaluations, "max_generations": max_generations}
    limits = {key: value for key, value in given.items() if value is not None}
    check_new_values("new limit", limits)
    return from_stored(population.scape, {**population.config, **limits})


def _previous_evaluations(session, population: Any) -> int:
    """The run's count before the current generation (E of the generation before it)."""
    if population.generation == 0:
        return 0
    return stat_row(session, population.id, population.generation - 1).evaluations


def _check(
    session, population: Any, old: Config, new: Config, recompute: bool = False, db: str = ""
) -> str | None:
    """Refuse (UserError) limits the run cannot be given; "recompute" when only starting again
    from the seed gives them (and `recompute` allows it)."""
    name, done = population.name, population.stage == "done"
    steady = scape_spec(population.scape).driver == "steady"
    evaluations, generation = population.evaluations, population.generation
    if steady:
        if done and (new.max_evaluations, new.max_generations) != (
            old.max_evaluations,
            old.max_generations,
        ):
            if recompute:
                return "recompute"
            raise UserError(
                f"{name} is a finished steady-state run, whose end wrote what a longer run would "
                "not have: add --recompute to run it again from its seed under its name with the "
                "new limits, or start a copy with "
                f"`{rerun_command(population, new.max_evaluations, new.max_generations, db)}`"
            )
        if not done and new.max_evaluations <= evaluations:
            raise UserError(
                f"{name} has done {evaluations:,} evaluations: --max-evaluations must be more "
                f"than that, not {new.max_evaluations:,}"
            )
        return None
    # Generations the run has begun: the current one, and the next when it decided to go on.
    least = generation + 1 + (1 if population.stage in ("select", "mutate") else 0)
    if new.max_generations < least:
        raise UserError(
            f"{name} has reached generation {least - 1} (counting from 0): --max-generations "
            f"must be at least {least}, not {new.max_generations}"
        )
    # A finished run needs at least the count it reached; an unfinished one a budget left: in
    # tune, evaluations for the generation under way; in select or mutate, more than the count
    # the generation reached (at it, that generation would have been the last).
    going_on = not done and population.stage != "tune"
    least = evaluations if done else evaluations + 1
    if new.max_evaluations < least:
        raise UserError(
            f"{name} has done {evaluations:,} evaluations: --max-evaluations must be at least "
            f"{least:,}, not {new.max_evaluations:,}"
        )
    if new.max_evaluations == old.max_evaluations or going_on:
        return None  # the budgets are those the stored phases had (going on: none was cut)
    # The phases of the current (or final) generation ran with the budget the old limit left.
    before = _previous_evaluations(session, population) if done else evaluations
    budget = min(old.max_evaluations, new.max_evaluations) - before
    cut = serials_tuned_at_least(session, population.id, generation, budget)
    if not cut:
        return None
    if recompute:
        return "recompute"
    agents = ", ".join(f"{name}/{s}" for s in cut[:5]) + (" …" if len(cut) > 5 else "")
    again = rerun_command(population, new.max_evaluations, new.max_generations, db)
    raise UserError(
        f"the tuning of {agents} in generation {generation} used all {max(budget, 0):,} "
        f"evaluations the old limit left it, so a run with --max-evaluations "
        f"{new.max_evaluations:,} differs from this one from there on: add --recompute to run "
        f"{name} again from its seed under the new limits ({evaluations:,} evaluations done "
        f"again), or start a new run, `{again}`"
    )


def _decide_again(store, session, population: Any, new: Config) -> None:
    """The final generation's decision under the new limits, from its stored tuning phases:
    the generation's count, champion and solved flag, the champion's solution report (removed
    from the old champion's tuning row when the run now goes on), the run's count, champion,
    stage and outcome — by the generational driver's own rule (evolution/decision.py)."""
    from ..models.storage import RunStorage

    generation = population.generation
    storage = RunStorage(store, population.id)
    connection = session.connection()
    tuned = storage.tuned(generation, connection)
    old_champion = population.champion_serial
    # The old report is what the driver merged into the old champion's tuning row.
    reports = _Reports(storage, connection, population, new)
    old_report = reports.of(tuned, old_champion) if population.outcome is not None else None
    decision = decide(generation, _previous_evaluations(session, population), tuned, new)
    if decision.outcome:
        decision = replace(decision, report=reports.of(tuned, decision.champion.serial))
    stat = stat_row(session, population.id, generation)
    stat.evaluations = decision.evaluations
    stat.champion_serial = decision.champion.serial
    stat.solved = decision.solved
    same_end = decision.outcome is not None and decision.champion.serial == old_champion
    if not same_end:
        if old_report:
            _unmerge(session, reports, tuned, old_champion, generation, old_report)
        if decision.report is not None:
            row = _tuning_row(session, decision.champion.agent_id, generation)
            row.champion_test = {**(row.champion_test or {}), **decision.report}
    population.evaluations = decision.evaluations
    population.champion_serial = decision.champion.serial
    population.outcome = decision.outcome
    population.stage = "done" if decision.outcome else "select"


class _Reports:
    """The scape's measures of a run's agents, from their stored genotypes."""

    def __init__(self, storage, connection, population: Any, config: Config) -> None:
        self.storage, self.connection = storage, connection
        self.name, self.scape, self.config = population.name, population.scape, config

    def genome(self, agent) -> Any:
        labels = {agent.agent_id: f"{self.name}/{agent.serial}"}
        return self.storage.genotypes(labels, self.connection)[agent.agent_id][1]

    def of(self, tuned, serial: int | None) -> dict[str, Any] | None:
        """The solution report of the agent with this serial (None if it is not among them)."""
        agent = next((t for t in tuned if t.serial == serial), None)
        if agent is None:
            return None
        return solution_report(self.scape, self.config, self.genome(agent))

    def description(self, agent) -> dict[str, Any]:
        """What a tuning phase that reached the goal measured of it (e.g. generalization)."""
        from ..runtime.phenotype import compile_genotype
        from ..sims.registry import make_scape

        net = compile_genotype(self.genome(agent), self.config.weight_clamp).agent_net
        return make_scape(self.scape, self.config.scape).describe_solution(net) or {}


def _tuning_row(session, agent_id: int, generation: int):
    return tuning_row(session, agent_id, generation)


def _unmerge(session, reports: _Reports, tuned, serial: int, generation: int, report: dict) -> None:
    """The old champion's tuning row as its tuning phase wrote it: without the solution report's
    keys, except those the phase itself measured (a goal's description, e.g. generalization =
    'every')."""
    agent = next(t for t in tuned if t.serial == serial)
    row = _tuning_row(session, agent.agent_id, generation)
    kept = reports.description(agent) if row.goal_evaluation is not None else {}
    test = {k: v for k, v in (row.champion_test or {}).items() if k not in report or k in kept}
    row.champion_test = test or None
