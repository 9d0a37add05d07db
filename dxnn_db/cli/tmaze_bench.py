"""`dxnn bench tmaze`: Sher's discrete T-maze benchmark (docs/tmaze.md) — his two substrate settings
at his 5,000-evaluation budget, beside his published figures, with DXNN's neural core on the same
task as a row (and a feedforward substrate without plasticity, which cannot remember, as a control).

Every run is an ordinary population (`bench-tmaze-KEY-SEED`): the same command again reuses the
finished runs and resumes the others. Runs never stop at the optimum (scape option goal = "none",
Sher's fitness_goal = inf), so each spends the whole budget and its population-average fitness
at the budget is measured. bench.py registers this command.
"""

from __future__ import annotations

import math
import statistics
import time
from pathlib import Path
from typing import Any

import click

from .common import (
    batch_executor_option,
    batch_workers_option,
    comma_choices,
    db_option,
    echo_json,
    format_option,
    opened,
    run_batches,
    set_option,
)

SCAPE = "tmaze"
OPTIMUM = 149.2
# Sher's Ch_16/Ch_17 benchmarker.erl (?INIT_CONSTRAINTS, #pmp, records.hrl's constraint defaults)
# mapped onto our keys; docs/tmaze.md says what each comes from.
SHER_COMMON = {
    "activations": ["tanh", "cos", "gaussian", "absolute"],  # neural_afs
    "perturbation": "dxnn2",  # dynamic_random tuning selection, perturbation uniform in ±Spread
    "weight_limit": math.pi,  # Spread = perturbation_range (1) · π · annealing^age
    "weight_clamp": 2 * math.pi,  # neuron.erl and genome_mutator.erl ?SAT_LIMIT
    "init_weight_range": 0.5,  # new weights and biases random:uniform() - 0.5
    "splice_weights": "fresh",  # outsplice links the new neuron with new random weights
    "mutation_operators": "book",  # records.hrl's thirteen operators, one weight each
    "annealing": 1.0,  # annealing_parameters = [1]
    "base_max_mistakes": 10,  # tuning_duration_f = {const, 10}
    "survival_fraction": 0.5,  # survival_percentage
    "max_generations": 1_000_000,  # generation_limit = inf
    "scape": {"goal": "none"},  # fitness_goal = inf
}
SETTINGS = {
    # Ch_16: substrate, plasticity none, jordan_recurrent, one species of 10
    "jordan": {
        "core": ["substrate"],
        "substrate_plasticity": "none",
        "substrate_link_form": "jordan_recurrent",
        "population_size": 10,
    },
    # Ch_17: substrate, plasticity iterative, l2l_feedforward (the default link form), 20 agents
    "iterative": {
        "core": ["substrate"],
        "substrate_plasticity": "iterative",
        "substrate_link_form": "l2l_feedforward",
        "population_size": 20,
    },
    # not Sher's: the neural core on the same task (Ch_16's population)
    "neural": {"core": ["neural"], "population_size": 10},
    # a control: a substrate that can neither remember nor learn (Ch_16's population)
    "feedforward": {
        "core": ["substrate"],
        "substrate_plasticity": "none",
        "substrate_link_form": "l2l_feedforward",
        "population_size": 10,
    },
}
LABELS = {
    "jordan": "substrate, plasticity none, jordan_recurrent (Sher Ch_16)",
    "iterative": "substrate, plasticity iterative, l2l_feedforward (Sher Ch_17)",
    "neural": "neural core",
    "feedforward": "substrate, plasticity none, l2l_feedforward (control)",
}
# Sher's published figures (BOOK Ch_16/Ch_17 benchmarks/graph_discrete_tmaze_report_Graphs, the
# book's text): evaluations at which the best of 20 runs reached 149.2; population-average
# fitness at 5,000 evaluations, mean ± sd over the 20 runs.
SHER = {
    "jordan": {"best_reaches": 3_500, "average": 117.3, "average_sd": 15.1},
    "iterative": {"best_reaches": 1_500, "average": 126.9, "average_sd": 10.5},
}
# Seeds: the held-out seeds report; the selection seeds are for choosing any setting of ours
# (none is tuned on the held-out ones). Run i of a set uses first + i.
SHER_CHAPTER = {"jordan": "Ch_16", "iterative": "Ch_17"}
# Sher's curves, the same files: at 500, 1,000, …, 5,000 evaluations, the population-average
# fitness (mean, sd over runs) and the best fitness over runs.
SHER_CURVES = {
    "jordan": {
        "mean": (112.53, 107.52, 111.44, 115.96, 112.41, 110.23, 116.00, 114.40, 116.37, 117.34),
        "sd": (8.39, 11.18, 14.36, 13.18, 13.80, 14.07, 13.25, 14.95, 12.57, 15.14),
        "best": (135.6, 142.0, 144.2, 144.2, 144.2, 148.4, 149.2, 149.2, 149.2, 149.2),
    },
    "iterative": {
        "mean": (106.76, 108.59, 114.95, 117.84, 121.16, 118.66, 121.02, 122.93, 122.86, 126.89),
        "sd": (9.16, 9.33, 9.82, 9.10, 9.78, 9.79, 11.12, 11.65, 10.83, 10.50),
        "best": (148.4, 148.4, 149.2, 149.2, 149.2, 149.2, 149.2, 149.2, 149.2, 149.2),
    },
}
SEED_SETS = {"held-out": 1, "selection": 100_001}
SHER_RUNS = 20  # his benchmarker's tot_runs: his best-run figures are the best of 20
SHER_STEP = 500  # his benchmarker gathers the population's statistics every 500 evaluations
CURVE_STEP = 100  # our curves' grid


