"""The Python API: network controllers and their sensor feeds, state export, errors, fitness."""

from __future__ import annotations

import json
import math

import numpy as np
import pymunk
import pytest

from dxnn_db.runtime.kernels import new_state, step
from dxnn_db.sims.flatland import config as flatland_config
from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.world import World, life_fitness


def still(obs):
    return (0.0, 0.0)


class Alone:
    """A network stepped by itself, outside the world."""

    def __init__(self, net):
        self.net, self.state, self.out = net, new_state(net), np.zeros(net.n_outputs)

    def step(self, x: np.ndarray) -> np.ndarray:
        step(self.net, self.state.buf, self.state.w, np.ascontiguousarray(x), self.out)
        return self.out.copy()


def test_ports_for_the_registry():
    assert flatland_config.SENSORS == (("range", 5), ("color", 5))
    assert flatland_config.ACTUATORS == (("two_wheels", 2),)
    assert flatland_config.SPECIES == ("prey", "predator")


@pytest.mark.parametrize(
    ("sensors", "columns"),
    [
        (("range", "color"), list(range(10))),
        (("color", "range"), [*range(5, 10), *range(5)]),  # the genome's sensor order decides
        (("range",), list(range(5))),
        (("color",), list(range(5, 10))),
    ],
)
def test_networks_read_their_sensors_in_their_order(net_factory, sensors, columns):
    """Every network of a step is run in one compiled pass; each must act exactly as if it were
    stepped alone on the slice of the observation its sensors ask for."""
    rng = np.random.default_rng(3)
    world = World(FlatlandConfig(poison=5), seed=8)
    nets, runners = {}, {}
    for serial in range(6):
        nets[serial] = net_factory(rng, sensors=sensors, recurrent=serial % 2 == 0)
        runners[serial] = Alone(nets[serial])
        world.add_robot("prey", serial, nets[serial], sensors=sensors)
    world.add_robot("prey", 6, lambda obs: (0.3, -0.2))  # a Python controller among them
    for _ in range(30):
        obs = {r.serial: row for r, row in zip(world.robots(), world.observations(), strict=True)}
        for serial, row in obs.items():
            if serial in nets:
                np.testing.assert_array_equal(world.observation("prey", serial), row[columns])
        world.step()
        actions = world.last_actions()
        for serial, runner in runners.items():
            if ("prey", serial) in actions:
                expected = np.clip(runner.step(obs[serial][columns]), -1, 1)
                np.testing.assert_array_equal(actions[("prey", serial)], expected)
        assert actions[("prey", 6)] == (0.3, -0.2)


def test_networks_keep_their_memory_while_others_come_and_go(net_factory):
    """Robots die (two with little energy) and newcomers take their places in the compiled
    pass; every network still acts as if alone, and the state exports its live memory."""
    rng = np.random.default_rng(12)
    world = World(FlatlandConfig(plants=0), seed=3)
    alone = {}

    def enter(serial: int, energy: float | None = None) -> None:
        net = net_factory(rng, recurrent=True)
        alone[serial] = Alone(net)
        world.add_robot("prey", serial, net, energy=energy)

    for serial in range(5):
        enter(serial, energy=0.25 if serial in (1, 3) else None)
    next_serial = 5
    for _ in range(12):
        obs = {r.serial: row for r, row in zip(world.robots(), world.observations(), strict=True)}
        report = world.step()
        for serial, action in ((s, a) for (_, s), a in world.last_actions().items()):
            np.testing.assert_array_equal(action, np.clip(alone[serial].step(obs[serial]), -1, 1))
        for _ in report.deaths:
            enter(next_serial)
            next_serial += 1
    assert next_serial == 7  # prey 1 and 3 died and were replaced
    for entry in world.state()["robots"]:
        assert entry["net"]["buf"] == alone[entry["serial"]].state.buf.tolist()
        assert any(entry["net"]["buf"])


def test_set_controller_swaps_the_network(net_factory):
    rng = np.random.default_rng(0)
    world = World(FlatlandConfig(plants=0), seed=1)
    world.add_robot("prey", 0, net_factory(rng))
    world.add_robot("prey", 1, net_factory(rng))
    world.step()
    replacement = net_factory(rng, sensors=("color",))
    world.set_controller("prey", 0, replacement, sensors=("color",))
    obs = world.observations()[0]
    world.step()
    expected = np.clip(Alone(replacement).step(obs[5:]), -1, 1)
    np.testing.assert_array_equal(world.last_actions()[("prey", 0)], expected)
    world.set_controller("prey", 1, still)
    world.step()
    assert world.last_actions()[("prey", 1)] == (0.0, 0.0)


