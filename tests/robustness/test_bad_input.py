"""Bad input (issue 15): every mistake a user can make ends in one line, exit 2, nothing changed.

Each case runs one `dxnn` command line in this process (`dxnn_db.cli.main.main`: a subprocess
costs about a second, so only the cases that need a process of their own get one) against one
SQLite database holding a finished xor run, and asserts:

- the exit status (2 for a user's mistake; click's own usage errors exit 2 as well);
- stderr is exactly one non-empty line naming the problem, `error: …`. The one exception is
  click's UsageError (an unknown option, a missing argument, a value of the wrong type for an
  option), which click prints as `Usage: …`, `Try '… --help' …` and a last line `Error: …`:
  accepted as click prints it when that last line names the problem (the rule: the last
  non-empty line starts with `Error: ` and a `Usage: ` line precedes it);
- no "Traceback" anywhere in the output, and no exception escapes `main`;
- the database's content is unchanged: the SHA-256 of the SQLite file's bytes and of a dump
  of every table (`sqlite3 iterdump`) before and after.

Cases that belong to the fault-injection suite (tests/robustness/test_faults.py: read-only files,
a full disk, PostgreSQL going away, SIGTERM/SIGHUP, a mistyped read-only path creating a
database, kill -9 before the first commit) are left out here; see the notes marked "faults:".
"""

from __future__ import annotations

import copy
import hashlib
import importlib.abc
import importlib.machinery
import json
import math
import os
import re
import sqlite3
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dxnn_db.cli.main import main

PG = os.environ.get("DXNN_TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:55432/postgres")
PG_SERVER = PG.rsplit("/", 1)[0]


@dataclass(frozen=True)
class Case:
    id: str
    argv: tuple[str, ...]  # {db}, {tmp}, {champion}, {bad} (the case's own file) are filled in
    expect: str  # a regular expression the problem line must match
    code: int = 2
    file: str | bytes | None = None  # contents of {bad}


# --- the world every case runs against ------------------------------------------------------------


class World:
    def __init__(self, root: Path):
        self.root = root
        self.path = root / "world.sqlite"
        self.url = f"sqlite:///{self.path}"
        code, _, err = run_cli(
            ["run", "xor", "--name", "xor-1", "--seed", "1", "--max-generations", "2"]
            + ["--progress", "none", "--db", self.url]
        )
        assert code == 0, err
        self.champion = root / "champion.json"
        code, _, err = run_cli(["export", "xor-1", "-o", str(self.champion), "--db", self.url])
        assert code == 0, err
        code, _, err = run_cli(["init", "dpb-v", "--name", "dpb", "--seed", "2", "--db", self.url])
        assert code == 0, err
        self.document = json.loads(self.champion.read_text())
        # Everything in the main file: a refused command must leave it byte for byte.
        with sqlite3.connect(self.path) as connection:
            connection.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        connection.close()

    def digest(self) -> str:
        return _digest(self.path)


