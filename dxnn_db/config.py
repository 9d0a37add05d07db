"""Experiment configuration: typed, validated in full, stored with the population.

Resolution order: built-in defaults, then the scape's defaults, then a TOML file (`--config`), then
`--set key=value` (values in TOML syntax; a bare word is a string). Scape-specific options live in a
`[scape]` table (`--set scape.variant=neat`). Every problem is reported, one line each.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import catalog
from .catalog import MIN_WEIGHT_CLAMP
from .errors import ConfigError
from .genotype import substrate_dimensions
from .optional import import_without_plotting
from .sims.registry import ScapeSpec, scape_spec

# Bounds that keep every value within the database's columns and the run within reason. Agent
# serials, generations and evaluation counts are 32-bit integers on PostgreSQL.
INT32_MAX = 2**31 - 1
# A seed population is written in one transaction before the first line of output (about 2 ms an
# agent): 10,000 agents already take some 20 s.
MAX_POPULATION = 10_000
# Weights and step sizes: beyond this uniform draws overflow (numpy refuses a range of 2e308) and
# tanh is saturated by any input anyway.
MAX_WEIGHT = 1e9
# The smallest weight clamp: below it every weight is practically 0 (5e-324, the smallest float,
# clamps them all to 0 or to a subnormal whose products vanish).


def _field(default: Any, doc: str, **rules: Any) -> Any:
    """A configuration field: its default, one line of documentation and validation rules."""
    kwargs = (
        {"default_factory": lambda: default} if isinstance(default, dict) else {"default": default}
    )
    return field(metadata={"doc": doc, **rules}, **kwargs)


@dataclass(frozen=True)
class Config:
    population_size: int = _field(
        10,
        "agents per generation (PopulationLimit)",
        min=1,
        max=MAX_POPULATION,
        sane=True,
        why="a seed population is written, about 2 ms an agent, before the first line of output",
    )
    survival_fraction: float = _field(
        0.5,
        "fraction of the ranked population kept by Competition",
        min=0.0,
        min_open=True,
        max=1.0,
    )
    max_evaluations: int = _field(
        50_000,
        "stop after this many evaluations (lockstep)",
        min=1,
        max=1_000_000_000,
        sane=True,
    )
    max_generations: int = _field(100, "stop after this many generations", min=1, max=INT32_MAX)
    base_max_mistakes: int = _field(
        10, "BaseMaxMistakes of the tuning phase", min=1, max=1_000_000, sane=True
    )
    ngn_generations: int = _field(
        3, "generations whose neurons are all tuned (NGN)", min=1, max=INT32_MAX
    )
    activations: tuple[str, ...] = _field(("tanh",), "activation functions to draw from", tags="af")
    learning: tuple[str, ...] = _field(("none",), "learning methods to draw from", tags="lm")
    init_weight_range: float = _field(
        math.pi / 2,
        "new weights are uniform in [-r, r]",
        min=0.0,
        min_open=True,
        max=MAX_WEIGHT,
        sane=True,
    )
    weight_limit: float = _field(
        math.pi,
        "WeightLimit: perturbations are uniform in [-L/2, L/2]",
        min=0.0,
        min_open=True,
        max=MAX_WEIGHT,
        sane=True,
    )
    perturbation: str = _field(
        "paper",
        "'paper': k of sqrt(n) parameters by ±L/2; 'dxnn2': each with p=1/sqrt(n), "
        "by ±L·annealing^age",
        choices=("paper", "dxnn2"),
    )
    annealing: float = _field(
        0.5,
        "dxnn2 perturbation: spread factor per generation of a neuron's age",
        min=0.0,
        min_open=True,
        max=1.0,
    )
    weight_clamp: float = _field(
        10 * math.pi,
        "every weight is clamped to [-c, c]",
        min=MIN_WEIGHT_CLAMP,
        max=MAX_WEIGHT,
        sane=True,
    )
    mutation_operators: str = _field(
        "paper",
        "offspring's topological operators: 'paper' the six of §4.4 (plus the tags, and add_cpp / "
        "add_cep 1/175 each for a substrate core: DXNN2's); 'book' the thirteen of Sher's book "
        "(Ch_16 and Ch_17 records.hrl), one weight each, mutate_weights and remove_bias among them",
        choices=("paper", "book"),
    )
    splice_weights: str = _field(
        "neutral",
        "splice: 'neutral' (old weight + 1) or 'fresh' weights",
        choices=("neutral", "fresh"),
    )
    connection_architecture: str = _field(
        "recurrent",
        "neural cores' new links: 'recurrent' (the paper's add_link and add_neuron, any "
        "direction) or 'feedforward' (from a lower layer to a strictly higher one only, Sher's "
        "book constraint connection_architecture; substrate CPPNs are always feedforward)",
        choices=("recurrent", "feedforward"),
    )
    sensor_tag_probability: float = _field(
        0.0, "probability that a mutation draw is add_sensor_tag", min=0.0, max=1.0
    )
    actuator_tag_probability: float = _field(
        0.0, "probability that a mutation draw is add_actuator_tag", min=0.0, max=1.0
    )
    seed_sensors: tuple[str, ...] = _field(
        (), "sensors seed agents start connected to (empty: all)", tags="sensor"
    )
    seed_actuators: tuple[str, ...] = _field(
        (), "actuators seed agents start connected to (empty: all)", tags="actuator"
    )
    seed_recurrent: bool = _field(
        False, "seed agents' output neurons start with a recurrent link to themselves"
    )
    seed_layers: str = _field(
        "paper",
        "seed agents with several connected sensors and one actuator: 'paper' two layers, a "
        "neuron per sensor and then one per actuator output (§4.1); 'dxnn2' one layer of the "
        "actuator's outputs, each fed by every sensor (Sher's DXNN2; runs stored before this "
        "key)",
        choices=("paper", "dxnn2"),
    )
    tuning: str = _field("rim", "tuning strategy (evolution/tuning/)", strategy=True)
    cmaes_sigma: float = _field(
        1.0,
        "tuning = 'cmaes': initial step size",
        min=0.0,
        min_open=True,
        max=MAX_WEIGHT,
        sane=True,
    )
    cmaes_popsize: int = _field(
        0,
        "tuning = 'cmaes': population size (0: 4 + 3 ln n)",
        min=0,
        max=MAX_POPULATION,
        sane=True,
    )
    lockstep_group: int = _field(
        10,
        "agents tuned in lockstep, all stopping at the tick one reaches the goal; the unit of "
        "parallel tuning work (1: every phase runs to its own end)",
        min=1,
        max=MAX_POPULATION,
    )
    # Beyond the paper (docs/algorithm.md, "Beyond the paper: spending fewer evaluations");
    # 0 is the paper.
    early_give_up: int = _field(
        0,
        "a tuning phase that has found nothing better than its first evaluation gives up after "
        "this MaxMistakes instead (at most the phase's own; 0: the paper)",
        min=0,
        max=1_000_000,
    )
    stall_generations: int = _field(
        0,
        "re-seed the whole population when its best fitness gained at most stall_gain "
        "(relative) over this many generations (0: never, the paper)",
        min=0,
        max=INT32_MAX,
    )
    stall_gain: float = _field(
        0.0,
        "stall_generations: the relative gain of the best fitness that still counts as stalled",
        min=0.0,
    )
    # Substrate cores (docs/substrate.md): which core types seed agents have, and the substrate's
    # shape and weight mapping. The defaults are DXNN2's.
    core: tuple[str, ...] = _field(
        ("neural",),
        "core types of seed agents, one drawn per agent: neural, substrate, or both (DXNN2's "
        "agent_encoding_types); a single name may be given as a string",
        tags="core",
        one_or_list=True,
    )
    substrate_depth: int = _field(
        1,
        "substrate cores: hidden layers (0: the input sheet straight to the output sheet)",
        min=0,
        max=16,
    )
    substrate_density: int = _field(
        5, "substrate cores: neurodes per axis of a hidden layer's plane", min=1, max=1000
    )
    substrate_cpps: tuple[str, ...] = _field(
        ("cartesian",), "substrate cores: the CPPs seed agents' CPPNs read", tags="cpp"
    )
    substrate_link_form: str = _field(
        "l2l_feedforward",
        "substrate cores: how layers connect",
        choices=catalog.SUBSTRATE_LINK_FORMS,
    )
    substrate_plasticity: str = _field(
        "none",
        "substrate cores: when weights are queried and how they learn (iterative, abcn: plastic)",
        choices=catalog.SUBSTRATE_PLASTICITY,
    )
    substrate_link_expression: str = _field(
        "none",
        "substrate cores of plasticity none: a CPPN output that decides where links exist (LEO): "
        "'leo', or 'leo_local' seeded toward local links",
        choices=catalog.LINK_EXPRESSION,
    )
    substrate_weight_threshold: float = _field(
        0.33,
        "substrate cores: CPPN outputs within ±threshold give no link (DXNN2 0.33, Gauci 0.2)",
        min=0.0,
        max=0.99,
    )
    substrate_weight_scale: float = _field(
        1.0,
        "substrate cores: the largest weight a CPPN output of ±1 gives (DXNN2 1.0, Gauci 3.0)",
        min=0.0,
        min_open=True,
        max=3.1415,
    )
    retain_dead_genotypes: bool = _field(
        True, "keep the neurons and synapses of removed agents (lineage rows are always kept)"
    )
    scape: dict[str, Any] = _field({}, "scape-specific options")

    @property
    def weight_bound(self) -> float:
        """The largest |weight| or |bias| a run of this configuration stores: tuning clamps to
        weight_clamp, but new genes are drawn from ±init_weight_range and a neutral splice writes a
        weight of 1 before any tuning (`db check` and `dxnn import` hold weights to it)."""
        splice = 1.0 if self.splice_weights == "neutral" else 0.0
        return max(self.weight_clamp, self.init_weight_range, splice)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (tuples become lists)."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in dataclasses.asdict(self).items()
        }


FIELDS = {f.name: f for f in dataclasses.fields(Config)}
_TAGS = {
    "af": catalog.ACTIVATIONS,
    "lm": catalog.LEARNING,
    "core": catalog.CORE_TYPES,
    "cpp": tuple(catalog.CPPS),
}


def _type_name(annotation: str) -> str:
    return {
        "int": "an integer",
        "float": "a number",
        "str": "a string",
        "bool": "true or false",
        "tuple[str, ...]": "a list of strings",
        "dict[str, Any]": "a table",
    }[annotation]


def _check_value(key: str, value: Any, stored: bool = False) -> tuple[Any, str | None]:
    """(normalised value, problem or None) for one general key (ports are checked later). A
    stored value is not held to the bounds marked `sane` (limits of reason for a new run, not of
    the database): a population made before such a bound existed can still be resumed."""
    spec = FIELDS[key]
    annotation = spec.type
    rules = spec.metadata
    if annotation == "int":
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif annotation == "float":
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
        ok = ok and math.isfinite(value)
    elif annotation == "bool":
        ok = isinstance(value, bool)
    elif annotation == "str":
        ok = isinstance(value, str)
    elif annotation == "tuple[str, ...]":
        if isinstance(value, str) and rules.get("one_or_list"):
            value = (value,)
        ok = isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)
        value = tuple(value) if ok else value
    else:
        ok = isinstance(value, Mapping)
    if not ok:
        return value, f"{key} must be {_type_name(annotation)}, got {value!r}"
    if "min" in rules and (
        value <= rules["min"] if rules.get("min_open") else value < rules["min"]
    ):
        bound = ">" if rules.get("min_open") else ">="
        return value, f"{key} must be {bound} {rules['min']}, got {value!r}"
    if "max" in rules and value > rules["max"] and not (stored and rules.get("sane")):
        why = f" ({rules['why']})" if "why" in rules else ""
        bound = rules["max"]
        shown = f"{int(bound):,}" if bound >= 1000 and float(bound).is_integer() else bound
        return value, f"{key} must be <= {shown}{why}, got {value!r}"
    choices = tuple(catalog.TUNING_STRATEGIES) if rules.get("strategy") else rules.get("choices")
    if choices is not None and value not in choices:
        return value, f"{key} must be one of {', '.join(map(repr, choices))}, got {value!r}"
    if rules.get("strategy") and (hint := _strategy_problem(value)):
        return value, hint
    if rules.get("tags") in _TAGS:
        return value, _tag_problem(key, value, _TAGS[rules["tags"]])
    return value, None


def _strategy_problem(strategy: str) -> str | None:
    """Why a tuning strategy cannot run here, else None. The package it needs is imported, not
    only looked for: a run must not store a population its tuner then fails to import (a broken
    install is found by the import, not by find_spec); without its plotting (optional.py)."""
    if hint := catalog.missing_extra(strategy):
        return hint
    needs = catalog.TUNING_STRATEGIES.get(strategy)
    if needs is None:
        return None
    module, extra = needs
    try:
        import_without_plotting(module)
    except Exception as err:  # noqa: BLE001 - whatever a broken package raises, one line
        return (
            f"tuning = {strategy!r} needs the {module} package, which is installed but cannot "
            f"be imported ({type(err).__name__}: {err}): pip install --force-reinstall "
            f"'dxnn_db[{extra}]'"
        )
    return None


def _tag_problem(key: str, value: tuple[str, ...], known: tuple[str, ...]) -> str | None:
    unknown = [v for v in value if v not in known]
    if unknown:
        return f"{key}: unknown {', '.join(map(repr, unknown))} (known: {', '.join(known)})"
    if known in _TAGS.values() and not value:
        return f"{key} must name at least one"
    if len(set(value)) != len(value):
        return f"{key} lists a name twice: {list(value)}"
    return None


def _suggest(key: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(key, list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def parse_set(assignment: str) -> tuple[list[str], Any]:
    """'a.b=value' -> (['a', 'b'], value); the value in TOML syntax, a bare word being a string."""
    key, sep, raw = assignment.partition("=")
    if not sep or not key.strip():
        raise ConfigError([f"--set expects key=value, got {assignment!r}"])
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return [part.strip() for part in key.split(".")], value


def load_file(path: Path) -> dict[str, Any]:
    if path.exists() and not path.is_file() and not path.is_dir():
        # A FIFO would block until something writes it; a device is no configuration file.
        raise ConfigError(
            [f"config file {path} is not a regular file (a FIFO or a device): give a .toml file"]
        )
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ConfigError([f"config file {path} does not exist"]) from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"config file {path} is not valid TOML: {err}"]) from None
    except UnicodeDecodeError as err:
        raise ConfigError(
            [f"config file {path} is not valid TOML: not UTF-8 text (byte {err.start})"]
        ) from None
    except OSError as err:
        raise ConfigError([f"cannot read config file {path}: {err.strerror}"]) from None


def resolve(
    scape: str,
    file: Path | None = None,
    sets: Sequence[str] = (),
    overrides: Mapping[str, Any] | None = None,
    first: Sequence[tuple[str, Mapping[str, Any]]] = (),
) -> Config:
    """The configuration of a new run, validated in full (ConfigError lists every problem).
    Layers, each over the last: `first` (origin, values) pairs (e.g. a genotype file's scape
    options), the file, each --set, the command-line options."""
    layers: list[tuple[str, Mapping[str, Any]]] = list(first)
    problems: list[str] = []
    if file is not None:
        layers.append((f"config file {file}", load_file(file)))
    given: dict[str, str] = {}  # key -> the --set that gave it
    for assignment in sets:
        try:
            path, value = parse_set(assignment)
        except ConfigError as err:
            problems += err.problems
            continue
        key = ".".join(path)
        if key in given:  # the last would win without a word
            problems.append(
                f"--set {key} is given twice ({given[key]!r}, then {assignment!r}): give it once"
            )
            continue
        given[key] = assignment
        nested: dict[str, Any] = {}
        target = nested
        for part in path[:-1]:
            target = target.setdefault(part, {})
        target[path[-1]] = value
        layers.append((f"--set {assignment}", nested))
    if overrides:
        layers.append(("command-line option", overrides))
    return validate(scape, layers, problems)


# A key added after runs were stored, and what those runs did before it existed.
BEFORE_THE_KEY = {"seed_layers": "dxnn2"}
# Keys added after batches were first named, at the value that does what every run did before
# the key existed: left out of a batch's key (evolution/experiments.Batch), so a database's
# stored batches are found again by the same command.
UNKEYED_DEFAULTS = {"mutation_operators": "paper", "connection_architecture": "recurrent"}


def refuse_generation_limit(
    scape: str, value: int, origin: str, instead: str = "--max-evaluations N", stored: int = 1
) -> None:
    """A generation limit on a steady-state run would not stop it: refused (ConfigError, one
    line) rather than ignored. The run's own stored value (1) is no limit, and passes."""
    if value != stored and scape_spec(scape).driver == "steady":
        raise ConfigError(
            [
                f"{scape} evolves steady-state, with no generations: {origin} would not stop "
                f"it; limit the run with {instead} (each life is one evaluation)"
            ]
        )


