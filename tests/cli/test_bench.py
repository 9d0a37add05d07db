"""`dxnn bench dpb / ablation / diversity`: small batches, checked against the database."""

from __future__ import annotations

import json
import math
import statistics

from sqlalchemy import select

from dxnn_db.models import GenerationStat, Population
from dxnn_db.store import open_store


def populations(url: str) -> dict[str, Population]:
    store = open_store(url)
    try:
        with store.read() as session:
            rows = session.scalars(select(Population)).all()
            session.expunge_all()
            return {p.name: p for p in rows}
    finally:
        store.dispose()


def test_bench_dpb_reports_what_the_runs_stored_and_reuses_them(dxnn_inprocess, sqlite_url):
    args = [
        "bench",
        "dpb",
        "--task",
        "dpb-v",
        "--runs",
        "3",
        "--workers",
        "1",
        "--seed",
        "4",
        "--set",
        "max_evaluations=3000",
        "--db",
        sqlite_url,
    ]
    result = dxnn_inprocess(*args, "--format", "json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    stored = populations(sqlite_url)
    assert sorted(p.seed for p in stored.values()) == [4, 5, 6]
    assert [r["seed"] for r in report["runs"]] == [4, 5, 6]
    for run in report["runs"]:
        population = stored[run["name"]]
        assert population.stage == "done"
        assert run["solved"] == (population.outcome == "solved")
        assert run["evaluations"] == population.evaluations
    solved = [r["evaluations"] for r in report["runs"] if r["solved"]]
    summary = report["summary"]
    assert summary["runs"] == 3 and summary["solved"] == len(solved)
    if solved:
        assert summary["mean_evaluations"] == statistics.mean(solved)
    assert report["paper"]["DXNN (paper)"] == 725 and report["paper"]["CoSyNE"] == 954

    again = dxnn_inprocess(*args)  # the same batch: reused, not run again
    assert again.returncode == 0, again.stderr
    assert populations(sqlite_url).keys() == stored.keys()
    assert "DXNN (paper)" in again.stdout and "725" in again.stdout
    assert f"{summary['solved']}/3" in again.stdout


def test_ablation_runs_one_batch_per_setting_of_the_study(dxnn_inprocess, sqlite_url):
    result = dxnn_inprocess(
        "bench",
        "ablation",
        "--study",
        "rim",
        "--task",
        "dpb-v",
        "--runs",
        "1",
        "--workers",
        "1",
        "--set",
        "max_evaluations=150",
        "--format",
        "json",
        "--db",
        sqlite_url,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    limits = [s["setting"]["weight_limit"] for s in report["settings"]]
    assert limits == [math.pi, math.pi / 2, 1.0, 0.5, 0.3, 0.2]  # Table 5: ±π … ±0.2
    assert all(s["setting"]["base_max_mistakes"] == 50 for s in report["settings"])
    assert all(s["summary"]["runs"] == 1 for s in report["settings"])
    assert all(s["paper"] is None for s in report["settings"])  # the paper ran dpb-nv-damped
    stored = sorted(p.config["weight_limit"] for p in populations(sqlite_url).values())
    assert stored == sorted(limits)


def test_diversity_plots_the_stored_minimum_diversity(dxnn_inprocess, sqlite_url, tmp_path):
    png = tmp_path / "diversity.png"
    result = dxnn_inprocess(
        "bench",
        "diversity",
        "--runs",
        "1",
        "--sizes",
        "3",
        "--workers",
        "1",
        "--set",
        "max_generations=3",
        "-o",
        str(png),
        "--db",
        sqlite_url,
    )
    assert result.returncode == 0, result.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    store = open_store(sqlite_url)
    with store.read() as session:
        first = {
            tuple(p.config["activations"]): stat.diversity
            for stat, p in session.execute(
                select(GenerationStat, Population)
                .join(Population)
                .where(GenerationStat.generation == 0)
            )
        }
    store.dispose()
    rows = [line.split() for line in result.stdout.splitlines() if line.startswith("3 ")]
    assert [row[1] for row in rows] == ["{tanh}", "{tanh,sin,gaussian}"]
    assert [float(row[2]) for row in rows] == [first[("tanh",)], first[("tanh", "sin", "gaussian")]]


def test_bad_population_sizes_are_one_line(dxnn_inprocess, sqlite_url):
    result = dxnn_inprocess("bench", "diversity", "--sizes", "ten", "--db", sqlite_url)
    assert result.returncode == 2
    assert "--sizes" in result.stderr and "Traceback" not in result.stderr


def test_bench_dpb_with_two_workers_gives_the_runs_of_one(dxnn_inprocess, tmp_path):
    """The helpers' server starts before the command imports the store (cli/common.helpers_ahead);
    the runs are the same."""
    args = ["bench", "dpb", "--task", "dpb-v", "--runs", "3", "--seed", "4"]
    args += ["--set", "max_evaluations=3000", "--format", "json"]
    reports = {}
    for workers in ("1", "2"):
        url = f"sqlite:///{tmp_path / f'w{workers}.sqlite'}"
        result = dxnn_inprocess(*args, "--workers", workers, "--db", url)
        assert result.returncode == 0, result.stderr
        reports[workers] = [
            (r["seed"], r["evaluations"], r["solved"]) for r in json.loads(result.stdout)["runs"]
        ]
    assert reports["2"] == reports["1"]
