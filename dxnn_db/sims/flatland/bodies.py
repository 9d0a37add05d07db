"""The world's geometry: one pymunk kinematic body with one circle shape per plant, poison and
robot, pymunk's spatial index and its queries, and the circles mirrored into arrays for the
compiled passes.

No body is ever simulated by `Space.step`, so pymunk caches no contacts and a restored world
continues bit-identically. Slots number the circles for the compiled passes: items first by
(kind, index), then the living robots ascending (species, serial), which is also the canonical
order every query result is sorted in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pymunk

from dxnn_db.runtime.net import AnyNet

from .config import ITEM_KINDS, N_RAYS, OBSERVATION_LENGTH, RAY_ANGLES, SPECIES, FlatlandConfig
from .moves import SLOP

# Shape filter categories: the pymunk ray path hides the circles a ray must ignore.
VISIBLE, HIDDEN = 0b10, 0b01
_VISIBLE = pymunk.ShapeFilter(categories=VISIBLE)
_HIDDEN = pymunk.ShapeFilter(categories=HIDDEN)
_SEES_VISIBLE = pymunk.ShapeFilter(mask=VISIBLE)
_ANY = pymunk.ShapeFilter()
_LEAST_DISTANCE = 5e-324
KINDS = (*ITEM_KINDS, *SPECIES)  # a circle's kind code is its index here (moves.PLANT_K..)

PythonController = Callable[[np.ndarray], Sequence[float] | np.ndarray]
Controller = AnyNet | PythonController


class Circle:
    """A plant, poison or robot: its numbers and its pymunk body and shape."""

    __slots__ = ("order", "kind", "x", "y", "radius", "code", "slot", "body", "shape")

    def __init__(self, kind: str, x: float, y: float, radius: float, code: float, order: tuple):
        self.kind, self.x, self.y, self.radius, self.code = kind, x, y, radius, code
        self.order = order  # canonical sort key: items by (kind, index), then robots
        self.slot = -1  # index into the mirrored arrays
        # Given by `Bodies.add` while the circle is in the space (pymunk objects are recycled:
        # making a body and a shape costs more than a robot's whole entry otherwise).
        self.body: pymunk.Body | None = None
        self.shape: pymunk.Circle | None = None


class Item(Circle):
    __slots__ = ("index",)

    def __init__(self, kind: str, index: int, x: float, y: float, config: FlatlandConfig):
        super().__init__(
            kind, x, y, config.radius(kind), config.color(kind), (0, ITEM_KINDS.index(kind), index)
        )
        self.index = index


class Robot(Circle):
    """A robot's numbers; its controller and the networks' working arrays ride along."""

    __slots__ = (
        "species",
        "serial",
        "heading",
        "energy",
        "age",
        "plants",
        "poison",
        "prey",
        "controller",
        "sensors",
        "feed",
        "net_state",
        "piece",
        "alive",
        "cause",
        "explicit_position",
    )

    def __init__(self, species: str, serial: int, config: FlatlandConfig):
        super().__init__(
            species,
            0.0,
            0.0,
            config.radius(species),
            config.color(species),
            (1, SPECIES.index(species), serial),
        )
        self.species, self.serial = species, serial
        self.heading, self.energy = 0.0, config.start_energy
        self.age = self.plants = self.poison = self.prey = 0
        self.controller: Controller | None = None
        self.sensors: tuple[str, ...] = ()
        self.feed = np.zeros(0, np.int64)
        self.net_state = None  # kernels.State of a network controller
        self.piece = None  # brains.Piece of a network controller
        self.alive, self.cause = True, None
        self.explicit_position = False


def touching_spot(
    ax: float, ay: float, bx: float, by: float, distance: float, heading: float
) -> tuple[float, float]:
    """Where b goes when moved out from a along the line a→b to `distance` (+ SLOP); along
    `heading` if the centres coincide."""
    dx, dy = bx - ax, by - ay
    d = math.hypot(dx, dy)
    if d == 0.0:
        dx, dy, d = math.cos(heading), math.sin(heading), 1.0
    scale = (distance + SLOP) / d
    return ax + dx * scale, ay + dy * scale


class Bodies:
    """pymunk's space of the world's circles, and their mirror in arrays by slot."""

    def __init__(self) -> None:
        self.space = pymunk.Space()
        self.owner: dict[pymunk.Shape, Circle] = {}
        self.spare: dict[float, list[tuple[pymunk.Body, pymunk.Circle]]] = {}  # by radius
        # The circles mirrored for the compiled passes, by slot (items, then robots): geo's rows
        # x, y, radius, colour code (cx, cy, cr, code are views of them), each circle's kind
        # (moves.PLANT_K..) and the robots' headings. Rebuilt when the set of robots changes;
        # `place` keeps pymunk and the mirror in step, the compiled moves change the mirror
        # alone and `sync` brings pymunk and the circles' numbers after it.
        self.set_mirror(np.zeros((4, 0)), np.zeros(0, np.int64), np.zeros(0))
        self.stale = False

    def set_mirror(self, geo: np.ndarray, kinds: np.ndarray, heading: np.ndarray) -> None:
        self.geo, self.kinds, self.heading = geo, kinds, heading
        self.cx, self.cy, self.cr, self.code = geo

    def add(self, circle: Circle) -> None:
        spare = self.spare.get(circle.radius)
        if spare:
            body, shape = spare.pop()
        else:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Circle(body, circle.radius)
            shape.filter = _VISIBLE
        body.position = (circle.x, circle.y)
        self.space.add(body, shape)
        circle.body, circle.shape = body, shape
        self.owner[shape] = circle

    def remove(self, circle: Circle) -> None:
        self.space.remove(circle.body, circle.shape)
        del self.owner[circle.shape]
        self.spare.setdefault(circle.radius, []).append((circle.body, circle.shape))
        circle.body = circle.shape = None

    def holds(self, circle: Circle) -> bool:
        return circle.shape is not None

    def rebuild(self, items: list[Item], robots: list[Robot]) -> None:
        """After the set of circles changed: slots and mirrored arrays."""
        circles = [*items, *robots]
        for slot, circle in enumerate(circles):
            circle.slot = slot
        geo = np.array(
            [[c.x for c in circles], [c.y for c in circles], [c.radius for c in circles]]
            + [[c.code for c in circles]],
            dtype=float,
        ).reshape(4, len(circles))
        kinds = np.array([KINDS.index(c.kind) for c in circles], dtype=np.int64)
        self.set_mirror(geo, kinds, np.array([r.heading for r in robots], dtype=float))
        self.stale = False

    def sync(self, items: list[Item], robots: list[Robot]) -> None:
        """After the compiled moves changed the mirror: the circles' numbers and pymunk's bodies
        and index where they moved (the robots' other numbers are the world's business)."""
        if not self.stale:
            return
        xs, ys = self.cx.tolist(), self.cy.tolist()
        for circle in [*items, *robots]:
            x, y = xs[circle.slot], ys[circle.slot]
            if x != circle.x or y != circle.y:
                circle.x, circle.y = x, y
                if circle.body is not None:
                    circle.body.position = (x, y)
                    self.space.reindex_shapes_for_body(circle.body)
        for robot, heading in zip(robots, self.heading.tolist(), strict=True):
            robot.heading = heading
        self.stale = False

    def place(self, circle: Circle, x: float, y: float) -> None:
        """Move a placed circle: its numbers, pymunk's body and index, the mirrored arrays."""
        circle.x, circle.y = x, y
        circle.body.position = (x, y)
        self.space.reindex_shapes_for_body(circle.body)
        self.cx[circle.slot] = x
        self.cy[circle.slot] = y

    def touching(self, circle: Circle) -> list[Circle]:
        """Everything overlapping `circle` (centre distance < r1 + r2), in canonical order."""
        found = [self.owner[info.shape] for info in self.space.shape_query(circle.shape)]
        if len(found) > 1:
            found.sort(key=lambda c: c.order)
        return found

    def robots_near(self, x: float, y: float, radius: float) -> list[Robot]:
        """Living robots a circle of `radius` at (x, y) would overlap."""
        found = self.space.point_query((x, y), radius, _ANY)
        return [c for c in (self.owner[info.shape] for info in found) if isinstance(c, Robot)]

    def cast_rays(
        self, robots: list[Robot], limit: float, miss_code: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rays through pymunk's `segment_query_first`, 5 queries per robot: the reference
        for the compiled pass. Chipmunk reports a shape containing the ray's origin at distance
        0, so the caster and every circle containing its centre are hidden for its rays."""
        n = len(robots)
        obs = np.empty((n, OBSERVATION_LENGTH))
        obs[:, :N_RAYS], obs[:, N_RAYS:] = 1.0, miss_code
        hits = np.full((n, N_RAYS), -1, dtype=np.int64)
        for k, robot in enumerate(robots):
            origin = (robot.x, robot.y)
            # Point-query distance < the least positive float: on or inside the boundary.
            inside = self.space.point_query(origin, _LEAST_DISTANCE, _ANY)
            hidden = [info.shape for info in inside]
            for shape in hidden:
                shape.filter = _HIDDEN
            for i, angle in enumerate(RAY_ANGLES):
                a = robot.heading + angle
                end = (robot.x + limit * math.cos(a), robot.y + limit * math.sin(a))
                info = self.space.segment_query_first(origin, end, 0.0, _SEES_VISIBLE)
                if info is not None:
                    hit = self.owner[info.shape]
                    obs[k, i], obs[k, N_RAYS + i], hits[k, i] = info.alpha, hit.code, hit.slot
            for shape in hidden:
                shape.filter = _VISIBLE
        return obs, hits

    def verify(self, items: list[Item], robots: list[Robot]) -> None:
        """Assert that pymunk's bodies sit exactly at the world's numbers."""
        circles = [*items, *robots]
        assert len(self.space.shapes) == len(circles), "pymunk holds other shapes"
        for c in circles:
            assert tuple(c.body.position) == (c.x, c.y), f"{c.kind} at {c.body.position}"
            assert self.owner[c.shape] is c
        assert self.cx.tolist() == [c.x for c in circles], "the mirrored x differ"
        assert self.cy.tolist() == [c.y for c in circles], "the mirrored y differ"
        assert self.heading.tolist() == [r.heading for r in robots], "headings differ"
