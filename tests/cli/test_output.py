"""What a first-time user reads: the seed at the start, why the champion's fitness is not the best
shown, hints that name the --db given, tables that never cut a name, JSON wherever a table is."""

from __future__ import annotations

import json

import pytest

# dpb-nv-damped, seed 2, 5 agents: solved in about a second, by an agent that passed the champion
# test while another one of its generation had a higher fitness.
DAMPED = ["--seed", "2", "--set", "population_size=5", "--max-evaluations", "4000"]


@pytest.fixture(scope="module")
def damped(tmp_path_factory):
    from dxnn_db.cli.main import main

    url = f"sqlite:///{tmp_path_factory.mktemp('out') / 'runs.sqlite'}"
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", "dpb-nv-damped", *DAMPED, "--name", "d", "--db", url]) == 0
    return url, out.getvalue()


def test_the_run_prints_its_seed_and_explains_its_champion(damped, dxnn_inprocess):
    url, out = damped
    lines = out.splitlines()
    assert lines[0].startswith("population d: dpb-nv-damped, seed 2 ")
    status = json.loads(dxnn_inprocess("status", "d", "--format", "json", "--db", url).stdout)
    assert status["seed"] == 2 and status["outcome"] == "solved"
    # The champion passed the champion test; another agent is fitter without having passed it.
    assert status["champion_fitness"] < status["generation_best_fitness"]
    assert status["best_fitness"] == status["generation_best_fitness"]
    assert status["generation_best_agent"] != status["champion"]
    assert "pass the champion test" in status["champion_is"]
    assert status["champion_test"]["long_run"] == 100_000
    assert status["champion_test"]["generalization_test"] is True
    assert status["champion_test"]["generalization"] >= 200
    champion = status["champion"]
    assert f"champion {champion}: fitness {status['champion_fitness']:.6g}" in out
    explanation = next(line for line in lines if line.startswith("the champion is"))
    assert "pass the champion test" in explanation
    assert f"{status['generation_best_agent']} has the generation's best fitness" in explanation
    assert f"{status['generation_best_fitness']:.6g}" in explanation
    assert f"{status['champion_test']['generalization']} of 625 starts generalize" in out
    text = dxnn_inprocess("status", "d", "--db", url).stdout
    assert f"champion {champion}: fitness" in text and explanation in text
    listed = json.loads(dxnn_inprocess("list", "--format", "json", "--db", url).stdout)
    assert listed[0]["champion_fitness"] == status["champion_fitness"]


def test_hints_carry_the_db_given_on_the_command_line_only(tmp_path, dxnn_inprocess, monkeypatch):
    url = f"sqlite:///{tmp_path / 'odd dir name.sqlite'}"
    given = dxnn_inprocess("run", "xor", "--seed", "3", "--max-generations", "1", "--db", url)
    assert given.returncode == 0, given.stderr
    quoted = f"--db '{url}'"  # shell-quoted: the hint can be pasted as it is
    assert f"`dxnn resume xor-1 {quoted}`" in given.stdout
    assert "dxnn show xor-1/" in given.stdout and given.stdout.count(quoted) == 3
    finished = dxnn_inprocess("resume", "xor-1", "--db", url).stdout
    assert f"dxnn status xor-1 {quoted}" in finished
    monkeypatch.setenv("DXNN_DB", url)  # the same database, found without --db
    from_env = dxnn_inprocess("run", "xor", "--seed", "3", "--max-generations", "1")
    assert from_env.returncode == 0, from_env.stderr
    assert "--db" not in from_env.stdout and "`dxnn resume xor-2`" in from_env.stdout
    monkeypatch.delenv("DXNN_DB")
    made = dxnn_inprocess("init", "xor", "--name", "seeds", "--db", url).stdout
    assert f"dxnn show seeds/0 --tuples {quoted}" in made


def test_tables_never_cut_a_name_at_80_columns(tmp_path, dxnn):
    url = f"sqlite:///{tmp_path / 'names.sqlite'}"
    names = ["dpb-nv-damped-with-a-rather-long-population-name-1", "x" * 90]
    for name, scape in zip(names, ("dpb-nv-damped", "xor"), strict=True):
        made = dxnn("init", scape, "--name", name, "--set", "population_size=2", "--db", url)
        assert made.returncode == 0, made.stderr
    narrow = {"COLUMNS": "80", "LINES": "24"}
    query = ["sql", "SELECT name FROM population"]
    for args in (["list"], ["status"], ["status", names[0]], query):
        out = dxnn(*args, "--db", url, env=narrow).stdout
        for name in names if args != ["status", names[0]] else names[:1]:
            assert name in out, (args, out)
        assert "…" not in out


def test_every_table_has_a_json_form(damped, dxnn_inprocess):
    url, _ = damped
    for args in (
        ["list"],
        ["status"],
        ["status", "d"],
        ["lineage", "d"],
        ["sql", "SELECT name, seed FROM population"],
        ["sql", "--list"],
    ):
        result = dxnn_inprocess(*args, "--format", "json", "--db", url)
        assert result.returncode == 0, (args, result.stderr)
        assert json.loads(result.stdout), args
    listing = json.loads(dxnn_inprocess("sql", "--list", "--format", "json").stdout)
    assert {"views", "queries"} <= listing.keys() and listing["queries"][0]["query"]
