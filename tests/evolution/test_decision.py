"""The end of a generation decided on plain data (evolution/decision.py), by hand."""

from __future__ import annotations

from dataclasses import replace

import pytest

from dxnn_db.config import resolve
from dxnn_db.evolution.decision import decide, generation_stat, plan_selection, stalled
from dxnn_db.records import TunedAgent


def agent(serial, fitness, evaluations, goal=None, neurons=1):
    return TunedAgent(
        agent_id=100 + serial,
        serial=serial,
        fitness=fitness,
        evaluations=evaluations,
        goal_evaluation=goal,
        neurons=neurons,
        fingerprint=None,
        wall_time=0.0,
    )


CONFIG = replace(resolve("xor"), max_evaluations=1_000, max_generations=10)
TUNED = [agent(0, 5.0, 10, neurons=2), agent(1, 9.0, 20, goal=7, neurons=3), agent(2, 9.0, 15)]


def test_the_first_to_reach_the_goal_is_the_champion_and_the_count_stops_at_its_tick():
    decision = decide(3, 100, TUNED, CONFIG)
    # lockstep: every agent still tuning pays one evaluation a tick, up to tick 7: 3 x 7
    assert (decision.evaluations, decision.champion.serial) == (121, 1)
    assert (decision.solved, decision.outcome) == (True, "solved")


def test_without_a_solver_the_best_fitness_then_fewer_neurons_wins():
    unsolved = [replace(t, goal_evaluation=None) for t in TUNED]
    decision = decide(3, 100, unsolved, CONFIG)
    assert (decision.evaluations, decision.champion.serial) == (145, 2)  # 10 + 20 + 15
    assert (decision.solved, decision.outcome) == (False, None)


def test_the_budget_ends_the_run_at_the_first_tick_that_reaches_it():
    unsolved = [replace(t, goal_evaluation=None) for t in TUNED]
    # 30 left: tick 9 costs 27, tick 10 costs 10 + 10 + 10 = 30
    decision = decide(3, 970, unsolved, CONFIG)
    assert (decision.evaluations, decision.outcome) == (1_000, "max_evaluations")
    # a solver past the budget does not count; with 10 left, tick 3 costs 9 and tick 4 costs 12:
    # the limit is passed by a few (docs/commands.md, "Limits are approximate")
    decision = decide(3, 990, TUNED, CONFIG)
    assert (decision.solved, decision.outcome, decision.evaluations) == (
        False,
        "max_evaluations",
        1_002,
    )


def test_the_last_generation_the_limit_allows_ends_the_run():
    unsolved = [replace(t, goal_evaluation=None) for t in TUNED]
    assert decide(8, 0, unsolved, CONFIG).outcome is None
    assert decide(9, 0, unsolved, CONFIG).outcome == "max_generations"


def test_the_competition_by_hand():
    """Fitness 4, 3, 2, 1, one neuron each, population 4: the top half is kept; energy cost
    10/4 = 2.5 allots round(1.6) = 2 and round(1.2) = 1, normalised by 3/4 to 3 and 1: serial 0
    lives on with two offspring, serial 1 alone, serials 2 and 3 die."""
    tuned = [agent(s, f, 10) for s, f in enumerate((4.0, 3.0, 2.0, 1.0))]
    selection = plan_selection(tuned, 10, replace(CONFIG, population_size=4))
    assert selection.removed == [102, 103]
    assert selection.offspring == [(10, 100), (11, 100)]
    assert (selection.next_serial, selection.survivors) == (12, 2)


def test_a_stall_needs_the_configured_window_without_gain():
    config = replace(CONFIG, stall_generations=2, stall_gain=0.1)
    best = [1.0, 1.05, 1.08, 2.0]
    assert not stalled(best, 1, config)  # not two generations yet
    assert stalled(best, 2, config)  # 1.08 <= 1.0 + 10%
    assert not stalled(best, 3, replace(config, stall_generations=0))


def test_generation_statistics():
    stat = generation_stat([1.0, 2.0, 4.0], [1, 2, 3, 4], ["a", "b", "a", "c"])
    assert (stat.best, stat.least, stat.mean_neurons, stat.diversity) == (4.0, 1.0, 2.5, 3)
    assert stat.mean == pytest.approx(7 / 3, abs=0, rel=1e-15)
    empty = generation_stat([], [2], ["a"])  # nobody has a fitness yet
    assert (empty.best, empty.mean, empty.least) == (0.0, 0.0, 0.0)
