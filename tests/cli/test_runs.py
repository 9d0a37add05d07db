"""`dxnn run`, `resume`, `status`, `list`, `config` as a user runs them."""

from __future__ import annotations

import json
import sys

import pytest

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


def test_a_predators_vs_prey_run_ends_naming_both_champions(dxnn_inprocess, sqlite_url):
    small = ["--set", "population_size=3", "--set", "scape.world={max_age = 800}"]
    run = dxnn_inprocess(
        "run", "flatland-predprey", "--name", "pp", "--seed", "3", *small,
        "--max-evaluations", "600", "--progress", "none", "--db", sqlite_url,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    status = json.loads(
        dxnn_inprocess("status", "pp", "--format", "json", "--db", sqlite_url).stdout
    )
    lines = run.stdout.splitlines()
    for each in status["species"]:  # the rule of `dxnn status`, which a test checks on the rows
        fitness, neurons = each["champion fitness"], each["champion neurons"]
        assert (
            f"champion {each['champion']} ({each['species']}): fitness {fitness:.6g}, "
            f"{neurons} neurons" in lines
        ), run.stdout
    assert [each["species"] for each in status["species"]] == ["prey", "predator"]


def test_a_generation_limit_on_a_steady_state_run_is_refused(dxnn_inprocess, tmp_path):
    """Flatland has no generations: a --max-generations (or max_generations from --set or a
    config file) would be ignored, so `dxnn run` and `dxnn init` refuse it in one line, exit 2,
    nothing stored; the scape's own value (1, which `dxnn config` prints) passes."""
    url = f"sqlite:///{tmp_path / 'f.sqlite'}"
    (tmp_path / "g.toml").write_text("max_generations = 7\n")
    for given, origin in (
        (["--max-generations", "5"], "--max-generations 5"),
        (["--set", "max_generations=5"], "--set max_generations=5"),
        (["--config", str(tmp_path / "g.toml")], f"max_generations in {tmp_path / 'g.toml'}"),
    ):
        for command in ("run", "init"):
            if command == "init" and given[0] == "--max-generations":
                continue  # init has no such option
            result = dxnn_inprocess(command, "flatland-food", *given, "--db", url)
            assert result.returncode == 2, result.stdout + result.stderr
            assert result.stderr.splitlines() == [
                f"error: flatland-food evolves steady-state, with no generations: {origin} would "
                "not stop it; limit the run with --max-evaluations N (each life is one evaluation)"
            ]
            assert not (tmp_path / "f.sqlite").exists()
    printed = dxnn_inprocess("config", "flatland-food").stdout
    assert "max_generations = 1" in printed
    (tmp_path / "c.toml").write_text(printed)
    made = dxnn_inprocess(
        "init", "flatland-food", "--name", "ff", "--config", str(tmp_path / "c.toml"), "--db", url
    )
    assert made.returncode == 0, made.stderr
    resumed = dxnn_inprocess("resume", "ff", "--max-generations", "5", "--db", url)
    assert resumed.returncode == 2 and resumed.stdout == ""
    assert "--max-generations 5 would not stop it" in resumed.stderr
    help_text = dxnn_inprocess("run", "--help").stdout
    assert "refused on a steady-state flatland-* run" in " ".join(help_text.split())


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


def test_status_in_a_new_folder_says_there_is_nothing_yet(tmp_path, monkeypatch):
    """`dxnn status` where nothing has run: the line `dxnn list` prints, exit 0, no file made;
    `dxnn status NAME` there is one line naming the missing database, exit 2."""
    from conftest import _run_in_process

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DXNN_DB", raising=False)
    listed = _run_in_process("list")
    shown = _run_in_process("status")
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout == listed.stdout and shown.stdout.startswith("no populations yet")
    assert shown.stderr == ""
    assert _run_in_process("status", "--format", "json").stdout.strip() == "[]"
    named = _run_in_process("status", "xor-1")
    assert named.returncode == 2 and named.stdout == ""
    assert named.stderr.splitlines() == [
        "error: no population named 'xor-1': there is no dxnn.sqlite here (no --db, no "
        "$DXNN_DB): run from the folder of your runs, or give --db"
    ]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(sys.platform == "win32", reason="pseudo-terminals are POSIX")
def test_ctrl_c_on_a_terminal_says_nothing_is_lost_after_the_live_view(tmp_path):
    """On a terminal (the live view), Ctrl-C ends the view, then prints the one line that says how
    to continue; the run resumes."""
    import os
    import signal
    import time

    from terminal import on_a_terminal

    url = f"sqlite:///{tmp_path / 'c.sqlite'}"
    shown_at: list[float] = []  # when the live view was first seen (its title)
    sent: list[bool] = []

    def ctrl_c_a_second_after_the_view(seen: bytes, process, _type) -> None:
        if not shown_at and b"generations" in seen:
            shown_at.append(time.monotonic())
        if not sent and shown_at and time.monotonic() > shown_at[0] + 1.0:
            os.killpg(process.pid, signal.SIGINT)  # what the terminal's Ctrl-C sends
            sent.append(True)

    # XOR with every weight clamped to ±1e-6 answers ~0 to every pattern and is never solved:
    # the run is still going at the Ctrl-C, however fast the machine (a solvable run ended
    # before it once, and the Ctrl-C then fell on the final table).
    never_done = ["--set", "weight_clamp=1e-6", "--max-generations", "100000"]
    status, shown = on_a_terminal(
        ["run", "xor", "--name", "c", "--seed", "3", *never_done, "--db", url],
        ctrl_c_a_second_after_the_view,
    )
    assert sent, shown
    assert status == 130, shown
    assert "interrupted; nothing is lost: continue with `dxnn resume c" in shown, shown


def test_the_live_view_ends_with_every_generation_once(monkeypatch):
    """The live view shows what fits the terminal while the run goes, and when it ends the whole
    table, once (not a last frame of 12 generations, nor a frame drawn twice)."""
    import io

    from rich.console import Console

    from dxnn_db.cli import runs
    from dxnn_db.events import Generation

    screen = io.StringIO()
    terminal = Console(file=screen, force_terminal=True, width=100, height=20)
    monkeypatch.setattr(runs, "console", lambda: terminal)
    with runs._Progress("live", 10_000, 100) as show:
        for g in range(30):
            show(
                Generation(
                    population="p",
                    generation=g,
                    evaluations=100 * (g + 1),
                    best_fitness=g / 10,
                    mean_fitness=0.0,
                    champion=g,
                    champion_neurons=1,
                    mean_neurons=1.0,
                    diversity=1,
                    solved=False,
                    outcome=None,
                )
            )
        assert len(show._table().rows) == 20 - 8  # what fits below the title, header, borders
    final = screen.getvalue().rsplit("\x1b[?25h", 1)[-1]  # after the live view ended
    assert [f"{100 * (g + 1):,}" in final for g in range(30)] == [True] * 30
    assert final.count("max 10,000 evaluations") == 1
