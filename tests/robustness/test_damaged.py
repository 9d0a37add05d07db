"""Damaged databases, special output files and files both back ends must treat alike (issue 28).

- A SQLite file with a malformed b-tree: `db check`, the reading commands and `resume` say so in
  one line (exit 3), and `resume` refuses before it writes (PRAGMA quick_check when a store is
  opened for writing): the file stays byte for byte.
- Damaged bytes in a JSON column (a hand edit, a bad disk), or bytes that are not UTF-8 in any
  TEXT column: one line naming the row, exit 3, nothing written.
- `export -o` onto a device writes the device (a full one is a fault, exit 3), never replaces
  it with a file; onto a symbolic link, writes the file it points to and keeps the link.
- A genotype whose History text is wider than its column is refused alike on SQLite and
  PostgreSQL.
- `--db PATH`, a bare file path, is that SQLite file (issue 29).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import stat
from pathlib import Path

import pytest

from dxnn_db.store import READ, Store, damaged_json, open_store

DAMAGE = "the SQLite database .* is damaged"


@pytest.fixture(scope="module")
def original(tmp_path_factory) -> Path:
    from tests.conftest import _run_in_process as dxnn  # a module-scoped world

    root = tmp_path_factory.mktemp("damaged")
    path = root / "original.sqlite"
    ran = dxnn(
        "run", "xor", "--name", "xor-1", "--seed", "1", "--max-generations", "2",
        "--progress", "none", "--db", f"sqlite:///{path}",
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    with sqlite3.connect(path) as connection:
        connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    connection.close()
    return path


def _copy(original: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "copy.sqlite"
    shutil.copy(original, copy)
    return copy


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _one_line(result, code: int, expect: str) -> str:
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    import re

    assert re.search(expect, lines[0]), lines[0]
    return lines[0]


def _break_btree(path: Path, table: str) -> None:
    """Overwrite the header of `table`'s root page: SQLite then calls the file malformed."""
    with sqlite3.connect(path) as connection:
        root = connection.execute(
            "SELECT rootpage FROM sqlite_master WHERE name = ?", (table,)
        ).fetchone()[0]
        page_size = connection.execute("PRAGMA page_size").fetchone()[0]
    connection.close()
    with open(path, "r+b") as handle:
        handle.seek((root - 1) * page_size)
        handle.write(b"\xff" * 8)


COMMANDS = [
    ("db", "check"),
    ("list",),
    ("status", "xor-1"),
    ("show", "xor-1"),
    ("resume", "xor-1", "--progress", "none", "--max-generations", "4"),
    ("run", "xor", "--progress", "none", "--max-generations", "1"),
    ("import", "{champion}"),
]


@pytest.mark.parametrize("table", ["agent", "population"])
def test_a_malformed_file_is_named_in_one_line_before_anything_writes(
    original, tmp_path, table, dxnn_inprocess
):
    champion = tmp_path / "champion.json"
    assert (
        dxnn_inprocess(
            "export", "xor-1", "-o", str(champion), "--db", f"sqlite:///{original}"
        ).returncode
        == 0
    )
    path = _copy(original, tmp_path)
    _break_btree(path, table)
    before = _digest(path)
    for command in COMMANDS:
        argv = [part.replace("{champion}", str(champion)) for part in command]
        result = dxnn_inprocess(*argv, "--db", f"sqlite:///{path}")
        _one_line(result, 3, DAMAGE + r".*\.recover")
        assert _digest(path) == before, command
        wal = path.with_name(path.name + "-wal")
        assert not wal.exists() or wal.stat().st_size == 0, command
    # `dxnn sql` meets the damage in its statement: the same line, not an "SQL error" (exit 2).
    read = dxnn_inprocess("sql", f"SELECT * FROM {table}", "--db", f"sqlite:///{path}")
    _one_line(read, 3, DAMAGE + r" \(database disk image is malformed\).*\.recover")
    assert _digest(path) == before


