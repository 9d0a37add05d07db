"""`dxnn bench flatland` on a tiny world and short budgets: the runs, their reuse, the PNGs and the
table checked against the stored rows by independent SQL, and bad input refused in one line."""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import shutil
import sqlite3
import statistics
import subprocess
from types import SimpleNamespace

import pytest
from PIL import Image
from sqlalchemy import create_engine, text

from dxnn_db.analysis import flatland as fl
from dxnn_db.cli.main import main

# A tiny world: short lives, plants close by (about 1.5 s per 1,000-evaluation run).
WORLD = (
    "scape.world={max_age = 150, plants = 30, plant_area = [0, 200, 0, 200], "
    "prey_area = [0, 200, 0, 200], predator_area = [200, 300, 0, 200]}"
)
SMALL = ["--set", "max_evaluations=1000", "--set", WORLD, "--workers", "1", "--quiet"]
FOOD = ["bench", "flatland", "--experiment", "food", "--versions", "p10-range+color,p10-range"]


def dxnn(*args: str) -> subprocess.CompletedProcess:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return subprocess.CompletedProcess(["dxnn", *args], code, out.getvalue(), err.getvalue())


def sql(url: str, query: str, **params) -> list:
    engine = create_engine(url)
    try:
        with engine.connect() as connection:
            return connection.execute(text(query), params).all()
    finally:
        engine.dispose()


def dumped(url: str) -> list[str]:
    """The whole database as SQL statements (every row of every table)."""
    connection = sqlite3.connect(url.removeprefix("sqlite:///"))
    try:
        return list(connection.iterdump())
    finally:
        connection.close()


def _make_food(directory) -> None:
    url = f"sqlite:///{directory / 'bench.sqlite'}"
    plots = directory / "plots"
    result = dxnn(*FOOD, "--runs", "2", *SMALL, "--db", url, "-o", str(plots), "--format", "json")
    assert result.returncode == 0, result.stderr
    (directory / "report.json").write_text(result.stdout)


