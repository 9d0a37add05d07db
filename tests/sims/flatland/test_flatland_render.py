"""Replays: frames record the world; the GIF shows them (colours where the things are)."""

from __future__ import annotations

import json
import math

import pytest
from PIL import Image

from dxnn_db.sims.flatland.config import FlatlandConfig
from dxnn_db.sims.flatland.policies import forager, hunter
from dxnn_db.sims.flatland.render import COLORS, Frame, record, render_frame, render_gif, snapshot
from dxnn_db.sims.flatland.world import World


@pytest.fixture
def world() -> World:
    config = FlatlandConfig(poison=5)
    world = World(config, seed=6)
    for serial in range(4):
        world.add_robot("prey", serial, forager(config))
    world.add_robot("predator", 0, hunter(config))
    return world


def test_frames_record_what_the_world_holds(world):
    frames = record(world, 10, every=5, rays=True)
    assert [f.step for f in frames] == [0, 5, 10]
    last = frames[-1]
    assert [(r.species, r.serial, r.x, r.energy) for r in last.robots] == [
        (r.species, r.serial, r.x, r.energy) for r in world.robots()
    ]
    assert last.plants == tuple(map(tuple, world.plants.tolist()))
    assert len(last.rays) == 5 * len(world.robots())
    # A ray ends where it hits: range × 400 from the robot along its direction.
    robot, obs = world.robots()[0], world.observations()[0]
    x0, y0, x1, y1, code = last.rays[0]
    assert (x0, y0, code) == (robot.x, robot.y, obs[5])
    assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(obs[0] * 400)
    assert Frame.from_dict(json.loads(json.dumps(last.to_dict()))) == last


def test_render_gif_writes_an_animation(world, tmp_path):
    frames = record(world, 12, rays=True)
    path = render_gif(frames, tmp_path / "replay.gif", config=world.config, max_width=700)
    with Image.open(path) as gif:
        assert gif.format == "GIF" and gif.n_frames == 13
        assert gif.size[0] == 700 and gif.size[1] > 250  # the map and the legend under it


def test_a_frame_draws_each_thing_in_its_colour_at_its_place(world):
    frame = snapshot(world)
    view, scale = (0.0, 1400.0, 0.0, 500.0), 0.5
    image = render_frame(frame, world.config, view, scale)

    def pixel(x: float, y: float):
        return image.getpixel((round(x * scale), round((500 - y) * scale)))

    prey = next(r for r in frame.robots if r.species == "prey")
    # The centre carries the heading line (black): look halfway to the rim, behind it.
    behind = prey.heading + math.pi
    spot = (
        prey.x + 0.5 * prey.radius * math.cos(behind),
        prey.y + 0.5 * prey.radius * math.sin(behind),
    )
    assert pixel(*spot) == COLORS["prey"]
    assert pixel(*frame.plants[0]) == COLORS["plant"]
    assert pixel(*frame.poison[0]) == COLORS["poison"]
