"""Properties over random worlds: invariants of every step, and exact resume from `state()`."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.policies import forager, hunter
from dxnn_db.sims.flatland.world import World

wheel = st.floats(-1.0, 1.0, allow_nan=False)
action = st.tuples(wheel, wheel)


def constant(wl: float, wr: float):
    value = np.array([wl, wr], dtype=float)
    return lambda obs: value


@st.composite
def crowded_worlds(draw):
    """A small arena full of robots with random constant drives, energies and some poison; the
    world's own seed places everything, so random spots and pushing are the common case."""
    side = draw(st.floats(80.0, 200.0))
    config = FlatlandConfig(
        plants=draw(st.integers(0, 12)),
        poison=draw(st.integers(0, 6)),
        plant_area=(0.0, side, 0.0, side),
        prey_area=(0.0, side, 0.0, side),
        predator_area=(side / 2, side * 1.5, 0.0, side),
    )
    world = World(config, seed=draw(st.integers(0, 2**32)))
    controllers = {}
    counts = (("prey", draw(st.integers(1, 12))), ("predator", draw(st.integers(0, 4))))
    for species, count in counts:
        for serial in range(count):
            energy = draw(st.sampled_from([None, 500.0, 1000.0, 2500.0]))
            controllers[(species, serial)] = constant(*draw(action))
            world.add_robot(species, serial, controllers[(species, serial)], energy=energy)
    return world, controllers


def assert_no_two_robots_overlap(world: World) -> None:
    robots = world.robots()
    for i, a in enumerate(robots):
        for b in robots[i + 1 :]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= a.radius + b.radius, (a, b)


@given(crowded_worlds())
def test_every_step_keeps_the_invariants(scene):
    world, _ = scene
    plants, poison = len(world.plants), len(world.poison)
    for _ in range(25):
        report = world.step()
        assert len(world.plants) == plants and len(world.poison) == poison
        assert_no_two_robots_overlap(world)
        world.verify_geometry()  # pymunk's bodies sit exactly at the world's numbers
        alive = {(r.species, r.serial) for r in world.robots()}
        assert not alive & {(d.species, d.serial) for d in report.deaths}
        assert all(r.energy <= world.config.energy_cap for r in world.robots())


def run(world: World, steps: int) -> list:
    return [world.step() for _ in range(steps)]


@given(crowded_worlds(), st.integers(1, 15), st.integers(1, 15))
def test_a_world_restored_from_its_state_continues_identically(scene, before, after):
    world, controllers = scene
    run(world, before)
    saved = json.loads(json.dumps(world.state()))  # through JSON, as a database row would
    restored = World.from_state(saved, controllers)
    assert restored.state() == saved
    assert run(restored, after) == run(world, after)
    assert restored.state() == world.state()


def test_resume_while_robots_are_pressed_together(net_factory):
    """Rows of prey drive into each other (equal and unequal energies) and predators push plants:
    contacts are resolved every step. Resuming at any step, networks with memory included, gives
    the uninterrupted run bit for bit."""
    config = FlatlandConfig(plants=4, poison=0)
    rng = np.random.default_rng(7)
    world = World(config, seed=9)
    controllers = {}
    for serial in range(6):
        y = 100.0 + 30.0 * (serial // 2)
        east = serial % 2 == 0
        key = ("prey", serial)
        controllers[key] = constant(1.0, 1.0)
        world.add_robot(
            "prey",
            serial,
            controllers[key],
            position=(100.0 if east else 120.5, y),
            heading=0.0 if east else math.pi,
            energy=1000.0 + 500.0 * (serial % 3 == 0),
        )
    for serial in range(3):
        key = ("predator", serial)
        controllers[key] = net_factory(rng, recurrent=True)
        world.add_robot("predator", serial, controllers[key], position=(900.0 + 40 * serial, 300.0))
        world.place_item("plant", serial, 910.0 + 40 * serial, 300.0)
    states = []
    for _ in range(40):
        states.append(json.loads(json.dumps(world.state())))
        world.step()
    final = world.state()
    pressed = sum(e.kind in ("pushed", "blocked") for e in world.last_report.events)
    assert pressed >= 3  # the scene really keeps robots in contact
    for start in (1, 10, 39):
        restored = World.from_state(states[start], controllers)
        for _ in range(40 - start):
            restored.step()
        assert restored.state() == final


def test_scripted_worlds_resume_identically_after_long_runs():
    config = FlatlandConfig(poison=10)
    world = World(config, seed=21)
    controllers = {}
    for species, count, policy in (("prey", 10, forager(config)), ("predator", 4, hunter(config))):
        for serial in range(count):
            controllers[(species, serial)] = policy
            world.add_robot(species, serial, policy)
    run(world, 300)
    saved = world.state()
    restored = World.from_state(saved, controllers)
    assert run(restored, 300) == run(world, 300)
    assert restored.state() == world.state()