def test_quick_check_names_the_damage_in_one_line(original, tmp_path):
    path = _copy(original, tmp_path)
    store = open_store(f"sqlite:///{path}")
    assert store.damage() is None and damaged_json(store) is None
    store.dispose()
    _break_btree(path, "synapse")
    reader = Store(f"sqlite:///{path}", READ)
    problem = reader.damage()
    reader.dispose()
    assert problem is not None and "Page" in problem and "***" not in problem, problem


def test_damaged_json_in_a_row_is_named_in_one_line(original, tmp_path, dxnn_inprocess):
    path = _copy(original, tmp_path)
    with sqlite3.connect(path) as connection:
        connection.execute("UPDATE population SET config = substr(config, 1, 30) || 'zz'")
        identifier = connection.execute("SELECT id FROM population").fetchone()[0]
    connection.close()
    before = _digest(path)
    expect = rf"is damaged.*population {identifier}'s config is not valid JSON"
    for command in COMMANDS[:5]:
        _one_line(dxnn_inprocess(*command, "--db", f"sqlite:///{path}"), 3, expect)
        assert _digest(path) == before, command


# Every command that reads a population's rows, the writing ones included: none writes.
READERS_AND_WRITERS = [
    *COMMANDS[:5],
    ("export", "xor-1", "-o", "{out}/champion.json"),
    ("report", "xor-1", "-o", "{out}/report"),
    ("delete", "xor-1", "--yes"),
    ("rename", "xor-1", "xor-2"),
]


@pytest.mark.parametrize(
    ("table", "column", "named"),
    [
        ("population", "config", "population {id}'s config"),
        ("neuron", "activation", "neuron {id}'s activation"),
        # A column no invariant reads: `db check` still finds it.
        ("mutation", "operator", "mutation {id}'s operator"),
    ],
)
def test_text_that_is_not_utf8_is_named_in_one_line(
    original, tmp_path, table, column, named, dxnn_inprocess
):
    """Bytes that are not UTF-8 in a TEXT column (SQLite stores them; Python's sqlite3 cannot
    read them back): a damaged database, named by its row, exit 3, nothing written."""
    path = _copy(original, tmp_path)
    with sqlite3.connect(path) as connection:
        identifier = connection.execute(f"SELECT max(id) FROM {table}").fetchone()[0]
        connection.execute(
            f"UPDATE {table} SET {column} = CAST(X'7B22FF' AS TEXT) WHERE id = ?", (identifier,)
        )
    connection.close()
    before = _digest(path)
    expect = rf"{DAMAGE}: {named.format(id=identifier)} is not valid UTF-8 text"
    commands = READERS_AND_WRITERS if table == "population" else [("db", "check")]
    commands = [*commands, ("sql", f"SELECT {column} FROM {table}")]
    for command in commands:
        argv = [part.replace("{out}", str(tmp_path)) for part in command]
        _one_line(dxnn_inprocess(*argv, "--db", f"sqlite:///{path}"), 3, expect)
        assert _digest(path) == before, command
    assert not (tmp_path / "champion.json").exists()


@pytest.fixture
def exported(original, dxnn_inprocess):
    return lambda output: dxnn_inprocess(
        "export", "xor-1", "-o", output, "--db", f"sqlite:///{original}"
    )


def _device(path: Path, minor: int) -> Path:
    """A character device like /dev/full (minor 7) or /dev/null (3), of the test's own: the code
    before the fix replaced the device it was given with a file."""
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, minor))
    except PermissionError:
        if os.environ.get("CI"):
            raise
        pytest.skip("making a device node needs root")
    return path


def test_export_onto_a_device_writes_the_device_and_a_full_one_is_a_fault(exported, tmp_path):
    full = _device(tmp_path / "full", 7)
    _one_line(exported(str(full)), 3, rf"cannot write {full}: No space left on device")
    assert stat.S_ISCHR(full.stat().st_mode)
    null = _device(tmp_path / "null", 3)
    result = exported(str(null))
    assert result.returncode == 0, result.stderr
    assert stat.S_ISCHR(null.stat().st_mode)
    assert not list(tmp_path.glob("*.tmp"))


