"""The paper's §8 Flatland experiments read back from the database: the versions of each
experiment, per-run results, curves over runs (Figs 11-16) and a table beside the paper's claims.

Everything here reads rows (`world_stat`, `life`, `dead_pool`, `agent` and the genome tables) of a
given set of run names and returns plain data; `dxnn bench flatland` (cli/flatland_bench.py) makes
the runs and prints. Definitions (docs/flatland.md, "The benchmark command"):

- Evaluations to adaptation, per run and species: the first statistics point (every 500
  evaluations) from which the Total Population Set's mean fitness stays at least ADAPTATION_GAIN
  (one food item or prey per life) above its first point for ADAPTATION_HOLD points in a row
  (that point and the next two); none ("never") when no point does. It reads the curve only up
  to the point found plus two, so a longer budget cannot move it, and noise around a flat curve
  never reaches it.
- Diversity range: the lowest and highest value of the mean-over-runs diversity curve, from the
  first point at which every run's Total Population Set is full (PopulationSize living and
  PopulationSize in the dead pool) — before that the set is smaller, so its diversity is too.
- Color sensor found: an agent of the run's final Total Population Set (living plus dead pool at
  the end) has a synapse reading the `color` sensor. Every core lists both sensors (add_sensor_tag
  connects an unused one), so the sensor rows alone say nothing: the synapses decide.
- First color link: the run's evaluation count at the birth of its first agent made by
  add_sensor_tag onto the color sensor (its `mutation` rows), whether or not its line lived on.
"""

from __future__ import annotations

import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session

from ..errors import UserError
from ..models import (
    Agent,
    Core,
    Life,
    Mutation,
    PoolEntry,
    Population,
    Sensor,
    Synapse,
    WorldStat,
)
from .tables import count_cell

COLOR_SENSOR = "color"  # the name sims/flatland/config.py gives it (not imported: that is a sim)
METRICS = ("mean_fitness", "max_fitness", "mean_neurons", "diversity")
BAND = "min-max over runs"


# --- the experiments and their versions (paper §8.2-§8.4) ---------------------------------------


@dataclass(frozen=True)
class Version:
    population_size: int
    sensors: str  # "range+color" or "range": what seed agents start connected to

    @property
    def key(self) -> str:
        return f"p{self.population_size}-{self.sensors}"

    @property
    def label(self) -> str:  # as the paper's legends name them
        return f"P-{self.population_size} " + (
            "range and color" if self.sensors == "range+color" else "range"
        )

    @property
    def sets(self) -> list[str]:
        """The --set assignments that make this version (before the user's own)."""
        return [f"population_size={self.population_size}", f"scape.sensors={self.sensors}"]


@dataclass(frozen=True)
class Experiment:
    name: str
    scape: str
    title: str
    section: str
    species: tuple[str, ...]
    versions: tuple[Version, ...]
    figures: Mapping[str, str]  # metric -> the paper's figure of it
    paper: Mapping[str, str]  # table row -> the paper's claim, with its line in the paper's text
    budget: int  # the paper's evaluations per run


