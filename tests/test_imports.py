"""The package at run time: light command-line start-up, no global randomness (its import rules
and the absence of cycles are tests/test_architecture.py's)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = (
    "numba",
    "matplotlib",
    "alembic",
    "dxnn_db.evolution.generational",
    "dxnn_db.runtime.kernels",
)
_PROBE = """
import json, sys
from dxnn_db.cli.main import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


@pytest.mark.parametrize(
    "args",
    [["--version"], ["--help"], ["list"], ["status"], ["status", "p"], ["run", "--help"]],
    ids=lambda args: " ".join(args),
)
def test_light_commands_import_nothing_heavy(args, tmp_path):
    url = f"sqlite:///{tmp_path / 'light.sqlite'}"
    made = subprocess.run(
        [sys.executable, "-m", "dxnn_db", "init", "xor", "--name", "p", "--db", url],
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    database = ["--db", url] if args[0] in ("list", "status") else []
    probe = subprocess.run(
        [sys.executable, "-c", _PROBE, *args, *database], capture_output=True, text=True
    )
    assert probe.returncode == 0, probe.stderr
    report = json.loads(probe.stdout.strip().splitlines()[-1])
    assert report["code"] == 0
    loaded = [m for m in report["modules"] if m in HEAVY or m.split(".")[0] in HEAVY]
    assert loaded == []
    if args in (["list"], ["status"]):  # read with sqlite3 alone (analysis/listing.py)
        assert "dxnn_db.analysis.listing" in report["modules"]
        assert [m for m in report["modules"] if m.split(".")[0] == "sqlalchemy"] == []


@pytest.mark.parametrize(
    "args",
    [
        ["run", "dpb-v", "--set", "tuning=cmaes", "--max-generations", "1", "--seed", "3"],
        ["bench", "dpb", "--task", "dpb-v", "--runs", "1", "--workers", "1", "--set",
         "tuning=cmaes", "--set", "max_generations=1", "--format", "json"],
    ],
    ids=["run cmaes", "bench cmaes"],
)  # fmt: skip
def test_a_cmaes_run_never_imports_matplotlib_and_alembic_only_to_make_the_schema(args, tmp_path):
    """Validating and tuning with pycma leave its plotting (matplotlib.pyplot) unimported; on a
    database that exists, alembic is not imported either (it is, to create a new one)."""
    url = f"sqlite:///{tmp_path / 'cmaes.sqlite'}"
    made = subprocess.run(
        [sys.executable, "-m", "dxnn_db", "db", "upgrade", "--db", url],
        capture_output=True,
        text=True,
    )
    assert made.returncode == 0, made.stderr
    probe = subprocess.run(
        [sys.executable, "-c", _PROBE, *args, "--db", url], capture_output=True, text=True
    )
    assert probe.returncode == 0, probe.stderr
    report = json.loads(probe.stdout.strip().splitlines()[-1])
    assert report["code"] == 0
    modules = set(report["modules"])
    assert "cma" in modules  # the run did tune with pycma
    assert {"matplotlib", "alembic"} & modules == set()


def test_the_package_imported_without_plotting_plots_when_asked():
    """After pycma's import without matplotlib, matplotlib and pycma's plotting still import."""
    code = (
        "import sys; from dxnn_db.optional import import_without_plotting as load; "
        "cma = load('cma'); assert 'matplotlib' not in sys.modules; "
        "es = cma.CMAEvolutionStrategy([0.0, 0.0], 1.0, {'verbose': -9, 'seed': 1}); "
        "es.optimize(lambda x: sum(v * v for v in x), iterations=3); "
        "import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot as plt; "
        "print(plt.__name__)"
    )
    probe = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == "matplotlib.pyplot"


# numpy's global random functions: calling one makes a run depend on process-wide state.
_GLOBAL_RANDOM = {
    "seed", "rand", "randn", "randint", "random", "random_sample", "choice", "shuffle",
    "permutation", "uniform", "normal", "set_state", "get_state",
}  # fmt: skip


def test_no_module_uses_numpys_global_random_state():
    offenders = []
    package = Path(__file__).resolve().parent.parent / "dxnn_db"
    for path in package.rglob("*.py"):
        name = str(path.relative_to(package.parent))
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and node.attr in _GLOBAL_RANDOM
                and ast.unparse(node.value) in ("np.random", "numpy.random")
            ):
                offenders.append(f"{name}:{node.lineno} np.random.{node.attr}")
    assert offenders == []


def test_tuning_and_runs_leave_numpys_global_state_untouched(sqlite_store):
    """What the package calls (cma included) must not draw from, or reseed, the global RNG."""
    import numpy as np

    from dxnn_db.config import resolve
    from dxnn_db.evolution.generational import GenerationalDriver
    from dxnn_db.evolution.initialize import new_population

    np.random.seed(2024)
    before = np.random.get_state()
    for scape, sets in (("xor", []), ("dpb-v", ["tuning=cmaes", "max_generations=3"])):
        name, _ = new_population(sqlite_store, scape, resolve(scape, sets=sets), seed=1)
        GenerationalDriver(sqlite_store, name).run()
    after = np.random.get_state()
    assert before[0] == after[0] and (before[1] == after[1]).all() and before[2:] == after[2:]
