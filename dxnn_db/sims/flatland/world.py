"""The Flatland world: the rules of specs/flatland.md, one lock-step world step at a time.

State is plain numbers (positions, headings, energies, ages, counters, the world Generator's
state, the step count, the networks' working arrays): `state()` exports it as a JSON-ready dict
and `World.from_state` rebuilds the world from it exactly, never from a pickle. pymunk holds the
geometry: one kinematic body with one circle shape per plant, poison and robot, its spatial index,
and the contact queries of the movers (`Space.shape_query`). No body is ever simulated by
`Space.step`, so pymunk caches no contacts and a restored world continues bit-identically. The
rays run in compiled code over the circles mirrored into arrays (`rays.py`); `rays="pymunk"`
casts them with `Space.segment_query_first` instead (the reference, and the slow path the
benchmark compares).

One step (spec "One world step"):
1. every living robot senses the same snapshot: 5 rays, range and colour of the nearest hit;
2. every controller computes one action (all networks in one compiled call, then any Python
   controllers), clipped to [-1, 1] (NaN counts as 0);
3. robots move one at a time in ascending (species, serial) order, prey before predators: rotate,
   then move along the new heading; then the mover's contacts are resolved (below);
4. energy and age are charged; energy <= 0 or age >= max_age is death;
5. dead robots are reported (`StepReport.deaths`, with their final counters and fitness) and
   removed. Robots added with `add_robot` enter together before the world is next read or
   stepped, in (species, serial) order (hand-placed ones first: they draw nothing): the end of
   the step, as far as the world can tell.

Contacts of a mover (centre distance < r1 + r2), our reading of the spec where it is silent:
- Same species first, as they decide where the mover ends: the rivals it overlaps are taken in
  serial order. If it has strictly more energy than all of them, each is pushed out along the
  centre line to touching distance, provided its new spot overlaps no robot; otherwise (a rival
  with as much energy or more, or a push that would squeeze a robot into another) nobody is
  pushed and the mover is blocked: it steps back along the centre line to touching distance of
  that rival (the first with as much energy or more, else the first that could not give way),
  or, if that spot overlaps a robot of its species, to where it started its move (keeping its
  new heading). So no two robots ever overlap.
- Then, at the final spot, in this order: plants and poison by index (prey eat them, predators
  push them out to touching distance), then robots of the other species by serial (the prey is
  eaten and the predator gains its energy, if positive).
- "Touching distance" is r1 + r2 + 1e-9, so rounding never leaves a hair of overlap.

World randomness, drawn from the one Generator in this order: at creation plants 0.., then
poison 0.. (x, then y: `lo + (hi - lo) * random()`); at each entry (in entry order) the spawn
spot (x, y; redrawn while it overlaps a robot) and then the heading (`2π·random()`), each
skipped when `add_robot` is given them; during moves, each eaten plant or poison respawns at once
(x, y).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk

from dxnn_db.runtime.kernels import new_state
from dxnn_db.runtime.phenotype import Net

from . import drive, rays
from .brains import Brains, feed_indices
from .config import (
    COLOR_SENSOR,
    ITEM_KINDS,
    N_RAYS,
    OBSERVATION_LENGTH,
    PLANT,
    POISON,
    PREDATOR,
    PREY,
    RANGE_SENSOR,
    RAY_ANGLES,
    SPECIES,
    FlatlandConfig,
)

STATE_FORMAT = "dxnn_db.flatland.world/1"
SLOP = 1e-9  # added to touching distance
TWO_PI = 2.0 * math.pi
DEATH_CAUSES = ("energy", "age", "eaten")
# Shape filter categories: the pymunk ray path hides the circles a ray must ignore.
VISIBLE, HIDDEN = 0b10, 0b01
_VISIBLE = pymunk.ShapeFilter(categories=VISIBLE)
_HIDDEN = pymunk.ShapeFilter(categories=HIDDEN)
_SEES_VISIBLE = pymunk.ShapeFilter(mask=VISIBLE)
_ANY = pymunk.ShapeFilter()
_ANGLES = np.array(RAY_ANGLES)
_LEAST_DISTANCE = 5e-324

PythonController = Callable[[np.ndarray], Sequence[float] | np.ndarray]
Controller = Net | PythonController


def life_fitness(
    species: str, steps: int, plants: int, prey: int, alive_steps: int = 1000
) -> float:
    """AlivePoints = min(steps, alive_steps)/alive_steps; + plants eaten (prey) or + prey eaten
    (predators) (paper)."""
    alive = min(steps, alive_steps) / alive_steps
    return alive + (plants if species == PREY else prey)


@dataclass(frozen=True)
class Event:
    """Something that happened to robot (species, serial) during a step.

    kind: "ate_plant", "ate_poison" (other = the item kind, other_id = its index, value = the
    energy change), "ate_prey" (other/other_id = the prey, value = energy gained), "eaten"
    (other/other_id = the predator), "pushed" (the mover pushed a robot or, as a predator, a
    plant or poison), "blocked" (the mover was stopped by that robot), "died" (cause = "energy",
    "age" or "eaten").
    """

    kind: str
    species: str
    serial: int
    other: str | None = None
    other_id: int | None = None
    value: float = 0.0
    cause: str | None = None


@dataclass(frozen=True)
class Life:
    """A finished life: the robot's final counters and its fitness (one evaluation)."""

    species: str
    serial: int
    steps: int  # steps lived, the step of death included
    plants: int
    poison: int
    prey: int
    energy: float  # at death (an eaten prey: what the predator gained)
    cause: str
    fitness: float
    died_at: int  # the world step (1-based) in which it died