def setting_config(setting: str, sets, max_evaluations: int):
    """A setting's configuration: Sher's common values, then the setting's, then --set, and the
    budget over all."""
    from ..config import resolve

    return resolve(
        SCAPE,
        sets=sets,
        overrides={"max_evaluations": max_evaluations},
        first=[
            ("bench tmaze: Sher's configuration", SHER_COMMON),
            (f"bench tmaze setting {setting}", SETTINGS[setting]),
        ],
    )


@click.command("tmaze")
@click.option("--runs", type=click.IntRange(1, 100_000), default=20, show_default=True)
@click.option(
    "--max-evaluations",
    type=click.IntRange(1),
    default=5_000,
    show_default=True,
    help="The budget of every run (Sher's: 5,000).",
)
@click.option(
    "--settings",
    "chosen",
    default=",".join(SETTINGS),
    show_default=True,
    help="A subset of " + ", ".join(SETTINGS) + ".",
)
@click.option(
    "--seeds",
    "seed_set",
    type=click.Choice(list(SEED_SETS)),
    default="held-out",
    show_default=True,
    help="held-out: the seeds results are reported on (1, 2, …); selection: seeds for choosing "
    "settings (100001, …).",
)
@click.option(
    "--plots",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("tmaze-bench"),
    show_default=True,
    help="Directory of the two PNGs (best run and population average vs evaluations).",
)
@batch_workers_option
@batch_executor_option
@set_option
@format_option
@db_option
def tmaze(
    runs, max_evaluations, chosen, seed_set, plots, workers, executor, sets, output, db_url
) -> None:
    """Sher's discrete T-maze: RUNS runs per setting, beside his Ch_16/Ch_17 figures."""
    from ..analysis.plots import require_plotting
    from ..evolution import experiments

    names = comma_choices(chosen, SETTINGS, "setting", "--settings")
    require_plotting("dxnn bench tmaze")  # before any run: the curves are half the point
    first = SEED_SETS[seed_set]
    seeds = tuple(range(first, first + runs))
    quiet = output == "json"
    batches = {
        s: experiments.Batch(SCAPE, setting_config(s, sets, max_evaluations), seeds) for s in names
    }
    store = opened(db_url)
    started = time.perf_counter()
    run_batches(store, list(batches.values()), workers, quiet=quiet, executor=executor)
    seconds = time.perf_counter() - started
    with store.read() as session:
        histories = {
            s: run_histories(session, batch.names, batch.config) for s, batch in batches.items()
        }
    summaries = {
        s: summarise(histories[s], max_evaluations, SHER.get(s, {}).get("best_reaches"))
        for s in names
    }
    plots.mkdir(parents=True, exist_ok=True)
    best_png, average_png = plots / "tmaze-best.png", plots / "tmaze-average.png"
    curves = {s: curve_of(histories[s], max_evaluations) for s in names}
    draw_best(curves, best_png, max_evaluations)
    draw_average(curves, average_png, max_evaluations)
    if output == "json":
        echo_json(
            {
                "task": SCAPE,
                "max_evaluations": max_evaluations,
                "seed_set": seed_set,
                "seeds": list(seeds),
                "wall_seconds": seconds,
                "plots": [str(best_png), str(average_png)],
                "settings": {
                    s: {
                        "label": LABELS[s],
                        "sher": SHER.get(s),
                        "summary": summaries[s],
                        "runs": histories[s],
                    }
                    for s in names
                },
            }
        )
        return
    click.echo(
        f"tmaze: {runs} runs per setting on the {seed_set} seeds ({seeds[0]}…{seeds[-1]}), "
        f"{max_evaluations:,} evaluations each, {workers} worker{'s' if workers != 1 else ''}, "
        f"{seconds:.0f} s wall time. Population average = the mean fitness of a run's population "
        f"at {max_evaluations:,} evaluations, then mean ± sd over runs (Sher's benchmarker). "
        "by Sher's: runs reaching 149.2 no later than Sher's best run; P(best of 20): the chance, "
        "at that rate, that the best of 20 runs (Sher's number) does. "
        "adapting: runs whose champion scores 149.2 at every one of the 30 possible swap trials; "
        f"sweep: the champions' mean fitness over them. Plots: {best_png}, {average_png}"
    )
    click.echo(table(names, summaries))