_FOUR = tuple(Version(size, sensors) for size in (10, 20) for sensors in ("range+color", "range"))
# The claims, from ../shared/paper/dxnn-paper.txt (line numbers of that text).
EXPERIMENTS: dict[str, Experiment] = {
    "food": Experiment(
        "food",
        "flatland-food",
        "Simple food gathering",
        "§8.2",
        ("prey",),
        _FOUR,
        {"mean_fitness": "Fig. 11", "mean_neurons": "Fig. 12", "diversity": "Fig. 13"},
        {
            "runs": "10 per version (l. 512)",
            "adaptation": "~5,000: 'begin to demonstrate adaptation' (l. 534)",
            "mean_fitness": "not in the text (Fig. 11)",
            "max_fitness": "~120 in a number of runs of all 4 versions (l. 544)",
            "best_life": "~120 (l. 544)",
            "mean_neurons": "6-10 towards the end (l. 534)",
            "diversity": "P-10: 14-18; P-20: 30-38 (l. 542)",
            "color": "range-only runs 'did rapidly evolve connections to the color sensors' "
            "(l. 540)",
            "first_color": "'rapidly' (l. 540)",
        },
        25_000,
    ),
    "poison": Experiment(
        "poison",
        "flatland-poison",
        "Dangerous food gathering",
        "§8.3",
        ("prey",),
        _FOUR,
        {"mean_fitness": "Fig. 14", "mean_neurons": "Fig. 15", "diversity": "Fig. 16"},
        {
            "runs": "10 per version (l. 499, 548)",
            "adaptation": "just after 10,000 (food vs poison); stable after 40,000 (l. 572)",
            "mean_fitness": "~60 in the ~25% conservative runs (l. 574)",
            "max_fitness": "~120 in the rest; ~110 in some runs of all 4 versions (l. 574)",
            "best_life": "~110-120 (l. 574)",
            "mean_neurons": "10-20; range-only more compact (l. 572)",
            "diversity": "'did not waver' (l. 576; no figures in the text)",
            "color": "range-only runs acquired the color sensor (l. 576)",
        },
        50_000,
    ),
    "predprey": Experiment(
        "predprey",
        "flatland-predprey",
        "Predators vs prey",
        "§8.4",
        ("prey", "predator"),
        tuple(Version(10, sensors) for sensors in ("range+color", "range")),
        {},
        {
            "runs": "10 per version (l. 499)",
            "adaptation": "both species 'eventually learned' (l. 586); ambush after ~70,000 "
            "(l. 590)",
            "mean_fitness": "'no useful graphs of Avg. Fitness' (l. 586)",
            "color": "similar strategies from range-only seeds (l. 592)",
        },
        100_000,
    ),
}


def experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise UserError(
            f"unknown experiment {name!r}: choose one of {', '.join(EXPERIMENTS)} (--experiment)"
        )
    return EXPERIMENTS[name]


def choose_versions(chosen: Experiment, text: str | None) -> list[Version]:
    """The versions named in a comma-separated list (in the experiment's order), or all."""
    if not text:
        return list(chosen.versions)
    by_key = {v.key: v for v in chosen.versions}
    wanted = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [part for part in wanted if part not in by_key]
    if unknown or not wanted:
        raise UserError(
            f"unknown version {', '.join(map(repr, unknown)) or repr(text)} of the {chosen.name} "
            f"experiment: choose from {', '.join(by_key)} (--versions, comma-separated)"
        )
    return [v for v in chosen.versions if v.key in wanted]


# --- what the database holds about one run ----------------------------------------------------

ADAPTATION_GAIN = 1.0  # fitness: one more plant (prey) or prey (predators) per life
ADAPTATION_HOLD = 3  # statistics points in a row (1,500 evaluations)


def adaptation(curve: Sequence[tuple[int, float]]) -> int | None:
    """The evaluations of the first point of `curve` ((evaluations, mean fitness), ascending)
    from which the mean stays >= the first point's + ADAPTATION_GAIN for ADAPTATION_HOLD points;
    None when no point does (module docstring)."""
    if not curve:
        return None
    bar = curve[0][1] + ADAPTATION_GAIN
    for i in range(len(curve) - ADAPTATION_HOLD + 1):
        if all(mean >= bar for _, mean in curve[i : i + ADAPTATION_HOLD]):
            return curve[i][0]
    return None


@dataclass
class SpeciesRun:
    """One species of one run: its statistics rows and what its final state says."""

    stats: list[WorldStat]
    best_life: float | None  # the best fitness of any single life
    color_agents: int = 0  # agents of the final Total Population Set reading the color sensor
    tps_agents: int = 0  # agents in the final Total Population Set
    first_color: int | None = None  # evaluations when add_sensor_tag first linked color

    @property
    def adaptation(self) -> int | None:
        """Evaluations to adaptation (module docstring)."""
        return adaptation([(s.evaluations, s.mean_fitness) for s in self.stats])

    @property
    def final(self) -> WorldStat | None:
        return self.stats[-1] if self.stats else None


