"""`dxnn bench tmaze`: a tiny-budget run reports what is stored and draws its two plots; the
summary's definitions (Sher's benchmarker) on hand-made histories; settings map to config keys."""

from __future__ import annotations

import json
import math

from sqlalchemy import select

from dxnn_db.cli import tmaze_bench
from dxnn_db.models import Population
from dxnn_db.store import open_store


def test_bench_tmaze_reports_the_stored_runs_and_draws_the_curves(
    dxnn_inprocess, sqlite_url, tmp_path
):
    plots = tmp_path / "plots"
    args = ["bench", "tmaze", "--runs", "1", "--max-evaluations", "40", "--workers", "1"]
    args += ["--settings", "neural", "--plots", str(plots), "--db", sqlite_url]
    result = dxnn_inprocess(*args, "--format", "json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["seed_set"] == "held-out" and report["seeds"] == [
        tmaze_bench.SEED_SETS["held-out"]
    ]
    (run,) = report["settings"]["neural"]["runs"]
    store = open_store(sqlite_url)
    try:
        with store.read() as session:
            (population,) = session.scalars(select(Population)).all()
            assert (population.name, population.evaluations) == (run["name"], run["evaluations"])
            # the goal never stops a bench run: it spends its budget
            assert population.outcome != "solved" and population.evaluations == 40
    finally:
        store.dispose()
    summary = report["settings"]["neural"]["summary"]
    final = run["generations"][-1]
    assert final["evaluations"] == 40 and summary["average"] == final["mean"]
    assert 10.0 <= final["mean"] <= final["best"] <= 149.2
    # the champion measured at every possible swap trial
    assert len(run["champion_sweep"]) == 30 and all(
        10.0 <= f <= 149.2 for f in run["champion_sweep"]
    )
    assert summary["adapting_champions"] == int(run["champion_adapts"])
    assert run["champion_adapts"] == (min(run["champion_sweep"]) == 149.2)
    for name in ("tmaze-best.png", "tmaze-average.png"):
        assert (plots / name).read_bytes()[:4] == b"\x89PNG"
    # the table again reuses the stored run
    again = dxnn_inprocess(*args)
    assert again.returncode == 0, again.stderr
    (row,) = [line for line in again.stdout.splitlines() if line.startswith("neural core")]
    assert row.split()[2] == "1"  # runs


def test_bench_tmaze_refuses_an_unknown_setting(dxnn_inprocess, sqlite_url):
    result = dxnn_inprocess("bench", "tmaze", "--settings", "hebbian", "--db", sqlite_url)
    assert result.returncode == 2
    assert "unknown setting hebbian: choose from jordan, iterative, neural" in result.stderr


def history(*generations):
    return {"generations": [{"evaluations": e, "best": b, "mean": m} for e, b, m in generations]}


def test_the_summary_is_sher_s_population_average_and_best_run():
    runs = [
        history((200, 120.0, 90.0), (450, 149.2, 100.0), (700, 149.2, 130.0)),
        history((300, 110.0, 80.0), (700, 140.0, 110.0)),
        history((250, 149.2, 95.0), (600, 149.2, 120.0), (700, 149.2, 140.0)),
    ]
    summary = tmaze_bench.summarise(runs, 700)
    assert summary["reached"] == 2 and summary["best_run_evaluations"] == 250
    assert summary["best_run_grid"] == 500  # the first of Sher's 500-evaluation points
    # the population mean of each run at the budget, then mean and sd over the runs
    assert summary["average"] == (130.0 + 110.0 + 140.0) / 3
    assert math.isclose(summary["average_sd"], 15.275252316519467)
    assert (summary["average_min"], summary["average_max"]) == (110.0, 140.0)
    # at 500 evaluations a run is where its last generation ended by then
    assert [tmaze_bench.at(r, 500, "mean") for r in runs] == [100.0, 80.0, 95.0]
    assert math.isnan(tmaze_bench.at(runs[1], 299, "mean"))
    # a last generation that ends past the budget is still the population at the budget
    late = history((300, 110.0, 80.0), (709, 140.0, 111.0))
    assert tmaze_bench.at(late, 700, "mean") == 80.0
    assert tmaze_bench.at(late, 700, "mean", 700) == 111.0
    assert tmaze_bench.summarise([late], 700)["average"] == 111.0
    curve = tmaze_bench.curve_of(runs, 700)
    assert curve["x"][0] == 200 and curve["best"][0] == 120.0  # only run 1 has a generation
    assert curve["best"][-1] == 149.2 and curve["median_best"][-1] == 149.2
    assert curve["mean"][-1] == summary["average"]


def test_runs_reaching_by_sher_s_figure_and_the_chance_for_the_best_of_20():
    runs = [
        history((250, 149.2, 95.0)),  # by 300
        history((300, 149.2, 95.0)),  # by 300: no later than it counts
        history((301, 149.2, 95.0)),  # too late
        history((300, 148.4, 95.0)),  # never
    ]
    summary = tmaze_bench.summarise(runs, 700, by=300)
    assert summary["reached"] == 3 and summary["reached_by_sher"] == 2
    # 2 of 4 runs by then: the best of 20 fails only if all 20 do, (1/2)^20
    assert summary["best_of_20_by_sher"] == 1 - 0.5**20
    assert tmaze_bench.best_of(20, 1, 20) == 1 - 0.95**20  # 64%
    assert tmaze_bench.best_of(20, 0, 60) == 0.0
    assert tmaze_bench.summarise(runs, 700)["reached_by_sher"] is None


def test_the_settings_are_sher_s_configuration_on_our_keys():
    jordan = tmaze_bench.setting_config("jordan", (), 5_000)
    assert jordan.core == ("substrate",) and jordan.substrate_link_form == "jordan_recurrent"
    assert jordan.substrate_plasticity == "none" and jordan.population_size == 10
    iterative = tmaze_bench.setting_config("iterative", ("population_size=30",), 1_000)
    assert iterative.substrate_plasticity == "iterative" and iterative.population_size == 30
    assert iterative.max_evaluations == 1_000
    neural = tmaze_bench.setting_config("neural", (), 5_000)
    assert neural.core == ("neural",) and neural.scape == {
        "ports": "book",
        "goal": "none",
        "swap": "evaluation",
    }
    assert neural.activations == ("tanh", "cos", "gaussian", "absolute")
    assert (neural.perturbation, neural.annealing, neural.base_max_mistakes) == ("dxnn2", 1.0, 10)
    # Sher's book: new weights U(-0.5, 0.5), weights saturated at 2π, fresh splice weights, his
    # thirteen operators
    assert (neural.init_weight_range, neural.weight_clamp) == (0.5, 2 * math.pi)
    assert (neural.splice_weights, neural.mutation_operators) == ("fresh", "book")
    assert jordan.mutation_operators == iterative.mutation_operators == "book"
