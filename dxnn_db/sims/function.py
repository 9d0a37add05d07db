"""A plain Python fitness function as a private scape: `dxnn_db.evolve(fitness, sensors=…)`.

The scape is named `function:MODULE:NAME`, so worker processes and a later `dxnn resume` import
the function by that reference (a lambda or a nested function has none: it is refused). Its
morphology comes from the options `sensors` and `actuators`, lists of vector lengths (ports
`input0`, `input1` … and `output0` …). The function is called once per evaluation with a
`Network` (`reset()`, `step(inputs) -> outputs`, inputs the sensors' vectors concatenated) and
returns the fitness, or `(fitness, solved)`.

A function defined in the script being run (`__main__`) is refused: no other process can import
it. An exception the function raises becomes a `FitnessError`, one line naming the function, the
agent and the exception; it ends the run before the tuning phase's results are written, so
`dxnn resume` continues the run once the function is fixed.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import FitnessError, UserError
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
    if module == "__main__":
        raise UserError(
            f"the fitness function {qualname} is defined in the script being run (__main__), "
            "which `dxnn resume`, `dxnn eval` and worker processes cannot import: move it to a "
            "module of its own (e.g. my_fitness.py beside the script) and import it from there"
        )
    if import_reference(f"{module}:{qualname}", name) is not function:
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

        try:
            result = self.fitness(Network(net))
        except Exception as err:  # noqa: BLE001 - whatever it raises, the user gets one line
            raise FitnessError(self._raised(err)) from err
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

    def _raised(self, err: Exception) -> str:
        lines = [line for line in str(err).splitlines() if line.strip()]
        last = f"{type(err).__name__}: {lines[-1]}" if lines else type(err).__name__
        agent = _agent_being_tuned()
        population = agent.rpartition("/")[0] if agent else "NAME"
        return (
            f"fitness function {self.reference} raised {last}"
            + (f" evaluating agent {agent}" if agent else "")
            + "; the run stopped before this tuning phase was written: fix the function, then "
            f"`dxnn resume {population}` continues the run"
        )


def _agent_being_tuned() -> str | None:
    """The label (POPULATION/SERIAL) of the agent whose network is being evaluated: the tuning
    phase's `Episodes` that called us holds its phenotype. The scape interface passes only the
    network, so the caller's frame is the one place that names it."""
    frame = sys._getframe(2)  # noqa: SLF001 - _raised <- evaluate <- the caller
    for _ in range(4):
        if frame is None:
            return None
        label = getattr(getattr(frame.f_locals.get("self"), "phenotype", None), "label", None)
        if isinstance(label, str):
            return label
        frame = frame.f_back
    return None