@dataclass(frozen=True)
class RobotInfo:
    species: str
    serial: int
    x: float
    y: float
    heading: float  # radians modulo 2π, counter-clockwise from +x (y points up)
    energy: float
    age: int  # steps lived
    plants: int
    poison: int
    prey: int
    fitness: float  # of the life so far
    radius: float
    sensors: tuple[str, ...]


@dataclass(frozen=True)
class StepReport:
    step: int  # the number of the step just taken (1-based)
    events: tuple[Event, ...]
    deaths: tuple[Life, ...]  # ascending (species, serial)


class _Circle:
    """A plant, poison or robot: its numbers and its pymunk body and shape."""

    __slots__ = ("order", "kind", "x", "y", "radius", "code", "slot", "body", "shape")

    def __init__(self, kind: str, x: float, y: float, radius: float, code: float, order: tuple):
        self.kind, self.x, self.y, self.radius, self.code = kind, x, y, radius, code
        self.order = order  # canonical sort key: items by (kind, index), then robots
        self.slot = -1  # index into the ray pass's circle arrays
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.body.position = (x, y)
        self.shape = pymunk.Circle(self.body, radius)
        self.shape.filter = _VISIBLE


class _Item(_Circle):
    __slots__ = ("index",)

    def __init__(self, kind: str, index: int, x: float, y: float, config: FlatlandConfig):
        super().__init__(
            kind, x, y, config.radius(kind), config.color(kind), (0, ITEM_KINDS.index(kind), index)
        )
        self.index = index


class _Robot(_Circle):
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
        self.alive, self.cause = True, None
        self.explicit_position = False

    def fitness(self, config: FlatlandConfig) -> float:
        return life_fitness(self.species, self.age, self.plants, self.prey, config.alive_steps)