@dataclass
class Run:
    name: str
    seed: int
    stage: str
    evaluations: int
    budget: int
    population_size: int
    species: dict[str, SpeciesRun] = field(default_factory=dict)

    @property
    def finished(self) -> bool:
        return self.stage == "done"

    @property
    def wall_seconds(self) -> float:
        """Seconds its statistics periods took (the species share a period: the first one's)."""
        first = next(iter(self.species.values()), None)
        return sum(s.wall_time for s in first.stats) if first else 0.0


def load_runs(session: Session, names: Sequence[str]) -> dict[str, Run]:
    """The runs of these names that exist, by name (a run not yet created is absent)."""
    populations = session.scalars(select(Population).where(Population.name.in_(names))).all()
    runs: dict[str, Run] = {}
    for population in populations:
        run = Run(
            population.name,
            population.seed,
            population.stage,
            population.evaluations,
            int(population.config.get("max_evaluations", 0)),
            int(population.config.get("population_size", 0)),
        )
        stats = session.scalars(
            select(WorldStat)
            .where(WorldStat.population_id == population.id)
            .order_by(WorldStat.species, WorldStat.evaluations)
        ).all()
        best = dict(
            session.execute(
                select(Life.species, func.max(Life.fitness))
                .where(Life.population_id == population.id)
                .group_by(Life.species)
            ).all()
        )
        for species in sorted({s.species for s in stats} | set(best)):
            run.species[species] = SpeciesRun(
                [s for s in stats if s.species == species], best.get(species)
            )
        if run.finished:
            _count_color(session, population.id, run)
        _first_color(session, population.id, run)
        runs[run.name] = run
    return runs


def _count_color(session: Session, population_id: int, run: Run) -> None:
    """Fill in, per species, how many agents of the final Total Population Set read the color
    sensor: the living agents and the dead pool's members at the end."""
    in_pool = select(PoolEntry.agent_id).where(
        PoolEntry.population_id == population_id, PoolEntry.left_at.is_(None)
    )
    members = session.execute(
        select(Agent.species, Core.id)
        .join(Core, Core.agent_id == Agent.id)
        .where(
            Agent.population_id == population_id,
            or_(Agent.status == "alive", Agent.id.in_(in_pool)),
        )
    ).all()
    cores = [core for _, core in members]
    color = dict(  # core -> the number of its color sensor
        session.execute(
            select(Sensor.core_id, Sensor.number).where(
                Sensor.core_id.in_(cores), Sensor.name == COLOR_SENSOR
            )
        ).all()
    )
    reads: set[int] = set()
    for core, from_sensor, sensor_list in session.execute(
        select(Synapse.core_id, Synapse.from_sensor, Synapse.sensor_list).where(
            Synapse.core_id.in_(list(color)),
            or_(Synapse.from_sensor.is_not(None), Synapse.sensor_list.is_not(None)),
        )
    ):
        if from_sensor == color[core] or color[core] in (sensor_list or ()):
            reads.add(core)
    for species, core in members:
        if species in run.species:
            run.species[species].tps_agents += 1
            run.species[species].color_agents += core in reads


def _first_color(session: Session, population_id: int, run: Run) -> None:
    """Per species, the run's evaluation count at the birth of its first agent that
    add_sensor_tag linked to the color sensor (clones keep their parent's sensor numbers, so one
    core's numbering is every core's)."""
    number = session.scalar(
        select(Sensor.number)
        .join(Core, Core.id == Sensor.core_id)
        .join(Agent, Agent.id == Core.agent_id)
        .where(Agent.population_id == population_id, Sensor.name == COLOR_SENSOR)
        .limit(1)
    )
    rows = session.execute(
        select(Agent.species, Agent.born_generation, Mutation.info)
        .join(Mutation, Mutation.agent_id == Agent.id)
        .where(Agent.population_id == population_id, Mutation.operator == "add_sensor_tag")
    ).all()
    for species, born, info in rows:
        part = run.species.get(species)
        if part is not None and number is not None and (info or {}).get("sensor") == number:
            part.first_color = born if part.first_color is None else min(part.first_color, born)