def _digest(path: Path) -> str:
    """SHA-256 of the file's bytes and of a dump of every table."""
    hasher = hashlib.sha256(path.read_bytes())
    connection = sqlite3.connect(path)
    try:
        for line in connection.iterdump():
            hasher.update(line.encode())
    finally:
        connection.close()
    return hasher.hexdigest()


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> World:
    return World(tmp_path_factory.mktemp("bad-input"))


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """main(argv) in this process: (exit status, stdout, stderr). An exception escaping main is
    what a user would see as a traceback: it fails the case with its traceback."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except BaseException:  # noqa: BLE001 - the test reports it
            pytest.fail(f"dxnn {' '.join(argv)} raised:\n{traceback.format_exc()}")
    return code, out.getvalue(), err.getvalue()


def problem_line(stderr: str) -> str:
    """The one line that names the problem (see the module docstring for click's usage errors)."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines, "nothing on stderr"
    if lines[-1].startswith("Error: ") and any(line.startswith("Usage: ") for line in lines):
        return lines[-1]
    assert len(lines) == 1, f"more than one line on stderr:\n{stderr}"
    assert lines[0].startswith("error: "), lines[0]
    return lines[0]


def assert_refused(world: World, argv: list[str], expect: str, code: int = 2) -> str:
    before = world.digest()
    status, out, err = run_cli(argv)
    assert "Traceback" not in out + err, out + err
    line = problem_line(err)
    assert status == code, f"exit {status}: {out}{err}"
    assert re.search(expect, line), f"{line!r} does not match {expect!r}"
    assert world.digest() == before, "the database changed"
    return line


# --- the cases ------------------------------------------------------------------------------------

CASES: list[Case] = []


def case(id: str, *argv: str, expect: str, code: int = 2, file: str | bytes | None = None):
    CASES.append(Case(id, argv, expect, code, file))


DB = ("--db", "{db}")

# URLs: each kind on a few commands (read-only, writing, schema), so every command meets two.
BAD_URLS = {
    "scheme": ("mysql://user@host/dxnn", r"unsupported database 'mysql'"),
    "malformed": ("::not a url::", r"malformed database URL"),
    "memory": ("sqlite://", r"names no file"),
    "no-directory": ("sqlite:///{tmp}/no/such/dir/x.sqlite", r"SQLite|does not exist"),
    "directory": ("sqlite:///{tmp}", r"SQLite|directory"),
    "refused": ("postgresql://nobody@127.0.0.1:1/dxnn", r"cannot connect"),
    "no-such-database": (f"{PG_SERVER}/dxnn_no_such_database", r"cannot connect"),
    "no-driver": ("postgresql+nosuchdriver://u@h/d", r"no driver|unsupported|driver"),
    # issue 28: SQLAlchemy warned in two lines and dropped it; libpq cut the URL at the NUL
    "sqlite-query": ("sqlite:///{tmp}/q.sqlite?mode=rwc", r"has query arguments \(mode\)"),
    "nul": (f"{PG_SERVER}/dxnn%00x", r"NUL character, %00"),
}
URL_COMMANDS = [
    ("list",),
    ("status",),
    ("status", "xor-1"),
    ("show", "xor-1"),
    ("export", "xor-1", "-o", "{tmp}/url.json"),
    ("import", "{champion}"),
    ("run", "xor", "--progress", "none"),
    ("resume", "xor-1"),
    ("init", "xor"),
    ("sql", "SELECT 1"),
    ("lineage", "xor-1"),
    ("export-phylogeny", "xor-1", "-o", "{tmp}/url.csv"),
    ("report", "xor-1", "-o", "{tmp}/url-report"),
    ("db", "current"),
    ("db", "check"),
    ("db", "upgrade"),
    ("db", "downgrade", "0006"),
    ("bench", "dpb", "--task", "dpb-v", "--runs", "1"),
]
_kinds = list(BAD_URLS)
for _i, _command in enumerate(URL_COMMANDS):
    for _kind in (_kinds[_i % len(_kinds)], _kinds[(_i + 3) % len(_kinds)]):
        _url, _expect = BAD_URLS[_kind]
        case(f"url-{_kind}-{'-'.join(_command[:2])}", *_command, "--db", _url, expect=_expect)
# faults: `dxnn list --db sqlite:///typo.sqlite` creating a database, read-only files and a
# PostgreSQL server going away are the fault suite's.
case("worker-needs-postgresql", "worker", *DB, expect=r"PostgreSQL|postgresql")
# Issue 28: URLs that were tracebacks (a port that is not a number, an unclosed bracket).
for _command in (("list",), ("run", "xor", "--progress", "none"), ("sql", "SELECT 1")):
    for _kind, _url in (
        ("port-word", "postgresql://u@127.0.0.1:abc/x"),
        ("bracket", "postgresql://u@[::1:55499/x"),
        ("port-huge", "postgresql://u@127.0.0.1:99999999999999999999/x"),
    ):
        case(
            f"url-{_kind}-{_command[0]}",
            *_command,
            "--db",
            _url,
            expect=r"malformed database URL .*(host or port|port must be)",
        )
case(
    "url-password-hidden",
    "list",
    "--db",
    "postgresql://u:hunter2@[::1/x",
    expect=r"^(?!.*hunter2).*malformed database URL 'postgresql://u:\*\*\*@",
)
# A bare path is that SQLite file (issue 29): a missing one is refused as a URL naming it is.
case("url-bare-missing", "list", "--db", "{tmp}/typo.sqlite", expect=r"there is no such file")
case("url-bare-directory", "list", "--db", "{tmp}", expect=r"SQLite|directory")

# Configuration values: --set on the commands that resolve a configuration.
SETS = [
    ("population_size=0", r"population_size must be >= 1"),
    ("population_size=1000000000", r"population_size must be <= 10,000"),
    ("population_size=1180591620717411303424", r"population_size must be <= 10,000"),
    ("population_size=ten", r"population_size must be an integer"),
    ("population_size=2.5", r"population_size must be an integer"),
    ("population_size=true", r"population_size must be an integer"),
    ("max_evaluations=1180591620717411303424", r"max_evaluations must be <= 1,000,000,000"),
    ("max_evaluations=-5", r"max_evaluations must be >= 1"),
    ("max_generations=9999999999999", r"max_generations must be <= |32-bit"),
    ("max_generations=1000000000", r"32-bit integers"),
    ("base_max_mistakes=0", r"base_max_mistakes must be >= 1"),
    ("base_max_mistakes=99999999999", r"base_max_mistakes must be <="),
    ("ngn_generations=0", r"ngn_generations must be >= 1"),
    ("cmaes_popsize=-1", r"cmaes_popsize must be >= 0"),
    ("cmaes_popsize=100000000", r"cmaes_popsize must be <="),
    ("cmaes_sigma=0", r"cmaes_sigma must be > 0"),
    ("survival_fraction=0", r"survival_fraction must be > 0"),
    ("survival_fraction=1.5", r"survival_fraction must be <= 1"),
    ("weight_clamp=nan", r"weight_clamp must be a number"),
    ("weight_clamp=inf", r"weight_clamp must be a number"),
    ("weight_clamp=-1", r"weight_clamp must be >= 1e-06"),
    ("weight_clamp=5e-324", r"weight_clamp must be >= 1e-06, got 5e-324"),
    ("weight_clamp=1e300", r"weight_clamp must be <="),
    ("init_weight_range=1e308", r"init_weight_range must be <="),
    ("weight_limit=-inf", r"weight_limit must be a number"),
    ("annealing=2", r"annealing must be <= 1"),
    ("activations=[]", r"activations must name at least one"),
    ("activations=['nope']", r"activations: unknown 'nope'"),
    ("activations=['tanh','tanh']", r"lists a name twice"),
    ("activations=tanh", r"activations must be a list of strings"),
    ("learning=['telepathy']", r"learning: unknown 'telepathy'"),
    ("perturbation=gaussian", r"perturbation must be one of"),
    ("splice_weights=random", r"splice_weights must be one of"),
    ("tuning=annealing", r"tuning must be one of"),
    ("sensor_tag_probability=2", r"sensor_tag_probability must be <= 1"),
    ("seed_sensors=['eyes']", r"seed_sensors: unknown 'eyes'"),
    ("retain_dead_genotypes=maybe", r"retain_dead_genotypes must be true or false"),
    ("populaton_size=5", r"unknown key 'populaton_size' \(did you mean 'population_size'\?\)"),
    ("scape.nope=1", r"scape xor has no option 'nope'"),
    ("scape=3", r"unknown key 'scape'|scape"),
    ("population_size", r"--set expects key=value"),
    ("=3", r"--set expects key=value"),
]
_set_commands = [("config", "xor"), ("init", "xor", *DB), ("run", "xor", *DB)]
for _i, (_assignment, _expect) in enumerate(SETS):
    _command = _set_commands[_i % len(_set_commands)]
    case(f"set-{_command[0]}-{_assignment[:40]}", *_command, "--set", _assignment, expect=_expect)
for _i, (_first, _second) in enumerate(
    (
        ("population_size=3", "population_size=4"),
        ("population_size=3", "population_size=3"),
        ("scape.variant='neat'", "scape.variant='damped'"),
    )
):
    _command = _set_commands[_i % len(_set_commands)]
    case(
        f"set-twice-{_i}-{_command[0]}",
        *(("config", "dpb-v") if "scape" in _first else _command),
        "--set",
        _first,
        "--set",
        _second,
        expect=r"--set \S+ is given twice .*: give it once",
    )
case(
    "set-tag-probabilities-sum",
    "init",
    "xor",
    "--set",
    "sensor_tag_probability=0.6",
    "--set",
    "actuator_tag_probability=0.6",
    *DB,
    expect=r"must be <= 1",
)
case(
    "set-bench",
    "bench",
    "dpb",
    "--task",
    "dpb-v",
    "--runs",
    "1",
    "--set",
    "population_size=0",
    *DB,
    expect="population_size",
)
case(
    "set-dpb-variant",
    "init",
    "dpb-v",
    "--set",
    "scape.variant=fast",
    *DB,
    expect=r"scape.variant must be one of",
)
case(
    "set-flatland-world",
    "init",
    "flatland-food",
    "--set",
    "scape.world={max_age=-5}",
    *DB,
    expect=r"scape.world",
)
case(
    "set-gym-goal",
    "config",
    "gym:CartPole-v1",
    "--set",
    "scape.goal=high",
    expect=r"scape.goal must be a finite number",
)
case(
    "set-gym-steps",
    "config",
    "gym:CartPole-v1",
    "--set",
    "scape.max_episode_steps=0",
    expect=r"scape.max_episode_steps must be an integer >= 1",
)

# Configuration files.
case("config-missing", "init", "xor", "--config", "{tmp}/none.toml", *DB, expect="does not exist")
case("config-directory", "init", "xor", "--config", "{tmp}", *DB, expect=r"cannot read|directory")
case("config-bad-toml", "run", "xor", "--config", "{bad}", *DB, expect="not valid TOML", file="a =")
case(
    "config-not-utf8",
    "config",
    "xor",
    "--config",
    "{bad}",
    expect=r"not valid TOML|cannot read|UTF-8",
    file=b"population_size = 5\n\xff\xfe\n",
)
case(
    "config-unknown-key",
    "init",
    "xor",
    "--config",
    "{bad}",
    *DB,
    expect=r"unknown key 'colour'",
    file="colour = 'red'\n",
)
case(
    "config-wrong-type",
    "config",
    "xor",
    "--config",
    "{bad}",
    expect=r"population_size must be an integer",
    file="population_size = '10'\n",
)
case(
    "config-fifo",
    "run",
    "xor",
    "--config",
    "{fifo}",
    *DB,
    expect=r"config file .* is not a regular file \(a FIFO or a device\)",
)
case("config-device", "init", "xor", "--config", "/dev/zero", *DB, expect=r"not a regular file")
case("config-dev-null", "config", "xor", "--config", "/dev/null", expect=r"not a regular file")
case(
    "import-fifo",
    "import",
    "{fifo}",
    *DB,
    expect=r"genotype file .* is not a regular file \(a FIFO or a device\)",
)
case("import-device", "import", "/dev/zero", *DB, expect=r"not a regular file")
case(
    "config-out-of-range",
    "config",
    "xor",
    "--config",
    "{bad}",
    expect=r"population_size must be <= 10,000",
    file="population_size = 1_000_000_000\n",
)
case(
    "config-scape-option",
    "config",
    "dpb-v",
    "--config",
    "{bad}",
    expect=r"scape dpb-v has no option 'variantt'",
    file="[scape]\nvariantt = 'neat'\n",
)

# Command-line options and arguments (click's usage errors, and values click accepts).
case("run-seed-negative", "run", "xor", "--seed", "-1", *DB, expect=r"seed must be in")
case("run-seed-huge", "run", "xor", "--seed", str(2**70), *DB, expect=r"seed must be in")
case("run-seed-word", "run", "xor", "--seed", "abc", *DB, expect=r"Error: .*'abc' is not")
case("run-max-evaluations-0", "run", "xor", "--max-evaluations", "0", *DB, expect=r"Error: ")
case(
    "run-max-evaluations-huge",
    "run",
    "xor",
    "--max-evaluations",
    str(2**70),
    *DB,
    expect=r"max_evaluations must be <=",
)
case("run-workers-0", "run", "xor", "--workers", "0", *DB, expect=r"Error: .*--workers")
case("run-progress", "run", "xor", "--progress", "loud", *DB, expect=r"Error: .*--progress")
case("run-queue-on-sqlite", "run", "xor", "--executor", "queue", *DB, expect=r"PostgreSQL")
case("run-name-taken", "run", "xor", "--name", "xor-1", *DB, expect=r"xor-1.*(exists|taken)")
case("run-name-bad", "run", "xor", "--name", "a b/c", *DB, expect=r"invalid population name")
case("init-name-empty", "init", "xor", "--name", "", *DB, expect=r"invalid population name ''")

case("run-no-scape", "run", *DB, expect=r"Error: Missing argument")
case("run-unknown-scape", "run", "tetris", *DB, expect=r"unknown scape 'tetris'")
case("run-unknown-option", "run", "xor", "--colour", *DB, expect=r"Error: No such option")
case("init-unknown-scape", "init", "dpb-x", *DB, expect=r"unknown scape 'dpb-x'")
case("config-module-class", "config", "no_such_module_q:Scape", expect=r"cannot import module")
case("config-not-a-scape", "config", "json:dumps", expect=r"not a subclass")
case("config-function-family", "config", "function:no_such_q:f", expect=r"cannot import|no_such")
case("config-gym-unknown-id", "config", "gym:NoSuchEnv-v9", expect=r"gymnasium cannot make")
case(
    "config-gym-unimportable-module",
    "config",
    "gym:no_such_module_q:Env-v0",
    expect=r"cannot import module 'no_such_module_q'",
)
case("config-gym-empty-module", "config", "gym::Env-v0", expect=r"expected gym:ENV_ID")
case(
    "config-gym-unsupported-space",
    "config",
    "gym:Blackjack-v1",
    expect=r"Box and Discrete observations",
)
case("unknown-command", "evolve", expect=r"Error: No such command")

# Agent names.
AGENTS = [
    ("nosuch", r"no population|nosuch"),
    ("xor-1/999", r"no agent|999"),
    ("xor-1/abc", r"serial|abc"),
    ("xor-1/-1", r"serial|-1"),
    ("xor-1/99999999999999999999", r"serial|no agent|99999999999999999999"),
    ("", r"population|agent|name"),
    ("/", r"population|agent|name"),
    ("xor-1/16/3", r"no population named 'xor-1/16'"),
    ("xor-1/²", r"must look like POPULATION/SERIAL"),
]
for _agent, _expect in AGENTS:
    for _command in (("show",), ("export", "-o", "{tmp}/agent.json"), ("lineage",)):
        case(
            f"agent-{_command[0]}-{_agent or 'empty'}",
            _command[0],
            _agent,
            *_command[1:],
            *DB,
            expect=_expect,
        )
case("status-nosuch", "status", "nosuch", *DB, expect=r"no population|nosuch")
case("resume-nosuch", "resume", "nosuch", *DB, expect=r"no population|nosuch")
case("report-nosuch", "report", "nosuch", "-o", "{tmp}/r", *DB, expect=r"no population|nosuch")
case("phylogeny-nosuch", "export-phylogeny", "nosuch", "-o", "{tmp}/p.csv", *DB, expect="nosuch")
case("db-check-nosuch", "db", "check", "--population", "nosuch", *DB, expect=r"nosuch")
case("show-tuples-and-dot", "show", "xor-1", "--tuples", "--dot", *DB, expect=r"choose one")

# Output paths.
case(
    "export-no-directory",
    "export",
    "xor-1",
    "-o",
    "no/such/dir/x.json",
    *DB,
    expect=r"directory no/such/dir does not exist",
)
case("export-to-directory", "export", "xor-1", "-o", "{tmp}", *DB, expect=r"is a directory")
case(
    "phylogeny-no-directory",
    "export-phylogeny",
    "xor-1",
    "-o",
    "{tmp}/no/such/p.csv",
    *DB,
    expect=r"does not exist|directory|cannot write",
)
case(
    "show-png-no-directory",
    "show",
    "xor-1",
    "--png",
    "{tmp}/no/such/x.png",
    *DB,
    expect=r"does not exist|directory|cannot write",
)
case(
    "report-onto-a-file",
    "report",
    "xor-1",
    "-o",
    "{champion}",
    *DB,
    expect=r"Error: |not a directory|is a file|exists",
)

# Schema revisions.
for _argv in (
    ("db", "downgrade", "zzzz"),
    ("db", "downgrade", "9999"),
    ("db", "downgrade", "+1"),
    ("db", "downgrade", " "),
    ("db", "upgrade", "--revision", "zzzz"),
    ("db", "upgrade", "--revision", "-1"),
):
    case(f"revision-{'-'.join(_argv[1:]).strip()}", *_argv, *DB, expect=r"revision|revisions")

# SQL.
case("sql-delete", "sql", "DELETE FROM population", *DB, expect=r"read-only|refused|write")
case("sql-drop", "sql", "DROP TABLE agent", *DB, expect=r"read-only|refused|write")
case("sql-syntax", "sql", "SELEC 1", *DB, expect=r"syntax|SQL|error")
case("sql-no-table", "sql", "SELECT * FROM nosuch", *DB, expect=r"nosuch")
case("sql-two-statements", "sql", "SELECT 1; SELECT 2", *DB, expect=r"one|statement")
case("sql-ready-missing-param", "sql", "lineage", "-p", "population=xor-1", *DB, expect="serial")
case("sql-ready-bad-param", "sql", "lineage", "-p", "serial", *DB, expect=r"NAME=VALUE|param")
case("sql-ready-unknown", "sql", "lineages", "-p", "serial=1", *DB, expect=r"lineages|ready")
case(
    "sql-ready-text-for-integer",
    "sql",
    "dead_pool_at",
    "-p",
    "population=xor-1",
    "-p",
    "evaluation=abc",
    *DB,
    expect=r"-p evaluation=abc must be an integer",
)
case("sql-nothing", "sql", *DB, expect=r"statement|STATEMENT|--list")
# Pragmas that act without a value: refused, not SQLite's "disk I/O error" (issue 28).
for _pragma in (
    "wal_checkpoint",
    "wal_checkpoint(TRUNCATE)",
    "WAL_CHECKPOINT(FULL)",
    "optimize",
    "incremental_vacuum",
    "main.wal_checkpoint",
):
    case(
        f"sql-pragma-{_pragma}",
        "sql",
        f"PRAGMA {_pragma}",
        *DB,
        expect=r"refused: dxnn sql only reads",
    )
case(
    "sql-ready-huge-param",
    "sql",
    "lineage",
    "-p",
    "population=xor-1",
    "-p",
    f"serial={2**70}",
    *DB,
    expect=r"beyond the database's 64-bit integers",
)
case(
    "lineage-tree-huge",
    "lineage",
    "xor-1",
    "--tree",
    str(2**70),
    "--png",
    "{tmp}/tree.png",
    *DB,
    expect=r"Error: .*--tree",
)
case(
    "bench-runs-huge",
    "bench",
    "dpb",
    "--task",
    "dpb-v",
    "--runs",
    str(2**70),
    *DB,
    expect=r"Error: .*--runs",
)
case(
    "bench-ablation-runs-huge",
    "bench",
    "ablation",
    "--study",
    "bmm",
    "--runs",
    str(2**70),
    *DB,
    expect=r"Error: .*--runs",
)
case("run-workers-huge", "run", "xor", "--workers", str(2**37), *DB, expect=r"Error: .*--workers")

# Bench, worker, replay.
case("bench-task", "bench", "dpb", "--task", "dpb-z", *DB, expect=r"Error: .*--task")
case("bench-runs-0", "bench", "dpb", "--task", "dpb-v", "--runs", "0", *DB, expect=r"Error: ")
case("bench-study", "bench", "ablation", "--study", "nope", *DB, expect=r"Error: .*--study")
case("worker-processes-0", "worker", "--processes", "0", *DB, expect=r"Error: .*--processes")
case("replay-no-robots", "replay", "-o", "{tmp}/r.gif", expect=r"prey|predator|genotype")
case("replay-missing-file", "replay", "--prey", "{tmp}/none.json", expect=r"does not exist")
case("replay-wrong-scape", "replay", "--prey", "{champion}", expect=r"xor|flatland|scape")
case("replay-truncated", "replay", "--prey", "{bad}", expect=r"not valid JSON", file='{"a": [1,')

# Genotype files: `dxnn import` of the champion's export, broken one way each.
IMPORTS: dict[str, tuple[object, str]] = {}


def mutation(id: str, expect: str):
    def register(change):
        IMPORTS[id] = (change, expect)
        return change

    return register


def _set(path: str, value):
    """A mutation putting `value` at a dotted path ('neurons.0.layer'; a key of None deletes)."""

    def change(document):
        *parents, last = path.split(".")
        target = document
        for part in parents:
            target = target[int(part)] if isinstance(target, list) else target[part]
        key = int(last) if isinstance(target, list) else last
        if value is _DELETE:
            del target[key]
        else:
            target[key] = value
        return document

    return change


_DELETE = object()
RAW = {  # whole files
    "empty": ("", r"not valid JSON"),
    "truncated": (None, r"not valid JSON"),  # the champion's export, cut in half
    "not-utf8": (b"\xff\xfe{", r"cannot read|not valid|UTF"),
    "array": ("[1, 2, 3]", r"not a dxnn genotype file"),
    "string": ('"dxnn-genotype"', r"not a dxnn genotype file"),
    "deep": ("[" * 100_000 + "]" * 100_000, r"nested too deeply|not a dxnn"),
    "other-format": ('{"format": "neat-genome", "version": 1}', r"not a dxnn genotype file"),
}
SETTINGS = {
    "version-2": ("version", 2, r"version 2 is not supported"),
    "version-string": ("version", "1", r'"version" is an integer \(got "1"\)'),
    "no-version": ("version", _DELETE, r'"version" is an integer \(it has none\)'),
    # issue 28; not "upgrade dxnn_db", which cannot help
    "version-float": ("version", 1.0, r'"version" is an integer \(got 1.0\): [^;]*"version": 1$'),
    "version-true": ("version", True, r'"version" is an integer \(got true\): [^;]*"version": 1$'),
    "no-core": ("core", _DELETE, r"\$.core is missing"),
    "core-list": ("core", [], r"\$.core must be an object"),
    "core-kind": ("core.kind", "quantum", r"\$.core.kind must be one of"),
    "core-generation-string": ("core.generation", "2", r"\$.core.generation must be an integer"),
    "core-generation-huge": ("core.generation", 2**70, r"must lie within"),
    "core-parameters-nan": ("core.parameters", {"x": math.nan}, r"finite numbers"),
    "no-neurons": ("neurons", _DELETE, r"\$.neurons is missing"),
    "neurons-object": ("neurons", {}, r"\$.neurons must be a list"),
    "neuron-layer-1": ("neurons.0.layer", 1.0, r"layer must lie in \[0, 1\)"),
    "neuron-layer-string": ("neurons.0.layer", "0.5", r"layer must be a finite number"),
    "neuron-layer-nan": ("neurons.0.layer", math.nan, r"layer must be a finite number"),
    "neuron-activation": ("neurons.0.activation", "relu6", r"unknown activation function"),
    "neuron-learning": ("neurons.0.learning", "telepathy", r"unknown learning method"),
    "neuron-number-huge": ("neurons.0.number", 2**40, r"must lie within"),
    "neuron-number-float": ("neurons.0.number", 1.5, r"number must be an integer"),
    "neuron-bias-inf": ("neurons.0.bias", math.inf, r"bias must be a finite number"),
    "neuron-bias-huge": ("neurons.0.bias", -1e300, r"bias -1e\+300 beyond"),
    "neuron-parameters-string": ("neurons.0.parameters", "none", r"must be a list"),
    "no-synapses": ("synapses", _DELETE, r"\$.synapses is missing"),
    "synapse-type": ("synapses.0.type", "wormhole", r"type must be one of"),
    "synapse-no-weights": ("synapses.0.weights", _DELETE, r"weights is missing"),
    "synapse-weights-empty": ("synapses.0.weights", [], r"weights must not be empty"),
    "synapse-weight-nan": ("synapses.0.weights.0", math.nan, r"must be a finite number"),
    "synapse-weight-inf": ("synapses.0.weights.0", -math.inf, r"must be a finite number"),
    "synapse-weight-1e308": ("synapses.0.weights.0", 1e308, r"weight 1e\+308 .*beyond"),
    "synapse-weight-string": ("synapses.0.weights.0", "0.5", r"must be a finite number"),
    "synapse-weight-bool": ("synapses.0.weights.0", True, r"must be a finite number"),
    "synapse-to-missing": ("synapses.0.to", 77, r"neuron 77 does not exist"),
    "sensor-length": ("sensors.0.vector_length", 3, r"weights|do not match"),
    "sensor-name": ("sensors.0.name", "eyes", r"do not match scape"),
    "actuator-inputs-missing": ("actuators.0.inputs", [42], r"neuron 42|gathers"),
    "weight-clamp-nan": ("weight_clamp", math.nan, r"weight_clamp must be a finite number"),
    "weight-clamp-negative": ("weight_clamp", -1.0, r"weight_clamp must be >= 1e-06"),
    "weight-clamp-subnormal": ("weight_clamp", 5e-324, r"weight_clamp must be >= 1e-06"),
    "weight-clamp-zero": ("weight_clamp", 0, r"weight_clamp must be >= 1e-06"),
    "weight-clamp-string": ("weight_clamp", "10", r"weight_clamp must be a finite number"),
    "scape-unknown": ("scape", "tetris", r"unknown scape 'tetris'"),
    "scape-number": ("scape", 3, r"\$.scape must be a string"),
    "history-object": ("history", {}, r"\$.history must be a list"),
    "history-entry-generation": ("history", [{"generation": "x"}], r"generation must be an"),
    # Beyond the history columns' 64 characters: refused alike on SQLite (which would store
    # it) and PostgreSQL (which failed with a traceback), issue 28.
    "history-operator-long": (
        "history",
        [{"generation": 0, "operator": "o" * 65, "element": "n", "info": {}}],
        r"history\[0\].operator must be at most 64 characters, got 65",
    ),
    "history-element-long": (
        "history",
        [{"generation": 0, "operator": "add_neuron", "element": "é" * 1000, "info": {}}],
        r"element must be at most 64 characters",
    ),
    "history-info-nan": (
        "history",
        [{"generation": 0, "operator": "add_neuron", "element": "n", "info": {"x": math.inf}}],
        r"finite numbers",
    ),
}
for _id, (_path, _value, _expect) in SETTINGS.items():
    mutation(_id, _expect)(_set(_path, _value))


@mutation("duplicate-neuron-numbers", r"same number|share a number")
def _(document):
    document["neurons"].append(copy.deepcopy(document["neurons"][0]))
    return document


@mutation("neuron-link-two-weights", r"weights|more than one weight")
def _(document):
    link = next(s for s in document["synapses"] if s["type"] == "neuron")
    link["weights"].append(0.5)
    return document


def _import_argv(id: str, *extra: str) -> tuple[str, ...]:
    return ("import", "{bad}", *extra, *DB)


for _id, (_text, _expect) in RAW.items():
    case(
        f"import-{_id}", *_import_argv(_id), expect=_expect, file=_text if _text is not None else ""
    )
for _id, (_change, _expect) in IMPORTS.items():
    case(f"import-{_id}", *_import_argv(_id), expect=_expect, file=f"mutation:{_id}")
case("import-missing-file", "import", "{tmp}/none.json", *DB, expect=r"does not exist")
case("import-directory", "import", "{tmp}", *DB, expect=r"is a directory")
case(
    "import-into-other-scape",
    "import",
    "{champion}",
    "--population",
    "dpb",
    *DB,
    expect=r"scape|population",
)
case(
    "import-population-name",
    "import",
    "{champion}",
    "--population",
    "bad name/1",
    *DB,
    expect=r"name",
)


def _file_for(world: World, case_: Case) -> str:
    path = world.root / f"{case_.id}.input"
    contents = case_.file
    if case_.id == "import-truncated":
        text = world.champion.read_text()
        contents = text[: len(text) // 2]
    elif isinstance(contents, str) and contents.startswith("mutation:"):
        change, _ = IMPORTS[contents.removeprefix("mutation:")]
        contents = json.dumps(change(copy.deepcopy(world.document)))  # NaN as JSON's NaN
    if isinstance(contents, bytes):
        path.write_bytes(contents)
    else:
        path.write_text(contents or "")
    return str(path)


def _argv(world: World, case_: Case) -> list[str]:
    values = {"db": world.url, "tmp": str(world.root), "champion": str(world.champion)}
    fifo = world.root / "fifo"  # nothing ever writes it: a reader would wait forever
    if not fifo.exists():
        os.mkfifo(fifo)
    values["fifo"] = str(fifo)
    if case_.file is not None:
        values["bad"] = _file_for(world, case_)
    return [_fill(part, values) for part in case_.argv]


def _fill(part: str, values: dict[str, str]) -> str:
    for key, value in values.items():
        part = part.replace(f"{{{key}}}", value)
    return part


def test_there_are_at_least_100_cases_over_every_command():
    from dxnn_db.cli.main import COMMANDS

    assert len({c.id for c in CASES}) == len(CASES), "case ids must be unique"
    assert len(CASES) >= 100
    covered = {c.argv[0] for c in CASES}
    original = set(COMMANDS) - {"delete", "rename", "eval"}  # issue 15's new commands: their own
    assert original <= covered, original - covered


@pytest.mark.parametrize("case_", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_one_line_exit_2_and_changes_nothing(world, case_, monkeypatch):
    monkeypatch.chdir(world.root)  # relative output paths land in the world's folder
    if case_.argv[0] == "export" and "no/such/dir/x.json" in case_.argv:
        assert not (world.root / "no").exists()
    assert_refused(world, _argv(world, case_), case_.expect, case_.code)
    assert not list(world.root.glob("*.tmp")), "a temporary file was left behind"


# Foreign files as --db: another program's SQLite database (rollback journal, as most are: a
# writer's connection would switch it to WAL), one that merely has a table named like dxnn's, and
# a file that is no database at all. Each command refuses in one line and the file stays byte
# for byte (before the fix, `run` and `init` added dxnn's tables to the first).
FOREIGN_COMMANDS = [
    ("run", "xor", "--progress", "none", "--max-generations", "1"),
    ("init", "xor"),
    ("import", "{champion}"),
    ("db", "upgrade"),
    ("resume", "xor-1"),
    ("delete", "xor-1", "--yes"),
    ("list",),
    ("status", "xor-1"),
    ("show", "xor-1"),
    ("db", "check"),
    ("sql", "SELECT 1"),
]
FOREIGN_FILES = {
    "other-program": (
        "CREATE TABLE t (x); INSERT INTO t VALUES ('kept'); CREATE VIEW v AS SELECT x FROM t",
        r"another program, not dxnn's \(it has t, v, and no dxnn_alembic_version table\)|"
        r"not a dxnn database",
    ),
    "dxnn-like-table": (
        "CREATE TABLE population (id INTEGER PRIMARY KEY, name TEXT)",
        r"another program, not dxnn's \(it has population, and no dxnn_alembic_version|"
        r"not a dxnn database",
    ),
    "not-a-database": (None, r"file is not a database"),
}


def _foreign_file(path: Path, script: str | None) -> Path:
    if script is None:
        path.write_text("these are someone's notes, not a database\n")
        return path
    with sqlite3.connect(path) as connection:
        connection.executescript(script)
    connection.close()
    return path


@pytest.mark.parametrize("kind", FOREIGN_FILES)
def test_a_foreign_file_as_db_is_refused_in_one_line_and_left_byte_for_byte(world, kind, tmp_path):
    script, expect = FOREIGN_FILES[kind]
    path = _foreign_file(tmp_path / "theirs.sqlite", script)
    before = path.read_bytes()
    for command in FOREIGN_COMMANDS:
        argv = [part.replace("{champion}", str(world.champion)) for part in command]
        for url in (f"sqlite:///{path}", str(path)):
            assert_refused(world, [*argv, "--db", url], expect)
            assert path.read_bytes() == before, (command, url)
            assert sorted(p.name for p in tmp_path.iterdir()) == ["theirs.sqlite"], command


def test_an_upgrade_to_an_older_revision_does_nothing_and_says_so(world):
    before = world.digest()
    status, out, err = run_cli(["db", "upgrade", "--revision", "0003", "--db", world.url])
    assert status == 0 and err == "", err
    assert "already past 0003" in out and "dxnn db downgrade 0003" in out, out
    assert world.digest() == before


def test_a_population_stored_before_a_sanity_bound_still_resumes(tmp_path):
    """population_size <= 10,000 is a bound of reason for new runs, not of the database: a
    stored configuration beyond it (made by an earlier version) is still valid, while a value
    beyond the database's columns is not."""
    from dxnn_db.config import from_stored, resolve
    from dxnn_db.errors import ConfigError

    stored = resolve("xor").to_dict()
    assert from_stored("xor", {**stored, "population_size": 20_000}).population_size == 20_000
    # The 32-bit serial bound too is one of reason for a stored run (the run stops with one
    # line if it really runs out of serials); a new run is held to it.
    huge = {"population_size": 20_000, "max_generations": 10**6}
    assert from_stored("xor", {**stored, **huge}).max_generations == 10**6
    with pytest.raises(ConfigError, match="32-bit"):
        resolve("xor", overrides={**huge, "population_size": 10_000})
    with pytest.raises(ConfigError, match="max_generations must be <="):
        from_stored("xor", {**stored, "max_generations": 2**40})  # beyond the database's column


# --- the same mistakes on PostgreSQL --------------------------------------------------------------


@pytest.mark.postgres
def test_refused_commands_leave_a_postgresql_database_unchanged(postgres_url, world, tmp_path):
    from sqlalchemy import create_engine, inspect, text

    from dxnn_db.sims.registry import scape_spec  # noqa: F401 - warm the registry

    assert run_cli(["import", str(world.champion), "--db", postgres_url])[0] == 0
    engine = create_engine(postgres_url.replace("postgresql://", "postgresql+psycopg://", 1))

    def digest() -> str:
        hasher = hashlib.sha256()
        with engine.connect() as connection:
            for table in sorted(inspect(connection).get_table_names()):
                rows = connection.execute(text(f'SELECT * FROM "{table}"')).all()
                hasher.update(f"{table}:{sorted(map(repr, rows))}".encode())
        return hasher.hexdigest()

    bad = tmp_path / "bad.json"
    document = copy.deepcopy(world.document)
    document["synapses"][0]["weights"][0] = 1e308
    bad.write_text(json.dumps(document))
    cases = [
        (["import", str(bad)], r"beyond"),
        (["db", "downgrade", "zzzz"], r"revision"),
        (["db", "upgrade", "--revision", "zzzz"], r"revision"),
        (["init", "xor", "--set", f"population_size={2**70}"], r"population_size must be <="),
        (["show", "imported/99999999999999999999"], r"serial|no agent|9999"),
        (["sql", "DELETE FROM population"], r"read-only|refused|write"),
    ]
    try:
        for argv, expect in cases:
            before = digest()
            status, out, err = run_cli([*argv, "--db", postgres_url])
            assert "Traceback" not in out + err
            assert status == 2, (argv, out, err)
            assert re.search(expect, problem_line(err)), (argv, err)
            assert digest() == before, argv
    finally:
        engine.dispose()


# --- missing and broken extras --------------------------------------------------------------------


class _BrokenFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds `name` (so find_spec sees it installed) but fails to import it, as a package broken
    by an incompatible numpy does."""

    def __init__(self, name: str):
        self.name = name

    def find_spec(self, fullname, path=None, target=None):
        if fullname == self.name:
            return importlib.machinery.ModuleSpec(fullname, self)
        return None

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        raise ImportError(f"{self.name}: numpy.core.multiarray failed to import")


def _without(monkeypatch, *names: str) -> None:
    for name in list(sys.modules):
        if name.split(".")[0] in names:
            monkeypatch.delitem(sys.modules, name)
    for name in names:
        monkeypatch.setitem(sys.modules, name, None)  # `import name` fails: not installed


def _broken(monkeypatch, name: str) -> None:
    for module in list(sys.modules):
        if module.split(".")[0] == name:
            monkeypatch.delitem(sys.modules, module)
    monkeypatch.setattr(sys, "meta_path", [_BrokenFinder(name), *sys.meta_path])


EXTRAS = [
    ("gym-missing-config", "gymnasium", _without, ("config", "gym:CartPole-v1"), r"need gymnasium"),
    ("gym-missing-run", "gymnasium", _without, ("run", "gym:CartPole-v1", *DB), r"need gymnasium"),
    (
        "gym-missing-module-env",
        "gymnasium",
        _without,
        ("init", "gym:some_module:Env-v0", *DB),
        r"need gymnasium",
    ),
    ("gym-broken", "gymnasium", _broken, ("config", "gym:CartPole-v1"), r"cannot be imported"),
    ("cma-missing-run", "cma", _without, ("run", "xor", "--set", "tuning=cmaes", *DB), r"needs"),
    ("cma-missing-init", "cma", _without, ("init", "xor", "--set", "tuning=cmaes", *DB), r"cma"),
    ("cma-broken-run", "cma", _broken, ("run", "xor", "--set", "tuning=cmaes", *DB), r"installed"),
    (
        "cma-broken-bench",
        "cma",
        _broken,
        ("bench", "dpb", "--task", "dpb-v", "--runs", "1", "--set", "tuning=cmaes", *DB),
        r"installed but cannot be imported",
    ),
    (
        "plot-missing-report",
        "matplotlib",
        _without,
        ("report", "xor-1", "-o", "{tmp}/rp", *DB),
        r"matplotlib|plot",
    ),
    (
        "plot-missing-show",
        "matplotlib",
        _without,
        ("show", "xor-1", "--png", "{tmp}/x.png", *DB),
        r"matplotlib|plot",
    ),
    (
        "plot-missing-lineage",
        "matplotlib",
        _without,
        ("lineage", "xor-1", "--png", "{tmp}/l.png", *DB),
        r"matplotlib|plot",
    ),
]


@pytest.mark.parametrize("id, package, remove, argv, expect", EXTRAS, ids=[e[0] for e in EXTRAS])
def test_a_missing_or_broken_extra_is_one_line_before_anything_is_stored(
    world, monkeypatch, id, package, remove, argv, expect
):
    remove(monkeypatch, package)
    argv = [_fill(a, {"db": world.url, "tmp": str(world.root)}) for a in argv]
    assert_refused(world, argv, expect)
    status, out, _ = run_cli(["list", "--format", "json", "--db", world.url])
    assert [p["name"] for p in json.loads(out)] == ["xor-1", "dpb"], "a population was left behind"


def _subprocess(args: list[str], pythonpath: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(pythonpath), *sys.path])}
    return subprocess.run(
        [sys.executable, "-m", "dxnn_db", *args], capture_output=True, text=True, env=env
    )


def test_the_real_command_without_gymnasium_and_with_a_broken_cma(world, tmp_path):
    """Two real processes, as a user's shell runs them: a `gymnasium` shadowed by a package that
    is not there (ModuleNotFoundError), a `cma` that fails on import; nothing is stored."""
    (tmp_path / "gymnasium").mkdir()
    (tmp_path / "gymnasium" / "__init__.py").write_text(
        "raise ModuleNotFoundError('No module named gymnasium', name='gymnasium')\n"
    )
    (tmp_path / "cma.py").write_text("raise ImportError('numpy.core.multiarray failed')\n")
    before = world.digest()
    for args, expect in (
        (["run", "gym:CartPole-v1", "--db", world.url], r"need gymnasium: pip install"),
        (["run", "xor", "--set", "tuning=cmaes", "--db", world.url], r"cannot be imported"),
    ):
        done = _subprocess(args, tmp_path)
        assert "Traceback" not in done.stderr, done.stderr
        assert done.returncode == 2, done.stderr
        assert re.search(expect, problem_line(done.stderr)), done.stderr
    assert world.digest() == before


# --- a weight beyond the clamp in the database ----------------------------------------------------


def test_check_show_and_export_flag_an_agent_whose_weight_is_beyond_the_clamp(world, tmp_path):
    path = tmp_path / "edited.sqlite"
    path.write_bytes(world.path.read_bytes())
    url = f"sqlite:///{path}"
    with sqlite3.connect(path) as connection:
        core = connection.execute(
            "SELECT core.id FROM core JOIN agent ON agent.id = core.agent_id"
            " JOIN population ON population.id = agent.population_id"
            " WHERE population.champion_serial = agent.serial"
        ).fetchone()[0]
        connection.execute(
            "UPDATE synapse SET weights = '[1e308]' WHERE core_id = ? AND vector_length = 1"
            " AND number = (SELECT min(number) FROM synapse WHERE core_id = ?"
            " AND vector_length = 1)",
            (core, core),
        )
    connection.close()
    status, out, err = run_cli(["db", "check", "--db", url])
    assert status == 1 and "weights-in-bounds" in out and "1e+308" in out, out + err
    for argv in (["show", "xor-1"], ["export", "xor-1", "-o", str(tmp_path / "x.json")]):
        status, out, err = run_cli([*argv, "--db", url])
        assert status == 0, err
        line = problem_line(err.replace("warning: ", "error: "))  # one line on stderr
        assert "weights-in-bounds" in line and "as stored" in line, line
    # The exported file keeps the weight, and importing it is refused.
    status, _, err = run_cli(["import", str(tmp_path / "x.json"), "--db", world.url])
    assert status == 2 and "beyond" in problem_line(err)
    # A sound agent says nothing.
    status, _, err = run_cli(["show", "xor-1", "--db", world.url])
    assert status == 0 and err == ""


# --- property tests -------------------------------------------------------------------------------

_KEYS = [
    "population_size",
    "max_evaluations",
    "max_generations",
    "base_max_mistakes",
    "weight_clamp",
    "init_weight_range",
    "survival_fraction",
    "activations",
    "tuning",
    "scape.variant",
    "seed_sensors",
    "nonsense",
]
_VALUES = st.one_of(
    st.integers(min_value=-(2**80), max_value=2**80).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(lambda x: repr(x).replace("inf", "inf")),
    st.text(max_size=12),
    st.sampled_from(["true", "[]", "['tanh']", "{}", "{a=1}", "nan", "-inf", "'", '"', "[1,"]),
)


@given(
    key=st.sampled_from(_KEYS),
    value=_VALUES,
    scape=st.sampled_from(["xor", "dpb-v", "flatland-food"]),
)
def test_random_set_values_never_raise(key, value, scape):
    status, out, err = run_cli(["config", scape, "--set", f"{key}={value}"])
    assert "Traceback" not in out + err
    assert status in (0, 2), err
    if status == 2:
        assert all(line.startswith("error: ") for line in err.splitlines() if line.strip()), err


_JSON_LEAVES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.just([]),
    st.just({}),
)


def _paths(value, prefix=()):
    """Every (path, value) inside a JSON document."""
    yield prefix, value
    if isinstance(value, dict):
        for key, child in value.items():
            yield from _paths(child, (*prefix, key))
    elif isinstance(value, list):
        for index, child in enumerate(value):
            yield from _paths(child, (*prefix, index))


@given(data=st.data())
def test_random_json_mutations_of_an_export_never_raise(world, data):
    document = copy.deepcopy(world.document)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(document) if p]
        path = data.draw(st.sampled_from(paths))
        *parents, last = path
        target = document
        for part in parents:
            target = target[part]
        if data.draw(st.booleans()) and isinstance(target, dict):
            del target[last]
        else:
            target[last] = data.draw(_JSON_LEAVES)
    file = world.root / "mutated.json"
    file.write_text(json.dumps(document))
    copy_ = world.root / "mutated.sqlite"  # a success imports: keep the world as it is
    copy_.write_bytes(world.path.read_bytes())
    before = _digest(copy_)
    status, out, err = run_cli(["import", str(file), "--db", f"sqlite:///{copy_}"])
    assert "Traceback" not in out + err
    if status != 0:  # else a harmless mutation (a source field, a history entry): imported
        assert status == 2, err
        problem_line(err)
        assert _digest(copy_) == before


# --- signals --------------------------------------------------------------------------------------
# faults: SIGTERM and SIGHUP (handled as Ctrl-C is) are the fault suite's.


def test_ctrl_c_during_a_run_is_one_line_naming_resume_and_the_database_stays_consistent(tmp_path):
    import signal

    url = f"sqlite:///{tmp_path / 'interrupted.sqlite'}"
    process = subprocess.Popen(
        [sys.executable, "-m", "dxnn_db", "run", "dpb-nv-damped", "--seed", "3"]
        + ["--progress", "jsonl", "--db", url],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    for line in process.stdout:  # interrupt inside the second generation's work
        if '"event": "generation"' in line:
            break
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert "Traceback" not in err
    line = problem_line(err.replace("interrupted", "error: interrupted", 1))
    assert "dxnn resume" in line, line
    status, out, err = run_cli(["db", "check", "--db", url])
    assert status == 0 and "invariants hold" in out, out + err


def test_a_stored_run_out_of_serials_stops_in_one_line(tmp_path, dxnn_inprocess):
    """What the 32-bit bound protects, when a stored run was allowed past it: the generation
    that would need a serial beyond 2**31 - 1 is refused in one line, nothing half-made."""
    from sqlalchemy import text

    from dxnn_db.store import open_store

    url = f"sqlite:///{tmp_path / 'serials.sqlite'}"
    made = dxnn_inprocess(
        "init", "xor", "--name", "full", "--set", "population_size=4", "--db", url
    )
    assert made.returncode == 0, made.stderr
    store = open_store(url)
    with store.transaction() as session:
        session.execute(text("UPDATE population SET next_serial = :n"), {"n": 2**31 - 2})
    store.dispose()
    result = dxnn_inprocess("resume", "full", "--progress", "none", "--db", url)
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert result.stderr.count("\n") == 1 and "has used every agent serial" in result.stderr
    assert dxnn_inprocess("db", "check", "--db", url).returncode == 0
