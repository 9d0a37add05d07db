"""`dxnn resume NAME --max-evaluations N --max-generations G`: a stored run given new limits ends
exactly as a run started with them, row for row (tests/run_snapshot.py); limits below what the
run did are one line, exit 2, nothing changed."""

from __future__ import annotations

import pytest
from run_snapshot import snapshot, world_snapshot
from sqlalchemy import select

from dxnn_db.config import resolve
from dxnn_db.evolution.initialize import new_population
from dxnn_db.evolution.runs import make_driver
from dxnn_db.models import Population
from dxnn_db.models.base import Base

XOR = ["population_size=6"]


def _run(store, name, scape, seed, sets, on_event=None):
    new_population(store, scape, resolve(scape, sets=sets), name=name, seed=seed)
    return make_driver(store, name, on_event=on_event).run()


def _config(store, name):
    with store.read() as session:
        return session.scalars(select(Population.config).where(Population.name == name)).one()


def _same_run(store, extended, fresh):
    assert snapshot(store, extended) == snapshot(store, fresh)
    assert _config(store, extended) == _config(store, fresh)


def _dump(store):
    with store.read() as session:
        connection = session.connection()
        return {t.name: connection.execute(select(t)).all() for t in Base.metadata.sorted_tables}


def _url(store):
    return store.engine.url.render_as_string(hide_password=False)


def test_a_run_stopped_by_either_limit_goes_on_as_one_started_with_the_larger(
    sqlite_store, dxnn_inprocess
):
    store, url = sqlite_store, _url(sqlite_store)
    # The evaluation limit: the last generation is counted again under the larger budget.
    assert _run(store, "e", "xor", 1, [*XOR, "max_evaluations=150"]).outcome == "max_evaluations"
    result = dxnn_inprocess(
        "resume", "e", "--max-evaluations", "600", "--progress", "none", "--db", url
    )
    assert result.returncode == 0, result.stderr
    assert "e: limits 600 evaluations, 100 generations (were 150 and 100)" in result.stdout
    _run(store, "e-fresh", "xor", 1, [*XOR, "max_evaluations=600"])
    _same_run(store, "e", "e-fresh")
    # The generation limit, on PostgreSQL's sibling path: both limits at once.
    assert _run(store, "g", "xor", 7, [*XOR, "max_generations=3"]).outcome == "max_generations"
    result = dxnn_inprocess(
        "resume", "g", "--max-generations", "7", "--max-evaluations", "900", "--db", url
    )
    assert result.returncode == 0, result.stderr
    _run(store, "g-fresh", "xor", 7, [*XOR, "max_generations=7", "max_evaluations=900"])
    _same_run(store, "g", "g-fresh")
    assert dxnn_inprocess("db", "check", "--db", url).returncode == 0


def test_a_phase_cut_by_the_old_limit_is_refused_unless_recomputed(sqlite_store, dxnn_inprocess):
    store, url = sqlite_store, _url(sqlite_store)
    _run(store, "cut", "xor", 2, [*XOR, "max_evaluations=300"])
    before = _dump(store)
    refused = dxnn_inprocess("resume", "cut", "--max-evaluations", "1200", "--db", url)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused
    assert "used all" in refused.stderr and "--recompute" in refused.stderr
    assert "dxnn run xor --name NEW_NAME --seed 2 --max-evaluations 1200" in refused.stderr
    assert "--set 'population_size=6'" in refused.stderr and f"--db {url}" in refused.stderr
    assert _dump(store) == before
    again = dxnn_inprocess(
        "resume", "cut", "--max-evaluations", "1200", "--recompute", "--progress", "none",
        "--db", url,
    )  # fmt: skip
    assert again.returncode == 0 and "started again from its seed" in again.stdout, again
    _run(store, "cut-fresh", "xor", 2, [*XOR, "max_evaluations=1200"])
    _same_run(store, "cut", "cut-fresh")


def test_limits_below_what_the_run_did_change_nothing(sqlite_store, dxnn_inprocess):
    store, url = sqlite_store, _url(sqlite_store)
    _run(store, "done", "xor", 7, [*XOR, "max_generations=3"])  # 3 generations, 0 … 2
    evaluations = snapshot(store, "done")["population"][3]
    before = _dump(store)
    for option, value, problem in (
        ("--max-generations", "2", "must be at least 3, not 2"),
        ("--max-evaluations", str(evaluations - 1), f"must be at least {evaluations:,}"),
    ):
        result = dxnn_inprocess("resume", "done", option, value, "--db", url)
        assert result.returncode == 2 and problem in result.stderr, result
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert _dump(store) == before
    alone = dxnn_inprocess("resume", "done", "--recompute", "--db", url)
    assert alone.returncode == 2 and "--recompute goes with new limits" in alone.stderr
    plain = dxnn_inprocess("resume", "done", "--db", url)  # finished: says how to extend it
    assert plain.returncode == 0 and "--max-evaluations N --max-generations G" in plain.stdout
    assert f"--db {url}" in plain.stdout  # the --db the user gave is in the hint
    assert _dump(store) == before