def test_export_through_a_symlink_writes_its_target_and_keeps_the_link(exported, tmp_path):
    target = tmp_path / "real.json"
    link = tmp_path / "link.json"
    link.symlink_to(target)
    result = exported(str(link))
    assert result.returncode == 0, result.stderr
    assert link.is_symlink() and json.loads(target.read_text())["format"] == "dxnn-genotype"
    assert not list(tmp_path.glob("*.tmp"))
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "no" / "such" / "x.json")
    _one_line(exported(str(dangling)), 2, r"directory .*no/such does not exist")
    assert dangling.is_symlink()


def test_two_writers_of_one_output_never_share_a_temporary_file(tmp_path, monkeypatch):
    """Each process writes its own TARGET.PID.tmp (it was TARGET.tmp for all: another export of
    the same target meanwhile overwrote, then renamed away, this one's temporary file)."""
    from dxnn_db import portable

    target = tmp_path / "out.json"
    temporaries = []
    rename = Path.replace

    def replace(self, other):
        temporaries.append(self.name)
        if len(temporaries) == 1:  # another process writes the same target, whole, meanwhile
            monkeypatch.setattr(portable.os, "getpid", lambda: 99999)
            portable.write_output(target, "second\n")
        return rename(self, other)

    monkeypatch.setattr(Path, "replace", replace)
    portable.write_output(target, "first\n")
    assert target.read_text() == "first\n"  # the last rename wins, whole
    assert len(set(temporaries)) == 2 and temporaries[1] == "out.json.99999.tmp", temporaries
    assert not list(tmp_path.glob("*.tmp"))


def test_a_long_history_text_is_refused_alike_on_both_back_ends(
    original, db_url, tmp_path, dxnn_inprocess
):
    champion = tmp_path / "champion.json"
    assert (
        dxnn_inprocess(
            "export", "xor-1", "-o", str(champion), "--db", f"sqlite:///{original}"
        ).returncode
        == 0
    )
    document = json.loads(champion.read_text())
    document["history"] = [{"generation": 0, "operator": "add_neuron", "element": "x" * 65}]
    champion.write_text(json.dumps(document))
    open_store(db_url).dispose()
    before = _content(db_url)
    _one_line(
        dxnn_inprocess("import", str(champion), "--db", db_url),
        2,
        r"history\[0\]\.element must be at most 64 characters, got 65",
    )
    assert _content(db_url) == before


def _content(url: str) -> str:
    """The database's content: the SQLite file's bytes, or PostgreSQL's pg_dump."""
    if url.startswith("sqlite"):
        return _digest(Path(url.removeprefix("sqlite:///")))
    import subprocess

    dump = subprocess.run(
        ["pg_dump", "--no-owner", url.replace("postgresql+psycopg://", "postgresql://")],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    # pg_dump's \restrict lines carry a random key of each dump's own.
    kept = [
        line for line in dump.splitlines() if not line.startswith(("\\restrict", "\\unrestrict"))
    ]
    return hashlib.sha256("\n".join(kept).encode()).hexdigest()


def test_a_bare_path_is_that_sqlite_file(tmp_path, dxnn_inprocess, monkeypatch):
    monkeypatch.chdir(tmp_path)
    made = dxnn_inprocess("init", "xor", "--name", "here", "--db", "sub.sqlite")
    assert made.returncode == 0 and (tmp_path / "sub.sqlite").is_file(), made.stderr
    absolute = dxnn_inprocess("list", "--format", "json", "--db", str(tmp_path / "sub.sqlite"))
    assert absolute.returncode == 0, absolute.stderr
    assert [p["name"] for p in json.loads(absolute.stdout)] == ["here"]