def from_stored(scape: str, stored: Mapping[str, Any]) -> Config:
    """The configuration stored with a population, validated again by the same rules (the rows
    may have been edited, or written by another version); a key it lacks because it was stored
    before the key existed means what the run did then (BEFORE_THE_KEY)."""
    stored = {**BEFORE_THE_KEY, **stored}
    return validate(scape, [("stored configuration", stored)], stored=True)


def check_new_values(origin: str, values: Mapping[str, Any]) -> None:
    """New values for a stored run (e.g. resume's new limits) held to every bound a new run's
    are, the bounds of reason included; ConfigError lists the problems."""
    problems = [
        f"{origin}: {problem}"
        for key, value in values.items()
        if (problem := _check_value(key, value, False)[1])
    ]
    if problems:
        raise ConfigError(problems)


def validate(
    scape: str,
    layers: Sequence[tuple[str, Mapping[str, Any]]],
    problems: Sequence[str] = (),
    *,
    stored: bool = False,
) -> Config:
    """Built-in defaults, then the scape's defaults, then each (origin, values) layer; every
    problem is reported, prefixed by the layer it came from. `stored`: a population's own
    configuration (see _check_value)."""
    spec = scape_spec(scape)
    problems = list(problems)
    values: dict[str, Any] = {}
    scape_options: dict[str, Any] = {key: option.default for key, option in spec.options.items()}
    for origin, layer in [(f"scape {scape} defaults", spec.defaults), *layers]:
        for key, value in layer.items():
            if key == "scape" and isinstance(value, Mapping):
                problems += _scape_options(spec, origin, value, scape_options)
                continue
            if key not in FIELDS:
                problems.append(f"{origin}: unknown key {key!r}{_suggest(key, FIELDS)}")
                continue
            normalised, problem = _check_value(key, value, stored)
            if problem:
                problems.append(f"{origin}: {problem}")
            else:
                values[key] = normalised
    problems += _cross_checks(values, spec, scape_options, stored)
    if problems:
        raise ConfigError(problems)
    return Config(**values, scape=scape_options)


