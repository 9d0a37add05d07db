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
    args += ["--seed", "3", "--methods", "substrate,neural,abrain", "--db", sqlite_url]
    result = dxnn_inprocess(*args, "--png", str(tmp_path), "--format", "json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["seeds"] == [3] and report["max_evaluations"] == 20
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
    runs = [run for m in ("substrate", "neural") for run in methods[m]["runs"]]
    assert {run["name"]: (run["evaluations"], run["solved"]) for run in runs} == stored
    for name in ("substrate", "neural", "abrain"):
        (run,) = methods[name]["runs"]
        assert 1 <= run["evaluations"] <= 20 + 100  # abrain stops at the end of a generation
        assert run["fitness"] == pytest.approx(1000 / (1 + run["errors"]))
        assert -0.5 <= run["modularity_q"] <= 1.0
        summary = methods[name]["summary"]
        assert summary["solved"] == int(run["solved"]) and summary["runs"] == 1
        low, high = summary["interval_95"]
        assert 0.0 <= low < high <= 1.0
    # the most and the least modular substrate champion (here the same one, drawn twice)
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