def table(names, summaries) -> str:
    from ..analysis.tables import format_table

    header = [
        "setting",
        "runs",
        "reach 149.2",
        "by Sher's",
        "P(best of 20)",
        "best run ev",
        "(500 grid)",
        "Sher",
        "pop. avg ± sd",
        "min-max",
        "as Sher samples",
        "Sher avg",
        "adapting",
        "sweep",
    ]
    rows = []
    for s in names:
        m, sher = summaries[s], SHER.get(s)
        rows.append(
            [
                LABELS[s],
                str(m["runs"]),
                f"{m['reached']}/{m['runs']}",
                f"{m['reached_by_sher']}/{m['runs']}" if sher else "-",
                f"{m['best_of_20_by_sher']:.0%}" if sher else "-",
                _count(m["best_run_evaluations"]),
                _count(m["best_run_grid"]),
                _count(sher["best_reaches"]) if sher else "-",
                f"{m['average']:.1f} ± {m['average_sd']:.1f}"
                if m["average_sd"] is not None
                else f"{m['average']:.1f}",
                f"{m['average_min']:.1f}-{m['average_max']:.1f}",
                f"{m['sampled']:.1f} ± {m['sampled_sd']:.1f}"
                if m.get("sampled_sd") is not None
                else f"{m.get('sampled', math.nan):.1f}",
                f"{sher['average']} ± {sher['average_sd']}" if sher else "-",
                f"{m['adapting_champions']}/{m['runs']}",
                f"{m['champion_sweep_mean']:.1f}",
            ]
        )
    return format_table(header, rows)


