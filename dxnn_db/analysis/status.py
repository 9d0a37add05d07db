"""Where populations are: one row per population (`dxnn list` / `status`), and one population's
configuration and generations (`dxnn status NAME`) — or, for a steady-state run, its species:
lives, living, dead pool, champion and `world_stat` rows (`steady_lines` prints them). A constant
number of queries, whatever the number of populations."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select, text
from sqlalchemy.orm import Session

from ..models import Agent, GenerationStat, Population, Tuning
from . import listing
from .steady import is_steady, species_data


def population_rows(session: Session, name: str | None = None) -> list[dict[str, Any]]:
    """Every population (or the one named), oldest first, with its latest generation's figures
    (analysis/listing.py: the same queries the fast `dxnn list` runs)."""
    return listing.population_rows(lambda sql, params: session.execute(text(sql), params), name)


def champion_account(session: Session, population: Population) -> dict[str, Any]:
    """The champion beside the best fitness of the last recorded generation, and why they can
    differ: a solved run's champion is the agent that reached the goal first by the lockstep
    count (on the damped double pole: the first to pass the champion test, 100,000 steps and 200
    of the 625 starts), which need not be the fittest; an unsolved run's champion is the fittest
    (ties: fewer neurons, then the lower serial)."""
    account: dict[str, Any] = {
        "champion_fitness": None,
        "champion_neurons": None,
        "champion_test": None,
        "champion_is": None,
        "generation_best_fitness": None,
        "generation_best_agent": None,
    }
    if population.champion_serial is None:
        return account
    agent = session.scalars(
        select(Agent).where(
            Agent.population_id == population.id, Agent.serial == population.champion_serial
        )
    ).one_or_none()
    if agent is None:
        return account
    account["champion_fitness"] = agent.fitness
    account["champion_neurons"] = agent.neuron_count
    latest = session.scalars(
        select(GenerationStat)
        .where(GenerationStat.population_id == population.id)
        .order_by(GenerationStat.generation.desc())
        .limit(1)
    ).first()
    if latest is None:  # a steady-state run: no generations
        account["champion_is"] = (
            "the fittest agent of the first species, living or in the dead pool (ties: fewer "
            "neurons, then the lower serial)"
        )
        return account
    account["champion_test"] = session.scalar(
        select(Tuning.champion_test).where(
            Tuning.agent_id == agent.id, Tuning.generation == latest.generation
        )
    )
    best = session.execute(
        select(Agent.serial, Tuning.fitness)
        .join(Tuning, Tuning.agent_id == Agent.id)
        .where(Agent.population_id == population.id, Tuning.generation == latest.generation)
        .order_by(Tuning.fitness.desc(), Agent.neuron_count, Agent.serial)
        .limit(1)
    ).first()
    if best is not None:
        account["generation_best_fitness"] = best.fitness
        account["generation_best_agent"] = f"{population.name}/{best.serial}"
    if latest.solved:
        test = account["champion_test"] or {}
        account["champion_is"] = (
            "the first agent to pass the champion test (100,000 steps, then 200 of the 625 "
            "starts), by the lockstep count"
            if "generalization_test" in test
            else "the first agent to reach the goal, by the lockstep count"
        )
    else:
        account["champion_is"] = (
            f"the fittest agent of generation {latest.generation} (ties: fewer neurons, then "
            "the lower serial)"
        )
    return account


def explain_champion(account: dict[str, Any]) -> str | None:
    """One line saying why the champion's fitness is not the best shown, or None if it is."""
    best, fitness = account["generation_best_fitness"], account["champion_fitness"]
    if best is None or fitness is None or fitness >= best:
        return None
    return (
        f"the champion is {account['champion_is']}; fitness ranks the evaluations, not the "
        f"goal: {account['generation_best_agent']} has the generation's best fitness, "
        f"{best:.6g}, without reaching the goal first"
    )


def population_detail(session: Session, population: Population) -> dict[str, Any]:
    """The population's row, its stored configuration, its champion beside the best fitness
    (`champion_account`) and every generation's statistics."""
    row = population_rows(session, population.name)[0]
    row.update(champion_account(session, population))
    row["config"] = population.config
    row["generations"] = [
        {
            "generation": s.generation,
            "evaluations": s.evaluations,
            "best_fitness": s.best_fitness,
            "mean_fitness": s.mean_fitness,
            "min_fitness": s.min_fitness,
            "mean_neurons": s.mean_neurons,
            "diversity": s.diversity,
            "population_size": s.population_size,
            "champion": s.champion_serial,
            "solved": s.solved,
            "wall_time": s.wall_time,
        }
        for s in session.scalars(
            select(GenerationStat)
            .where(GenerationStat.population_id == population.id)
            .order_by(GenerationStat.generation)
        )
    ]
    if is_steady(session, population):
        row["species"] = [
            {"species": each.species, **each.summary(population.name), "world_stat": each.stats}
            for each in species_data(session, population)
        ]
    return row


STEADY_ROWS = 10  # `dxnn status NAME` shows the latest this many statistics rows per species


def steady_lines(row: dict[str, Any]) -> list[str]:
    """A steady-state run's part of `dxnn status NAME`: a line per species, then its latest
    `world_stat` rows as a table; [] for a generational run."""
    from .tables import format_table

    lines: list[str] = []
    species = row.get("species") or []

    def number(value: Any, form: str = ".4g") -> str:
        return "-" if value is None else format(value, form)

    for each in species:
        lines.append(
            f"{each['species']}: {each['lives']:,} lives (mean fitness "
            f"{number(each['mean life fitness'])}, best {number(each['best life fitness'])}"
            + (f"; deaths by {each['deaths by']}" if each["deaths by"] else "")
            + f"), {each['living']} living, dead pool {each['dead pool']} (best "
            f"{number(each['dead pool best'])}), champion {each['champion'] or '-'}"
            + (
                ""
                if each["champion"] is None
                else f" (fitness {number(each['champion fitness'], '.6g')}, "
                f"{each['champion neurons']} neurons)"
            )
        )
    if not species:
        return lines
    header = ["evaluations", "species", "mean", "best", "pool best", "neurons", "diversity"]
    header += ["living", "pool"]
    cells = [
        [
            f"{stat['evaluations']:,}",
            each["species"],
            number(stat["mean_fitness"], ".5g"),
            number(stat["max_fitness"], ".5g"),
            number(stat["pool_best"], ".5g"),
            number(stat["mean_neurons"], ".2f"),
            stat["diversity"],
            stat["living"],
            stat["pool_size"],
        ]
        for each in species
        for stat in each["world_stat"][-STEADY_ROWS:]
    ]
    cells.sort(key=lambda c: (int(c[0].replace(",", "")), c[1] != "prey"))
    lines.append(f"statistics (every 500 evaluations; the latest {STEADY_ROWS} per species)")
    lines.append(format_table(header, cells, left=(1,)) if cells else "  none yet")
    return lines


def diversity_by_generation(session: Session, names: list[str]) -> dict[int, float]:
    """Mean Minimum Diversity per generation over the named runs (those that reached it)."""
    rows = session.execute(
        select(GenerationStat.generation, func.avg(GenerationStat.diversity))
        .join(Population, Population.id == GenerationStat.population_id)
        .where(Population.name.in_(names))
        .group_by(GenerationStat.generation)
        .order_by(GenerationStat.generation)
    )
    return {generation: float(mean) for generation, mean in rows}
