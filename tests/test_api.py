"""The Python API (docs/api.md): every snippet of the page runs, and the API and the CLI agree."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest
from run_snapshot import snapshot

import dxnn_db
from dxnn_db.errors import UserError
from dxnn_db.store import open_store

DOCS = Path(__file__).resolve().parent.parent / "docs" / "api.md"


def _blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)


def test_every_snippet_of_the_api_page_runs(tmp_path, monkeypatch, capsys):
    """Blocks that start with `# NAME.py` are written as modules; the others run in order, in one
    namespace, in a fresh directory (so the default database is new)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("DXNN_DB", raising=False)
    # `dxnn` in a snippet is the command of this interpreter's environment
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    namespace: dict = {"__name__": "api_docs"}
    ran = 0
    for block in _blocks():
        first = block.splitlines()[0]
        if match := re.fullmatch(r"# (\w+)\.py", first):
            (tmp_path / f"{match[1]}.py").write_text(block)
            continue
        exec(compile(block, f"docs/api.md block {ran}", "exec"), namespace)  # noqa: S102
        ran += 1
    assert ran >= 6
    result = namespace["result"]
    assert result.solved and result.population == "my-xor"
    assert namespace["parity"].population.startswith("my_scapes:Parity")
    out = capsys.readouterr().out
    assert "solved" in out and "<Network my-xor/" in out
    for module in ("my_problem", "my_scapes"):
        sys.modules.pop(module, None)


def test_api_and_cli_give_the_same_run(dxnn, sqlite_url):
    cli = dxnn("run", "xor", "--name", "by-cli", "--seed", "11", "--db", sqlite_url)
    assert cli.returncode == 0, cli.stderr
    api = dxnn_db.evolve("xor", name="by-api", seed=11, db=sqlite_url)
    store = open_store(sqlite_url)
    try:
        assert snapshot(store, "by-api") == snapshot(store, "by-cli")
    finally:
        store.dispose()
    serial = cli.stdout.split("champion by-cli/")[1].split(":")[0]
    assert api.champion.reference == f"by-api/{serial}"


def test_evolve_a_substrate_core_from_python_as_from_the_cli(dxnn, sqlite_url):
    """evolve(..., core="substrate") is --set core=substrate: the same run; the champion's
    network is its decoded substrate."""
    limits = ["--max-generations", "3", "--set", "population_size=4"]
    cli = dxnn(
        "run",
        "dpb-nv",
        "--name",
        "cli",
        "--seed",
        "4",
        "--set",
        "core=substrate",
        *limits,
        "--db",
        sqlite_url,
    )
    assert cli.returncode == 0, cli.stderr
    api = dxnn_db.evolve(
        "dpb-nv",
        name="api",
        seed=4,
        db=sqlite_url,
        core="substrate",
        max_generations=3,
        population_size=4,
    )
    store = open_store(sqlite_url)
    try:
        run = snapshot(store, "api")
        assert run == snapshot(store, "cli")
        assert {g.kind for g in run["genotypes"].values()} == {"substrate"}
    finally:
        store.dispose()
    network = api.champion.network
    assert network.genotype.kind == "substrate"
    assert (network.n_inputs, network.n_outputs, network.net.n_neurons) == (3, 1, 6)


def test_a_fitness_function_runs_like_a_scape_and_resumes(sqlite_url):
    from fitness_functions import xor_fitness

    first = dxnn_db.evolve(
        xor_fitness, sensors=2, actuators=1, name="f", seed=3, db=sqlite_url, max_generations=2
    )
    assert first.scape == "function:fitness_functions:xor_fitness"
    assert first.outcome == "max_generations"
    again = dxnn_db.evolve(xor_fitness, sensors=2, actuators=1, name="f", db=sqlite_url)
    assert again.evaluations == first.evaluations  # finished: the same result, nothing re-run
    with pytest.raises(UserError, match="another population_size"):
        dxnn_db.evolve(
            xor_fitness, sensors=2, actuators=1, name="f", db=sqlite_url, population_size=3
        )
    with pytest.raises(UserError, match="seed"):
        dxnn_db.evolve(xor_fitness, sensors=2, actuators=1, name="f", seed=4, db=sqlite_url)


def test_a_fitness_function_in_worker_processes_gives_the_same_run(sqlite_url):
    from fitness_functions import xor_fitness

    args = dict(sensors=2, actuators=1, seed=5, db=sqlite_url, max_generations=3)
    one = dxnn_db.evolve(xor_fitness, name="w1", **args)
    two = dxnn_db.evolve(xor_fitness, name="w2", workers=2, **args)
    store = open_store(sqlite_url)
    try:
        assert snapshot(store, "w1") == snapshot(store, "w2")
    finally:
        store.dispose()
    assert one.evaluations == two.evaluations


