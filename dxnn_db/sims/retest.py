"""The task's own test of one network, for `dxnn eval`: what a user runs to check a claim.

No database here: the caller gives the genotype, the scape, its options and the weight clamp
(from the population that stored the agent, or from an exported file). What is measured:

- double pole (dpb-v, dpb-nv, dpb-nv-damped): one evaluation (its fitness: steps balanced, or
  the damped fitness), the 100,000-step run from the standard start (the champion test's first
  half; solved at 100,000) and the generalization score over the 625 standard starts (each
  balanced for 1,000 steps); on the damped task also the champion test itself (100,000 steps,
  then at least 200 of the 625 starts), as the tuning phase ran it;
- xor: the four outputs beside their targets, the fitness and whether every output is within
  0.5 of its target;
- boxes: the fitness, and the mean distance errors on the 75 training trials and the 7,952-pair
  generalization set at 11×11 through the agent's network; for a substrate core also at 11×11,
  33×33 and 55×55 with its CPPN decoded again there (sims/boxes.py, docs/boxes.md);
- any other private scape: the fitness of one evaluation (episode seed as given) and whether it
  reached the goal.

All of these are deterministic given the network and, for a random scape, the episode seed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import UserError
from ..genotype import Genotype
from ..runtime.phenotype import compile_genotype
from .registry import make_scape, scape_spec


def retest(
    genotype: Genotype,
    scape: str,
    scape_options: dict[str, Any],
    weight_clamp: float,
    episode_seed: int = 0,
) -> dict[str, Any]:
    """The task's test of `genotype` on `scape`: a JSON-ready dict (see the module)."""
    if scape_spec(scape).driver == "steady":
        raise UserError(
            f"scape {scape} evaluates an agent as one life in a shared world, which depends on "
            "the other agents: `dxnn eval` has no test of one agent for it; watch exported "
            "agents with `dxnn replay --prey FILE.json`"
        )
    net = compile_genotype(genotype, weight_clamp).agent_net
    simulation = make_scape(scape, scape_options)
    from .dpb.scape import LONG_RUN, DoublePole
    from .xor import Xor

    evaluation = simulation.evaluate(net, episode_seed)
    result: dict[str, Any] = {
        "scape": scape,
        "fitness": evaluation.fitness,
        "episode_seed": episode_seed,
    }
    if isinstance(simulation, DoublePole):
        long_run = simulation.episode(net, LONG_RUN)
        result["long_run"] = long_run  # steps of 100,000 balanced from the standard start
        result["generalization"] = simulation.generalization(net)  # of 625 starts
        if simulation.damped:
            passed, test = simulation.champion_test(net)
            result["champion_test"] = {"passed": passed, **test}
            result["solved"] = passed
        else:
            result["solved"] = long_run >= LONG_RUN
    elif isinstance(simulation, Xor):
        from ..runtime.network import Network
        from .xor import INPUTS, TARGETS, TOLERANCE

        network = Network(net, genotype)
        outputs = []
        for inputs, target in zip(INPUTS, TARGETS, strict=True):
            network.reset()  # as the scape: reset before each pattern, one cycle on it
            output = float(network.step(inputs)[0])
            outputs.append({"inputs": inputs.tolist(), "target": float(target), "output": output})
        result["outputs"] = outputs
        result["solved"] = bool(
            np.all([abs(o["output"] - o["target"]) <= TOLERANCE for o in outputs])
        )
    elif scape == "boxes":
        from .boxes import measure_genotype

        measured = measure_genotype(genotype, weight_clamp)
        result["boxes"] = {key: value for key, value in measured.items() if key != "fitness"}
        result["solved"] = evaluation.goal
    else:
        result["solved"] = evaluation.goal
    return result


def agreement(result: dict[str, Any], stored: dict[str, Any]) -> dict[str, bool]:
    """Which stored figures the test reproduced: fitness, and those of the stored champion test
    or solution report (long run, generalization score, champion test passed)."""
    checks: dict[str, bool] = {}
    if stored.get("fitness") is not None:
        checks["fitness"] = bool(np.isclose(result["fitness"], stored["fitness"], rtol=1e-9))
    test = stored.get("champion_test") or {}
    if "long_run" in test and "long_run" in result:
        checks["long_run"] = test["long_run"] == result["long_run"]
    if "generalization" in test and "generalization" in result:
        checks["generalization"] = test["generalization"] == result["generalization"]
    if "generalization_test" in test and "champion_test" in result:
        checks["champion_test"] = test["generalization_test"] == result["champion_test"]["passed"]
    return checks
