"""A plain Python fitness function as a private scape: `dxnn_db.evolve(fitness, sensors=…)`.

The scape is named `function:MODULE:NAME`, so worker processes and a later `dxnn resume` import
the function by that reference (a lambda or a nested function has none: it is refused). Its
morphology comes from the options `sensors` and `actuators`, lists of vector lengths (ports
`input0`, `input1` … and `output0` …). The function is called once per evaluation with a
`Network` (`reset()`, `step(inputs) -> outputs`, inputs the sensors' vectors concatenated) and
returns the fitness, or `(fitness, solved)`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import UserError
from .base import Evaluation, Scape
from .registry import Option, Port, ScapeSpec, import_reference

PREFIX = "function"


def _lengths_problem(value: Any) -> str | None:
    if (
        isinstance(value, list | tuple)
        and value
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
    ):
        return None
    return f"must be a non-empty list of positive vector lengths, got {value!r}"


OPTIONS = {
    "sensors": Option([1], "vector length of each sensor", check=_lengths_problem),
    "actuators": Option([1], "vector length of each actuator", check=_lengths_problem),
}


def _ports(options: Mapping[str, Any]) -> tuple[tuple[Port, ...], tuple[Port, ...]]:
    return (
        tuple(Port(f"input{i}", n) for i, n in enumerate(options.get("sensors", [1]))),
        tuple(Port(f"output{i}", n) for i, n in enumerate(options.get("actuators", [1]))),
    )


def reference_of(function: Callable) -> str:
    """The scape name of a fitness function; a UserError when workers could not import it."""
    module = getattr(function, "__module__", None)
    qualname = getattr(function, "__qualname__", "")
    if not callable(function) or module is None or "<" in qualname:
        raise UserError(
            f"the fitness function {qualname or function!r} cannot be imported by name (a lambda "
            "or a function defined inside another): define it with `def` at the top level of a "
            "module"
        )
    name = f"{PREFIX}:{module}:{qualname}"
    if module != "__main__" and import_reference(f"{module}:{qualname}", name) is not function:
        raise UserError(f"{name} does not name the function given: define it at module level")
    return name


def describe(reference: str) -> ScapeSpec:
    """The spec of function:MODULE:NAME (its function must import)."""
    if reference.count(":") != 1:
        raise UserError(f"scape 'function:{reference}' must look like function:MODULE:NAME")
    # Imported now, so a mistyped name is refused before a population is stored.
    import_reference(reference, f"scape function:{reference}")
    return ScapeSpec(
        f"{PREFIX}:{reference}",
        (),
        (),
        entry_point=f"{__name__}:FunctionScape",
        options=OPTIONS,
        doc=f"the Python fitness function {reference}",
        kwargs={"reference": reference},
        ports=_ports,
    )


class FunctionScape(Scape):
    def __init__(self, options: dict[str, Any] | None = None, *, reference: str):
        super().__init__(options)
        self.reference = reference
        self.fitness = import_reference(reference, f"scape function:{reference}")

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        from ..runtime.network import Network

        result = self.fitness(Network(net))
        fitness, solved = result if isinstance(result, tuple) else (result, False)
        if not (
            isinstance(fitness, numbers.Real)
            and not isinstance(fitness, bool)
            and math.isfinite(fitness)
        ):
            raise UserError(
                f"fitness function {self.reference} returned {result!r}: it must return a finite "
                "number, or (number, solved)"
            )
        return Evaluation(float(fitness), goal=bool(solved))