def test_an_interrupted_run_takes_new_limits_and_a_solved_one_stays_solved(
    sqlite_store, dxnn_inprocess
):
    store, url = sqlite_store, _url(sqlite_store)

    def stop_after_generation_1(event):
        if event["event"] == "generation" and event["generation"] == 1:
            raise KeyboardInterrupt  # stage select: generation 1 counted, nothing selected

    with pytest.raises(KeyboardInterrupt):
        _run(store, "cut-short", "xor", 7, [*XOR, "max_generations=3"], stop_after_generation_1)
    result = dxnn_inprocess(
        "resume", "cut-short", "--max-generations", "6", "--progress", "none", "--db", url
    )
    assert result.returncode == 0, result.stderr
    _run(store, "cut-short-fresh", "xor", 7, [*XOR, "max_generations=6"])
    _same_run(store, "cut-short", "cut-short-fresh")
    # dpb-v with seed 1 is solved in generation 1: larger limits change only the stored ones.
    solved = ["max_generations=3"]
    assert _run(store, "pole", "dpb-v", 1, solved).outcome == "solved"
    result = dxnn_inprocess("resume", "pole", "--max-generations", "30", "--db", url)
    assert result.returncode == 0 and "stays finished: it is solved" in result.stdout, result
    _run(store, "pole-fresh", "dpb-v", 1, ["max_generations=30"])
    _same_run(store, "pole", "pole-fresh")


def test_dpb_stopped_by_the_generation_limit_goes_on(sqlite_store, dxnn_inprocess):
    store, url = sqlite_store, _url(sqlite_store)
    sets = ["population_size=5", "max_generations=2"]
    assert _run(store, "nv", "dpb-nv", 3, sets).outcome == "max_generations"
    result = dxnn_inprocess(
        "resume", "nv", "--max-generations", "4", "--progress", "none", "--db", url
    )
    assert result.returncode == 0, result.stderr
    _run(store, "nv-fresh", "dpb-nv", 3, ["population_size=5", "max_generations=4"])
    _same_run(store, "nv", "nv-fresh")


FLATLAND = ["population_size=3", "scape.world={max_age = 300}"]


def test_steady_state_an_unfinished_run_extends_a_finished_one_is_recomputed(
    sqlite_store, dxnn_inprocess
):
    store, url = sqlite_store, _url(sqlite_store)

    def stop_at_the_first_checkpoint(event):
        if event["event"] == "checkpoint":
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(store, "w", "flatland-food", 5, [*FLATLAND, "max_evaluations=120"],
             stop_at_the_first_checkpoint)  # fmt: skip
    result = dxnn_inprocess(
        "resume", "w", "--max-evaluations", "180", "--progress", "none", "--db", url
    )
    assert result.returncode == 0, result.stderr
    _run(store, "w-fresh", "flatland-food", 5, [*FLATLAND, "max_evaluations=180"])
    assert world_snapshot(store, "w") == world_snapshot(store, "w-fresh")
    assert _config(store, "w") == _config(store, "w-fresh")
    before = _dump(store)
    refused = dxnn_inprocess("resume", "w", "--max-evaluations", "400", "--db", url)
    assert refused.returncode == 2 and "finished steady-state run" in refused.stderr, refused
    assert refused.stderr.count("\n") == 1 and "--recompute" in refused.stderr
    assert _dump(store) == before
    again = ("resume", "w", "--max-evaluations", "400", "--recompute", "--progress", "none")
    result = dxnn_inprocess(*again, "--db", url)
    assert result.returncode == 0, result.stderr
    _run(store, "w-400", "flatland-food", 5, [*FLATLAND, "max_evaluations=400"])
    assert world_snapshot(store, "w") == world_snapshot(store, "w-400")


def test_the_old_champions_solution_report_goes_when_the_run_goes_on(sqlite_store, dxnn_inprocess):
    """dpb-nv-damped stopped by its evaluation limit: the champion's 625-start score was merged
    into its tuning row; the extended run must not keep it there (the fresh run never wrote it)."""
    store, url = sqlite_store, _url(sqlite_store)
    sets = ["population_size=5", "max_evaluations=500"]
    assert _run(store, "damped", "dpb-nv-damped", 2, sets).outcome == "max_evaluations"
    tests = [t[-1] for t in snapshot(store, "damped")["tunings"] if t[-1]]
    assert any("generalization" in t for t in tests)  # the report, as the run ended
    result = dxnn_inprocess(
        "resume", "damped", "--max-evaluations", "1000", "--progress", "none", "--db", url
    )
    assert result.returncode == 0, result.stderr
    _run(store, "damped-fresh", "dpb-nv-damped", 2, ["population_size=5", "max_evaluations=1000"])
    _same_run(store, "damped", "damped-fresh")
