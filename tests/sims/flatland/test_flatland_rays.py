"""The compiled ray pass against pymunk's own `Space.segment_query_first`, on random scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dxnn_db.sims.flatland.config import RAY_ANGLES, FlatlandConfig
from dxnn_db.sims.flatland.policies import forager, hunter
from dxnn_db.sims.flatland.world import World

BOX = 150.0  # small, so that most rays hit something
coordinate = st.floats(0.0, BOX, allow_nan=False)
point = st.tuples(coordinate, coordinate)


def circles(world: World) -> list[tuple[float, float, float]]:
    """(x, y, radius) by the index `ray_hits` uses: plants, poison, then robots."""
    cfg = world.config
    items = [(x, y, cfg.plant_radius) for x, y in world.plants.tolist()]
    items += [(x, y, cfg.poison_radius) for x, y in world.poison.tolist()]
    return items + [(r.x, r.y, r.radius) for r in world.robots()]


def entry_distance(origin, angle: float, circle) -> float:
    """Where a ray from `origin` at `angle` enters `circle` (worked out independently)."""
    (ox, oy), (cx, cy, r) = origin, circle
    along = math.cos(angle) * (cx - ox) + math.sin(angle) * (cy - oy)
    return along - math.sqrt(r * r - (cx - ox) ** 2 - (cy - oy) ** 2 + along * along)


def assert_paths_agree(world: World) -> None:
    """Same circle hit, same range and colour; except that on an exact tie (coincident circles)
    the compiled pass takes the lower index, pymunk whichever its index yields first."""
    fast, fast_hits = world.observations(), world.ray_hits()
    reference, reference_hits = world.sense_with_pymunk()
    np.testing.assert_allclose(fast[:, :5], reference[:, :5], rtol=0, atol=1e-9)
    same = fast_hits == reference_hits
    np.testing.assert_array_equal(fast[:, 5:][same], reference[:, 5:][same])
    if same.all():
        return
    everything, robots = circles(world), world.robots()
    for k, i in zip(*np.nonzero(~same), strict=True):
        a, b = fast_hits[k, i], reference_hits[k, i]
        assert 0 <= a < b, "a hit against a miss, or a tie not taken by the lower index"
        origin, angle = (robots[k].x, robots[k].y), robots[k].heading + RAY_ANGLES[i]
        distances = [entry_distance(origin, angle, everything[j]) for j in (a, b)]
        assert distances[0] == pytest.approx(distances[1], abs=1e-9)


@given(
    plants=st.lists(point, max_size=12),
    poison=st.lists(point, max_size=6),
    robots=st.lists(
        st.tuples(st.sampled_from(["prey", "predator"]), point, st.floats(0, 2 * math.pi)),
        min_size=1,
        max_size=10,
    ),
)
def test_compiled_rays_agree_with_pymunk_segment_queries(plants, poison, robots):
    config = FlatlandConfig(plants=len(plants), poison=len(poison))
    world = World(config, seed=0)
    for kind, points in (("plant", plants), ("poison", poison)):
        for index, (x, y) in enumerate(points):
            world.place_item(kind, index, x, y)
    placed: list[tuple[float, float, float]] = []
    for serial, (species, (x, y), heading) in enumerate(robots):
        r = config.radius(species)
        if all(math.hypot(x - px, y - py) >= r + pr for px, py, pr in placed):
            world.add_robot(
                species, serial, lambda obs: (0.0, 0.0), position=(x, y), heading=heading
            )
            placed.append((x, y, r))
    assert_paths_agree(world)


def test_the_paths_agree_along_a_run():
    """A busy world, stepped: both paths at every step, and both worlds on the same trajectory."""
    config = FlatlandConfig(poison=10)
    fast, slow = World(config, seed=4), World(config, seed=4, rays="pymunk")
    for world in (fast, slow):
        for serial in range(12):
            world.add_robot("prey", serial, forager(config))
        for serial in range(4):
            world.add_robot("predator", serial, hunter(config))
    for _ in range(150):
        assert_paths_agree(fast)
        fast.step()
        slow.step()
    assert fast.state()["robots"] == slow.state()["robots"]
