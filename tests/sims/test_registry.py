"""The scape registry: every registered scape conforms (as Gymnasium tests every registered env),
names resolve in the documented order, and third-party scapes plug in without forking."""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from dxnn_db.config import resolve
from dxnn_db.errors import UserError
from dxnn_db.evolution.initialize import seed_genotype
from dxnn_db.runtime.phenotype import compile_genotype
from dxnn_db.sims.registry import (
    Port,
    families,
    make_scape,
    markdown_table,
    scape_names,
    scape_spec,
)

TESTS = Path(__file__).resolve().parent.parent
# Every registered scape with a simulation (tests register some without), one member of each
# family, and a plug-in class.
CONFORMING = [
    *(name for name in scape_names() if scape_spec(name).entry_point),
    "gym:CartPole-v1",
    "function:fitness_functions:xor_fitness",
    "plugin_scapes:Parity",
]


def test_the_families_are_gym_and_function():
    assert set(families()) == {"gym", "function"}


@pytest.mark.parametrize("core", ["neural", "substrate"])
@pytest.mark.parametrize("name", CONFORMING)
def test_every_scape_evaluates_a_seed_network_deterministically(name, core):
    """A seed agent of either core type: a substrate agent's network is its decoded substrate."""
    spec = scape_spec(name)
    assert spec.name == name and spec.doc
    sets = [f"core={core}"] + (["scape.sensors=[2]"] if name.startswith("function:") else [])
    config = resolve(name, sets=sets)
    sensors, actuators = spec.morphology(config.scape)
    genotype = seed_genotype(spec, config, np.random.default_rng(3), f"{name}/0")
    assert genotype.kind == core
    net = compile_genotype(genotype, config.weight_clamp).agent_net
    assert net.n_inputs == sum(p.vector_length for p in sensors)
    assert net.n_outputs == sum(p.vector_length for p in actuators)
    scape = make_scape(name, config.scape)
    assert scape.name == name
    first = scape.evaluate(net, 12345)
    again = scape.evaluate(net, 12345)  # the same scape object: no state carried over
    fresh = make_scape(name, config.scape).evaluate(net, 12345)
    assert math.isfinite(first.fitness)
    assert first == again == fresh


def test_the_docs_list_every_registered_scape_as_the_registry_describes_it():
    page = (TESTS.parent / "docs" / "scapes.md").read_text()
    assert markdown_table() in page, (
        "docs/scapes.md is out of date: paste the output of "
        "python -c 'from dxnn_db.sims.registry import markdown_table; print(markdown_table())'"
    )


def test_every_option_default_passes_its_own_check():
    for name in CONFORMING:
        for key, option in scape_spec(name).options.items():
            assert option.problem(option.default) is None, (name, key)


def test_a_plug_in_class_brings_its_defaults_and_options():
    config = resolve("plugin_scapes:Parity", sets=["scape.tolerance=0.25"])
    assert config.max_generations == 4 and config.scape == {"tolerance": 0.25}
    assert scape_spec("plugin_scapes:Parity").sensors == (Port("bits", 2),)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("nope", "unknown scape 'nope': choose one of xor, dpb-v"),
        ("no_such_module:Scape", "cannot import module 'no_such_module'"),
        ("plugin_scapes:Missing", "module 'plugin_scapes' has no 'Missing'"),
        ("plugin_scapes:NoPorts", "declares no sensors or no actuators"),
        ("fitness_functions:xor_fitness", "is not a subclass of dxnn_db.sims.base.Scape"),
        ("function:nocolon", "must look like function:MODULE:NAME"),
        ("gym:NoSuchEnv-v9", "gymnasium cannot make 'NoSuchEnv-v9'"),
    ],
)
def test_bad_names_are_one_clear_line(name, message):
    with pytest.raises(UserError, match=re.escape(message)):
        scape_spec(name)


def test_a_function_scape_takes_its_ports_from_the_options():
    name = "function:fitness_functions:xor_fitness"
    config = resolve(name, sets=["scape.sensors=[3, 2]"])
    sensors, actuators = scape_spec(name).morphology(config.scape)
    assert [p.vector_length for p in sensors] == [3, 2] and len(actuators) == 1
    with pytest.raises(UserError, match="positive vector lengths"):
        resolve("function:fitness_functions:xor_fitness", sets=["scape.sensors=[0]"])


def _run_cli(args, tmp_path, extra_path):
    import subprocess

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*extra_path, str(TESTS)])}
    return subprocess.run(
        [sys.executable, "-m", "dxnn_db", *args, "--db", f"sqlite:///{tmp_path / 'p.sqlite'}"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        cwd=tmp_path,
    )


def test_dxnn_run_takes_a_module_class_reference(tmp_path):
    result = _run_cli(["run", "plugin_scapes:Parity", "--seed", "1"], tmp_path, [])
    assert result.returncode == 0, result.stderr
    assert "population plugin_scapes:Parity-1" in result.stdout


def test_an_installed_package_registers_scapes_by_entry_point(tmp_path):
    """A distribution on sys.path whose metadata lists `[dxnn_db.scapes] parity = …`."""
    info = tmp_path / "site" / "my_scapes_pkg-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-scapes-pkg\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[dxnn_db.scapes]\nparity = plugin_scapes:Parity\n")
    result = _run_cli(
        ["run", "parity", "--seed", "1", "--name", "p"], tmp_path, [str(tmp_path / "site")]
    )
    assert result.returncode == 0, result.stderr
    status = _run_cli(["status", "p", "--format", "json"], tmp_path, [str(tmp_path / "site")])
    assert '"scape": "parity"' in status.stdout
