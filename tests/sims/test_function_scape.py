"""Your own fitness function from the shell: a module in the working folder imports without
PYTHONPATH; one that raises ends the run in one line (exit 2) and the run resumes once it is
fixed, ending as a run that never failed; one defined in the script being run is refused."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from run_snapshot import snapshot

from dxnn_db.errors import FitnessError, UserError
from dxnn_db.sims.function import FunctionScape, reference_of
from dxnn_db.store import open_store

# The fitness of docs/api.md's my_problem.py, failing while a file named `broken` exists.
MODULE = """
from pathlib import Path

PATTERNS = [((-1.0, -1.0), -1.0), ((-1.0, 1.0), 1.0), ((1.0, -1.0), 1.0), ((1.0, 1.0), -1.0)]
CALLS = [0]


def xor_fitness(net):
    CALLS[0] += 1
    if CALLS[0] > 25 and Path("broken").exists():
        raise ValueError("a bug in my fitness\\nsecond line of the message")
    errors = []
    for inputs, target in PATTERNS:
        net.reset()
        errors.append(net.step(inputs)[0] - target)
    return 1.0 / (sum(e * e for e in errors) + 1e-5), all(abs(e) < 0.5 for e in errors)
"""

RUN = ["--set", "scape.sensors=[2]", "--seed", "5", "--max-generations", "3"]


def _dxnn_script(tmp_path: Path, *args: str):
    """The installed `dxnn` console script (not `python -m`, which puts the working directory on
    sys.path itself), run in tmp_path without PYTHONPATH."""
    import subprocess

    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DXNN_DB")}
    script = Path(sys.executable).parent / "dxnn"
    return subprocess.run(
        [str(script), *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "my_fitness.py").write_text(MODULE)
    return tmp_path


def test_a_module_in_the_working_folder_imports_without_pythonpath(folder):
    done = _dxnn_script(folder, "run", "function:my_fitness:xor_fitness", "--name", "p", *RUN)
    assert done.returncode == 0, done.stderr
    assert "champion p/" in done.stdout
    evaluated = _dxnn_script(folder, "eval", "p")
    assert evaluated.returncode == 0, evaluated.stderr
    assert "on function:my_fitness:xor_fitness" in evaluated.stdout


def test_a_fitness_function_that_raises_is_one_line_and_the_run_resumes(folder):
    (folder / "broken").write_text("")
    failed = _dxnn_script(folder, "run", "function:my_fitness:xor_fitness", "--name", "p", *RUN)
    assert failed.returncode == 2, failed.stderr
    assert "Traceback" not in failed.stderr
    error = [line for line in failed.stderr.splitlines() if line.strip()]
    assert len(error) == 1, failed.stderr
    assert error[0].startswith("error: fitness function my_fitness:xor_fitness raised ")
    assert "ValueError: second line of the message" in error[0]
    assert "evaluating agent p/" in error[0] and "`dxnn resume p`" in error[0]
    again = _dxnn_script(folder, "resume", "p")  # still broken: the same line, nothing lost
    assert again.returncode == 2 and "raised ValueError" in again.stderr
    (folder / "broken").unlink()
    resumed = _dxnn_script(folder, "resume", "p")
    assert resumed.returncode == 0, resumed.stderr
    whole = _dxnn_script(folder, "run", "function:my_fitness:xor_fitness", "--name", "q", *RUN)
    assert whole.returncode == 0, whole.stderr
    store = open_store(f"sqlite:///{folder / 'dxnn.sqlite'}")
    try:
        assert snapshot(store, "p") == snapshot(store, "q")
    finally:
        store.dispose()


def _defined_in_a_script(net):
    return 0.0


def test_a_function_of_the_script_being_run_is_refused_with_the_fix():
    _defined_in_a_script.__module__ = "__main__"  # as if defined in `python my_script.py`
    try:
        with pytest.raises(UserError, match=r"__main__.*move it to a module"):
            reference_of(_defined_in_a_script)
    finally:
        _defined_in_a_script.__module__ = __name__


def test_the_error_is_a_fitness_error_without_a_tuning_phase_around_it():
    from dxnn_db.genotype import ActuatorGene, Genotype, NeuronGene, SensorGene, SynapseGene
    from dxnn_db.runtime.phenotype import compile_genotype

    genotype = Genotype(
        "t/0",
        "neural",
        0,
        (SensorGene(0, "input0", 2),),
        (ActuatorGene(0, "output0", 1, (0,)),),
        (NeuronGene(0, 0.0, "tanh", "none", 0),),
        (SynapseGene(0, 0, "block", (0.2, 0.1), from_sensor=0),),
    )
    scape = FunctionScape({"sensors": [2]}, reference="fitness_functions:xor_fitness")
    scape.fitness = lambda net: 1 / 0
    with pytest.raises(FitnessError, match=r"raised ZeroDivisionError: division by zero; "):
        scape.evaluate(compile_genotype(genotype).net, 0)
