"""Beyond the paper: CMA-ES (the `cma` package) as the tuning phase's local search.

It optimises exactly what the paper's targeted tuning perturbs — the parameters of the NGN
neurons (weights, biases, learning parameters) — starting from the agent's stored values, with
step size `cmaes_sigma` and population `cmaes_popsize` (0: cma's default, 4 + 3 ln n). It stops
by the paper's rule counted in evaluations: MaxMistakes consecutive evaluations without a new
best, the goal, or the run's budget; every episode is one evaluation. When CMA-ES stops on its
own criteria first it restarts from the best parameters. Its randomness comes from the agent's
tuning Generator (cma's `randn` option), so runs stay deterministic and resumable.
"""

from __future__ import annotations

import numpy as np

from ... import catalog
from ...errors import UserError
from . import strategy
from .problem import TuningProblem


@strategy("cmaes")
def cmaes(problem: TuningProblem) -> None:
    try:
        import cma
    except ModuleNotFoundError:
        raise UserError(catalog.missing_extra("cmaes")) from None
    problem.evaluate(problem.best_params.copy())
    targeted = problem.targeted
    if not len(targeted):
        return
    config, rng = problem.config, problem.rng
    options = {
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": float("nan"),  # no clock-based seeding: `randn` is the source
        "verbose": -9,
        "bounds": [-config.weight_clamp, config.weight_clamp],
    }
    if config.cmaes_popsize:
        options["popsize"] = config.cmaes_popsize
    # cma needs at least two dimensions: a lone parameter gets a dummy partner it ignores.
    pad = 1 if len(targeted) == 1 else 0
    mistakes = 0  # consecutive evaluations without a new best
    while not problem.done:
        x0 = np.concatenate([problem.best_params[targeted], np.zeros(pad)])
        es = cma.CMAEvolutionStrategy(x0, config.cmaes_sigma, options)
        while not es.stop():
            candidates = es.ask()
            losses = []
            for x in candidates:
                params = problem.best_params.copy()
                params[targeted] = x[: len(targeted)]
                before = problem.best_fitness
                losses.append(-problem.evaluate(problem.clamp(params)))  # cma minimises
                mistakes = 0 if problem.best_fitness > before else mistakes + 1
                if problem.done or mistakes >= problem.max_mistakes - 1:
                    return
            es.tell(candidates, losses)
