"""One hand-placed scene per rule of specs/flatland.md; every expected number is worked out here
from the spec (distances, costs, energies), never taken from the code under test."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.world import SLOP, World

EMPTY = FlatlandConfig(plants=0, poison=0)
PATHS = ("compiled", "pymunk")


def constant(wl: float, wr: float):
    action = np.array([wl, wr], dtype=float)
    return lambda obs: action


STILL = constant(0.0, 0.0)
AHEAD = constant(1.0, 1.0)


def polar(x: float, y: float, angle_deg: float, distance: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return x + distance * math.cos(a), y + distance * math.sin(a)


# -- sensors --------------------------------------------------------------------------------


@pytest.mark.parametrize("path", PATHS)
def test_a_ray_hitting_a_plant_gives_its_range_and_colour(path):
    world = World(FlatlandConfig(plants=1, poison=0), seed=0, rays=path)
    world.place_item("plant", 0, 200.0, 100.0)
    world.add_robot("prey", 0, STILL, position=(100.0, 100.0), heading=0.0)
    obs = world.observation("prey", 0)
    # The 0° ray (third, index 2) meets the plant's edge at 100 - 3 = 97; 97 / 400.
    assert obs[2] == pytest.approx(97 / 400, abs=1e-12)
    assert obs[5 + 2] == -0.5
    others = [0, 1, 3, 4]  # the ±22.5° rays pass 100·sin 22.5° ≈ 38 from its centre: misses
    assert obs[others].tolist() == [1.0] * 4
    assert obs[[5 + i for i in others]].tolist() == [1.0] * 4


@pytest.mark.parametrize("path", PATHS)
def test_rays_ignore_the_caster(path):
    world = World(EMPTY, seed=0, rays=path)
    world.add_robot("prey", 0, STILL, position=(100.0, 100.0), heading=1.0)
    assert world.observation("prey", 0).tolist() == [1.0] * 10


@pytest.mark.parametrize("path", PATHS)
def test_a_circle_containing_the_ray_origin_is_not_seen(path):
    world = World(FlatlandConfig(plants=1, poison=1), seed=0, rays=path)
    world.place_item("poison", 0, 101.0, 100.0)  # 1 from the prey's centre: contains it
    world.place_item("plant", 0, 150.0, 100.0)
    world.add_robot("prey", 0, STILL, position=(100.0, 100.0), heading=0.0)
    obs = world.observation("prey", 0)
    assert obs[2] == pytest.approx(47 / 400, abs=1e-12)  # the plant beyond, not the poison
    assert obs[7] == -0.5


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 143.0])
def test_rays_run_left_to_right_from_plus_45_degrees(path, heading_deg):
    """One thing on each ray but the centre one, at distances that tell the rays apart."""
    world = World(FlatlandConfig(plants=1, poison=1), seed=0, rays=path)
    x, y, h = 500.0, 250.0, heading_deg
    world.place_item("plant", 0, *polar(x, y, h + 45, 50))
    world.place_item("poison", 0, *polar(x, y, h - 45, 150))
    world.add_robot("prey", 0, STILL, position=(x, y), heading=math.radians(h))
    world.add_robot("prey", 1, STILL, position=polar(x, y, h + 22.5, 80), heading=0.0)
    world.add_robot("predator", 0, STILL, position=polar(x, y, h - 22.5, 200), heading=0.0)
    obs = world.observation("prey", 0)
    expected_range = [47 / 400, 70 / 400, 1.0, 194 / 400, 147 / 400]
    np.testing.assert_allclose(obs[:5], expected_range, rtol=0, atol=1e-12)
    assert obs[5:].tolist() == [-0.5, 0.0, 1.0, 0.5, -1.0]


# -- drive and energy -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action", "cost", "advance", "turn_deg"),
    [
        ((1.0, 1.0), 1.1, 1.0, 0.0),  # full speed straight: 1 + 0.1
        ((-1.0, 1.0), 1.1, 0.0, 90.0),  # a 90° spin: 1 + 0.1
        ((1.0, -1.0), 1.1, 0.0, -90.0),
        ((0.0, 0.0), 0.1, 0.0, 0.0),  # standing still: the use of the drive only
        ((0.5, 0.5), 0.6, 0.5, 0.0),  # half speed: scaled linearly
        ((-1.0, -1.0), 1.1, -1.0, 0.0),  # backwards
        ((1.0, 0.0), 1.1, 0.5, -45.0),  # 0.5 speed + 45° turn + 0.1
        ((3.0, float("nan")), 1.1, 0.5, -45.0),  # clipped to [1, 0]: NaN counts as 0
    ],
)
def test_the_drive_rotates_then_moves_and_costs_energy(action, cost, advance, turn_deg):
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, constant(*action), position=(100.0, 100.0), heading=0.0)
    world.step()
    robot = world.robot("prey", 0)
    assert robot.energy == pytest.approx(1000 - cost, abs=1e-12)
    heading = math.radians(turn_deg) % (2 * math.pi)
    assert robot.heading == pytest.approx(heading, abs=1e-12)
    # Rotate first, then move along the new heading.
    assert robot.x == pytest.approx(100 + advance * math.cos(heading), abs=1e-12)
    assert robot.y == pytest.approx(100 + advance * math.sin(heading), abs=1e-12)
    assert robot.age == 1


def test_predators_are_slower_and_pay_for_their_speed():
    world = World(EMPTY, seed=0)
    world.add_robot("predator", 0, AHEAD, position=(900.0, 100.0), heading=0.0)
    world.step()
    robot = world.robot("predator", 0)
    assert robot.x == pytest.approx(900.9, abs=1e-12)
    assert robot.energy == pytest.approx(1000 - 0.9 - 0.1, abs=1e-12)


def test_death_when_energy_reaches_zero():
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, STILL, position=(100.0, 100.0), energy=0.2)
    assert world.step().deaths == ()
    report = world.step()  # 0.2 - 0.1 - 0.1 = 0: "energy <= 0" is death
    (life,) = report.deaths
    assert (life.species, life.serial, life.cause, life.steps, life.died_at) == (
        "prey",
        0,
        "energy",
        2,
        2,
    )
    assert life.fitness == pytest.approx(2 / 1000)
    assert any(e.kind == "died" and e.cause == "energy" for e in report.events)
    assert len(world) == 0
    world.verify_geometry()  # its body left pymunk too


def test_death_of_old_age_at_20000():
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, STILL, position=(100.0, 100.0), energy=5000.0)
    for _ in range(19_999):
        assert not world.step().deaths
    assert world.robot("prey", 0).age == 19_999
    (life,) = world.step().deaths
    assert (life.cause, life.steps) == ("age", 20_000)
    assert life.energy == pytest.approx(5000 - 20_000 * 0.1, abs=1e-6)
    assert life.fitness == 1.0  # AlivePoints saturate at 1000 steps


def test_a_prey_eats_a_plant_which_respawns_in_its_area():
    world = World(FlatlandConfig(plants=1, poison=0), seed=3)
    world.place_item("plant", 0, 108.0, 100.0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.robots()  # let it enter: the world Generator is now where the respawn draws
    rng = copy.deepcopy(world.rng)
    report = world.step()  # at x = 101 the centres are 7 < 10 + 3 apart
    robot = world.robot("prey", 0)
    assert robot.plants == 1
    assert robot.energy == pytest.approx(1000 + 500 - 1.1, abs=1e-12)
    ate = [e for e in report.events if e.kind == "ate_plant"]
    assert [(e.serial, e.other, e.other_id, e.value) for e in ate] == [(0, "plant", 0, 500.0)]
    # The respawn: x, then y, uniform in the plant area, from the world Generator.
    x, y = 800 * rng.random(), 500 * rng.random()
    assert world.plants.tolist() == [[x, y]]
    assert 0 <= x < 800 and 0 <= y < 500
    assert robot.fitness == pytest.approx(1 / 1000 + 1)


def test_poison_costs_2000_and_no_fitness():
    world = World(FlatlandConfig(plants=0, poison=1), seed=3)
    world.place_item("poison", 0, 108.0, 100.0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    report = world.step()
    (life,) = report.deaths  # 1000 - 2000 - 1.1 <= 0
    assert (life.cause, life.poison, life.plants) == ("energy", 1, 0)
    assert life.energy == pytest.approx(1000 - 2000 - 1.1, abs=1e-9)
    assert life.fitness == pytest.approx(1 / 1000)
    assert [e.value for e in report.events if e.kind == "ate_poison"] == [-2000.0]
    assert len(world.poison) == 1
    assert not (world.poison == [[108.0, 100.0]]).all()  # respawned


def test_a_predator_eats_a_prey_and_gains_its_energy():
    world = World(EMPTY, seed=0)
    world.add_robot("predator", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.add_robot("prey", 0, STILL, position=(116.5, 100.0), energy=700.0)
    report = world.step()  # the predator reaches 100.9: 15.6 < 6 + 10
    predator = world.robot("predator", 0)
    assert predator.energy == pytest.approx(1000 + 700 - 1.0, abs=1e-12)
    assert predator.prey == 1
    assert predator.fitness == pytest.approx(1 / 1000 + 1)
    (life,) = report.deaths
    assert (life.species, life.cause, life.energy, life.steps) == ("prey", "eaten", 700.0, 1)
    kinds = [(e.kind, e.species, e.serial, e.other, e.other_id) for e in report.events]
    assert ("ate_prey", "predator", 0, "prey", 0) in kinds
    assert ("eaten", "prey", 0, "predator", 0) in kinds
    assert [r.species for r in world.robots()] == ["predator"]
    world.verify_geometry()


def test_a_prey_running_into_a_predator_is_eaten():
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.add_robot("predator", 0, STILL, position=(116.5, 100.0))
    (life,) = world.step().deaths  # the prey moves first, to 101: 15.5 < 16
    assert life.cause == "eaten"
    # It had not been charged yet (energy is charged after all moves): 1000 goes over.
    assert world.robot("predator", 0).energy == pytest.approx(1000 + 1000 - 0.1, abs=1e-12)


def test_a_predator_pushes_a_plant_and_cannot_eat_it():
    world = World(FlatlandConfig(plants=1, poison=0), seed=0)
    world.place_item("plant", 0, 109.5, 100.0)
    world.add_robot("predator", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.robots()
    rng_state = world.rng.bit_generator.state
    report = world.step()  # at 100.9 the plant is 8.6 < 6 + 3 away: pushed to touching
    np.testing.assert_allclose(world.plants, [[100.9 + 9 + SLOP, 100.0]], rtol=0, atol=1e-12)
    assert world.robot("predator", 0).energy == pytest.approx(999.0, abs=1e-12)
    assert world.rng.bit_generator.state == rng_state  # nothing eaten, nothing respawned
    assert [(e.kind, e.other) for e in report.events] == [("pushed", "plant")]


@pytest.mark.parametrize("mover_serial", [0, 1], ids=["mover-first", "mover-second"])
@pytest.mark.parametrize("mover_stronger", [True, False], ids=["stronger", "weaker"])
def test_the_robot_with_more_energy_wins_a_push(mover_serial, mover_stronger):
    """The mover drives 1 unit into a robot standing 20.5 away (prey radii sum to 20)."""
    world = World(EMPTY, seed=0)
    mover_energy, other_energy = (2000.0, 1000.0) if mover_stronger else (1000.0, 2000.0)
    world.add_robot(
        "prey", mover_serial, AHEAD, position=(100.0, 100.0), heading=0.0, energy=mover_energy
    )
    world.add_robot(
        "prey",
        1 - mover_serial,
        STILL,
        position=(120.5, 100.0),
        heading=math.pi,
        energy=other_energy,
    )
    report = world.step()
    mover, other = world.robot("prey", mover_serial), world.robot("prey", 1 - mover_serial)
    if mover_stronger:  # the other is moved out along the centre line to touching distance
        assert (mover.x, mover.y) == (101.0, 100.0)
        assert other.x == pytest.approx(101 + 20 + SLOP, abs=1e-12)
        assert [e.kind for e in report.events] == ["pushed"]
    else:  # the mover is moved back to touching distance
        assert other.x == 120.5
        assert mover.x == pytest.approx(120.5 - 20 - SLOP, abs=1e-12)
        assert [e.kind for e in report.events] == ["blocked"]
    assert mover.y == other.y == 100.0
    # Being pushed costs nothing.
    assert other.energy == pytest.approx(other_energy - 0.1, abs=1e-12)
    assert math.hypot(mover.x - other.x, mover.y - other.y) >= 20


def test_equal_energy_blocks_the_mover():
    world = World(EMPTY, seed=0)
    world.add_robot("predator", 0, AHEAD, position=(900.0, 100.0), heading=0.0)
    world.add_robot("predator", 1, STILL, position=(912.5, 100.0))
    world.step()  # 900.9 is 11.6 < 12 from the other: blocked at 912.5 - 12
    assert world.robot("predator", 0).x == pytest.approx(912.5 - 12 - SLOP, abs=1e-12)
    assert world.robot("predator", 1).x == 912.5


def test_a_push_that_would_squeeze_a_robot_into_another_is_refused():
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0, energy=3000.0)
    world.add_robot("prey", 1, STILL, position=(120.5, 100.0))
    world.add_robot("prey", 2, STILL, position=(140.7, 100.0))  # no room for prey 1
    world.step()
    xs = [r.x for r in world.robots()]
    assert xs[1:] == [120.5, 140.7]
    assert xs[0] == pytest.approx(120.5 - 20 - SLOP, abs=1e-12)


def test_energy_is_capped_at_10000():
    world = World(FlatlandConfig(plants=1, poison=0), seed=0)
    world.place_item("plant", 0, 108.0, 100.0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0, energy=9800.0)
    world.add_robot("predator", 0, AHEAD, position=(900.0, 100.0), heading=0.0, energy=9500.0)
    world.add_robot("prey", 1, STILL, position=(916.5, 100.0), energy=1000.0)
    world.step()
    assert world.robot("prey", 0).energy == pytest.approx(10_000 - 1.1, abs=1e-9)
    assert world.robot("predator", 0).energy == pytest.approx(10_000 - 1.0, abs=1e-9)


# -- the step order -------------------------------------------------------------------------


def test_everyone_senses_before_anyone_moves():
    seen = []
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 0, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.add_robot(
        "prey",
        1,
        lambda obs: seen.append(obs.copy()) or STILL(obs),
        position=(300.0, 100.0),
        heading=math.pi,
    )
    world.step()
    # Prey 1 sees prey 0 where it stood before this step's moves: 200 - 10 away.
    assert seen[0][2] == pytest.approx(190 / 400, abs=1e-12)
    assert world.observation("prey", 1)[2] == pytest.approx(189 / 400, abs=1e-12)


@pytest.mark.parametrize("left_serial", [0, 1])
def test_robots_move_in_serial_order(left_serial):
    """Two prey of equal energy drive at each other across a gap of 1.5: the first to move gets
    its full step; the second is blocked at touching distance."""
    world = World(EMPTY, seed=0)
    world.add_robot("prey", left_serial, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.add_robot("prey", 1 - left_serial, AHEAD, position=(121.5, 100.0), heading=math.pi)
    world.step()
    left, right = world.robot("prey", left_serial), world.robot("prey", 1 - left_serial)
    if left_serial == 0:
        assert left.x == 101.0
        assert right.x == pytest.approx(101 + 20 + SLOP, abs=1e-12)
    else:
        assert right.x == pytest.approx(120.5, abs=1e-12)
        assert left.x == pytest.approx(120.5 - 20 - SLOP, abs=1e-12)


def test_prey_move_before_predators_whatever_their_serials():
    world = World(EMPTY, seed=0)
    world.add_robot("prey", 9, AHEAD, position=(100.0, 100.0), heading=0.0)
    world.add_robot("predator", 0, AHEAD, position=(83.5, 100.0), heading=0.0)
    report = world.step()
    # The prey first reaches 101, then the predator 84.4: 16.6 apart, not 15.6: no catch.
    assert report.deaths == ()
    assert world.robot("predator", 0).x == pytest.approx(84.4, abs=1e-12)


def test_entries_draw_their_spots_in_serial_order():
    positions = []
    for serials in ((7, 2), (2, 7)):
        world = World(EMPTY, seed=11)
        for serial in serials:
            world.add_robot("prey", serial, STILL)
        positions.append({r.serial: (r.x, r.y, r.heading) for r in world.robots()})
    assert positions[0] == positions[1]
    rng = np.random.default_rng(11)  # no items: the first draws are prey 2's x, y, heading
    assert positions[0][2] == (800 * rng.random(), 500 * rng.random(), 2 * math.pi * rng.random())


def test_new_robots_enter_at_the_end_of_the_step_in_their_areas():
    world = World(FlatlandConfig(), seed=5)
    world.add_robot("prey", 0, AHEAD)
    world.step()
    for serial in range(1, 40):
        world.add_robot("prey", serial, STILL)
        world.add_robot("predator", serial, STILL)
    robots = world.robots()
    assert len(robots) == 79 and world.step_count == 1
    newcomers = [r for r in robots if r.serial > 0]
    assert all(r.age == 0 for r in newcomers)
    for r in newcomers:
        x0, x1, y0, y1 = world.config.area(r.species)
        assert x0 <= r.x < x1 and y0 <= r.y < y1
        assert 0 <= r.heading < 2 * math.pi
        assert r.energy == 1000.0


def test_spawn_spots_never_overlap_a_robot():
    crowded = FlatlandConfig(plants=0, poison=0, prey_area=(0.0, 60.0, 0.0, 60.0))
    world = World(crowded, seed=2)
    for serial in range(8):
        world.add_robot("prey", serial, STILL)
    robots = world.robots()
    for i, a in enumerate(robots):
        for b in robots[i + 1 :]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= 20
    tiny = FlatlandConfig(plants=0, poison=0, prey_area=(0.0, 1.0, 0.0, 1.0), spawn_attempts=50)
    world = World(tiny, seed=0)
    world.add_robot("prey", 0, STILL)
    world.add_robot("prey", 1, STILL)
    with pytest.raises(RuntimeError, match="too crowded"):
        world.robots()