# --- over the runs of one version -------------------------------------------------------------


@dataclass(frozen=True)
class Point:
    evaluations: int
    runs: int
    mean: float
    low: float
    high: float
    sd: float


def curve(runs: Sequence[Run], species: str, metric: str) -> list[Point]:
    """The metric's mean over the runs at each statistics point, with min, max and sd."""
    by_x: dict[int, list[float]] = {}
    for run in runs:
        if species in run.species:
            for row in run.species[species].stats:
                by_x.setdefault(row.evaluations, []).append(float(getattr(row, metric)))
    return [
        Point(
            x,
            len(values),
            statistics.fmean(values),
            min(values),
            max(values),
            statistics.pstdev(values),
        )
        for x, values in sorted(by_x.items())
    ]


def _spread(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {"mean": statistics.fmean(values), "min": min(values), "max": max(values)}


@dataclass
class Summary:
    """One species of one version, over its finished runs."""

    version: Version
    species: str
    runs: int  # finished
    wanted: int  # asked for
    budget: int | None
    adaptation: dict[str, float] | None  # over the runs that adapted
    never_adapted: int
    mean_fitness: dict[str, float] | None  # at the budget
    max_fitness: dict[str, float] | None  # at the budget
    best_life: float | None
    mean_neurons: dict[str, float] | None  # at the budget
    diversity: tuple[float, float] | None  # range of the mean curve, full sets only
    diversity_from: int | None  # the evaluations where that range starts
    color_runs: int  # runs whose final Total Population Set reads the color sensor
    color_share: float | None  # mean share of that set's agents reading it
    first_color: dict[str, float] | None  # over the runs where add_sensor_tag linked color
    color_linked: int  # those runs
    wall_seconds: float | None  # mean per run

    def as_dict(self) -> dict[str, Any]:
        return {
            "version": self.version.key,
            "species": self.species,
            "runs": self.runs,
            "wanted": self.wanted,
            "budget": self.budget,
            "adaptation": self.adaptation,
            "never_adapted": self.never_adapted,
            "mean_fitness": self.mean_fitness,
            "max_fitness": self.max_fitness,
            "best_life": self.best_life,
            "mean_neurons": self.mean_neurons,
            "diversity": list(self.diversity) if self.diversity else None,
            "diversity_from": self.diversity_from,
            "color_runs": self.color_runs,
            "color_share": self.color_share,
            "first_color": self.first_color,
            "color_linked": self.color_linked,
            "wall_seconds": self.wall_seconds,
        }


def summarise(version: Version, species: str, runs: Sequence[Run], wanted: int) -> Summary:
    done = [r for r in runs if r.finished and species in r.species and r.species[species].stats]
    parts = [r.species[species] for r in done]
    finals = [p.final for p in parts if p.final is not None]
    adapted = [p.adaptation for p in parts]
    size = version.population_size
    full_from = None
    for point_x in sorted({s.evaluations for p in parts for s in p.stats}):
        rows = [next((s for s in p.stats if s.evaluations == point_x), None) for p in parts]
        if all(r is not None and r.living == size and r.pool_size == size for r in rows):
            full_from = point_x
            break
    diversity = None
    if full_from is not None:
        values = [p.mean for p in curve(done, species, "diversity") if p.evaluations >= full_from]
        diversity = (min(values), max(values))
    lives = [p.best_life for p in parts if p.best_life is not None]
    return Summary(
        version=version,
        species=species,
        runs=len(done),
        wanted=wanted,
        budget=done[0].budget if done else None,
        adaptation=_spread([a for a in adapted if a is not None]),
        never_adapted=sum(a is None for a in adapted),
        mean_fitness=_spread([f.mean_fitness for f in finals]),
        max_fitness=_spread([f.max_fitness for f in finals]),
        best_life=max(lives) if lives else None,
        mean_neurons=_spread([f.mean_neurons for f in finals]),
        diversity=diversity,
        diversity_from=full_from,
        color_runs=sum(p.color_agents > 0 for p in parts),
        color_share=statistics.fmean(p.color_agents / p.tps_agents for p in parts)
        if parts and all(p.tps_agents for p in parts)
        else None,
        first_color=_spread([p.first_color for p in parts if p.first_color is not None]),
        color_linked=sum(p.first_color is not None for p in parts),
        wall_seconds=statistics.fmean(r.wall_seconds for r in done) if done else None,
    )


# --- the table beside the paper --------------------------------------------------------------

ROWS = (  # (key, what the row says)
    ("runs", "finished runs"),
    ("adaptation", "evaluations to adaptation, mean (min-max)"),
    ("mean_fitness", "mean fitness at the budget, mean (min-max)"),
    ("max_fitness", "best fitness at the budget, max (mean)"),
    ("best_life", "best single life, any time"),
    ("mean_neurons", "mean neurons at the budget, mean (min-max)"),
    ("diversity", "diversity range (mean curve, full set)"),
    ("color", "runs whose final set reads color (share of agents)"),
    ("first_color", "first color link by add_sensor_tag, evaluations"),
    ("wall", "wall time per run"),
)


def _number(value: float) -> str:
    return f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.1f}"