@pytest.fixture(scope="session")
def food(tmp_path_factory, worker_id):
    """One food batch for every test here, made once even with several xdist workers (their
    shared temporary root, a lock file; pytest-xdist's documented recipe). Tests only read it."""
    if worker_id == "master":
        directory = tmp_path_factory.mktemp("flatland")
        _make_food(directory)
    else:
        root = tmp_path_factory.getbasetemp().parent  # this session's, shared by its workers
        directory = root / "flatland-bench"
        with open(root / "flatland-bench.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (directory / "report.json").exists():
                directory.mkdir(exist_ok=True)
                _make_food(directory)
    return SimpleNamespace(
        directory=directory,
        url=f"sqlite:///{directory / 'bench.sqlite'}",
        plots=directory / "plots",
        report=json.loads((directory / "report.json").read_text()),
    )


def test_each_version_is_a_batch_of_seeded_runs_that_all_finished(food):
    report = food.report
    assert [v["key"] for v in report["versions"]] == ["p10-range+color", "p10-range"]
    assert report["budget"] == 1000 and report["paper_budget"] == 25_000
    names = [run["name"] for v in report["versions"] for run in v["runs"]]
    stored = sql(food.url, "SELECT name, seed, stage, evaluations, config FROM population")
    assert sorted(r.name for r in stored) == sorted(names)
    for row in stored:
        config = json.loads(row.config)
        assert row.stage == "done" and row.evaluations == 1000
        assert config["population_size"] == 10 and row.seed in (1, 2)
        key = "p10-range+color" if config["scape"]["sensors"] == "range+color" else "p10-range"
        assert row.name.startswith("bench-flatland-food-") and row.name in [
            run["name"] for v in report["versions"] if v["key"] == key for run in v["runs"]
        ]


def test_the_numbers_are_the_stored_statistics(food):
    for version in food.report["versions"]:
        names = [run["name"] for run in version["runs"]]
        summary = version["summary"]["prey"]
        assert summary["runs"] == summary["wanted"] == 2
        placeholders = ", ".join(f":n{i}" for i in range(len(names)))
        params = {f"n{i}": n for i, n in enumerate(names)}
        final = sql(
            food.url,
            "SELECT avg(w.mean_fitness), max(w.max_fitness), avg(w.mean_neurons) FROM world_stat w "
            f"JOIN population p ON p.id = w.population_id WHERE p.name IN ({placeholders}) "
            "AND w.evaluations = 1000 AND w.species = 'prey'",
            **params,
        )[0]
        assert summary["mean_fitness"]["mean"] == pytest.approx(final[0])
        assert summary["max_fitness"]["max"] == pytest.approx(final[1])
        assert summary["mean_neurons"]["mean"] == pytest.approx(final[2])
        best = sql(
            food.url,
            "SELECT max(l.fitness) FROM life l JOIN population p ON p.id = l.population_id "
            f"WHERE p.name IN ({placeholders})",
            **params,
        )[0][0]
        assert summary["best_life"] == pytest.approx(best)
        # the curve: a point every 500 evaluations, the mean over the two runs
        curve = version["curves"]["prey"]["diversity"]
        rows = sql(
            food.url,
            "SELECT w.evaluations, avg(w.diversity), min(w.diversity), max(w.diversity) "
            "FROM world_stat w JOIN population p ON p.id = w.population_id "
            f"WHERE p.name IN ({placeholders}) GROUP BY w.evaluations ORDER BY 1",
            **params,
        )
        assert [(p["evaluations"], p["mean"], p["low"], p["high"]) for p in curve] == [
            (x, pytest.approx(mean), low, high) for x, mean, low, high in rows
        ]
        assert [p["evaluations"] for p in curve] == [500, 1000]
        # evaluations to adaptation, from the rows by the documented rule
        adapted = []
        for name in names:
            series = sql(
                food.url,
                "SELECT w.evaluations, w.mean_fitness FROM world_stat w JOIN population p "
                "ON p.id = w.population_id WHERE p.name = :n ORDER BY 1",
                n=name,
            )
            bar = series[0][1] + fl.ADAPTATION_GAIN
            hold = fl.ADAPTATION_HOLD
            expected = next(
                (
                    series[i][0]
                    for i in range(len(series) - hold + 1)
                    if all(f >= bar for _, f in series[i : i + hold])
                ),
                None,
            )
            run = next(r for r in version["runs"] if r["name"] == name)
            assert run["species"]["prey"]["adaptation"] == expected
            adapted.append(expected)
        if any(a is not None for a in adapted):
            assert summary["adaptation"]["mean"] == statistics.fmean(
                a for a in adapted if a is not None
            )


def test_the_color_sensor_count_is_the_final_sets_synapses(food):
    found = {}
    for version in food.report["versions"]:
        names = [run["name"] for run in version["runs"]]
        rows = sql(
            food.url,
            "SELECT DISTINCT p.name FROM population p JOIN agent a ON a.population_id = p.id "
            "JOIN core c ON c.agent_id = a.id "
            "JOIN sensor s ON s.core_id = c.id AND s.name = 'color' "
            "JOIN synapse y ON y.core_id = c.id AND (y.from_sensor = s.number OR EXISTS "
            "(SELECT 1 FROM json_each(y.sensor_list) j WHERE j.value = s.number)) "
            "WHERE (a.status = 'alive' OR a.id IN "
            "(SELECT agent_id FROM dead_pool d WHERE d.left_at IS NULL)) AND p.name IN (:a, :b)",
            a=names[0],
            b=names[1],
        )
        found[version["key"]] = version["summary"]["prey"]["color_runs"]
        assert found[version["key"]] == len(rows)
        for run in version["runs"]:
            tps = sql(
                food.url,
                "SELECT count(*) FROM agent a JOIN population p ON p.id = a.population_id "
                "WHERE p.name = :n AND (a.status = 'alive' OR a.id IN "
                "(SELECT agent_id FROM dead_pool WHERE left_at IS NULL))",
                n=run["name"],
            )[0][0]
            assert run["species"]["prey"]["tps_agents"] == tps == 20  # 10 living + 10 pooled
    assert found["p10-range+color"] == 2  # seeded connected to it


def test_the_first_color_link_is_the_first_birth_by_add_sensor_tag_to_color(food):
    for version in food.report["versions"]:
        for run in version["runs"]:
            first = sql(
                food.url,
                "SELECT min(a.born_generation) FROM mutation m JOIN agent a ON a.id = m.agent_id "
                "JOIN population p ON p.id = a.population_id WHERE p.name = :n "
                "AND m.operator = 'add_sensor_tag' AND json_extract(m.info, '$.sensor') = "
                "(SELECT s.number FROM sensor s JOIN core c ON c.id = s.core_id JOIN agent b "
                "ON b.id = c.agent_id WHERE b.population_id = p.id AND s.name = 'color' LIMIT 1)",
                n=run["name"],
            )[0][0]
            assert run["species"]["prey"]["first_color"] == first
        firsts = [r["species"]["prey"]["first_color"] for r in version["runs"]]
        linked = [f for f in firsts if f is not None]
        summary = version["summary"]["prey"]["first_color"]
        assert summary == (
            {"mean": statistics.fmean(linked), "min": min(linked), "max": max(linked)}
            if linked
            else None
        )


def test_the_plots_are_real_pictures(food):
    assert sorted(p.name for p in food.plots.iterdir()) == sorted(
        f"{stem}.png" for _, stem, _, _ in fl.PLOTS
    )
    for path in food.plots.iterdir():
        with Image.open(path) as image:
            assert image.format == "PNG"
            width, height = image.size
            assert 800 <= width <= 2000 and 500 <= height <= 1200
            assert len(image.convert("RGB").getcolors(1 << 16) or range(1 << 16)) > 20  # drawn


def test_a_second_invocation_reuses_the_runs_and_more_runs_only_add(food, tmp_path):
    shutil.copy(food.directory / "bench.sqlite", tmp_path / "bench.sqlite")  # others read food's
    food = SimpleNamespace(url=f"sqlite:///{tmp_path / 'bench.sqlite'}", plots=tmp_path / "plots")
    before = sql(food.url, "SELECT name, id FROM population ORDER BY id")
    stats = sql(food.url, "SELECT count(*) FROM world_stat")[0][0]
    again = dxnn(*FOOD, "--runs", "2", *SMALL, "--db", food.url, "-o", str(food.plots))
    assert again.returncode == 0, again.stderr
    assert sql(food.url, "SELECT name, id FROM population ORDER BY id") == before
    assert sql(food.url, "SELECT count(*) FROM world_stat")[0][0] == stats
    lines = again.stdout.splitlines()
    assert lines[1].split()[:2] == ["p10-range+color", "p10-range"]
    assert lines[2].split()[:4] == ["finished", "runs", "2/2", "2/2"]
    assert "(l. 542)" in again.stdout  # the paper's column

    # --report-only with more runs asked for: nothing made or changed, the missing ones named
    dump = dumped(food.url)
    report = dxnn(*FOOD, "--runs", "3", *SMALL, "--db", food.url, "-o", str(food.plots),
                  "--report-only")  # fmt: skip
    assert report.returncode == 0, report.stderr
    assert dumped(food.url) == dump
    assert "-3 not started" in report.stdout and "2/3" in report.stdout

    # one more run of one version: the two stored ones are reused, one is made
    more = dxnn(*FOOD[:-1], "p10-range", "--runs", "3", *SMALL, "--db", food.url,
                "-o", str(food.plots), "--format", "json")  # fmt: skip
    assert more.returncode == 0, more.stderr
    after = sql(food.url, "SELECT name, id FROM population ORDER BY id")
    assert after[: len(before)] == before and len(after) == len(before) + 1
    assert json.loads(more.stdout)["versions"][0]["summary"]["prey"]["runs"] == 3


def test_predators_and_prey_get_a_table_and_plots_per_species(tmp_path):
    url = f"sqlite:///{tmp_path / 'pp.sqlite'}"
    args = ["bench", "flatland", "--experiment", "predprey", "--versions", "p10-range"]
    loud = [a for a in SMALL if a != "--quiet"]  # the progress bar and its poller run too
    result = dxnn(*args, "--runs", "1", *loud, "--db", url, "-o", str(tmp_path / "pp"))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "pp").iterdir()) == sorted(
        f"{species}-{stem}.png" for species in ("prey", "predator") for _, stem, _, _ in fl.PLOTS
    )
    labels = [line.split(":")[0] for line in result.stdout.splitlines()]
    assert labels.count("prey") == labels.count("predator") == len(fl.ROWS)
    assert "finished runs" in result.stdout and "1/1" in result.stdout