def run_histories(session, names, config) -> list[dict[str, Any]]:
    """Per run: its seed, per generation (cumulative evaluations, best and mean fitness), and its
    champion at every possible swap trial (sims/tmaze.py `sweep`)."""
    from ..analysis.fitness_curves import generation_histories, sampled_average
    from ..models.convert import load_genotype
    from ..runtime.phenotype import compile_genotype
    from ..sims.tmaze import OPTIMUM as SCAPE_OPTIMUM
    from ..sims.tmaze import sweep

    histories = generation_histories(session, names)
    for history in histories:
        history["sampled"] = sampled_average(session, history["name"], config.max_evaluations)
        scores = []
        if history["champion_id"] is not None:
            genotype = load_genotype(session, history["champion_id"], history["name"])
            net = compile_genotype(genotype, config.weight_clamp).agent_net
            scores = sweep(net, config.scape["ports"])
        history["champion_sweep"] = scores
        history["champion_adapts"] = bool(scores) and min(scores) >= SCAPE_OPTIMUM
    return histories


def reached_at(history: dict[str, Any]) -> int | None:
    """The cumulative evaluations at the end of the first generation whose best is 149.2."""
    for g in history["generations"]:
        if g["best"] >= OPTIMUM:  # fitness is exact in tenths (sims/tmaze.py)
            return g["evaluations"]
    return None


def at(history: dict[str, Any], evaluations: int, key: str, budget: int | None = None) -> float:
    """`key` of the last generation that ended by `evaluations` (NaN before the first); at the
    `budget`, of the run's last generation (the lockstep count may end it a few evaluations past
    the budget: it is still the population at the budget)."""
    value = math.nan
    if budget is not None and evaluations >= budget and history["generations"]:
        return history["generations"][-1][key]
    for g in history["generations"]:
        if g["evaluations"] > evaluations:
            break
        value = g[key]
    return value


def best_of(runs: int, reaching: int, total: int) -> float:
    """The chance that the best of `runs` runs reaches the optimum, if each does independently
    with the rate `reaching` / `total` measured: 1 - (1 - p)^runs."""
    return 1 - (1 - reaching / total) ** runs if total else math.nan


def summarise(
    histories: list[dict[str, Any]], budget: int, by: int | None = None
) -> dict[str, Any]:
    """The batch's figures; `by` (Sher's evaluations to 149.2): how many runs reach it by then,
    and the chance that the best of Sher's 20 does, at that rate."""
    reached = [r for r in (reached_at(h) for h in histories) if r is not None]
    reached_by = sum(r <= by for r in reached) if by is not None else None
    finals = [at(h, budget, "mean", budget) for h in histories]
    finals = [f for f in finals if not math.isnan(f)]
    sampled = [h["sampled"] for h in histories if h.get("sampled") is not None]
    best = min(reached) if reached else None
    return {
        "runs": len(histories),
        "reached": len(reached),
        "best_run_evaluations": best,
        # the first point of Sher's 500-evaluation grid at which the best run had reached it
        "best_run_grid": -(-best // SHER_STEP) * SHER_STEP if best is not None else None,
        "median_evaluations_of_reaching_runs": statistics.median(reached) if reached else None,
        "reached_by_sher": reached_by,
        "best_of_20_by_sher": best_of(SHER_RUNS, reached_by, len(histories))
        if reached_by is not None
        else None,
        "average": statistics.fmean(finals) if finals else math.nan,
        "average_sd": statistics.stdev(finals) if len(finals) > 1 else None,
        "average_min": min(finals) if finals else math.nan,
        "average_max": max(finals) if finals else math.nan,
        # Sher's sampling: mid-generation, agents not yet re-tuned holding their old fitness
        "sampled": statistics.fmean(sampled) if sampled else math.nan,
        "sampled_sd": statistics.stdev(sampled) if len(sampled) > 1 else None,
        "final_best": [at(h, budget, "best", budget) for h in histories],
        # champions that score 149.2 whatever the swap trial: they adapt, not count
        "adapting_champions": sum(h.get("champion_adapts", False) for h in histories),
        "champion_sweep_mean": statistics.fmean(
            [statistics.fmean(h["champion_sweep"]) for h in histories if h.get("champion_sweep")]
            or [math.nan]
        ),
    }


def curve_of(histories: list[dict[str, Any]], budget: int) -> dict[str, list[float]]:
    """On a grid of CURVE_STEP evaluations: the best fitness over runs (Sher's "Avg. Max
    Fitness", a max over runs), the median run's best, and the population average's mean ± sd
    over runs."""
    xs = list(range(CURVE_STEP, budget + 1, CURVE_STEP)) or [budget]
    curve: dict[str, list[float]] = {k: [] for k in ("x", "best", "median_best", "mean", "sd")}
    for x in xs:
        best = [v for v in (at(h, x, "best", budget) for h in histories) if not math.isnan(v)]
        mean = [v for v in (at(h, x, "mean", budget) for h in histories) if not math.isnan(v)]
        if not best:
            continue
        curve["x"].append(x)
        curve["best"].append(max(best))
        curve["median_best"].append(statistics.median(best))
        curve["mean"].append(statistics.fmean(mean))
        curve["sd"].append(statistics.stdev(mean) if len(mean) > 1 else 0.0)
    return curve


def _axes(title: str, budget: int):
    from matplotlib.ticker import FuncFormatter

    from ..analysis.plots import new_figure

    figure = new_figure(8, 4.8)
    axis = figure.add_subplot()
    axis.set_xlabel("evaluations")
    axis.set_ylabel("fitness")
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:,.0f}"))
    axis.set_xlim(0, budget * 1.02)
    axis.axhline(OPTIMUM, color="0.5", linewidth=1, linestyle="--", label="optimum 149.2")
    return figure, axis


