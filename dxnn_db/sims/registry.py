"""The scape registry: one spec per scape, known before any simulation is imported.

A spec says what a scape looks like to the rest of the system — its morphology (sensor and
actuator ports with their vector lengths), the configuration defaults and options it brings, the
paper's table it reproduces — and where its simulation lives, as a lazy "module:Class" entry point
(the way Gymnasium's `register(id, entry_point=…)` works). Seed populations are made and
configurations validated from specs alone; `make_scape` imports the simulation only when a run
evaluates something.

A name is looked up, in order, among the scapes registered here, the families ("gym:ENV_ID",
"function:MODULE:NAME"), the `dxnn_db.scapes` entry-point group of installed packages (name ->
"module:Class"), and finally as "module:Class" itself. A third-party class declares its spec as
class attributes of `dxnn_db.sims.base.Scape` (`sensors`, `actuators`, `config_defaults`,
`option_specs`, `doc`).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from ..errors import UserError
from .ports import Option, Port

if TYPE_CHECKING:
    from .base import Scape

ENTRY_POINT_GROUP = "dxnn_db.scapes"


@dataclass(frozen=True)
class ScapeSpec:
    name: str
    sensors: tuple[Port, ...]
    actuators: tuple[Port, ...]
    entry_point: str | None = None  # "module:Class" of the simulation, imported by make_scape
    defaults: Mapping[str, Any] = field(default_factory=dict)  # general configuration keys
    options: Mapping[str, Option] = field(default_factory=dict)
    doc: str = ""
    kwargs: Mapping[str, Any] = field(default_factory=dict)  # passed to the class with the options
    paper: str | None = None  # the paper's table this scape reproduces (analysis/paper.py)
    # Families whose ports depend on the options (function scapes): options -> (sensors, actuators)
    ports: Callable[[Mapping[str, Any]], tuple[tuple[Port, ...], tuple[Port, ...]]] | None = None
    # How a run of this scape evolves: "generational" (private scapes, evolution/generational.py) or
    # "steady" (a public world many agents share, evolution/steady.py).
    driver: str = "generational"
    species: tuple[str, ...] = ()  # steady-state scapes: the species that co-evolve in the world
    # The sensors seed agents start connected to, from the options, when seed_sensors is empty.
    seed_sensors: Callable[[Mapping[str, Any]], tuple[str, ...]] | None = None

    def morphology(self, options: Mapping[str, Any]) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
        """(sensors, actuators) of a run with these scape options."""
        return self.ports(options) if self.ports is not None else (self.sensors, self.actuators)

    def make(self, options: Mapping[str, Any] | None = None) -> Scape:
        if self.entry_point is None:
            raise UserError(
                f"scape {self.name!r} has no simulation (its spec names no entry point)"
            )
        cls = import_reference(self.entry_point, f"scape {self.name}")
        scape = cls(dict(options or {}), **self.kwargs)
        scape.name = self.name
        return scape


_SPECS: dict[str, ScapeSpec] = {}
# "prefix" -> "module:function" describing "prefix:ARGUMENT" as a spec, imported on demand.
_FAMILIES: dict[str, str] = {}


def register(spec: ScapeSpec) -> None:
    _SPECS[spec.name] = spec


def register_family(prefix: str, describe: str) -> None:
    _FAMILIES[prefix] = describe


def scape_names() -> tuple[str, ...]:
    """The registered scapes (not the families or plug-ins), in registration order."""
    return tuple(_SPECS)


def families() -> tuple[str, ...]:
    return tuple(_FAMILIES)


def scape_spec(name: str) -> ScapeSpec:
    if name in _SPECS:
        return _SPECS[name]
    prefix, _, argument = name.partition(":")
    if argument and prefix in _FAMILIES:
        return import_reference(_FAMILIES[prefix], f"scape family {prefix}")(argument)
    plugged = _plug_ins().get(name)
    if plugged is not None:
        return spec_of_class(name, import_reference(plugged, f"scape {name}"))
    if _CLASS_REFERENCE.match(name):
        return spec_of_class(name, import_reference(name, f"scape {name}"))
    known = ", ".join([*_SPECS, *_plug_ins(), *(f"{p}:…" for p in _FAMILIES), "module:Class"])
    raise UserError(f"unknown scape {name!r}: choose one of {known}")


def make_scape(name: str, options: Mapping[str, Any] | None = None) -> Scape:
    """The simulation of a scape, built from its stored options (cheap; no database)."""
    return scape_spec(name).make(options)


_CLASS_REFERENCE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


def import_reference(reference: str, what: str) -> Any:
    """The object a "module:attribute" reference names; a clear UserError when it cannot."""
    module_name, _, attribute = reference.partition(":")
    try:
        target: Any = importlib.import_module(module_name)
    except Exception as err:  # noqa: BLE001 - whatever the module raises, the user gets one line
        raise UserError(
            f"{what}: cannot import module {module_name!r} ({type(err).__name__}: {err})"
        ) from None
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise UserError(f"{what}: module {module_name!r} has no {attribute!r}")
        target = getattr(target, part)
    return target


def spec_of_class(name: str, cls: Any) -> ScapeSpec:
    """The spec a Scape subclass declares in its class attributes (plug-ins, "module:Class")."""
    if not (isinstance(cls, type) and callable(getattr(cls, "evaluate", None))):
        raise UserError(f"scape {name!r} is not a subclass of dxnn_db.sims.base.Scape")
    if not getattr(cls, "sensors", ()) or not getattr(cls, "actuators", ()):
        raise UserError(
            f"scape {name!r} declares no sensors or no actuators: give the class "
            "`sensors = (Port(name, length), …)` and `actuators = (…)`"
        )
    return ScapeSpec(
        name=name,
        sensors=tuple(cls.sensors),
        actuators=tuple(cls.actuators),
        entry_point=f"{cls.__module__}:{cls.__qualname__}",
        defaults=dict(cls.config_defaults),
        options=dict(cls.option_specs),
        doc=cls.doc or (cls.__doc__ or "").strip().split("\n")[0],
    )


_plug_in_cache: dict[str, str] | None = None


def _plug_ins() -> dict[str, str]:
    """Scapes installed packages declare in the `dxnn_db.scapes` entry-point group."""
    global _plug_in_cache
    if _plug_in_cache is None:
        from importlib.metadata import entry_points

        _plug_in_cache = {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}
    return _plug_in_cache


# --- the built-in scapes ----------------------------------------------------------------------

register(
    ScapeSpec(
        "xor",
        (Port("xor_input", 2),),
        (Port("xor_output", 1),),
        entry_point="dxnn_db.sims.xor:Xor",
        doc="XOR of two inputs in {-1, 1}; solved when every output is within 0.5 of its target",
    )
)

_DPB_OPTIONS = {
    "variant": Option("gomez", "simulator variant (docs/scapes.md)", ("gomez", "neat")),
    "champion_test": Option(
        "improving",
        "damped task: test an evaluation that balances 1,000 steps when it improves the agent's "
        "best ('improving', the spec) or always ('every', a diagnostic variant)",
        ("improving", "every"),
    ),
    "generalization": Option(
        "champion",
        "the 625-start generalization score: of the run's champion ('champion'), also of every "
        "evaluation that solves ('every', costs a test per solution), or of none ('none')",
        ("champion", "every", "none"),
    ),
}
for _name, _velocities, _damped, _bmm, _paper, _doc in (
    ("dpb-v", True, False, 10, "Table 1", "double pole balancing with velocities (paper Table 1)"),
    (
        "dpb-nv",
        False,
        False,
        20,
        "Table 2 (standard fitness)",
        "double pole balancing without velocities (paper Table 2, standard fitness)",
    ),
    (
        "dpb-nv-damped",
        False,
        True,
        20,
        "Table 2 (damped fitness)",
        "double pole balancing without velocities, damped fitness (Table 2)",
    ),
):
    register(
        ScapeSpec(
            _name,
            (Port("pole_state", 6) if _velocities else Port("pole_angles", 3),),
            (Port("cart_force", 1),),
            entry_point="dxnn_db.sims.dpb.scape:DoublePole",
            defaults={"base_max_mistakes": _bmm},
            options=_DPB_OPTIONS,
            doc=_doc,
            kwargs={"velocities": _velocities, "damped": _damped},
            paper=_paper,
        )
    )

_FLATLAND_DEFAULTS = {  # the paper's §8.1 set-up
    "population_size": 10,
    "base_max_mistakes": 20,
    "activations": ["tanh", "sin", "linear", "gaussian", "sqrt", "absolute", "log"],
    "sensor_tag_probability": 0.1,
    "actuator_tag_probability": 0.1,
    "max_generations": 1,  # no generations in a steady-state run
}


def _world_problem(value: Any) -> str | None:
    from .flatland.config import FlatlandConfig  # a leaf module: dataclasses only

    if not isinstance(value, Mapping):
        return f"must be a table of world constants, got {value!r}"
    try:
        FlatlandConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
    except (TypeError, ValueError) as err:
        return f"is not a valid world: {err} (docs/flatland-world.md lists the constants)"
    return None


_FLATLAND_OPTIONS = {
    "world": Option(
        {},
        "world constants to change, e.g. {max_age = 5000, plants = 20} (docs/flatland-world.md)",
        check=_world_problem,
    ),
    "sensors": Option(
        "range+color",
        "what seed agents start connected to: 'range+color', or 'range' (they must evolve a "
        "link to the color sensor, add_sensor_tag)",
        ("range+color", "range"),
    ),
}
for _name, _species, _poison, _budget, _doc in (
    ("flatland-food", ("prey",), 0, 25_000, "Flatland food gathering (paper §8.2)"),
    ("flatland-poison", ("prey",), 10, 50_000, "Flatland dangerous food gathering (paper §8.3)"),
    (
        "flatland-predprey",
        ("prey", "predator"),
        0,
        100_000,
        "Flatland predators vs prey, two co-evolving species (paper §8.4)",
    ),
):
    register(
        ScapeSpec(
            _name,
            (Port("range", 5), Port("color", 5)),
            (Port("two_wheels", 2),),
            entry_point="dxnn_db.sims.flatland.scape:FlatlandScape",
            defaults={**_FLATLAND_DEFAULTS, "max_evaluations": _budget},
            options=_FLATLAND_OPTIONS,
            doc=_doc,
            kwargs={"species": _species, "poison": _poison},
            driver="steady",
            species=_species,
            seed_sensors=lambda options: tuple(options.get("sensors", "range+color").split("+")),
        )
    )

register(
    ScapeSpec(
        "boxes",
        (Port("boxes_field", 121, (11, 11)),),
        (Port("boxes_answer", 121, (11, 11)),),
        entry_point="dxnn_db.sims.boxes:Boxes",
        # the budget is evaluations (as in HyperNEAT's boxes runs): no generation cap binds
        defaults={"max_evaluations": 30_000, "max_generations": 1_000_000},
        options={
            "ties": Option(
                "mean",
                "outputs tied at the highest: 'mean' counts each alike (the expected score of a "
                "random pick), 'first' takes the first in row-major order (Gauci's loop)",
                choices=("mean", "first"),
            )
        },
        doc="boxes visual discrimination (Gauci & Stanley 2007): point at the big box of two on "
        "an 11×11 field; 75 fixed trials (docs/boxes.md)",
    )
)


def _tmaze_ports(options: Mapping[str, Any]) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
    from .tmaze import ACTUATORS, SENSORS  # numpy and the kernels only, once a run needs them

    ports = options.get("ports", "book")
    return SENSORS[ports], ACTUATORS[ports]


register(
    ScapeSpec(
        "tmaze",
        (Port("tmaze_reward", 1), Port("tmaze_range", 3)),
        (Port("tmaze_turn", 3),),
        entry_point="dxnn_db.sims.tmaze:TMaze",
        # Sher's benchmark: 5,000 evaluations, no generation cap, tuning of 10 attempts
        defaults={"max_evaluations": 5_000, "max_generations": 1_000_000, "base_max_mistakes": 10},
        options={
            "ports": Option(
                "book",
                "'book': sensors reward (1) and range (3), actuator [left, forward, right] "
                "(Sher's book, which made his curves); 'dxnn2': one sensor of 4, one output "
                "thresholded at ±0.33 (docs/tmaze.md)",
                choices=("book", "dxnn2"),
            ),
            "goal": Option(
                "optimum",
                "'optimum': a run stops at fitness 149.2; 'none': never (Sher's fitness_goal = "
                "inf: the run spends its whole budget, as dxnn bench tmaze runs it)",
                choices=("optimum", "none"),
            ),
            "swap": Option(
                "evaluation",
                "the swap trial: 'evaluation' drawn from the episode seed and a digest of the "
                "network, a new draw per network evaluated (Sher's); 'phase' from the episode "
                "seed alone, every evaluation of a tuning phase alike (tuning can then fit a "
                "network to that one trial: docs/tmaze.md)",
                choices=("evaluation", "phase"),
            ),
        },
        doc="Sher's discrete T-maze: 100 trials, rewards 1 and 0.2 swap at trial 35 + U{1..30}, "
        "crash −0.4, start 50, optimum 149.2 (docs/tmaze.md)",
        ports=_tmaze_ports,
    )
)

register(
    ScapeSpec(
        "retina",
        (Port("retina", 8, (4, 2)), Port("retina_bias", 1)),
        (Port("retina_answer", 2, (2,)),),
        entry_point="dxnn_db.sims.retina:Retina",
        defaults={"max_evaluations": 10_000, "max_generations": 1_000_000},
        options={
            "encoding": Option(
                "binary",
                "pixel values: 'binary' (on 1, off 0, as goESHyperNEAT) or 'signed' (1, -1)",
                choices=("binary", "signed"),
            ),
            "error": Option(
                "thresholded",
                "E of F = 1000/(1 + E): 'thresholded' (goESHyperNEAT's: the wrong answers) or "
                "'squared' (HANDS's raw squared error, targets ±1); solved is all right either way",
                choices=("thresholded", "squared"),
            ),
        },
        doc="the left & right retina (Kashtan & Alon 2005), goESHyperNEAT's objects, all 256 "
        "retinas; F = 1000/(1 + wrong answers), solved when all are right (docs/retina.md)",
    )
)

register_family("gym", "dxnn_db.sims.gym_scape:describe")
register_family("function", "dxnn_db.sims.function:describe")


def markdown_table() -> str:
    """The registered scapes as the table docs/scapes.md shows (a test keeps the page current)."""

    def ports(items: tuple[Port, ...]) -> str:
        return ", ".join(f"`{p.name}` ({p.vector_length})" for p in items)

    lines = [
        "| scape | sensors | actuators | options | defaults | what |",
        "|---|---|---|---|---|---|",
    ]
    for name, spec in _SPECS.items():
        if spec.entry_point is None:  # described but not runnable (tests register such)
            continue
        options = ", ".join(f"`{key}`" for key in spec.options) or "-"
        unused = {"max_generations"} if spec.driver == "steady" else set()  # no generations
        defaults = (
            ", ".join(f"`{k}` = {v}" for k, v in spec.defaults.items() if k not in unused) or "-"
        )
        lines.append(
            f"| `{name}` | {ports(spec.sensors)} | {ports(spec.actuators)} | {options} | "
            f"{defaults} | {spec.doc} |"
        )
    return "\n".join(lines)