@pytest.mark.parametrize(
    "args, says",
    [
        (["--experiment", "fish"], "unknown experiment 'fish'"),
        (["--experiment", "food", "--versions", "p30-range"], "unknown version 'p30-range'"),
        (["--experiment", "food", "--set", "max_evaluationz=5"], "max_evaluationz"),
        (["--experiment", "food", "--set", "population_size=5"], "--versions instead"),
        (["--experiment", "poison", "--set", "scape={sensors = 'range'}"], "--versions instead"),
        (["--experiment", "food", "--report-only"], "no such file"),  # reads, never creates
    ],
)
def test_bad_input_is_one_line_and_exit_2_and_stores_nothing(args, says, tmp_path):
    url = f"sqlite:///{tmp_path / 'bad.sqlite'}"
    result = dxnn("bench", "flatland", *args, "--runs", "1", "--db", url, "-o", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and says in result.stderr, result.stderr
    assert not (tmp_path / "bad.sqlite").exists() and not list(tmp_path.glob("*.png"))


def test_evaluations_to_adaptation_is_a_held_gain_of_one_item_per_life():
    def run(*means):
        rows = [
            SimpleNamespace(evaluations=500 * (i + 1), mean_fitness=m) for i, m in enumerate(means)
        ]
        return fl.SpeciesRun(rows, None)

    assert (fl.ADAPTATION_GAIN, fl.ADAPTATION_HOLD) == (1.0, 3)
    assert run(1.0, 2.0, 5.0, 9.0, 9.5).adaptation == 1000  # 2.0, 5.0, 9.0 all >= 1 + 1
    assert run(1.0, 2.5, 1.5, 2.5, 2.6, 2.7).adaptation == 2000  # the dip resets the hold
    # a flat, noisy curve that ends above its start (the old half-the-gain rule said 1,500)
    assert run(4.0, 4.5, 3.8, 4.9, 4.2, 4.6).adaptation is None
    assert run(1.0, 1.2, 1.1, 3.0, 3.5).adaptation is None  # a rise not yet held: never (so far)
    assert run(4.0).adaptation is None and run().adaptation is None
    # the budget does not move it: any longer curve with the same start gives the same point
    curve = (1.0, 1.5, 2.2, 2.4, 2.1, 3.0, 6.0, 9.0, 12.0)
    found = run(*curve).adaptation
    assert found == 1500
    for end in range(5, len(curve) + 1):
        assert run(*curve[:end]).adaptation == found


def test_an_unusable_plot_directory_is_refused_before_any_run(tmp_path):
    (tmp_path / "file").write_text("")
    url = f"sqlite:///{tmp_path / 'bad.sqlite'}"
    out = str(tmp_path / "file" / "plots")
    result = dxnn("bench", "flatland", "--experiment", "food", "--db", url, "-o", out)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "plots' directory" in result.stderr
    assert not (tmp_path / "bad.sqlite").exists()
