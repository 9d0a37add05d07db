"""What a scape is to the tuner: something that evaluates a compiled network.

A scape is built from plain options (so a worker process can build its own) and never sees the
database. One `evaluate` call is one fitness computation — one evaluation in the paper's count.
The built-in scapes are described in registry.py; a third-party scape (`dxnn run module:Class`, or
the `dxnn_db.scapes` entry-point group) declares its spec here, as class attributes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from .ports import Option, Port

if TYPE_CHECKING:
    from ..runtime.phenotype import Net


@dataclass(frozen=True)
class Evaluation:
    fitness: float
    goal: bool = False  # this evaluation alone reaches the scape's goal
    # The goal is decided by `champion_test`, run when this evaluation improves the agent's best
    # (spec), or whenever it needs one if `always_test` (a diagnostic variant).
    needs_test: bool = False
    always_test: bool = False


class Scape:
    """Base class of the private scapes (one network per episode).

    Subclasses get their stored scape options as `options` (defaults filled in) and the spec's
    keyword arguments; `name` is set by `make_scape`."""

    # The spec of a third-party scape (built-in scapes are described in registry.py instead).
    sensors: ClassVar[tuple[Port, ...]] = ()
    actuators: ClassVar[tuple[Port, ...]] = ()
    config_defaults: ClassVar[dict[str, Any]] = {}
    option_specs: ClassVar[dict[str, Option]] = {}
    doc: ClassVar[str] = ""

    name: str = ""

    def __init__(self, options: dict[str, Any] | None = None):
        self.options = dict(options or {})

    def evaluate(self, net: Net, episode_seed: int) -> Evaluation:
        raise NotImplementedError

    def champion_test(self, net: Net) -> tuple[bool, dict[str, Any]]:
        """For scapes whose goal is a separate test (not counted as an evaluation)."""
        raise NotImplementedError(f"scape {self.name} has no champion test")

    def describe_solution(self, net: Net) -> dict[str, Any] | None:
        """Measurements of every network that reaches the goal during tuning (not evaluations),
        stored with its tuning row. Most scapes measure only the run's final champion instead
        (`solution_report`), which costs once per run."""
        return None

    def episode_inputs(self, net: Net, episode_seed: int) -> Any:
        """The input vectors `net` reads in one episode from reset, in order (steps, inputs),
        or None where the scape cannot say: what a picture of a plastic substrate's weights
        over time replays (analysis/substrate_drawing.py)."""
        return None

    def solution_report(self, net: Net) -> dict[str, Any] | None:
        """Measurements of the run's final champion (not evaluations), merged into its tuning
        row when the run ends: e.g. the double pole generalization score."""
        return None
