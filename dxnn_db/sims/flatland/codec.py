"""The world's state codec: every number of a world as a JSON-ready dict and back, exactly.

No pymunk object and no pickle: positions, headings, energies, ages, counters, the world
Generator's state, the step count and the networks' working arrays. Controllers are not state:
networks are passed again on restore, with their working arrays (recurrent outputs, plastic
weights) restored from the dict.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import pymunk

from .bodies import Controller, Robot
from .config import ITEM_KINDS, FlatlandConfig

STATE_FORMAT = "dxnn_db.flatland.world/1"


def encode(world: Any) -> dict[str, Any]:
    """The state of a settled `World` (its entering robots have entered). The world is typed
    loosely: this module sits below world.py and imports nothing of it."""
    robots = []
    for r in world._robots:
        entry: dict[str, Any] = {
            "species": r.species,
            "serial": r.serial,
            "x": r.x,
            "y": r.y,
            "heading": r.heading,
            "energy": r.energy,
            "age": r.age,
            "plants": r.plants,
            "poison": r.poison,
            "prey": r.prey,
            "sensors": list(r.sensors),
        }
        if r.net_state is not None:
            entry["net"] = {"buf": r.net_state.buf.tolist(), "w": r.net_state.w.tolist()}
        robots.append(entry)
    return {
        "format": STATE_FORMAT,
        "pymunk": pymunk.version,
        "config": world.config.to_dict(),
        "step": world.step_count,
        "rng": world.rng.bit_generator.state,
        "items": {kind: world.items(kind).tolist() for kind in ITEM_KINDS},
        "robots": robots,
    }


def decode(
    cls: type,
    state: Mapping[str, Any],
    controllers: Mapping[tuple[str, int], Controller],
    rays: str,
    moves: str,
) -> Any:
    """The `World` (class `cls`) that `encode` exported, continuing exactly."""
    if state.get("format") != STATE_FORMAT:
        raise ValueError(f"not a Flatland world state (format {state.get('format')!r})")
    if state["pymunk"] != pymunk.version:
        warnings.warn(
            f"the state was written with pymunk {state['pymunk']}, this is {pymunk.version}",
            stacklevel=3,
        )
    rng_state = state["rng"]
    rng = np.random.Generator(getattr(np.random, rng_state["bit_generator"])())
    rng.bit_generator.state = rng_state
    world = cls.__new__(cls)
    world._setup(FlatlandConfig.from_dict(dict(state["config"])), rng, rays, moves)
    world.step_count = int(state["step"])
    for kind in ITEM_KINDS:
        for index, (x, y) in enumerate(state["items"][kind]):
            world._add_item(kind, index, float(x), float(y))
    world._rebuild()
    for entry in state["robots"]:
        key = (entry["species"], int(entry["serial"]))
        if key not in controllers:
            raise KeyError(f"no controller given for {key[0]} {key[1]}")
        robot = Robot(key[0], key[1], world.config)
        world._attach(robot, controllers[key], tuple(entry["sensors"]))
        robot.x, robot.y = float(entry["x"]), float(entry["y"])
        robot.heading, robot.energy = float(entry["heading"]), float(entry["energy"])
        robot.age, robot.plants = int(entry["age"]), int(entry["plants"])
        robot.poison, robot.prey = int(entry["poison"]), int(entry["prey"])
        if "net" in entry:
            if robot.net_state is None:
                raise ValueError(f"{key[0]} {key[1]} had a network; give it one")
            buf, w = robot.net_state
            if len(entry["net"]["buf"]) != len(buf) or len(entry["net"]["w"]) != len(w):
                raise ValueError(f"{key[0]} {key[1]}: the network is not the one it had")
            buf[:] = entry["net"]["buf"]
            w[:] = entry["net"]["w"]
        world._bodies.add(robot)
        world._robots.append(robot)
    world._robots.sort(key=lambda r: r.order)
    world._rebuild()
    return world