def _scape_options(
    spec: ScapeSpec, origin: str, layer: Mapping[str, Any], options: dict[str, Any]
) -> list[str]:
    """Apply one layer's `[scape]` table to `options`; returns its problems."""
    problems = []
    for option, value in layer.items():
        if option not in spec.options:
            known = ", ".join(spec.options) or "none"
            problems.append(
                f"{origin}: scape {spec.name} has no option {option!r}"
                f"{_suggest(option, spec.options)} (options: {known})"
            )
        elif problem := spec.options[option].problem(value):
            problems.append(f"{origin}: scape.{option} {problem}")
        else:
            options[option] = value
    return problems


def _substrate_problems(values: Mapping[str, Any], defaults: Config) -> list[str]:
    """The substrate keys between themselves: a plastic substrate's CPPN reads a link's [I, O, W]
    (the CPP iow, which its seed always has) and decides every weight itself, so it has no link
    expression."""
    problems = []
    plasticity = values.get("substrate_plasticity", defaults.substrate_plasticity)
    plastic = [c for c in values.get("substrate_cpps", ()) if c in catalog.PLASTIC_CPPS]
    if plastic:
        problems.append(
            f"substrate_cpps: {', '.join(map(repr, plastic))} (a link's [I, O, W]) is not "
            "listed: a plastic substrate's seed reads it by itself, as its first CPP, and a "
            "substrate of plasticity 'none' cannot: remove it"
        )
    expression = values.get("substrate_link_expression", defaults.substrate_link_expression)
    if expression != "none" and plasticity in catalog.PLASTIC_SUBSTRATES:
        problems.append(
            f"substrate_link_expression = {expression!r} needs substrate_plasticity = 'none', "
            f"got {plasticity!r}: a plastic substrate's CPPN sets every weight itself; drop one"
        )
    return problems


