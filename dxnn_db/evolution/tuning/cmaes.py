"""Beyond the paper: CMA-ES (the `cma` package) as the tuning phase's local search.

It optimises exactly what the paper's targeted tuning perturbs — the parameters of the NGN
neurons (weights, biases, learning parameters) — starting from the agent's stored values, with
step size `cmaes_sigma` and population `cmaes_popsize` (0: cma's default, 4 + 3 ln n). It stops
by the paper's rule counted in evaluations: MaxMistakes consecutive evaluations without a new
best, the goal, or the run's budget; every episode is one evaluation, so a CMA-ES generation is
asked one candidate at a time. When CMA-ES stops on its own criteria first it restarts from the
best parameters. Its randomness comes from the agent's tuning Generator (cma's `randn` option),
so runs stay deterministic and resumable.

Checkpoint: cma can only pickle its state (`pickle_dumps`), and a pickle is no database value.
As every random number cma uses comes from our Generator, the current CMA-ES run is instead
replayed: the checkpoint keeps the Generator's state and x0 when the run started, how many
generations it asked and every loss told to it; rebuilding creates the same ES and asks and tells
it again (no episode is re-run), which reproduces it exactly. Earlier runs (before a restart)
are not needed. The replay costs cma's own work for the evaluations of one run, milliseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ... import catalog
from ...errors import UserError
from ...optional import import_without_plotting
from . import strategy
from .problem import TuningProblem
from .tuner import Tuner, encode


@strategy("cmaes")
class CmaEs(Tuner):
    """CMA-ES over the targeted parameters, asked and told one candidate at a time."""

    def __init__(self, problem: TuningProblem, rng: np.random.Generator) -> None:
        super().__init__(problem, rng)
        try:  # helper processes skip the configuration's check: pycma without its plotting here too
            cma = import_without_plotting("cma")
        except ImportError as err:  # configuration checks this first (config.py); a last guard
            raise UserError(
                catalog.missing_extra("cmaes") or f"the cma package cannot be imported: {err}"
            ) from None
        self._cma = cma
        self.mistakes = 0  # consecutive evaluations without a new best
        self._es: Any = None  # cma.CMAEvolutionStrategy of the current run
        # The current run, enough to replay it: see the module docstring.
        self._run_rng: dict[str, Any] = {}
        self._x0 = np.zeros(0)
        self._generations = 0  # generations asked of this run
        self._losses: list[float] = []  # every loss told to this run
        self._candidates: list[np.ndarray] | None = None  # the generation being evaluated
        self._told: list[float] = []  # its losses so far

    def _start_run(self, x0: np.ndarray | None = None) -> None:
        targeted, config = self.problem.targeted, self.problem.config
        if x0 is None:
            # cma needs at least two dimensions: a lone parameter gets a dummy partner it ignores.
            pad = np.zeros(1 if len(targeted) == 1 else 0)
            # Clamped, as cma refuses an x0 outside its bounds (stored weights may be: the clamp
            # applies after perturbations); a no-op for every x0 within them.
            x0 = self.problem.clamp(np.concatenate([self.best_params[targeted], pad]))
        options = {
            "randn": lambda *shape: self.rng.standard_normal(shape),
            "seed": float("nan"),  # no clock-based seeding: `randn` is the source
            "verbose": -9,
            "bounds": [-config.weight_clamp, config.weight_clamp],
        }
        if config.cmaes_popsize:
            options["popsize"] = config.cmaes_popsize
        self._run_rng = self.rng.bit_generator.state
        self._x0 = x0.copy()
        self._es = self._cma.CMAEvolutionStrategy(x0, config.cmaes_sigma, options)
        self._generations, self._losses, self._candidates = 0, [], None

    def _ask_generation(self) -> None:
        self._candidates = self._es.ask()
        self._generations += 1
        self._told = []

    def _learn(self, loss: float) -> None:
        assert self._candidates is not None
        self._told.append(loss)
        self._losses.append(loss)
        if len(self._told) == len(self._candidates):
            self._es.tell(self._candidates, self._told)
            self._candidates = None

    def propose(self) -> np.ndarray:
        if self._candidates is None:
            while self._es is None or self._es.stop():  # cma's own stop: restart from the best
                self._start_run()
            self._ask_generation()
        assert self._candidates is not None
        targeted = self.problem.targeted
        params = self.best_params.copy()
        params[targeted] = self._candidates[len(self._told)][: len(targeted)]
        return self.problem.clamp(params)

    def observe(self, fitness: float, improved: bool) -> None:
        self.mistakes = 0 if improved else self.mistakes + 1
        # As RIM's AttemptCounter, which starts at 1: the first evaluation counts as a mistake.
        if self.mistakes >= self.mistake_limit - 1:
            self.gave_up = True
        else:
            self._learn(-fitness)  # cma minimises

    def search_state(self) -> dict[str, Any]:
        run = None
        if self._es is not None:
            run = {
                "rng": self._run_rng,
                "x0": self._x0.tolist(),
                "generations": self._generations,
                "losses": [encode(loss) for loss in self._losses],
            }
        return {"mistakes": self.mistakes, "run": run}

    def load_search_state(self, state: dict[str, Any]) -> None:
        self.mistakes = state["mistakes"]
        run = state["run"]
        if run is None:
            return
        now = self.rng.bit_generator.state
        self.rng.bit_generator.state = run["rng"]
        self._start_run(np.array(run["x0"], dtype=np.float64))
        losses = [float(loss) for loss in run["losses"]]
        for _ in range(run["generations"]):
            if self._es.stop():  # it did not stop then, or a new run would have started
                break
            self._ask_generation()
            for loss in losses[len(self._losses) : len(self._losses) + len(self._candidates)]:
                self._learn(loss)
        replayed = (self._generations, len(self._losses)) == (run["generations"], len(losses))
        if not replayed or self.rng.bit_generator.state != now:
            raise RuntimeError("replaying the CMA-ES run did not reproduce it (another cma?)")