def _cell(summary: Summary, key: str) -> str:
    s = summary
    if key == "runs":
        return f"{s.runs}/{s.wanted}"
    if not s.runs:
        return "-"
    if key == "adaptation":
        never = f"; never: {s.never_adapted}" if s.never_adapted else ""
        if s.adaptation is None:
            return f"never ({s.never_adapted})"
        a = s.adaptation
        return f"{count_cell(a['mean'])} ({count_cell(a['min'])}-{count_cell(a['max'])}){never}"
    if key in ("mean_fitness", "mean_neurons"):
        v = getattr(s, key)
        return f"{_number(v['mean'])} ({_number(v['min'])}-{_number(v['max'])})"
    if key == "max_fitness":
        return f"{_number(s.max_fitness['max'])} ({_number(s.max_fitness['mean'])})"
    if key == "best_life":
        return "-" if s.best_life is None else _number(s.best_life)
    if key == "diversity":
        if s.diversity is None:
            return "- (never full)"
        return f"{s.diversity[0]:.1f}-{s.diversity[1]:.1f} from {count_cell(s.diversity_from)}"
    if key == "color":
        share = "" if s.color_share is None else f" ({s.color_share:.0%})"
        return f"{s.color_runs}/{s.runs}{share}"
    if key == "first_color":
        if s.version.sensors == "range+color":
            return "seeded"
        if s.first_color is None:
            return "never"
        f, never = s.first_color, s.runs - s.color_linked
        return f"{count_cell(f['mean'])} ({count_cell(f['min'])}-{count_cell(f['max'])})" + (
            f"; never: {never}" if never else ""
        )
    if key == "wall":
        return "-" if s.wall_seconds is None else f"{s.wall_seconds / 60:.1f} min"
    raise ValueError(key)


def table(chosen: Experiment, summaries: Sequence[Summary]) -> tuple[list[str], list[list[str]]]:
    """Header and rows: one row per measure (per species when there are two), one column per
    version, the paper's claim last."""
    versions = list(dict.fromkeys(s.version for s in summaries))
    header = ["", *[v.key for v in versions], "paper"]
    rows = []
    for species in chosen.species:
        for key, text in ROWS:
            label = f"{species}: {text}" if len(chosen.species) > 1 else text
            cells = [
                _cell(next(s for s in summaries if s.version == v and s.species == species), key)
                for v in versions
            ]
            rows.append([label, *cells, chosen.paper.get(key, "-")])
    return header, rows


# --- the plots (Figs 11-16) --------------------------------------------------------------------

PLOTS = (  # (metric, file stem, y label, the paper's caption wording)
    ("mean_fitness", "fitness", "mean fitness of the Total Population Set", "Avg. Fitness"),
    ("mean_neurons", "neurons", "mean neurons per organism", "Avg. # of Neurons/Organism"),
    ("diversity", "diversity", "diversity (distinct fingerprints)", "Avg. Diversity"),
    ("max_fitness", "best-fitness", "best fitness in the Total Population Set", "Best Fitness"),
)


