"""Faults of the machine (docs/reliability.md, "Faults of the machine"), each reproduced for real:
a read-only file (chattr +i) and a read-only filesystem (a read-only bind mount), a full disk (a
small tmpfs, filled mid-run), the PostgreSQL server stopped mid-run (a throwaway server), SIGTERM
and SIGHUP, a mistyped database path, and `kill -9` before a run's first commit.

Each asserts the exit status (2 for the user's mistake, 3 for a fault, 128 + N for signal N),
exactly one line on stderr and no traceback; a refused command leaves the database file
byte-identical, and a run stopped by a fault passes `dxnn db check` and resumes, once the fault is
cleared, to exactly the rows of an uninterrupted run (tests/run_snapshot.py).
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import interrupting
import pytest
from distributed.conftest import PrivateServer
from run_snapshot import snapshot
from sqlalchemy import create_engine, inspect
from sqlalchemy.pool import NullPool

from dxnn_db.store import open_store

RUN = ["--seed", "3", "--set", "population_size=6", "--max-generations", "4"]
# Seconds a run sleeps inside its selection and mutation transactions after saying so: the fault
# lands while the run is busy, not after it ended.
PAUSE = "0.05"
WATCHDOG_SECONDS = 90
READING = [  # every reading command, on population "p" (`dxnn init` makes it)
    ["list"],
    ["status"],
    ["status", "p"],
    ["show", "p/0"],
    ["show", "p/0", "--tuples"],
    ["lineage", "p/0"],
    ["sql", "SELECT count(*) FROM agent"],
    ["db", "check"],
    ["db", "current"],
]


# --- helpers ---------------------------------------------------------------------------------


def _one_line(result, status: int, *words: str) -> str:
    """The command ended with `status` and exactly one line on stderr holding `words`."""
    assert result.returncode == status, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.endswith("\n"), result.stderr
    for word in words:
        assert word in result.stderr, result.stderr
    return result.stderr


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _url(path: Path) -> str:
    return f"sqlite:///{path}"


def _mount(*arguments: str) -> None:
    done = subprocess.run(["mount", *arguments], capture_output=True, text=True)
    if done.returncode != 0:
        message = f"cannot mount ({done.stderr.strip()}): these fault tests need root"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def _unmount(path: Path) -> None:
    subprocess.run(["umount", "--lazy", str(path)], capture_output=True)


@pytest.fixture
def tmpfs(tmp_path) -> Iterator[Callable[[str], Path]]:
    """tmpfs(size) -> a directory on a new tmpfs of that size (e.g. "64k"); unmounted after."""
    mounted: list[Path] = []

    def mount(size: str) -> Path:
        directory = tmp_path / f"tmpfs-{len(mounted)}"
        directory.mkdir()
        _mount("-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(directory))
        mounted.append(directory)
        return directory

    yield mount
    for directory in mounted:
        _unmount(directory)


@pytest.fixture
def read_only_view(tmp_path) -> Iterator[Callable[[Path], Path]]:
    """read_only_view(directory) -> the same directory through a read-only bind mount."""
    mounted: list[Path] = []

    def view(directory: Path) -> Path:
        target = tmp_path / f"ro-{len(mounted)}"
        target.mkdir()
        _mount("--bind", str(directory), str(target))
        mounted.append(target)
        _mount("-o", "remount,bind,ro", str(target))
        return target

    yield view
    for target in mounted:
        _unmount(target)


@pytest.fixture
def immutable() -> Iterator[Callable[[Path], None]]:
    """immutable(path): chattr +i (even root cannot write it); undone after the test."""
    marked: list[Path] = []

    def mark(path: Path) -> None:
        subprocess.run(["chattr", "+i", str(path)], check=True, capture_output=True)
        marked.append(path)

    yield mark
    for path in marked:
        subprocess.run(["chattr", "-i", str(path)], capture_output=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The rows of the uninterrupted run every faulted run must end as."""
    from dxnn_db.cli.main import main

    url = _url(tmp_path_factory.mktemp("reference") / "reference.sqlite")
    assert main(["run", "xor", "--name", "x", *RUN, "--progress", "none", "--db", url]) == 0
    store = open_store(url)
    rows = snapshot(store, "x")
    store.dispose()
    return rows