def _touching_spot(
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


class World:
    """A Flatland world. Drive it with `add_robot` and `step`; read it with `robots`,
    `observation(s)`, `plants`, `poison`; checkpoint it with `state` / `from_state`.

    `rng` is the world Generator (all its randomness); without one, `seed` makes it
    (`np.random.default_rng(seed)`). `rays` chooses the ray path: "compiled" or "pymunk".
    """

    def __init__(
        self,
        config: FlatlandConfig | None = None,
        seed: int | None = None,
        *,
        rng: np.random.Generator | None = None,
        rays: str = "compiled",
    ) -> None:
        self._setup(config or FlatlandConfig(), rng or np.random.default_rng(seed), rays)
        for kind, count in ((PLANT, self.config.plants), (POISON, self.config.poison)):
            for index in range(count):
                self._add_item(kind, index, *self._draw_spot(kind))
        self._rebuild()

    def _setup(self, config: FlatlandConfig, rng: np.random.Generator, ray_path: str) -> None:
        if ray_path not in ("compiled", "pymunk"):
            raise ValueError(f"rays must be 'compiled' or 'pymunk', not {ray_path!r}")
        self.config = config
        self.rng = rng
        self.ray_path = ray_path
        self.step_count = 0
        self.space = pymunk.Space()
        self._owner: dict[pymunk.Shape, _Circle] = {}
        self._items: list[_Item] = []
        self._robots: list[_Robot] = []  # living, ascending (species, serial)
        self._pending: list[_Robot] = []
        self._brains = Brains()
        self._python_rows: list[int] = []
        self._speed = np.zeros(0)
        self._senses: tuple[np.ndarray, np.ndarray] | None = None
        # The circles mirrored for the compiled passes, by slot (items, then robots), and the
        # robots' headings: rebuilt when the set of robots changes, kept in step by `_place`.
        self._cx = self._cy = self._cr = self._code = self._heading = np.zeros(0)
        self.last_report = StepReport(0, (), ())
        self._last_actions: tuple[list[_Robot], np.ndarray] = ([], np.zeros((0, 2)))
        # Seconds spent per phase, for the benchmark's profile.
        self.profile = dict.fromkeys(("sense", "think", "move", "bookkeeping"), 0.0)

    # -- building ---------------------------------------------------------------------------

    def add_robot(
        self,
        species: str,
        serial: int,
        controller: Controller,
        *,
        sensors: Sequence[str] = (RANGE_SENSOR, COLOR_SENSOR),
        position: tuple[float, float] | None = None,
        heading: float | None = None,
        energy: float | None = None,
    ) -> None:
        """A new life: the robot enters, with the others added before the next read or step, in
        (species, serial) order. `controller` is a compiled network (`Net`, reset here) or a
        callable observation -> [wl, wr]. `sensors`: the genotype's sensors in its order (the
        network reads their concatenation). Without `position`/`heading` they are drawn;
        `energy` defaults to the start energy."""
        if species not in SPECIES:
            raise ValueError(f"unknown species {species!r}; expected one of {SPECIES}")
        serial = int(serial)
        taken = {(r.species, r.serial) for r in self._robots + self._pending}
        if (species, serial) in taken:
            raise ValueError(f"{species} {serial} is already in the world")
        robot = _Robot(species, serial, self.config)
        self._attach(robot, controller, tuple(sensors))
        if position is not None:
            robot.x, robot.y = float(position[0]), float(position[1])
            robot.explicit_position = True
            placed = [r for r in self._pending if r.explicit_position]
            if self._robots_near(robot.x, robot.y, robot.radius) or any(
                math.hypot(r.x - robot.x, r.y - robot.y) < r.radius + robot.radius for r in placed
            ):
                raise ValueError(f"{species} {serial} would overlap a robot at {position}")
        robot.heading = math.nan if heading is None else float(heading) % TWO_PI
        if energy is not None:
            robot.energy = float(energy)
        self._pending.append(robot)

    def set_controller(
        self,
        species: str,
        serial: int,
        controller: Controller,
        sensors: Sequence[str] | None = None,
    ) -> None:
        """Replace a robot's controller (a network starts from its reset state)."""
        self._settle()
        robot = self._find(species, serial)
        self._attach(robot, controller, tuple(sensors) if sensors is not None else robot.sensors)
        self._brains.forget((species, serial))
        self._rebuild()

    def _attach(self, robot: _Robot, controller: Controller, sensors: tuple[str, ...]) -> None:
        feed = feed_indices(sensors)
        if isinstance(controller, Net):
            if controller.n_inputs != len(feed):
                raise ValueError(
                    f"{robot.species} {robot.serial}: the network reads {controller.n_inputs} "
                    f"inputs, its sensors {sensors} give {len(feed)}"
                )
            if controller.n_outputs != 2:
                raise ValueError(
                    f"{robot.species} {robot.serial}: the network drives {controller.n_outputs} "
                    "outputs; the two_wheels actuator takes 2"
                )
            robot.net_state = new_state(controller)
        elif callable(controller):
            robot.net_state = None
        else:
            raise TypeError("a controller is a compiled network (Net) or a callable obs -> action")
        robot.controller, robot.sensors, robot.feed = controller, sensors, feed

    def place_item(self, kind: str, index: int, x: float, y: float) -> None:
        """Move plant or poison `index` (for hand-made scenes)."""
        items = [item for item in self._items if item.kind == kind and item.index == index]
        if not items:
            raise KeyError(f"no {kind} {index}")
        self._place(items[0], float(x), float(y))
        self._senses = None

    def _add_item(self, kind: str, index: int, x: float, y: float) -> None:
        item = _Item(kind, index, x, y, self.config)
        self._items.append(item)
        self._add_shape(item)

    def _add_shape(self, circle: _Circle) -> None:
        circle.body.position = (circle.x, circle.y)
        self.space.add(circle.body, circle.shape)
        self._owner[circle.shape] = circle

    def _remove_shape(self, circle: _Circle) -> None:
        self.space.remove(circle.body, circle.shape)
        del self._owner[circle.shape]

    def _draw_spot(self, kind: str) -> tuple[float, float]:
        x0, x1, y0, y1 = self.config.area(kind)
        x = x0 + (x1 - x0) * self.rng.random()
        y = y0 + (y1 - y0) * self.rng.random()
        return x, y

    def _robots_near(self, x: float, y: float, radius: float) -> list[_Robot]:
        """Living robots a circle of `radius` at (x, y) would overlap."""
        found = self.space.point_query((x, y), radius, _ANY)
        return [c for c in (self._owner[info.shape] for info in found) if isinstance(c, _Robot)]

    def _settle(self) -> None:
        """Let the robots added since the last step enter, in (species, serial) order."""
        if not self._pending:
            return
        pending, self._pending = self._pending, []
        try:
            # Hand-placed robots first (they draw nothing), so drawn spots avoid them too.
            for robot in sorted(pending, key=lambda r: (not r.explicit_position, r.order)):
                if not robot.explicit_position:
                    for _ in range(self.config.spawn_attempts):
                        robot.x, robot.y = self._draw_spot(robot.species)
                        if not self._robots_near(robot.x, robot.y, robot.radius):
                            break
                    else:
                        raise RuntimeError(
                            f"no free spot for {robot.species} {robot.serial} after "
                            f"{self.config.spawn_attempts} draws: the spawn area is too crowded"
                        )
                if math.isnan(robot.heading):
                    robot.heading = TWO_PI * self.rng.random()
                self._add_shape(robot)
                self._robots.append(robot)
        finally:  # the robots that did enter stay consistent; the others are dropped
            self._robots.sort(key=lambda r: r.order)
            self._rebuild()

    def _rebuild(self) -> None:
        """After the set of robots changed: slots, mirrored arrays, the networks' typed lists,
        per-robot speeds."""
        circles = [*self._items, *self._robots]
        for slot, circle in enumerate(circles):
            circle.slot = slot
        self._cx = np.array([c.x for c in circles], dtype=float)
        self._cy = np.array([c.y for c in circles], dtype=float)
        self._cr = np.array([c.radius for c in circles], dtype=float)
        self._code = np.array([c.code for c in circles], dtype=float)
        self._heading = np.array([r.heading for r in self._robots], dtype=float)
        members = []
        self._python_rows = []
        for k, robot in enumerate(self._robots):
            if robot.net_state is not None:
                key = (robot.species, robot.serial)
                members.append((key, k, robot.controller, *robot.net_state, robot.feed))
            else:
                self._python_rows.append(k)
        self._brains.update(members)
        self._speed = np.array([self.config.speed(r.species) for r in self._robots])
        self._senses = None

    # -- geometry ---------------------------------------------------------------------------

    def _place(self, circle: _Circle, x: float, y: float) -> None:
        """Move a placed circle: its numbers, pymunk's body and index, the mirrored arrays."""
        circle.x, circle.y = x, y
        circle.body.position = (x, y)
        self.space.reindex_shapes_for_body(circle.body)
        self._cx[circle.slot] = x
        self._cy[circle.slot] = y

    def _touching(self, circle: _Circle) -> list[_Circle]:
        """Everything overlapping `circle` (centre distance < r1 + r2), in canonical order."""
        found = [self._owner[info.shape] for info in self.space.shape_query(circle.shape)]
        if len(found) > 1:
            found.sort(key=lambda c: c.order)
        return found

    # -- sensing ----------------------------------------------------------------------------

    def _sense(self) -> tuple[np.ndarray, np.ndarray]:
        """(observations [robots, range(5) | color(5)], hit circle slot or -1 [robots, 5])."""
        if self._senses is None:
            if self.ray_path == "compiled":
                n = len(self._robots)
                obs, hits = np.empty((n, OBSERVATION_LENGTH)), np.empty((n, N_RAYS), np.int64)
                rays.cast(
                    self._cx,
                    self._cy,
                    self._cr,
                    self._code,
                    len(self._items),
                    self._heading,
                    _ANGLES,
                    self.config.range_limit,
                    self.config.color_nothing,
                    obs,
                    hits,
                )
                self._senses = obs, hits
            else:
                self._senses = self.sense_with_pymunk()
        return self._senses

    def sense_with_pymunk(self) -> tuple[np.ndarray, np.ndarray]:
        """The rays through pymunk's `segment_query_first`, 5 queries per robot: the reference
        for the compiled pass. Chipmunk reports a shape containing the ray's origin at distance
        0, so the caster and every circle containing its centre are hidden for its rays."""
        n, limit = len(self._robots), self.config.range_limit
        obs = np.empty((n, OBSERVATION_LENGTH))
        obs[:, :N_RAYS], obs[:, N_RAYS:] = 1.0, self.config.color_nothing
        hits = np.full((n, N_RAYS), -1, dtype=np.int64)
        for k, robot in enumerate(self._robots):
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
                    hit = self._owner[info.shape]
                    obs[k, i], obs[k, N_RAYS + i], hits[k, i] = info.alpha, hit.code, hit.slot
            for shape in hidden:
                shape.filter = _VISIBLE
        return obs, hits

    # -- reading ----------------------------------------------------------------------------

    def observations(self) -> np.ndarray:
        """[robots, 10]: range(5) then color(5) of every living robot, in `robots()` order."""
        self._settle()
        return self._sense()[0].copy()

    def observation(self, species: str, serial: int) -> np.ndarray:
        """What this robot's controller reads next: its sensors' values, in its sensor order."""
        self._settle()
        robot = self._find(species, serial)
        return self._sense()[0][robot.slot - len(self._items), robot.feed]

    def ray_hits(self) -> np.ndarray:
        """[robots, 5]: index of the circle each ray hits (-1: none); items come first, by
        (kind, index), then robots in `robots()` order."""
        self._settle()
        return self._sense()[1].copy()

    def last_actions(self) -> dict[tuple[str, int], tuple[float, float]]:
        """(wl, wr) each robot applied in the last step, after clipping, by (species, serial)."""
        robots, actions = self._last_actions
        return {
            (r.species, r.serial): (a[0], a[1])
            for r, a in zip(robots, actions.tolist(), strict=True)
        }

    def robots(self) -> list[RobotInfo]:
        """Every living robot, ascending (species, serial)."""
        self._settle()
        return [self._info(r) for r in self._robots]

    def robot(self, species: str, serial: int) -> RobotInfo:
        self._settle()
        return self._info(self._find(species, serial))

    def _info(self, r: _Robot) -> RobotInfo:
        return RobotInfo(
            r.species,
            r.serial,
            r.x,
            r.y,
            r.heading,
            r.energy,
            r.age,
            r.plants,
            r.poison,
            r.prey,
            r.fitness(self.config),
            r.radius,
            r.sensors,
        )

    def _find(self, species: str, serial: int) -> _Robot:
        for robot in self._robots:
            if robot.species == species and robot.serial == serial:
                return robot
        raise KeyError(f"no living {species} {serial}")

    def items(self, kind: str) -> np.ndarray:
        """[count, 2] positions of the plants or the poison, by index."""
        return np.array([(i.x, i.y) for i in self._items if i.kind == kind]).reshape(-1, 2)

    @property
    def plants(self) -> np.ndarray:
        return self.items(PLANT)

    @property
    def poison(self) -> np.ndarray:
        return self.items(POISON)

    def __len__(self) -> int:
        self._settle()
        return len(self._robots)

    # -- one step ---------------------------------------------------------------------------

    def step(self) -> StepReport:
        """Sense all, think all, move one by one, charge, report deaths (module docstring)."""
        clock = time.perf_counter
        start = clock()
        self._settle()
        cfg, robots = self.config, self._robots
        t0 = clock()
        obs = self._sense()[0]
        t1 = clock()
        n = len(robots)
        actions = np.zeros((n, 2))
        self._brains.run(obs, actions)
        for k in self._python_rows:
            action = robots[k].controller(obs[k, robots[k].feed])
            actions[k] = np.asarray(action, dtype=float).reshape(2)
        t2 = clock()
        dx, dy, cost = np.empty(n), np.empty(n), np.empty(n)
        drive.plan(
            actions,
            self._heading,
            self._speed,
            cfg.max_turn_deg,
            cfg.speed_cost,
            cfg.turn_cost,
            cfg.use_cost,
            dx,
            dy,
            cost,
        )
        events: list[Event] = []
        self._last_actions = (list(robots), actions)  # a copy: entries extend the list
        moves = zip(robots, self._heading.tolist(), dx.tolist(), dy.tolist(), strict=True)
        for robot, heading, ddx, ddy in moves:
            if robot.alive:
                self._move(robot, heading, ddx, ddy, events)
        t3 = clock()
        self.step_count += 1
        deaths = self._charge(cost.tolist(), events)
        self.last_report = StepReport(self.step_count, tuple(events), tuple(deaths))
        self._senses = None
        t4 = clock()
        profile = self.profile
        profile["sense"] += t1 - t0
        profile["think"] += t2 - t1
        profile["move"] += t3 - t2
        profile["bookkeeping"] += (t0 - start) + (t4 - t3)  # entries, then charges and deaths
        return self.last_report

    def _move(
        self, robot: _Robot, heading: float, dx: float, dy: float, events: list[Event]
    ) -> None:
        """Rotate, move, resolve the mover's contacts (module docstring)."""
        robot.heading = heading
        x0, y0 = robot.x, robot.y
        self._place(robot, x0 + dx, y0 + dy)
        touching = self._touching(robot)
        if not touching:
            return
        rivals = [c for c in touching if isinstance(c, _Robot) and c.species == robot.species]
        if rivals:
            self._contest(robot, rivals, x0, y0, events)
            touching = self._touching(robot)
        for other in touching:
            if isinstance(other, _Item):
                if robot.species == PREY:
                    self._eat(robot, other, events)
                else:
                    self._push_item(robot, other, events)
            elif other.species != robot.species and other.alive:
                if robot.species == PREY:
                    self._predation(other, robot, events)
                    return  # the mover is dead
                self._predation(robot, other, events)

    def _contest(
        self, robot: _Robot, rivals: list[_Robot], x0: float, y0: float, events: list[Event]
    ) -> None:
        """Same-species overlap: the stronger pushes; otherwise the mover is blocked."""
        blocker = next((r for r in rivals if r.energy >= robot.energy), None)
        if blocker is None:
            moved: list[tuple[_Robot, float, float]] = []
            for rival in rivals:
                moved.append((rival, rival.x, rival.y))
                distance = robot.radius + rival.radius
                spot = _touching_spot(robot.x, robot.y, rival.x, rival.y, distance, robot.heading)
                self._place(rival, *spot)
                if any(isinstance(c, _Robot) for c in self._touching(rival)):
                    blocker = rival  # it cannot give way: nobody is pushed
                    break
            if blocker is None:
                events.extend(
                    Event("pushed", robot.species, robot.serial, r.species, r.serial)
                    for r in rivals
                )
                return
            for rival, x, y in reversed(moved):
                self._place(rival, x, y)
        distance = robot.radius + blocker.radius
        back = _touching_spot(
            blocker.x, blocker.y, robot.x, robot.y, distance, robot.heading + math.pi
        )
        self._place(robot, *back)
        if any(isinstance(c, _Robot) and c.species == robot.species for c in self._touching(robot)):
            self._place(robot, x0, y0)
        events.append(
            Event("blocked", robot.species, robot.serial, blocker.species, blocker.serial)
        )

    def _eat(self, robot: _Robot, item: _Item, events: list[Event]) -> None:
        """A prey over a plant or poison eats it; it respawns at once in its area."""
        cfg = self.config
        gain = cfg.plant_energy if item.kind == PLANT else cfg.poison_energy
        before = robot.energy
        robot.energy = min(before + gain, cfg.energy_cap)
        if item.kind == PLANT:
            robot.plants += 1
        else:
            robot.poison += 1
        events.append(
            Event(
                f"ate_{item.kind}",
                robot.species,
                robot.serial,
                item.kind,
                item.index,
                robot.energy - before,
            )
        )
        self._place(item, *self._draw_spot(item.kind))

    def _push_item(self, robot: _Robot, item: _Item, events: list[Event]) -> None:
        """A predator over a plant or poison pushes it out to touching distance (paper §8.4)."""
        distance = robot.radius + item.radius
        spot = _touching_spot(robot.x, robot.y, item.x, item.y, distance, robot.heading)
        self._place(item, *spot)
        events.append(Event("pushed", robot.species, robot.serial, item.kind, item.index))

    def _predation(self, predator: _Robot, prey: _Robot, events: list[Event]) -> None:
        """The prey dies; the predator gains its energy at this moment (paper), if positive."""
        before = predator.energy
        predator.energy = min(before + max(prey.energy, 0.0), self.config.energy_cap)
        predator.prey += 1
        prey.alive, prey.cause = False, "eaten"
        self._remove_shape(prey)  # at once, so no later mover meets it
        gained = predator.energy - before
        events.append(Event("ate_prey", PREDATOR, predator.serial, PREY, prey.serial, gained))
        events.append(Event("eaten", PREY, prey.serial, PREDATOR, predator.serial, -prey.energy))

    def _charge(self, cost: list[float], events: list[Event]) -> list[Life]:
        """Energy and age of this step; deaths are reported and removed."""
        cfg = self.config
        deaths: list[Life] = []
        survivors: list[_Robot] = []
        for robot, c in zip(self._robots, cost, strict=True):
            robot.age += 1  # it used its drive this step, also if it was eaten during it
            if robot.alive:
                robot.energy -= c
                if robot.energy <= 0.0:
                    robot.cause = "energy"
                elif robot.age >= cfg.max_age:
                    robot.cause = "age"
            if robot.cause is None:
                survivors.append(robot)
                continue
            if robot.alive:
                self._remove_shape(robot)
                robot.alive = False
            events.append(Event("died", robot.species, robot.serial, cause=robot.cause))
            deaths.append(
                Life(
                    robot.species,
                    robot.serial,
                    robot.age,
                    robot.plants,
                    robot.poison,
                    robot.prey,
                    robot.energy,
                    robot.cause,
                    robot.fitness(cfg),
                    self.step_count,
                )
            )
        if deaths:
            self._robots = survivors
            self._rebuild()
        return deaths

    # -- state ------------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """Every number of the world as a JSON-ready dict (no pymunk object, no pickle).

        Controllers are not state: networks are passed again to `from_state`, with their
        working arrays (recurrent outputs, plastic weights) restored from here."""
        self._settle()
        robots = []
        for r in self._robots:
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
            "config": self.config.to_dict(),
            "step": self.step_count,
            "rng": self.rng.bit_generator.state,
            "items": {kind: self.items(kind).tolist() for kind in ITEM_KINDS},
            "robots": robots,
        }

    @classmethod
    def from_state(
        cls,
        state: Mapping[str, Any],
        controllers: Mapping[tuple[str, int], Controller],
        *,
        rays: str = "compiled",
    ) -> World:
        """The world `state()` exported, continuing exactly. `controllers` maps (species, serial)
        of every robot to its controller (a network must be the one it had)."""
        if state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a Flatland world state (format {state.get('format')!r})")
        if state["pymunk"] != pymunk.version:
            warnings.warn(
                f"the state was written with pymunk {state['pymunk']}, this is {pymunk.version}",
                stacklevel=2,
            )
        rng_state = state["rng"]
        rng = np.random.Generator(getattr(np.random, rng_state["bit_generator"])())
        rng.bit_generator.state = rng_state
        world = cls.__new__(cls)
        world._setup(FlatlandConfig.from_dict(dict(state["config"])), rng, rays)
        world.step_count = int(state["step"])
        for kind in ITEM_KINDS:
            for index, (x, y) in enumerate(state["items"][kind]):
                world._add_item(kind, index, float(x), float(y))
        world._rebuild()
        for entry in state["robots"]:
            key = (entry["species"], int(entry["serial"]))
            if key not in controllers:
                raise KeyError(f"no controller given for {key[0]} {key[1]}")
            robot = _Robot(key[0], key[1], world.config)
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
            world._add_shape(robot)
            world._robots.append(robot)
        world._robots.sort(key=lambda r: r.order)
        world._rebuild()
        return world

    def verify_geometry(self) -> None:
        """Assert that pymunk's bodies sit exactly at the world's numbers (a consistency check
        for tests and debugging)."""
        circles = [*self._items, *self._robots]
        assert len(self.space.shapes) == len(circles), "pymunk holds other shapes"
        for c in circles:
            assert tuple(c.body.position) == (c.x, c.y), f"{c.kind} at {c.body.position}"
            assert self._owner[c.shape] is c
        assert self._cx.tolist() == [c.x for c in circles], "the mirrored x differ"
        assert self._cy.tolist() == [c.y for c in circles], "the mirrored y differ"
        assert self._heading.tolist() == [r.heading for r in self._robots], "headings differ"
