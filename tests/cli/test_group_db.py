"""`dxnn --db URL COMMAND …` means what `dxnn COMMAND … --db URL` does."""

from __future__ import annotations

import os

from dxnn_db.cli.main import _command_of


def test_the_db_before_the_command_is_the_commands_db(sqlite_url, dxnn_inprocess, monkeypatch):
    monkeypatch.delenv("DXNN_DB", raising=False)
    made = dxnn_inprocess("--db", sqlite_url, "init", "xor", "--name", "p", "--seed", "1")
    assert made.returncode == 0, made.stderr
    before = dxnn_inprocess("--db", sqlite_url, "list")
    after = dxnn_inprocess("list", "--db", sqlite_url)
    assert before.returncode == after.returncode == 0, before.stderr
    assert before.stdout == after.stdout and "p " in before.stdout
    assert dxnn_inprocess(f"--db={sqlite_url}", "status", "p").returncode == 0
    assert "DXNN_DB" not in os.environ  # for that one command only
    # the command's own --db wins
    other = dxnn_inprocess("--db", "sqlite:///no/such/file.sqlite", "list", "--db", sqlite_url)
    assert other.returncode == 0 and other.stdout == before.stdout


def test_the_command_is_found_after_the_group_db():
    assert _command_of(["--db", "postgresql://h/d", "worker", "--processes", "2"]) == "worker"
    assert _command_of(["--db=sqlite:///x", "list"]) == "list"
    assert _command_of(["list", "--db", "x"]) == "list"