@pytest.fixture(scope="module")
def server() -> Iterator[PrivateServer]:
    """A throwaway PostgreSQL server the tests may stop and start (tests/distributed/conftest)."""
    private = PrivateServer()
    try:
        yield private
    finally:
        private.destroy()


@pytest.fixture
def server_url(server) -> Iterator[str]:
    """A fresh database on the throwaway server (which is running)."""
    import uuid

    from sqlalchemy import text

    name = f"faults_{uuid.uuid4().hex[:12]}"
    admin = create_engine(  # no pooled connection: the server restarts in between
        server.url.replace("postgresql://", "postgresql+psycopg://"),
        isolation_level="AUTOCOMMIT",
        poolclass=NullPool,
    )
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    yield server.url.rsplit("/", 1)[0] + f"/{name}"
    with admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    admin.dispose()


def _start_run(url: str, *options: str) -> subprocess.Popen:
    return interrupting.start(
        ["run", "xor", "--name", "x", *RUN, *options, "--db", url], pause=PAUSE
    )


def _at_event(process: subprocess.Popen, kind: str | Callable[[], bool], then: Callable[[], None]):
    """Call `then` at the run's first `kind` event of generation >= 1 (or, for a function, once
    it returns true); the finished process's CompletedProcess. None of the process group may
    outlive it."""
    if callable(kind):
        watched = interrupting.watch(process, then, poll=kind, watchdog=WATCHDOG_SECONDS)
    else:
        at = lambda e: e["event"] == kind and e.get("generation", 0) >= 1  # noqa: E731
        watched = interrupting.watch(process, then, at=at, watchdog=WATCHDOG_SECONDS)
    time.sleep(0.5)  # a helper ended with the run has gone by now
    left = [pid for pid in _group(process.pid) if pid != process.pid]
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)  # whatever of the group is left
    assert watched.fired, f"the run ended before its first {kind!r} event: {watched.stderr}"
    assert not watched.killed, f"the watchdog ended a hung run: {watched.stderr}"
    assert left == [], f"processes of the run outlived it: {left}"
    return subprocess.CompletedProcess(process.args, watched.returncode, "", watched.stderr)


