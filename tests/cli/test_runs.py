"""`dxnn run`, `resume`, `status`, `list`, `config` as a user runs them."""

from __future__ import annotations

import json

RUN = ["--seed", "7", "--set", "population_size=6", "--max-generations", "4"]


def test_run_shows_progress_and_names_the_champion(dxnn, sqlite_url):
    result = dxnn("run", "xor", *RUN, "--db", sqlite_url)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "population xor-1: xor" in out  # the next free name
    assert "generation   0  evaluations" in out and "diversity" in out
    assert "champion xor-1/" in out and "dxnn show xor-1/" in out and "--tuples" in out
    champion = out.split("champion xor-1/")[1].split(":")[0]
    status = json.loads(dxnn("status", "xor-1", "--format", "json", "--db", sqlite_url).stdout)
    assert status["champion"] == f"xor-1/{champion}"
    assert status["stage"] == "done" and status["outcome"] in ("solved", "max_generations")
    assert status["config"]["population_size"] == 6 and status["config"]["max_generations"] == 4
    assert [g["generation"] for g in status["generations"]] == list(
        range(len(status["generations"]))
    )
    assert dxnn("run", "xor", *RUN, "--db", sqlite_url).stdout.startswith("population xor-2")


def test_jsonl_progress_is_one_event_per_line(dxnn, sqlite_url):
    result = dxnn("run", "xor", *RUN, "--progress", "jsonl", "--db", sqlite_url)
    events = [json.loads(line) for line in result.stdout.splitlines()]
    kinds = [e["event"] for e in events]
    assert kinds[-1] == "done" and "generation" in kinds and "tuned" in kinds
    generations = [e for e in events if e["event"] == "generation"]
    assert all(
        {"evaluations", "best_fitness", "champion_neurons", "diversity"} <= e.keys()
        for e in generations
    )


def test_status_list_and_resume_of_a_finished_run(dxnn, sqlite_url):
    assert (
        dxnn(
            "run", "xor", "--name", "mine", *RUN, "--progress", "none", "--db", sqlite_url
        ).returncode
        == 0
    )
    listing = dxnn("list", "--db", sqlite_url)
    assert "mine" in listing.stdout
    rows = json.loads(dxnn("status", "--format", "json", "--db", sqlite_url).stdout)
    assert [r["name"] for r in rows] == ["mine"] and rows[0]["running"] is None
    resumed = dxnn("resume", "mine", "--db", sqlite_url)
    assert resumed.returncode == 0 and "is finished" in resumed.stdout
    jsonl = dxnn("resume", "mine", "--progress", "jsonl", "--db", sqlite_url)
    [line] = jsonl.stdout.splitlines()  # only JSON, for a jsonl reader: the run's final event
    done = json.loads(line)
    assert done["event"] == "done" and done["population"] == "mine"
    assert done["outcome"] == rows[0]["outcome"] and done["evaluations"] == rows[0]["evaluations"]
    table = dxnn("status", "mine", "--db", sqlite_url)
    assert table.returncode == 0 and "configuration: population_size=6" in table.stdout


def test_unknown_population_and_bad_arguments_are_one_line(dxnn, sqlite_store, sqlite_url):
    sqlite_store.dispose()  # the database exists (a missing one is its own error)
    for arguments in (["resume", "nobody"], ["status", "nobody"], ["show", "nobody/3"]):
        result = dxnn(*arguments, "--db", sqlite_url)
        assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
        assert "no population named 'nobody'" in result.stderr
    result = dxnn("run", "nonsense", "--db", sqlite_url)
    assert result.returncode == 2 and "unknown scape 'nonsense'" in result.stderr
    result = dxnn("run", "xor", "--max-generations", "0", "--db", sqlite_url)
    assert result.returncode == 2 and "Traceback" not in result.stderr


def test_config_prints_what_a_run_would_use(dxnn, tmp_path):
    result = dxnn("config", "dpb-nv", "--set", "scape.variant=neat")
    assert result.returncode == 0
    assert "base_max_mistakes = 20" in result.stdout and 'variant = "neat"' in result.stdout
    (tmp_path / "c.toml").write_text(result.stdout)
    again = dxnn("config", "dpb-nv", "--config", str(tmp_path / "c.toml"))
    assert again.stdout == result.stdout


def test_the_first_list_in_a_new_folder_says_there_is_nothing_yet(tmp_path, monkeypatch):
    """No --db, no $DXNN_DB and no dxnn.sqlite here: nothing to list, and no file is made."""
    from conftest import _run_in_process

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DXNN_DB", raising=False)
    listed = _run_in_process("list")
    assert listed.returncode == 0, listed.stderr
    assert "no populations yet" in listed.stdout and "dxnn run xor" in listed.stdout
    assert _run_in_process("list", "--format", "json").stdout.strip() == "[]"
    assert list(tmp_path.iterdir()) == []