def _cross_checks(
    values: Mapping[str, Any],
    spec: ScapeSpec,
    scape_options: Mapping[str, Any],
    stored: bool = False,
) -> list[str]:
    """Rules between keys, over the valid values (defaults for the others). The serial bound
    is one of reason for a new run: a stored run only fails it if it really makes that many
    agents (the database then refuses the serial), so it stays resumable."""
    defaults = Config()
    problems = []
    tags = sum(
        values.get(key, getattr(defaults, key))
        for key in ("sensor_tag_probability", "actuator_tag_probability")
    )
    if tags > 1:
        problems.append(
            f"sensor_tag_probability + actuator_tag_probability must be <= 1, got {tags}"
        )
    # Every generation gives each offspring a new serial, a 32-bit integer in the database.
    agents = values.get("population_size", defaults.population_size) * (
        values.get("max_generations", defaults.max_generations) + 1
    )
    if agents > INT32_MAX and not stored:
        problems.append(
            f"population_size × (max_generations + 1) must be <= {INT32_MAX:,} (agent serials "
            f"are 32-bit integers in the database), got {agents:,}: lower either"
        )
    sensors, actuators = spec.morphology(scape_options)
    problems += _substrate_problems(values, defaults)
    plasticity = values.get("substrate_plasticity", defaults.substrate_plasticity)
    if (
        spec.driver == "steady"
        and "substrate" in values.get("core", defaults.core)
        and plasticity in catalog.PLASTIC_SUBSTRATES
    ):
        problems.append(
            f"substrate_plasticity = {plasticity!r}: the {spec.name} world runs fixed-weight "
            "networks (a plastic substrate's rule is not packed with its robot): use 'none'"
        )
    if "substrate" in values.get("core", defaults.core):
        dimensions = substrate_dimensions([*sensors, *actuators])
        absent = [
            cpp
            for cpp in values.get("substrate_cpps", defaults.substrate_cpps)
            if catalog.cpp_vector_length(cpp, dimensions) is None
        ]
        if absent:
            problems.append(
                f"substrate_cpps: {', '.join(map(repr, absent))} do not exist on this scape's "
                f"{dimensions}-dimensional substrate: use others of "
                f"{', '.join(c for c in catalog.CPPS if catalog.cpp_vector_length(c, dimensions))}"
            )
    for key, ports in (("seed_sensors", sensors), ("seed_actuators", actuators)):
        if key in values and (
            problem := _tag_problem(key, values[key], tuple(p.name for p in ports))
        ):
            problems.append(problem)
    return problems