def _group(group: int) -> list[int]:
    """The living processes of a process group (zombies aside)."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if fields[0] not in ("Z", "X") and int(fields[2]) == group:
                members.append(int(stat.parent.name))
    return members


def _resumed_as_uninterrupted(dxnn_inprocess, url: str, reference: dict) -> None:
    """`dxnn db check` passes, and `dxnn resume` ends the run as the uninterrupted one (both in
    this process: the fault is over, and the faulted run was a real subprocess)."""
    dxnn = dxnn_inprocess
    check = dxnn("db", "check", "--db", url)
    assert check.returncode == 0, check.stdout + check.stderr
    resumed = dxnn("resume", "x", "--progress", "none", "--db", url)
    assert resumed.returncode == 0, resumed.stderr
    store = open_store(url)
    try:
        assert snapshot(store, "x") == reference
    finally:
        store.dispose()


# --- read-only files and filesystems ---------------------------------------------------------


def _made(dxnn_inprocess, directory: Path) -> tuple[Path, Path]:
    """A database holding population "p" (seed agents only), and p/0 exported beside it."""
    directory.mkdir(exist_ok=True)
    database = directory / "runs.sqlite"
    made = dxnn_inprocess("init", "xor", "--name", "p", "--seed", "1", "--db", _url(database))
    assert made.returncode == 0, made.stderr
    genotype = directory.parent / "p0.json"
    exported = dxnn_inprocess("export", "p/0", "-o", str(genotype), "--db", _url(database))
    assert exported.returncode == 0, exported.stderr
    return database, genotype


def _without_empty_wal(database: Path) -> None:
    """Remove the empty -wal and the -shm a read-only connection leaves (it may not delete them);
    the file stays in WAL mode."""
    wal = database.with_name(database.name + "-wal")
    assert not wal.exists() or wal.stat().st_size == 0
    wal.unlink(missing_ok=True)
    database.with_name(database.name + "-shm").unlink(missing_ok=True)
    assert database.read_bytes()[18:20] == b"\x02\x02"  # the header's WAL-mode versions


def _writes(database: Path, genotype: Path) -> list[list[str]]:
    url = _url(database)
    return [
        ["run", "xor", "--name", "more", "--db", url],
        ["init", "xor", "--name", "more", "--db", url],
        ["import", str(genotype), "--db", url],
        ["resume", "p", "--db", url],
    ]


def test_a_read_only_filesystem_reads_and_refuses_writes_in_one_line(
    tmp_path, dxnn_inprocess, read_only_view
):
    database, genotype = _made(dxnn_inprocess, tmp_path / "db")
    _without_empty_wal(database)  # a WAL-mode file alone, as a copied or archived one is:
    before = _digest(database)
    view = read_only_view(database.parent) / database.name  # SQLite cannot make its -shm there
    outputs = [
        ["export", "p/0", "-o", str(tmp_path / "out.json")],
        ["export-phylogeny", "p", "-o", str(tmp_path / "tree.csv")],
        ["report", "p", "-o", str(tmp_path / "report")],
    ]
    for command in READING + outputs:
        result = dxnn_inprocess(*command, "--db", _url(view))
        assert result.returncode == 0, (command, result.stderr)
        assert result.stderr == "", (command, result.stderr)
    assert "p/0" in dxnn_inprocess("show", "p/0", "--db", _url(view)).stdout
    for command in _writes(view, genotype):
        _one_line(dxnn_inprocess(*command), 3, "read-only filesystem", "nothing was changed")
    assert _digest(database) == before
    assert sorted(os.listdir(database.parent)) == ["runs.sqlite"]


def test_a_read_only_file_reads_and_refuses_writes_in_one_line(
    tmp_path, dxnn, dxnn_inprocess, immutable
):
    database, genotype = _made(dxnn_inprocess, tmp_path / "db")
    before = _digest(database)
    immutable(database)
    for command in READING:
        result = dxnn_inprocess(*command, "--db", _url(database))
        assert result.returncode == 0 and result.stderr == "", (command, result.stderr)
    for command in _writes(database, genotype):
        _one_line(dxnn_inprocess(*command), 3, "the file is read-only", "chattr -i")
    # Through the real command too: before the fix this was a 75-line traceback.
    _one_line(dxnn(*_writes(database, genotype)[0]), 3, "cannot write SQLite database")
    assert _digest(database) == before


def test_a_read_only_filesystem_whose_wal_holds_commits_is_refused_not_shown_stale(
    tmp_path, dxnn_inprocess, read_only_view
):
    """immutable=1 would ignore the -wal: the commits in it must not silently disappear."""
    database, _ = _made(dxnn_inprocess, tmp_path / "db")
    _without_empty_wal(database)
    copy = tmp_path / "copy"
    copy.mkdir()
    holder = sqlite3.connect(database)  # while it is open the WAL is not folded into the file
    holder.execute("PRAGMA wal_autocheckpoint = 0")
    holder.execute("UPDATE population SET name = 'renamed'")
    holder.commit()
    for suffix in ("", "-wal"):
        source = database.with_name(database.name + suffix)
        (copy / source.name).write_bytes(source.read_bytes())
    holder.close()
    view = read_only_view(copy) / "runs.sqlite"
    for command in (["list"], ["sql", "SELECT name FROM population"]):
        _one_line(dxnn_inprocess(*command, "--db", _url(view)), 3, "holds commits", "-wal")


def test_a_write_lock_held_past_the_busy_timeout_is_one_line(
    sqlite_store, sqlite_url, dxnn_inprocess, monkeypatch
):
    """Another process keeping SQLite's write lock longer than the busy timeout (60 s; 0.2 s
    here) is a fault of the environment, not a traceback."""
    import dxnn_db.store

    sqlite_store.dispose()
    monkeypatch.setattr(dxnn_db.store.engines, "SQLITE_BUSY_TIMEOUT_MS", 200)
    holder = sqlite3.connect(sqlite_url.removeprefix("sqlite:///"), isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        result = dxnn_inprocess("init", "xor", "--name", "p", "--db", sqlite_url)
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    _one_line(result, 3, "stayed locked by another process", "give the same command again")
    assert dxnn_inprocess("init", "xor", "--name", "p", "--db", sqlite_url).returncode == 0


# --- a mistyped path --------------------------------------------------------------------------


def test_commands_other_than_the_creating_ones_never_create_a_database(
    tmp_path, dxnn_inprocess, dxnn
):
    typo = tmp_path / "typo.sqlite"
    commands = [
        *READING,
        ["export", "p/0", "-o", str(tmp_path / "x.json")],
        ["export-phylogeny", "p", "-o", str(tmp_path / "x.csv")],
        ["resume", "p"],
        ["db", "downgrade", "0001"],
        ["worker"],  # it refuses SQLite (no job queue), and makes no file first
    ]
    for command in commands:
        words = {  # `dxnn sql` has always had its own line for this, `worker` its own
            "sql": ["no SQLite database at", "reads existing databases only"],
            "worker": ["needs a PostgreSQL database"],
        }.get(command[0], ["there is no such file", "create it with `dxnn db upgrade --db"])
        _one_line(dxnn_inprocess(*command, "--db", _url(typo)), 2, str(typo), *words)
        assert sorted(os.listdir(tmp_path)) == [], command
    _one_line(dxnn("list", "--db", _url(typo)), 2, "no such file")
    assert not typo.exists()


@pytest.mark.postgres
def test_reading_commands_leave_an_empty_postgresql_database_empty(postgres_url, dxnn_inprocess):
    for command in (["list"], ["status", "p"], ["db", "check"], ["resume", "p"]):
        _one_line(dxnn_inprocess(*command, "--db", postgres_url), 2, "holds no dxnn database")
    engine = create_engine(postgres_url.replace("postgresql://", "postgresql+psycopg://"))
    with engine.connect() as connection:
        assert inspect(connection).get_table_names() == []
    engine.dispose()


# --- a full disk ------------------------------------------------------------------------------


def _fill(directory: Path) -> Path:
    """Take every free byte of the filesystem holding `directory`."""
    filler = directory / "filler"
    chunk = b"\0" * 65536
    with open(filler, "wb", buffering=0) as file:
        with contextlib.suppress(OSError):
            while True:
                file.write(chunk)
        with contextlib.suppress(OSError):  # the last pages
            while True:
                file.write(b"\0" * 512)
    return filler


def test_a_disk_full_mid_run_is_one_line_and_resumes_identically(tmpfs, dxnn_inprocess, reference):
    directory = tmpfs("8m")
    url = _url(directory / "runs.sqlite")
    filler: list[Path] = []
    result = _at_event(_start_run(url), "selected", lambda: filler.append(_fill(directory)))
    _one_line(
        result, 3, "the disk is full", "nothing committed is lost", f"dxnn resume x --db {url}"
    )
    check = dxnn_inprocess("db", "check", "--db", url)  # while the disk is still full
    assert check.returncode == 0, check.stdout + check.stderr
    filler[0].unlink()  # space freed
    _resumed_as_uninterrupted(dxnn_inprocess, url, reference)


# A run whose rows outweigh the schema's 217 KB: 420 KB when finished.
SMALL_DISK_RUN = ["--seed", "3", "--set", "population_size=80", "--max-generations", "5"]


def test_a_disk_smaller_than_twice_the_database_is_enough_and_a_fault_on_it_clears(
    tmpfs, tmp_path, dxnn_inprocess
):
    """Issue 28: on a disk smaller than twice the finished database the write-ahead log grew to
    the whole disk (SQLite folds it into the main file only at 4 MB), and `resume` after space
    was freed failed again. Now the log is folded early on a small disk, and a log a fault left
    larger than that is folded by the first writer after space is freed."""
    finished = tmp_path / "finished.sqlite"
    run = ["run", "xor", "--name", "x", *SMALL_DISK_RUN, "--progress", "none"]
    assert dxnn_inprocess(*run, "--db", _url(finished)).returncode == 0
    store = open_store(_url(finished))
    reference = snapshot(store, "x")
    store.dispose()
    size = finished.stat().st_size  # every page in the main file: the run closed it
    disk = f"{int(1.9 * size) // 1024}k"
    # Enough: the same run on a disk 1.9 times its size.
    directory = tmpfs(disk)
    url = _url(directory / "runs.sqlite")
    result = dxnn_inprocess(*run, "--db", url)
    assert result.returncode == 0, result.stderr
    # And a disk filled mid-run: once the filler is gone, `resume` ends the run as uninterrupted.
    directory = tmpfs(disk)
    url = _url(directory / "runs.sqlite")
    process = interrupting.start([*run[:-2], "--db", url], pause=PAUSE)
    filler: list[Path] = []
    result = _at_event(process, "selected", lambda: filler.append(_fill(directory)))
    _one_line(result, 3, "the disk is full", f"dxnn resume x --db {url}")
    filler[0].unlink()  # space freed: the disk is the database's again
    resumed = dxnn_inprocess("resume", "x", "--progress", "none", "--db", url)
    assert resumed.returncode == 0, resumed.stderr
    store = open_store(url)
    try:
        assert snapshot(store, "x") == reference
    finally:
        store.dispose()


def test_a_disk_too_small_for_the_schema_leaves_nothing_behind(tmpfs, dxnn_inprocess):
    directory = tmpfs("64k")
    url = _url(directory / "runs.sqlite")
    result = dxnn_inprocess("run", "xor", "--db", url)
    _one_line(result, 3, "the disk is full", "give the same command again")
    assert os.listdir(directory) == []  # not even an empty file
    _mount("-o", "remount,size=4m", str(directory))  # space freed
    assert dxnn_inprocess("init", "xor", "--name", "p", "--db", url).returncode == 0


def test_a_full_disk_writing_a_file_is_one_line(tmpfs, sqlite_url, dxnn_inprocess):
    assert dxnn_inprocess("init", "xor", "--name", "p", "--db", sqlite_url).returncode == 0
    directory = tmpfs("64k")
    _fill(directory)
    result = dxnn_inprocess("export", "p/0", "-o", str(directory / "p.json"), "--db", sqlite_url)
    _one_line(result, 3, os.strerror(errno.ENOSPC), "nothing stored is lost or changed")
    assert sorted(os.listdir(directory)) == ["filler"]  # no half-written file


# --- the PostgreSQL server going away ----------------------------------------------------------


@pytest.mark.postgres
def test_the_server_stopped_mid_run_is_one_line_and_resumes_identically(
    server, server_url, dxnn_inprocess, reference
):
    result = _at_event(_start_run(server_url), "selected", server.stop)
    try:
        _one_line(result, 3, "lost the database", "nothing committed is lost", "dxnn resume x")
    finally:
        server.start()
    _resumed_as_uninterrupted(dxnn_inprocess, server_url, reference)


@pytest.mark.postgres
@pytest.mark.parametrize(
    "command, target",
    [
        (["run", "xor", "--name", "x", *RUN], "dxnn_db.evolution.initialize.new_population"),
        (["import", "{genotype}", "--population", "y"], "dxnn_db.evolution.transfer.import_agent"),
        (
            ["bench", "dpb", "--task", "dpb-nv", "--runs", "1", "--workers", "1"],
            "dxnn_db.evolution.experiments.prepare",
        ),
    ],
    ids=["run-start-up", "import", "bench"],
)
def test_the_server_stopped_inside_a_command_is_one_line(
    server, server_url, dxnn_inprocess, monkeypatch, tmp_path, command, target
):
    """The server stops inside the command's first write (its transaction open): every path,
    not only a running run, ends in the one line and exit status 3, and nothing is stored."""
    import importlib

    assert dxnn_inprocess("init", "xor", "--name", "p", "--db", server_url).returncode == 0
    genotype = tmp_path / "p0.json"
    assert dxnn_inprocess("export", "p/0", "-o", str(genotype), "--db", server_url).returncode == 0
    module_name, _, attribute = target.rpartition(".")
    module = importlib.import_module(module_name)
    original = getattr(module, attribute)

    def stopping(*args, **kwargs):
        server.stop()
        return original(*args, **kwargs)

    monkeypatch.setattr(module, attribute, stopping)
    arguments = [a.replace("{genotype}", str(genotype)) for a in command]
    try:
        _one_line(dxnn_inprocess(*arguments, "--db", server_url), 3, "lost the database")
    finally:
        server.start()
    monkeypatch.undo()
    listed = dxnn_inprocess("list", "--format", "json", "--db", server_url)
    assert [row["name"] for row in json.loads(listed.stdout)] == ["p"]  # nothing half-stored


# --- signals -----------------------------------------------------------------------------------


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        found += [int(child) for child in (task / "children").read_text().split()]
    return found


@pytest.mark.parametrize(
    "number, workers",
    [(signal.SIGTERM, 1), (signal.SIGHUP, 1), (signal.SIGINT, 1), (signal.SIGTERM, 2)],
    ids=["SIGTERM", "SIGHUP", "SIGINT", "SIGTERM-workers-2"],
)
def test_a_signal_stops_a_run_as_ctrl_c_does_and_it_resumes_identically(
    sqlite_url, dxnn_inprocess, reference, number, workers
):
    process = _start_run(sqlite_url, "--workers", str(workers))
    helpers: list[int] = []

    def send() -> None:
        helpers.extend(_children(process.pid))
        process.send_signal(number)

    result = _at_event(process, "selected", send)
    name = signal.Signals(number).name
    what = "" if number == signal.SIGINT else f" ({name})"
    line = _one_line(result, 128 + number, f"interrupted{what}; nothing is lost: continue with")
    assert line.strip().endswith(f"`dxnn resume x --db {sqlite_url}`"), line
    assert bool(helpers) == (workers > 1), helpers  # (and _at_event: none outlived the run)
    _resumed_as_uninterrupted(dxnn_inprocess, sqlite_url, reference)


@pytest.mark.parametrize("moment", ["starting", "selected"])
def test_ctrl_c_at_a_terminal_reaches_the_helpers_too_and_is_one_line(
    sqlite_url, dxnn_inprocess, reference, moment
):
    """A terminal's Ctrl-C goes to the whole process group: the helpers (spawned, perhaps still
    importing) leave it to the run, which says its one line (they printed tracebacks before)."""
    process = _start_run(sqlite_url, "--workers", "2")

    def stored() -> bool:  # the population is committed: its helpers are starting now
        with contextlib.suppress(sqlite3.Error):  # read-only: never makes the file itself
            database = sqlite3.connect(f"file:{sqlite_url[10:]}?mode=ro", uri=True)
            try:
                return database.execute("SELECT count(*) FROM population").fetchone()[0] > 0
            finally:
                database.close()
        return False

    when = stored if moment == "starting" else moment
    result = _at_event(process, when, lambda: os.killpg(process.pid, signal.SIGINT))
    if result.returncode == 0:
        pytest.fail(f"the run ended before the interrupt: {result.stderr}")
    _one_line(result, 130, "interrupted")
    _resumed_as_uninterrupted(dxnn_inprocess, sqlite_url, reference)


# What the commands raise when interrupted inside code that exec() made from a string.
_INTERRUPTED_IN_EXEC = {
    "command": 'exec("raise KeyboardInterrupt")',  # main() says it, exit 130
    "run": (  # cli/runs.py says it and raises SystemExit(130)
        'try:\n    exec("raise KeyboardInterrupt")\nexcept KeyboardInterrupt:\n'
        "    raise SystemExit(130)"
    ),
}


@pytest.mark.parametrize("where", sorted(_INTERRUPTED_IN_EXEC))
def test_an_interrupt_handled_after_generated_code_still_exits_130(tmp_path, where):
    """CPython kills a `python -m` process with SIGINT at exit (status -2) when a
    KeyboardInterrupt left code run by exec() of a string, even once handled; SQLAlchemy,
    dataclasses and numba generate code that way, so a Ctrl-C landing there (the test above,
    under load, 1 run in 4) lost the 130."""
    body = textwrap.indent(_INTERRUPTED_IN_EXEC[where], "    ")
    (tmp_path / "interrupted").mkdir()
    (tmp_path / "interrupted" / "__main__.py").write_text(
        "\n".join(
            [
                "import sys",
                "from dxnn_db.cli import main as m",
                f"def invoke(context):\n{body}",
                "m.cli.invoke = invoke",
                'sys.exit(m.main(["list"]))',
            ]
        )
    )
    result = subprocess.run(
        [sys.executable, "-m", "interrupted"], cwd=tmp_path, capture_output=True, text=True
    )
    assert result.returncode == 130, result
    assert "Traceback" not in result.stderr


BENCH = ["bench", "dpb", "--task", "dpb-nv", "--runs", "2", "--seed", "4"]
BENCH += ["--set", "population_size=4", "--set", "max_generations=5", "--format", "json"]


def test_sigterm_stops_a_bench_with_its_helpers_and_the_same_command_continues(
    tmp_path, dxnn_inprocess
):
    url = _url(tmp_path / "bench.sqlite")
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", *BENCH, "--workers", "2", "--db", url],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "DXNN_EVENT_PAUSE": PAUSE},
        start_new_session=True,
    )
    helpers: list[int] = []

    def under_way() -> bool:  # a run of the batch past its first generation, none finished
        with (
            contextlib.suppress(sqlite3.Error),
            sqlite3.connect(f"file:{url[10:]}?mode=ro", uri=True) as db,
        ):
            rows = db.execute("SELECT generation, stage FROM population").fetchall()
            return any(g >= 1 for g, _ in rows) and all(stage != "done" for _, stage in rows)
        return False

    def send() -> None:
        helpers.extend(_children(process.pid))
        process.send_signal(signal.SIGTERM)

    result = _at_event(process, under_way, send)
    _one_line(result, 143, "interrupted (SIGTERM); nothing committed is lost", "same command")
    assert helpers, "no helper process was running"
    check = dxnn_inprocess("db", "check", "--db", url)
    assert check.returncode == 0, check.stdout + check.stderr
    again = dxnn_inprocess(*BENCH, "--workers", "1", "--db", url)
    assert again.returncode == 0, again.stderr
    whole = _url(tmp_path / "whole.sqlite")
    uninterrupted = dxnn_inprocess(*BENCH, "--workers", "1", "--db", whole)
    assert uninterrupted.returncode == 0, uninterrupted.stderr
    runs = [
        [
            {k: v for k, v in run.items() if k != "tuning_seconds"}
            for run in json.loads(out.stdout)["runs"]
        ]
        for out in (again, uninterrupted)
    ]
    assert runs[0] == runs[1] and len(runs[0]) == 2
    stores = [open_store(u) for u in (url, whole)]
    try:
        for name in (row["name"] for row in runs[0]):
            assert snapshot(stores[0], name) == snapshot(stores[1], name)
    finally:
        for store in stores:
            store.dispose()


# --- kill -9 before the first commit -----------------------------------------------------------


def test_resume_after_a_kill_before_the_first_commit_says_what_happened(
    sqlite_store, sqlite_url, dxnn, dxnn_inprocess
):
    sqlite_store.dispose()  # the database exists; the run is killed before storing anything
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", "run", "xor", "--name", "early", "--db", sqlite_url],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(0.1)  # still starting Python: far from its first commit
    process.send_signal(signal.SIGKILL)
    process.wait()
    listed = dxnn_inprocess("list", "--format", "json", "--db", sqlite_url)
    assert json.loads(listed.stdout) == [], "the kill came after the first commit"
    _one_line(
        dxnn("resume", "early", "--db", sqlite_url),
        2,
        "no population named 'early'",
        "stopped before its first commit",
        "give that `dxnn run` command again",
    )
    again = ["run", "xor", "--name", "early", *RUN, "--progress", "none", "--db", sqlite_url]
    assert dxnn_inprocess(*again).returncode == 0  # as the line says