def test_a_network_must_fit_its_sensors_and_the_actuator(net_factory):
    world = World(seed=0)
    net = net_factory(np.random.default_rng(0), sensors=("range",))
    with pytest.raises(ValueError, match="reads 5 inputs"):
        world.add_robot("prey", 0, net)  # the default sensors give 10
    world.add_robot("prey", 0, net, sensors=("range",))
    with pytest.raises(ValueError, match="unknown Flatland sensor"):
        world.add_robot("prey", 1, net, sensors=("smell",))
    with pytest.raises(TypeError):
        world.add_robot("prey", 2, 42)


def test_add_robot_refuses_what_would_break_the_world():
    world = World(seed=0)
    world.add_robot("prey", 0, still, position=(100.0, 100.0))
    with pytest.raises(ValueError, match="already in the world"):
        world.add_robot("prey", 0, still)
    with pytest.raises(ValueError, match="unknown species"):
        world.add_robot("plant", 1, still)
    with pytest.raises(ValueError, match="overlap"):
        world.add_robot("predator", 0, still, position=(110.0, 100.0))  # 10 < 10 + 6
    world.add_robot("predator", 0, still, position=(116.0, 100.0))  # touching is fine
    assert len(world) == 2


def test_the_state_is_plain_json_and_restores_exactly(net_factory):
    world = World(FlatlandConfig(poison=3), seed=1)
    controllers = {("prey", 0): net_factory(np.random.default_rng(0), recurrent=True)}
    controllers[("predator", 4)] = still
    for (species, serial), controller in controllers.items():
        world.add_robot(species, serial, controller)
    for _ in range(20):
        world.step()
    state = world.state()
    text = json.dumps(state)  # no numpy scalars, no objects
    assert json.loads(text) == state
    assert state["pymunk"] == pymunk.version
    assert state["step"] == 20
    assert {"config", "rng", "items", "robots"} <= set(state)
    (prey, predator) = state["robots"]
    assert (prey["species"], predator["serial"]) == ("prey", 4)
    assert len(prey["net"]["buf"]) == controllers[("prey", 0)].buffer_length
    assert "net" not in predator
    restored = World.from_state(json.loads(text), controllers)
    assert restored.state() == state
    restored.verify_geometry()
    with pytest.raises(KeyError, match="predator 4"):
        World.from_state(state, {("prey", 0): controllers[("prey", 0)]})
    other = net_factory(np.random.default_rng(0))  # no recurrent links: other arrays
    with pytest.raises(ValueError, match="not the one it had"):
        World.from_state(state, {**controllers, ("prey", 0): other})


def test_from_state_warns_about_another_pymunk():
    world = World(seed=0)
    state = {**world.state(), "pymunk": "0.0.1"}
    with pytest.warns(UserWarning, match="pymunk 0.0.1"):
        World.from_state(state, {})


def test_config_round_trips_and_validates():
    config = FlatlandConfig(poison=10, prey_speed=1.5)
    assert FlatlandConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    with pytest.raises(ValueError, match="unknown Flatland configuration keys: walls"):
        FlatlandConfig.from_dict({"walls": True})
    with pytest.raises(ValueError, match="prey_area"):
        FlatlandConfig(prey_area=(10.0, 0.0, 0.0, 5.0))
    with pytest.raises(ValueError, match="plants"):
        FlatlandConfig(plants=-1)


@pytest.mark.parametrize(
    ("species", "steps", "plants", "prey", "fitness"),
    [
        ("prey", 1, 0, 0, 0.001),
        ("prey", 500, 3, 0, 3.5),
        ("prey", 1000, 0, 0, 1.0),
        ("prey", 15_000, 7, 2, 8.0),  # AlivePoints stop at 1000 steps; prey eaten is not prey's
        ("predator", 250, 4, 2, 2.25),  # plants are not predators'
    ],
)
def test_life_fitness(species, steps, plants, prey, fitness):
    assert life_fitness(species, steps, plants, prey) == pytest.approx(fitness)


def test_robot_infos_and_items_read_the_world():
    world = World(FlatlandConfig(plants=3, poison=2), seed=4)
    world.add_robot("prey", 2, still, position=(10.0, 20.0), heading=-math.pi / 2, energy=50.0)
    (robot,) = world.robots()
    assert (robot.x, robot.y, robot.energy, robot.radius) == (10.0, 20.0, 50.0, 10.0)
    assert robot.heading == pytest.approx(1.5 * math.pi)
    assert world.plants.shape == (3, 2) and world.poison.shape == (2, 2)
    assert world.observations().shape == (1, 10)
    with pytest.raises(KeyError):
        world.robot("prey", 3)