def _save(figure, path: Path) -> None:
    from ..analysis.plots import DPI

    figure.tight_layout()
    figure.savefig(path, dpi=DPI)


def draw_best(curves, path: Path, budget: int) -> None:
    figure, axis = _axes("T-maze: best run (max over runs), median run dotted", budget)
    for index, (s, c) in enumerate(curves.items()):
        colour = f"C{index % 10}"
        axis.plot(c["x"], c["best"], color=colour, linewidth=1.8, label=LABELS[s])
        axis.plot(c["x"], c["median_best"], color=colour, linewidth=1, linestyle=":")
        if s in SHER_CURVES:
            axis.plot(
                _sher_x(),
                SHER_CURVES[s]["best"],
                color=colour,
                linewidth=1,
                linestyle="--",
                marker="s",
                markersize=3,
                label=f"Sher {SHER_CHAPTER[s]}, best of his 20 runs",
            )
        if s in SHER:
            axis.plot(
                [SHER[s]["best_reaches"]],
                [OPTIMUM],
                marker="*",
                markersize=13,
                color=colour,
                markeredgecolor="black",
                linestyle="none",
                label=f"Sher: best run at 149.2 by {SHER[s]['best_reaches']:,}",
            )
    axis.legend(loc="lower right", fontsize=8)
    _save(figure, path)


def draw_average(curves, path: Path, budget: int) -> None:
    figure, axis = _axes("T-maze: population-average fitness, mean ± sd over runs", budget)
    for index, (s, c) in enumerate(curves.items()):
        colour = f"C{index % 10}"
        low = [m - d for m, d in zip(c["mean"], c["sd"], strict=True)]
        high = [m + d for m, d in zip(c["mean"], c["sd"], strict=True)]
        axis.fill_between(c["x"], low, high, color=colour, alpha=0.12, linewidth=0)
        axis.plot(c["x"], c["mean"], color=colour, linewidth=1.8, label=LABELS[s])
        if s in SHER_CURVES:
            axis.errorbar(
                _sher_x(),
                SHER_CURVES[s]["mean"],
                yerr=SHER_CURVES[s]["sd"],
                color=colour,
                linewidth=1,
                linestyle="--",
                marker="s",
                markersize=3,
                capsize=2,
                alpha=0.8,
                label=f"Sher {SHER_CHAPTER[s]}, mean ± sd over his 20 runs",
            )
    axis.legend(loc="lower right", fontsize=8)
    _save(figure, path)


def _sher_x() -> list[int]:
    return [SHER_STEP * (k + 1) for k in range(10)]


def _count(value) -> str:
    return "-" if value is None else f"{value:,.0f}"