@pytest.mark.parametrize(
    ("problem", "kwargs", "message"),
    [
        (lambda net: 0.0, {"sensors": 1, "actuators": 1}, "lambda or a function defined inside"),
        ("fitness_functions:xor_fitness", {}, "not a subclass of dxnn_db.sims.base.Scape"),
        ("no_such_module:Thing", {}, "cannot import module 'no_such_module'"),
        ("nope", {}, "unknown scape 'nope'"),
        (42, {}, "problem must be a scape name"),
        ("xor", {"population_sise": 3}, "unknown key 'population_sise'"),
    ],
)
def test_bad_problems_are_one_clear_error(problem, kwargs, message, sqlite_url):
    with pytest.raises(UserError, match=re.escape(message)):
        dxnn_db.evolve(problem, db=sqlite_url, **kwargs)


def test_a_fitness_function_needs_its_morphology(sqlite_url):
    from fitness_functions import xor_fitness

    with pytest.raises(UserError, match="sensors="):
        dxnn_db.evolve(xor_fitness, actuators=1, db=sqlite_url)


def test_a_bad_fitness_value_is_named(sqlite_url):
    from fitness_functions import returns_text

    with pytest.raises(UserError, match="returned 'high'"):
        dxnn_db.evolve(returns_text, sensors=1, actuators=1, db=sqlite_url)


def test_load_gives_the_stored_and_the_exported_network(dxnn, sqlite_url, tmp_path):
    result = dxnn_db.evolve("xor", name="x", seed=2, db=sqlite_url)
    file = tmp_path / "x.json"
    exported = dxnn("export", "x", "-o", str(file), "--db", sqlite_url)
    assert exported.returncode == 0, exported.stderr
    stored = dxnn_db.load("x", db=sqlite_url)
    from_file = dxnn_db.load(file)
    for inputs in ([-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]):
        for net in (stored, from_file, result.champion.network):
            net.reset()
        expected = stored.step(inputs)
        assert list(from_file.step(inputs)) == list(expected)
        assert list(result.champion.network.step(inputs)) == list(expected)
        assert abs(expected[0] - (1.0 if inputs[0] != inputs[1] else -1.0)) < 0.5


def test_after_the_run_resume_sql_populations_delete_and_progress(sqlite_url, capsys):
    """The API after a run: new limits through resume (the same run as one started with them),
    rows through sql (dicts or a DataFrame), the populations, delete, and the progress printer."""
    first = dxnn_db.evolve("xor", db=sqlite_url, name="a", seed=4, max_generations=2)
    assert first.outcome == "max_generations" and first.generation == 1
    longer = dxnn_db.resume("a", db=sqlite_url, max_generations=60, on_event=dxnn_db.print_progress)
    whole = dxnn_db.evolve("xor", db=sqlite_url, name="b", seed=4, max_generations=60)
    assert (longer.outcome, longer.evaluations) == (whole.outcome, whole.evaluations)
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("generation   2  evaluations")  # the first it ran
    assert printed[-1].startswith(f"a: {longer.outcome} after {longer.evaluations:,} evaluations")
    query = "SELECT name, evaluations FROM population ORDER BY name"
    rows = dxnn_db.sql(query, db=sqlite_url)
    assert rows == [
        {"name": "a", "evaluations": longer.evaluations},
        {"name": "b", "evaluations": whole.evaluations},
    ]
    frame = dxnn_db.sql(query, db=sqlite_url, dataframe=True)
    assert list(frame.columns) == ["name", "evaluations"] and list(frame["name"]) == ["a", "b"]
    assert [p["name"] for p in dxnn_db.populations(db=sqlite_url)] == ["a", "b"]
    deleted = dxnn_db.delete("b", db=sqlite_url)
    assert deleted["population"] == 1 and deleted["agent"] > 0
    assert [p["name"] for p in dxnn_db.populations(db=sqlite_url)] == ["a"]
    with pytest.raises(UserError, match="recompute= goes with new limits"):
        dxnn_db.resume("a", db=sqlite_url, recompute=True)


def test_a_generation_limit_on_a_steady_state_run_is_refused_from_python(tmp_path):
    """Flatland has no generations: evolve(max_generations=…) (or in its config) would be
    ignored, so it is refused before anything is stored, as `dxnn run` refuses it."""
    db = tmp_path / "f.sqlite"
    for given in ({"max_generations": 5}, {"config": {"max_generations": 7}}):
        with pytest.raises(UserError) as refused:
            dxnn_db.evolve("flatland-food", db=f"sqlite:///{db}", **given)
        line = str(refused.value)
        assert "\n" not in line and line.startswith(
            "flatland-food evolves steady-state, with no generations: max_generations = "
        ), line
        assert line.endswith("limit the run with max_evaluations=N (each life is one evaluation)")
        assert not db.exists()
