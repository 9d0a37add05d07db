"""Configuration: defaults, layering (scape < file < --set < options), validation, the CLI path."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dxnn_db.config import Config, from_stored, parse_set, resolve
from dxnn_db.errors import ConfigError


def problems(scape: str = "xor", *sets: str, **kwargs) -> list[str]:
    """The problems `resolve` reports (the test fails if it reports none)."""
    with pytest.raises(ConfigError) as caught:
        resolve(scape, sets=sets, **kwargs)
    assert str(caught.value) == "\n".join(caught.value.problems)  # one problem per line
    return caught.value.problems


def toml_file(tmp_path: Path, text: str, name: str = "run.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --- defaults -----------------------------------------------------------------------------------


def test_defaults_are_the_spec_constants():
    config = resolve("xor")
    assert config.population_size == 10
    assert config.survival_fraction == 0.5
    assert config.max_evaluations == 50_000
    assert config.max_generations == 100
    assert config.base_max_mistakes == 10
    assert config.ngn_generations == 3
    assert config.activations == ("tanh",)
    assert config.learning == ("none",)
    assert config.init_weight_range == pytest.approx(math.pi / 2)
    assert config.weight_limit == pytest.approx(math.pi)
    assert config.weight_clamp == pytest.approx(10 * math.pi)
    assert config.splice_weights == "neutral"
    assert (config.sensor_tag_probability, config.actuator_tag_probability) == (0.0, 0.0)
    assert config.tuning == "rim"
    assert config.scape == {}
    assert config == Config()


@pytest.mark.parametrize(
    "scape, base_max_mistakes",
    [("xor", 10), ("dpb-v", 10), ("dpb-nv", 20), ("dpb-nv-damped", 20)],
)
def test_scape_defaults(scape, base_max_mistakes):
    assert resolve(scape).base_max_mistakes == base_max_mistakes


def test_dpb_scapes_default_to_the_gomez_variant_and_the_specs_champion_test():
    assert resolve("dpb-v").scape == {
        "variant": "gomez",
        "champion_test": "improving",
        "generalization": "champion",
    }


# --- layering -----------------------------------------------------------------------------------


def test_file_then_set_then_overrides(tmp_path):
    path = toml_file(
        tmp_path,
        "population_size = 20\n"
        "max_evaluations = 100\n"
        "base_max_mistakes = 5\n"
        'activations = ["tanh", "sin"]\n'
        "[scape]\n"
        'variant = "neat"\n',
    )
    config = resolve(
        "dpb-nv",
        path,
        sets=["population_size=30", "max_evaluations=200"],
        overrides={"max_evaluations": 300},
    )
    assert config.base_max_mistakes == 5  # the file beats the scape's default of 20
    assert config.activations == ("tanh", "sin")  # from the file alone
    assert config.scape["variant"] == "neat"
    assert config.population_size == 30  # --set beats the file
    assert config.max_evaluations == 300  # a command-line option beats --set


def test_a_key_set_twice_is_refused_rather_than_the_last_winning_silently(tmp_path):
    with pytest.raises(ConfigError, match=r"--set population_size is given twice"):
        resolve("xor", sets=["population_size=4", "population_size=6"])
    # A --set still beats the file beneath it: that is layering, not a repeat.
    path = toml_file(tmp_path, "population_size = 7\n")
    assert resolve("xor", path, sets=["population_size=6"]).population_size == 6


def test_the_scape_default_applies_when_no_layer_sets_the_key(tmp_path):
    path = toml_file(tmp_path, "population_size = 7\n")
    config = resolve("dpb-nv", path)
    assert (config.population_size, config.base_max_mistakes) == (7, 20)


# --- values in TOML syntax ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "assignment, path, value",
    [
        ("population_size=12", ["population_size"], 12),
        ("weight_limit=0.25", ["weight_limit"], 0.25),
        ("weight_limit=1e-1", ["weight_limit"], 0.1),
        ("retain_dead_genotypes=false", ["retain_dead_genotypes"], False),
        ('activations=["tanh", "sin"]', ["activations"], ["tanh", "sin"]),
        ("splice_weights=fresh", ["splice_weights"], "fresh"),  # a bare word is a string
        ('splice_weights="fresh"', ["splice_weights"], "fresh"),
        ("scape.variant=neat", ["scape", "variant"], "neat"),
        (" population_size = 3 ", ["population_size"], 3),
    ],
)
def test_parse_set(assignment, path, value):
    parsed_path, parsed_value = parse_set(assignment)
    assert parsed_path == path
    assert parsed_value == value and type(parsed_value) is type(value)


@pytest.mark.parametrize("assignment", ["population_size", "=3"])
def test_parse_set_needs_key_and_value(assignment):
    with pytest.raises(ConfigError, match="--set expects key=value"):
        parse_set(assignment)


def test_set_values_are_typed():
    config = resolve(
        "xor",
        sets=[
            'activations=["tanh", "gaussian"]',
            "weight_limit=1",  # an integer is a number
            "retain_dead_genotypes=false",
            "splice_weights=fresh",
            'learning=["none", "hebbian"]',
        ],
    )
    assert config.activations == ("tanh", "gaussian")
    assert config.weight_limit == 1.0 and isinstance(config.weight_limit, float)
    assert config.retain_dead_genotypes is False
    assert config.splice_weights == "fresh"
    assert config.learning == ("none", "hebbian")


# --- scape options ------------------------------------------------------------------------------


@pytest.mark.parametrize("scape", ["dpb-v", "dpb-nv", "dpb-nv-damped"])
def test_scape_variant_via_set(scape):
    assert resolve(scape, sets=["scape.variant=neat"]).scape["variant"] == "neat"


def test_scape_table_in_a_file(tmp_path):
    path = toml_file(tmp_path, '[scape]\nvariant = "neat"\n')
    assert resolve("dpb-v", path).scape["variant"] == "neat"


def test_unknown_scape_option():
    (problem,) = problems("dpb-v", "scape.varient=neat")
    assert "scape dpb-v has no option 'varient'" in problem
    assert "did you mean 'variant'?" in problem


def test_xor_has_no_scape_options():
    (problem,) = problems("xor", "scape.variant=neat")
    assert "scape xor has no option 'variant'" in problem


def test_scape_option_outside_its_choices():
    (problem,) = problems("dpb-v", "scape.variant=bogus")
    assert "scape.variant must be one of 'gomez', 'neat'" in problem and "'bogus'" in problem


# --- validation ---------------------------------------------------------------------------------


def test_unknown_key_suggests_the_closest():
    (problem,) = problems("xor", "populaton_size=5")
    assert problem.startswith("--set populaton_size=5: ")
    assert "unknown key 'populaton_size'" in problem
    assert "did you mean 'population_size'?" in problem


def test_unknown_key_far_from_any_has_no_suggestion():
    (problem,) = problems("xor", "bogus=1")
    assert "unknown key 'bogus'" in problem and "did you mean" not in problem


def test_unknown_key_in_a_file_names_the_file(tmp_path):
    path = toml_file(tmp_path, "max_generation = 3\n")
    (problem,) = problems("xor", file=path)
    assert problem.startswith(f"config file {path}: ")
    assert "did you mean 'max_generations'?" in problem


@pytest.mark.parametrize(
    "assignment, message",
    [
        ('population_size="ten"', "population_size must be an integer, got 'ten'"),
        ("population_size=1.5", "population_size must be an integer, got 1.5"),
        ("population_size=true", "population_size must be an integer, got True"),
        ("survival_fraction=true", "survival_fraction must be a number, got True"),
        ("weight_limit=nan", "weight_limit must be a number"),
        ("retain_dead_genotypes=1", "retain_dead_genotypes must be true or false, got 1"),
        ("activations=tanh", "activations must be a list of strings, got 'tanh'"),
        ("activations=[1, 2]", "activations must be a list of strings"),
        ("splice_weights=3", "splice_weights must be a string, got 3"),
        ("scape=3", "scape must be a table, got 3"),
    ],
)
def test_wrong_types(assignment, message):
    (problem,) = problems("xor", assignment)
    assert message in problem


@pytest.mark.parametrize(
    "assignment, message",
    [
        ("population_size=0", "population_size must be >= 1, got 0"),
        ("max_evaluations=-5", "max_evaluations must be >= 1, got -5"),
        ("survival_fraction=0", "survival_fraction must be > 0.0, got 0.0"),
        ("survival_fraction=1.5", "survival_fraction must be <= 1.0, got 1.5"),
        ("weight_limit=-1", "weight_limit must be > 0.0, got -1.0"),
        ("weight_clamp=0", "weight_clamp must be >= 1e-06, got 0.0"),
        ("sensor_tag_probability=1.5", "sensor_tag_probability must be <= 1.0, got 1.5"),
        ("actuator_tag_probability=-0.1", "actuator_tag_probability must be >= 0.0, got -0.1"),
        ("splice_weights=stale", "splice_weights must be one of 'neutral', 'fresh'"),
        ("tuning=annealing", "tuning must be one of"),
    ],
)
def test_out_of_range(assignment, message):
    (problem,) = problems("xor", assignment)
    assert message in problem


@pytest.mark.parametrize("value", ["1.0", "0.5"])
def test_survival_fraction_bounds_are_open_below_and_closed_above(value):
    assert resolve("xor", sets=[f"survival_fraction={value}"]).survival_fraction == float(value)


def test_probabilities_may_sum_to_one():
    config = resolve("xor", sets=["sensor_tag_probability=0.25", "actuator_tag_probability=0.75"])
    assert config.sensor_tag_probability + config.actuator_tag_probability == 1.0


def test_probabilities_summing_above_one():
    (problem,) = problems("xor", "sensor_tag_probability=0.6", "actuator_tag_probability=0.6")
    assert "sensor_tag_probability + actuator_tag_probability must be <= 1" in problem


@pytest.mark.parametrize(
    "assignment, message",
    [
        ('activations=["tanh", "bogus"]', "activations: unknown 'bogus'"),
        ('learning=["nope"]', "learning: unknown 'nope'"),
        ("activations=[]", "activations must name at least one"),
        ('activations=["tanh", "tanh"]', "activations lists a name twice"),
        ('seed_sensors=["pole_state"]', "seed_sensors: unknown 'pole_state'"),
    ],
)
def test_unknown_tags(assignment, message):
    (problem,) = problems("xor", assignment)
    assert message in problem


def test_every_problem_is_reported_one_per_line():
    found = problems(
        "xor",
        "population_size=0",
        "bogus=1",
        "survival_fraction=0",
        'activations=["nope"]',
        "no-equals-sign",
    )
    assert len(found) == 5
    assert any("population_size must be >= 1" in p for p in found)
    assert any("unknown key 'bogus'" in p for p in found)
    assert any("survival_fraction must be > 0.0" in p for p in found)
    assert any("activations: unknown 'nope'" in p for p in found)
    assert any("--set expects key=value" in p for p in found)
    assert all("\n" not in p for p in found)


def test_cross_check_problems_are_reported_with_the_others():
    found = problems(
        "xor", "population_size=0", "sensor_tag_probability=0.6", "actuator_tag_probability=0.6"
    )
    assert len(found) == 2


def test_missing_file_is_one_problem(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as caught:
        resolve("xor", path)
    assert caught.value.problems == [f"config file {path} does not exist"]


def test_invalid_toml_is_one_problem(tmp_path):
    path = toml_file(tmp_path, "population_size = = 3\n[broken\n")
    with pytest.raises(ConfigError) as caught:
        resolve("xor", path)
    (problem,) = caught.value.problems
    assert problem.startswith(f"config file {path} is not valid TOML")
    assert "\n" not in problem


# --- stored configuration -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "scape, sets",
    [
        ("xor", []),
        ("dpb-v", ["scape.variant=neat", 'activations=["tanh", "sin"]', "weight_limit=0.5"]),
        ("dpb-nv", ['learning=["none", "oja"]', "retain_dead_genotypes=false"]),
    ],
)
def test_round_trip_through_the_stored_dict(scape, sets):
    config = resolve(scape, sets=sets)
    stored = json.loads(json.dumps(config.to_dict()))  # what the database keeps
    assert from_stored(scape, stored) == config


def test_stored_configuration_is_validated_again():
    stored = {**Config().to_dict(), "population_size": 0, "colour": "red"}
    with pytest.raises(ConfigError) as caught:
        from_stored("xor", stored)
    assert len(caught.value.problems) == 2
    assert any("population_size must be >= 1" in p for p in caught.value.problems)
    assert any("unknown key 'colour'" in p for p in caught.value.problems)


# --- the command line ---------------------------------------------------------------------------


def error_lines(result) -> list[str]:
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert lines and all(line.startswith("error: ") for line in lines), result.stderr
    return lines


def test_cli_reports_each_problem_and_creates_nothing(dxnn, tmp_path):
    database = tmp_path / "runs.sqlite"
    url = f"sqlite:///{database}"
    result = dxnn("run", "xor", "--set", "population_size=0", "--set", "bogus=1", "--db", url)
    assert result.returncode == 2
    lines = error_lines(result)
    assert len(lines) == 2
    assert "population_size must be >= 1, got 0" in lines[0]
    assert "unknown key 'bogus'" in lines[1]
    assert not database.exists()  # nothing was stored: not even the database was created


def test_cli_config_error_leaves_an_existing_database_without_populations(
    dxnn, sqlite_store, sqlite_url
):
    sqlite_store.dispose()  # the database exists, at the current schema
    result = dxnn("run", "xor", "--set", "survival_fraction=0", "--db", sqlite_url)
    assert result.returncode == 2
    assert len(error_lines(result)) == 1
    listed = dxnn("list", "--db", sqlite_url)
    assert listed.returncode == 0, listed.stderr
    assert "no populations yet" in listed.stdout


@pytest.mark.parametrize("content", [None, "population_size = = 3\n"])
def test_cli_bad_config_file_is_one_line(dxnn, tmp_path, content):
    path = tmp_path / "run.toml"
    if content is not None:
        path.write_text(content)
    result = dxnn("run", "xor", "--config", str(path), "--db", f"sqlite:///{tmp_path / 'x.sqlite'}")
    assert result.returncode == 2
    (line,) = error_lines(result)
    assert str(path) in line


def test_status_shows_the_resolved_configuration(dxnn, tmp_path):
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    path = toml_file(tmp_path, "base_max_mistakes = 4\n")
    run = dxnn(
        "run",
        "xor",
        "--name",
        "cfg",
        "--config",
        str(path),
        "--set",
        "population_size=4",
        "--set",
        'activations=["tanh", "sin"]',
        "--max-generations",
        "1",
        "--seed",
        "1",
        "--progress",
        "none",
        "--db",
        url,
    )
    assert run.returncode == 0, run.stderr
    status = dxnn("status", "cfg", "--format", "json", "--db", url)
    assert status.returncode == 0, status.stderr
    shown = json.loads(status.stdout)["config"]
    assert shown["population_size"] == 4
    assert shown["activations"] == ["tanh", "sin"]
    assert shown["base_max_mistakes"] == 4
    assert shown["max_generations"] == 1
    assert shown["max_evaluations"] == 50_000  # a default is shown too
    assert from_stored("xor", shown) == Config(
        population_size=4, activations=("tanh", "sin"), base_max_mistakes=4, max_generations=1
    )


def test_a_stored_run_beyond_todays_bounds_of_reason_still_loads():
    """A population stored before a bound of reason existed (no generation limit to speak of,
    a huge evaluation budget) must stay resumable; a new run is held to the bounds."""
    stored = {"max_generations": 10**9, "max_evaluations": 10**10}
    config = from_stored("xor", stored)
    assert (config.max_generations, config.max_evaluations) == (10**9, 10**10)
    with pytest.raises(ConfigError, match="population_size × \\(max_generations \\+ 1\\)"):
        resolve("xor", sets=["max_generations=1000000000"])
    with pytest.raises(ConfigError, match="max_evaluations must be <="):
        resolve("xor", sets=["max_evaluations=10000000000"])


@pytest.mark.parametrize("plasticity", ["iterative", "abcn"])
def test_a_steady_state_world_refuses_a_plastic_substrate(plasticity):
    """Flatland packs its robots' networks without a substrate's learning rule."""
    sets = ["core=substrate", f"substrate_plasticity={plasticity}"]
    with pytest.raises(ConfigError, match="world runs fixed-weight networks"):
        resolve("flatland-food", sets=sets)
    assert resolve("flatland-food", sets=["core=substrate"]).substrate_plasticity == "none"