def render(
    chosen: Experiment, runs_by_version: Mapping[Version, Sequence[Run]], directory: Path
) -> list[Path]:
    """One PNG per metric (and species, for two), one line per version: the mean over its
    finished runs, the band from the lowest to the highest run."""
    from .plots import batch_curves_plot

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for species in chosen.species:
        for metric, stem, ylabel, caption in PLOTS:
            curves = {}
            for version, runs in runs_by_version.items():
                done = [r for r in runs if r.finished]
                points = curve(done, species, metric)
                if points:
                    count = f"{len(done)} run" + ("s" if len(done) != 1 else "")
                    curves[f"{version.label} ({count})"] = (
                        [p.evaluations for p in points],
                        [p.mean for p in points],
                        [p.low for p in points],
                        [p.high for p in points],
                    )
            figure = chosen.figures.get(metric)
            title = f"{chosen.title}{f', {species}' if len(chosen.species) > 1 else ''}: "
            title += f"{caption} vs. Evaluations" + (
                f" (paper {figure})" if figure else " (no figure in the paper)"
            )
            name = f"{species}-{stem}.png" if len(chosen.species) > 1 else f"{stem}.png"
            path = directory / name
            # The Total Population Set holds 2 x PopulationSize: the most diversity can be.
            sizes = sorted({v.population_size for v in runs_by_version})
            references = (
                {f"P-{size}: set of {2 * size}": 2 * size for size in sizes}
                if metric == "diversity" and curves
                else None
            )
            batch_curves_plot(
                curves,
                path,
                f"{ylabel}\n(mean over runs, band {BAND})",
                title,
                references=references,
            )
            written.append(path)
    return written


def curves_json(runs: Sequence[Run], species: str) -> dict[str, list[dict[str, float]]]:
    return {
        metric: [p.__dict__ for p in curve([r for r in runs if r.finished], species, metric)]
        for metric in METRICS
    }


_FINAL = ("mean_fitness", "max_fitness", "mean_neurons", "diversity", "living", "pool_size")


def bench_document(
    chosen: Experiment,
    batches: dict,
    found: dict,
    by_version: dict,
    summaries: Sequence[Summary],
    budget: int,
    seconds: float,
    plots: Sequence,
) -> dict[str, Any]:
    """`dxnn bench flatland --format json`: the experiment, every version's runs, summaries and
    curves. `batches`: version -> its batch (evolution/experiments.Batch); `found`: version ->
    run name -> Run; `by_version`: version -> its finished runs."""
    return {
        "experiment": chosen.name,
        "scape": chosen.scape,
        "budget": budget,
        "paper_budget": chosen.budget,
        "band": BAND,
        "wall_seconds": seconds,
        "plots": [str(p) for p in plots],
        "paper": dict(chosen.paper),
        "versions": [
            {
                "key": version.key,
                "label": version.label,
                "population_size": version.population_size,
                "sensors": version.sensors,
                "batch": batch.key,
                "runs": [_run_json(found[version], name) for name in batch.names],
                "summary": {s.species: s.as_dict() for s in summaries if s.version == version},
                "curves": {
                    species: curves_json(by_version[version], species) for species in chosen.species
                },
            }
            for version, batch in batches.items()
        ],
    }


def _run_json(runs: dict, name: str) -> dict:
    run = runs.get(name)
    if run is None:
        return {"name": name, "stage": "absent"}
    return {
        "name": name,
        "seed": run.seed,
        "stage": run.stage,
        "evaluations": run.evaluations,
        "wall_seconds": run.wall_seconds,
        "species": {
            species: {
                "adaptation": part.adaptation,
                "final": None
                if part.final is None
                else {k: getattr(part.final, k) for k in ("evaluations", *_FINAL)},
                "best_life": part.best_life,
                "color_agents": part.color_agents,
                "tps_agents": part.tps_agents,
                "first_color": part.first_color,
            }
            for species, part in run.species.items()
        },
    }
