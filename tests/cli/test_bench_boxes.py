"""`dxnn bench boxes` with tiny budgets: the runs it reports are the stored ones, every method's
row is there, and a bad --methods is one line."""

from __future__ import annotations

import json

from sqlalchemy import select

from dxnn_db.cli.boxes_bench import SIDES
from dxnn_db.models import Population
from dxnn_db.store import open_store


def test_bench_boxes_reports_the_stored_runs_and_the_peer(dxnn_inprocess, sqlite_url):
    args = ["bench", "boxes", "--runs", "1", "--max-evaluations", "20", "--workers", "1"]
    args += ["--seed", "3", "--methods", "substrate,neural,multineat", "--db", sqlite_url]
    result = dxnn_inprocess(*args, "--format", "json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["seeds"] == [3] and report["max_evaluations"] == 20
    methods = report["methods"]
    substrate, neural, peer = methods["substrate"], methods["neural"], methods["multineat"]
    store = open_store(sqlite_url)
    try:
        with store.read() as session:
            stored = {
                p.name: (p.evaluations, p.outcome == "solved")
                for p in session.scalars(select(Population)).all()
            }
    finally:
        store.dispose()
    runs = [run for method in (substrate, neural) for run in method["runs"]]
    assert {run["name"]: (run["evaluations"], run["solved"]) for run in runs} == stored
    run_solved = neural["runs"][0]["solved"]
    for method in (substrate, neural, peer):
        (run,) = method["runs"]
        assert 1 <= run["evaluations"] <= 20 and 10.0 <= run["fitness"] <= 2260.0
        assert method["summary"]["solved"] == int(run["solved"])
        for kind in ("train", "generalization"):
            assert 0.0 <= method["summary"]["errors"]["11"][kind] < 16
    assert neural["summary"]["errors"]["33"]["train"] is None  # a neural core does not scale
    assert peer["summary"]["errors"]["33"]["train"] is not None
    assert peer["summary"]["errors"]["55"]["train"] is None  # not measured (docs/boxes.md)
    # the substrate champion decoded again at every side
    assert all(substrate["summary"]["errors"][side]["train"] is not None for side in SIDES)
    # the DXNN part again reuses the stored run, and prints its table row
    again = dxnn_inprocess(*args[:-4], "--methods", "neural", "--db", sqlite_url)
    assert again.returncode == 0, again.stderr
    (row,) = [line for line in again.stdout.splitlines() if line.startswith("DXNN neural")]
    assert row.split()[5] == ("1/1" if run_solved else "0/1")


def test_bench_boxes_refuses_an_unknown_method(dxnn_inprocess, sqlite_url):
    result = dxnn_inprocess("bench", "boxes", "--methods", "neat", "--db", sqlite_url)
    assert result.returncode == 2
    assert "unknown method neat: choose from substrate, neural, multineat" in result.stderr


def test_a_set_changes_a_methods_setting_and_the_budget_is_the_commands():
    from dxnn_db.cli.boxes_bench import method_config

    config = method_config("substrate", ("substrate_weight_scale=1.0",), 500)
    assert config.core == ("substrate",) and config.substrate_depth == 0
    assert (config.substrate_weight_threshold, config.substrate_weight_scale) == (0.2, 1.0)
    assert config.max_evaluations == 500
    assert method_config("neural", (), 30_000).core == ("neural",)
