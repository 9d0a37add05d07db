"""`dxnn bench retina` with tiny budgets: every method's row is there, the DXNN runs it reports
are the stored ones, their champions' modularity is measured, the pictures are drawn, and a bad
--methods is one line."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import select

from dxnn_db.cli import retina_bench
from dxnn_db.models import Population
from dxnn_db.store import open_store


def test_bench_retina_reports_the_stored_runs_and_the_peer(dxnn_inprocess, sqlite_url, tmp_path):
    pytest.importorskip("abrain")  # in the test extras (pyproject.toml)
    args = ["bench", "retina", "--runs", "1", "--max-evaluations", "20", "--workers", "1"]
    args += ["--seed", "3", "--methods", "substrate,substrate-leo,neural,abrain"]
    # GOES's thresholded error, so that every method's fitness is 1000/(1 + wrong answers); the
    # --set reaches the abrain runs too
    args += ["--set", "scape.error=thresholded", "--db", sqlite_url]
    result = dxnn_inprocess(*args, "--png", str(tmp_path), "--format", "json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["seeds"] == [3] and report["max_evaluations"] == 20
    assert report["task_id"] == "retina-goes-hands-256-signed-thresholded"
    methods = report["methods"]
    store = open_store(sqlite_url)
    try:
        with store.read() as session:
            stored = {
                p.name: (p.evaluations, p.outcome == "solved")
                for p in session.scalars(select(Population)).all()
            }
    finally:
        store.dispose()
    runs = [run for m in ("substrate", "substrate-leo", "neural") for run in methods[m]["runs"]]
    assert {run["name"]: (run["evaluations"], run["solved"]) for run in runs} == stored
    for name in ("substrate", "substrate-leo", "neural", "abrain"):
        (run,) = methods[name]["runs"]
        assert 1 <= run["evaluations"] <= 20 + 100  # abrain stops at the end of a generation
        assert run["fitness"] == pytest.approx(1000 / (1 + run["errors"]))
        assert -0.5 <= run["modularity_q"] <= 1.0
        summary = methods[name]["summary"]
        assert summary["solved"] == int(run["solved"]) and summary["runs"] == 1
        low, high = summary["interval_95"]
        assert 0.0 <= low < high <= 1.0
    # the most and the least modular substrate champion
    assert len(report["pictures"]) == 2
    assert all(
        p.endswith(".png") and (tmp_path / p.split("/")[-1]).exists() for p in report["pictures"]
    )


def test_bench_retina_refuses_an_unknown_method(dxnn_inprocess, sqlite_url):
    result = dxnn_inprocess("bench", "retina", "--methods", "neat", "--db", sqlite_url)
    assert result.returncode == 2
    assert "unknown method neat: choose from substrate, substrate-leo, neural, abrain" in (
        result.stderr
    )


def test_the_wilson_interval_of_small_samples():
    # 0 of 20: [0, 16.1%]; 20 of 20: [83.9%, 100%]; 10 of 20: 29.9% … 70.1% (by the formula)
    assert retina_bench.wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    assert retina_bench.wilson_interval(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)
    assert retina_bench.wilson_interval(10, 20) == pytest.approx((0.2993, 0.7007), abs=1e-4)


def test_a_set_changes_a_methods_setting_and_the_budget_is_the_commands():
    config = retina_bench.method_config("substrate", ("substrate_density=3",), 500)
    assert config.core == ("substrate",) and config.substrate_depth == 1
    assert config.substrate_density == 3 and config.max_evaluations == 500
    assert retina_bench.method_config("neural", (), 700).core == ("neural",)


def test_the_bench_task_is_the_same_for_every_method_and_a_set_changes_it():
    from dxnn_db.sims.retina import task_id

    assert retina_bench.TASK == {"error": "squared", "encoding": "signed"}
    for method in retina_bench.OVERRIDES:
        assert retina_bench.method_config(method, (), 100).scape == retina_bench.TASK
    assert retina_bench._scape_options((), 100) == retina_bench.TASK  # the abrain runs' task
    sets = ("scape.error=thresholded", "scape.encoding=binary")
    assert retina_bench.method_config("neural", sets, 100).scape == {
        "error": "thresholded",
        "encoding": "binary",
    }
    assert task_id(**retina_bench._scape_options(sets, 100)) == "retina-goes-hands-256"


def _retina_queries() -> list[str]:
    """The retina queries of docs/queries.md (the test runs what the page shows)."""
    from pathlib import Path

    page = (Path(__file__).parents[2] / "docs" / "queries.md").read_text()
    section = page[page.index("## Retina: the champion's modularity") :]
    return [block.split("```", 1)[0] for block in section.split("```sql\n")[1:]]


def test_the_docs_query_lists_the_runs_with_their_champions_q(dxnn_inprocess, db_url):
    run = dxnn_inprocess(
        "run", "retina", "--seed", "4", "--max-evaluations", "15", "--progress", "none",
        "--db", db_url,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    per_run, per_batch = _retina_queries()
    result = dxnn_inprocess("sql", per_run, "--format", "json", "--db", db_url)
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(result.stdout)
    assert row["outcome"] == "max_evaluations" and 0 <= row["errors"] <= 512
    assert -0.5 <= row["q"] <= 1.0 and str(row["separate"]) in ("true", "false", "1", "0")
    # the stored Q is the champion's, as the scape measures it
    from dxnn_db.api import load
    from dxnn_db.sims.retina import Retina

    network = load(row["population"], db=db_url)
    report = Retina().solution_report(network.net)
    assert row["q"] == pytest.approx(report["modularity_q"])
    assert row["errors"] == report["errors"]
    result = dxnn_inprocess("sql", per_batch, "--format", "json", "--db", db_url)
    assert result.returncode == 0, result.stderr
    (batch,) = json.loads(result.stdout)
    assert batch["batch"] == "retina" and batch["runs"] == 1 and batch["solved"] == 0
    assert batch["mean_q"] == pytest.approx(row["q"])
    assert batch["separate"] == (1 if str(row["separate"]) in ("true", "1") else 0)


def test_by_default_the_bench_runs_the_held_out_seeds_not_the_selection_ones():
    seed = next(p for p in retina_bench.retina.params if p.name == "seed")
    runs = next(p for p in retina_bench.retina.params if p.name == "runs")
    default = set(range(seed.default, seed.default + runs.default))
    assert default == set(retina_bench.HELD_OUT_SEEDS)
    assert not default & set(retina_bench.SELECTION_SEEDS)
