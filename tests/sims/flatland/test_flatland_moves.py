"""The compiled move phase against the reference (pymunk's queries, robot by robot): identical
numbers, step by step, on random crowded worlds; and a world of networks only, whose step is one
compiled call, against the same passes called one by one (timed) and the reference."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.moves import hypot
from dxnn_db.sims.flatland.policies import forager, hunter
from dxnn_db.sims.flatland.world import World

from .conftest import build_net


def test_hypot_is_pythons_math_hypot():
    rng = np.random.default_rng(3)
    a = rng.uniform(-20, 20, 50_000) * 10.0 ** rng.integers(-12, 5, 50_000)
    b = rng.uniform(-20, 20, 50_000) * 10.0 ** rng.integers(-12, 5, 50_000)
    special = [0.0, -0.0, 5e-324, 1e-310, 3.0, 4.0, 1e300, -7.5, math.inf]
    pairs = list(zip(a.tolist(), b.tolist(), strict=True))
    pairs += [(x, y) for x in special for y in special]
    mismatches = [(x, y) for x, y in pairs if hypot(x, y) != math.hypot(x, y)]
    assert mismatches == []
    assert math.isnan(hypot(math.nan, 1.0))


def crowded(seed: int) -> tuple[FlatlandConfig, dict]:
    """A small arena, many robots of both species (networks, scripted and constant drives,
    varied energies), plants and poison: pushing, blocking, eating and predation every step."""
    rng = np.random.default_rng(seed)
    side = float(rng.uniform(110.0, 180.0))
    config = FlatlandConfig(
        plants=int(rng.integers(3, 14)),
        poison=int(rng.integers(1, 8)),
        plant_area=(0.0, side, 0.0, side),
        prey_area=(0.0, side, 0.0, side),
        predator_area=(side / 3, side * 1.3, 0.0, side),
        max_age=int(rng.integers(30, 150)),
    )
    plan = {
        "prey": int(rng.integers(4, 14)),
        "predator": int(rng.integers(1, 6)),
        "controllers": int(rng.integers(1 << 30)),
    }
    return config, plan


def populate(worlds: list[World], config: FlatlandConfig, plan: dict, networks_only: bool):
    """Fills each world with the plan's robots, the same in each (networks, scripted and
    constant drives, varied energies); returns enter(w, species), which adds the next robot of
    that species to world w."""
    streams = [np.random.default_rng(plan["controllers"]) for _ in worlds]
    serials = [{"prey": 0, "predator": 0} for _ in worlds]

    def enter(w: int, species: str) -> None:
        rng, serial = streams[w], serials[w][species]
        choice = 0 if networks_only else int(rng.integers(4))
        if choice == 0:
            controller = build_net(rng, recurrent=bool(rng.integers(2)))
        elif choice == 1:
            controller = forager(config) if species == "prey" else hunter(config)
        else:
            value = rng.uniform(-1.0, 1.0, 2)
            controller = lambda obs, value=value: value  # noqa: E731
        energy = [None, 40.0, 900.0, 1000.0, 2500.0][int(rng.integers(5))]
        worlds[w].add_robot(species, serial, controller, energy=energy)
        serials[w][species] += 1

    for w in range(len(worlds)):
        for species in ("prey", "predator"):
            for _ in range(plan[species]):
                enter(w, species)
    return enter


def drive_both(seed: int, steps: int, networks_only: bool = False) -> int:
    """Steps a compiled world and a reference world side by side (and, for networks only, a
    compiled world stepping its passes one by one); returns the events seen."""
    config, plan = crowded(seed)
    worlds = [World(config, seed=seed, moves=path) for path in ("compiled", "pymunk")]
    if networks_only:
        worlds.append(World(config, seed=seed))
        worlds[2].profile = {"sense": 0.0, "think": 0.0, "move": 0.0, "bookkeeping": 0.0}
    enter = populate(worlds, config, plan, networks_only)
    events = 0
    for step in range(steps):
        fast, reference, *timed = (world.step() for world in worlds)
        assert repr(fast) == repr(reference), f"seed {seed}, step {step + 1}"
        assert [repr(report) for report in timed] == [repr(fast)] * len(timed)
        events += len(fast.events)
        for w, report in enumerate((fast, reference, *timed)):
            for life in report.deaths:
                enter(w, life.species)
        if step % 17 == 0:
            worlds[0].verify_geometry()  # pymunk follows the compiled moves when it is read
    if networks_only:
        assert worlds[0]._one_call is not None, "the one-call step did not run"
        assert worlds[2].profile["move"] > 0.0
    states = [json.dumps(world.state(), sort_keys=True) for world in worlds]
    assert states[1:] == [states[0]] * (len(worlds) - 1), f"seed {seed}"
    return events


@pytest.mark.parametrize("seed", range(12))
def test_compiled_moves_give_the_reference_numbers(seed):
    assert drive_both(seed, 120) > 0


@pytest.mark.parametrize("seed", range(12, 18))
def test_a_world_of_networks_steps_in_one_call_to_the_reference_numbers(seed):
    assert drive_both(seed, 120, networks_only=True) > 0


@pytest.mark.parametrize(("seed", "networks_only"), [(20, True), (21, True), (22, False)])
def test_advance_takes_the_steps_that_step_takes(seed, networks_only):
    """World.advance (a run's steps to the next death; in one compiled call for networks only)
    against step() after step(): the same deaths at the same steps, the same last reports
    and states."""
    config, plan = crowded(seed)
    worlds = [World(config, seed=seed) for _ in range(2)]
    enter = populate(worlds, config, plan, networks_only)
    advancing, stepping = worlds
    advances = 0
    while advancing.step_count < 600:
        report = advancing.advance(int(1 + advances % 40))  # stretches cut short and not
        advances += 1
        while stepping.step_count < advancing.step_count:
            reference = stepping.step()
            if stepping.step_count < advancing.step_count:
                assert reference.deaths == (), f"advance stepped over a death at {reference.step}"
        assert repr(report) == repr(reference)
        for w, deaths in enumerate((report.deaths, reference.deaths)):
            for life in deaths:
                enter(w, life.species)
        states = [json.dumps(world.state(), sort_keys=True) for world in worlds]
        assert states[0] == states[1], f"seed {seed}, step {advancing.step_count}"
    assert advances < 600, "no stretch of several steps was taken"
    assert (advancing._one_call is not None) == networks_only


def test_the_crowd_exercises_every_rule():
    kinds: set[str] = set()
    for seed in range(6):
        config, plan = crowded(seed)
        world = World(config, seed=seed)
        rng = np.random.default_rng(plan["controllers"])
        for species in ("prey", "predator"):
            for serial in range(plan[species]):
                world.add_robot(species, serial, build_net(rng))
        for _ in range(120):
            kinds |= {event.kind for event in world.step().events}
    assert kinds >= {"ate_plant", "ate_poison", "ate_prey", "eaten", "pushed", "blocked", "died"}


def test_the_generator_is_where_the_reference_leaves_it():
    config, _ = crowded(5)
    worlds = [World(config, seed=9, moves=path) for path in ("compiled", "pymunk")]
    for world in worlds:
        for serial in range(10):
            world.add_robot("prey", serial, forager(config))
    for _ in range(200):
        for world in worlds:
            world.step()
    states = [world.rng.bit_generator.state for world in worlds]
    assert states[0] == states[1]
    assert worlds[0].rng.random() == worlds[1].rng.random()


def test_an_unknown_move_path_is_refused():
    with pytest.raises(ValueError, match="moves must be 'compiled' or 'pymunk'"):
        World(moves="fast")
