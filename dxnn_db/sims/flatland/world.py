"""The Flatland world: the rules of specs/flatland.md, one lock-step world step at a time.

The rooms: `records.py` (what the world reports), `bodies.py` (pymunk's bodies, shapes and
queries, and the circles mirrored into arrays), `rules.py` (the moves' contacts, eating, poison,
predation, the charges, robot by robot over pymunk's queries), `moves.py` (the same move phase
compiled over the arrays), `codec.py` (`state()` / `from_state`), `rays.py`, `brains.py` and
`drive.py` (the other compiled passes), `passes.py` (all of them in one call). This module holds
the world's lock-step order, the entries of new robots and the readings.

State is plain numbers (positions, headings, energies, ages, counters, the world Generator's
state, the step count, the networks' working arrays): `state()` exports it as a JSON-ready dict
and `World.from_state` rebuilds the world from it exactly, never from a pickle. pymunk is the
geometry's reference: its shapes, spatial index and queries define the contacts and the rays.
The default passes compute the same numbers in compiled code over the circles mirrored into
arrays (`rays.py`, `moves.py`); `rays="pymunk"` and `moves="pymunk"` go through pymunk's
queries instead (the references the tests compare them with). After compiled moves the
arrays lead and pymunk's bodies follow when anything reads them (`_pull`): an entry's spawn
check, a reading, the state, the reference paths.

One step (spec "One world step"):
1. every living robot senses the same snapshot: 5 rays, range and colour of the nearest hit;
2. every controller computes one action (all networks in one compiled call, then any Python
   controllers), clipped to [-1, 1] (NaN counts as 0);
3. robots move one at a time in ascending (species, serial) order, prey before predators: rotate,
   then move along the new heading; then the mover's contacts are resolved (`rules.py`);
4. energy and age are charged; energy <= 0 or age >= max_age is death;
5. dead robots are reported (`StepReport.deaths`, with their final counters and fitness) and
   removed. Robots added with `add_robot` enter together before the world is next read or
   stepped, in (species, serial) order (hand-placed ones first: they draw nothing): the end of
   the step, as far as the world can tell.

World randomness, drawn from the one Generator in this order: at creation plants 0.., then
poison 0.. (x, then y: `lo + (hi - lo) * random()`); at each entry (in entry order) the spawn
spot (x, y; redrawn while it overlaps a robot) and then the heading (`2π·random()`), each
skipped when `add_robot` is given them; during moves, each eaten plant or poison respawns at once
(x, y).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from dxnn_db.runtime.kernels import new_state
from dxnn_db.runtime.net import NETS

from . import codec, drive, moves, passes, rays
from .bodies import SLOP, Bodies, Controller, Item, PythonController, Robot
from .brains import Brains, feed_indices, piece_of
from .codec import STATE_FORMAT
from .config import (
    COLOR_SENSOR,
    N_RAYS,
    OBSERVATION_LENGTH,
    PLANT,
    POISON,
    RANGE_SENSOR,
    RAY_ANGLES,
    SPECIES,
    FlatlandConfig,
)
from .draws import Draws
from .records import DEATH_CAUSES, Event, Life, RobotInfo, StepReport, life_fitness
from .rules import Rules, finished_life, fitness

__all__ = [
    "DEATH_CAUSES",
    "SLOP",
    "STATE_FORMAT",
    "Controller",
    "PythonController",
    "Event",
    "Life",
    "RobotInfo",
    "StepReport",
    "World",
    "life_fitness",
]

TWO_PI = 2.0 * math.pi
PATHS = ("compiled", "pymunk")
_EVENT_KINDS = ("ate_plant", "ate_poison", "ate_prey", "eaten", "pushed", "blocked")  # moves.ATE_..


def _cause_code(cause: str | None) -> int:
    return moves.NO_CAUSE if cause is None else DEATH_CAUSES.index(cause)


_ANGLES = np.array(RAY_ANGLES)


class World:
    """A Flatland world. Drive it with `add_robot` and `step`; read it with `robots`,
    `observation(s)`, `plants`, `poison`; checkpoint it with `state` / `from_state`.

    `rng` is the world Generator (all its randomness); without one, `seed` makes it
    (`np.random.default_rng(seed)`). `rays` chooses the ray path and `moves` the move phase:
    "compiled" (the fast path, over the mirrored arrays) or "pymunk" (the reference, through
    pymunk's queries); both give the same numbers.
    """

    def __init__(
        self,
        config: FlatlandConfig | None = None,
        seed: int | None = None,
        *,
        rng: np.random.Generator | None = None,
        rays: str = "compiled",
        moves: str = "compiled",
    ) -> None:
        self._setup(config or FlatlandConfig(), rng or np.random.default_rng(seed), rays, moves)
        for kind, count in ((PLANT, self.config.plants), (POISON, self.config.poison)):
            for index in range(count):
                self._add_item(kind, index, *self._draw_spot(kind))
        self._rebuild()

    def _setup(
        self, config: FlatlandConfig, rng: np.random.Generator, ray_path: str, move_path: str
    ) -> None:
        for name, path in (("rays", ray_path), ("moves", move_path)):
            if path not in PATHS:
                raise ValueError(f"{name} must be 'compiled' or 'pymunk', not {path!r}")
        self.config = config
        self._draws = Draws(rng)  # the Generator, with the compiled moves' doubles drawn ahead
        self.ray_path = ray_path
        self.move_path = move_path
        self._params = moves.params_of(config)
        self._stale = False  # the robots' numbers are in the arrays, not yet in the objects
        self._rebuild_due = False  # the set of robots changed since the arrays were built
        self.step_count = 0
        self._bodies = Bodies()
        self._rules = Rules(config, self._bodies, self._draw_spot)
        self._items: list[Item] = []
        self._robots: list[Robot] = []  # living, ascending (species, serial)
        self._pending: list[Robot] = []
        self._brains = Brains()
        self._python_rows: list[int] = []
        self._speed = np.zeros(0)
        self._energy = np.zeros(0)
        self._counts = np.zeros((0, moves.N_COUNTS), np.int64)
        self._log = np.zeros((0, 4), np.int64)
        self._values = np.zeros(0)
        self._senses: tuple[np.ndarray, np.ndarray] | None = None
        self._one_call: tuple | None = None  # passes.advance's world, when it can step it
        self.last_report = StepReport(0, (), ())
        self._last_actions: tuple[list[Robot], np.ndarray] = ([], np.zeros((0, 2)))
        # Seconds per phase when set to a dict (the benchmark's profile): the step then runs its
        # passes as separate calls, to time each; None runs a network-driven world's step in one.
        self.profile: dict[str, float] | None = None

    @property
    def rng(self) -> np.random.Generator:
        """The world Generator, exactly where the draws so far leave it."""
        return self._draws.generator()

    def _pull(self) -> None:
        """After compiled moves: the arrays' numbers into the circles and into pymunk."""
        if not self._stale:
            return
        self._bodies.sync(self._items, self._robots)
        counts = self._counts.tolist()
        for robot, energy, row in zip(self._robots, self._energy.tolist(), counts, strict=True):
            robot.energy = energy
            robot.age, robot.plants, robot.poison, robot.prey = row[:4]
            robot.alive = bool(row[moves.ALIVE])
            cause = row[moves.CAUSE]
            robot.cause = None if cause == moves.NO_CAUSE else DEATH_CAUSES[cause]
        self._stale = False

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
        robot = Robot(species, serial, self.config)
        self._attach(robot, controller, tuple(sensors))
        if position is not None:
            self._pull()
            robot.x, robot.y = float(position[0]), float(position[1])
            robot.explicit_position = True
            placed = [r for r in self._pending if r.explicit_position]
            if self._bodies.robots_near(robot.x, robot.y, robot.radius) or any(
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
        self._rebuild()

    def _attach(self, robot: Robot, controller: Controller, sensors: tuple[str, ...]) -> None:
        feed = feed_indices(sensors)
        if isinstance(controller, NETS):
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
            robot.piece = piece_of(controller)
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
        self._pull()
        self._bodies.place(items[0], float(x), float(y))
        self._senses = None

    def _add_item(self, kind: str, index: int, x: float, y: float) -> None:
        item = Item(kind, index, x, y, self.config)
        self._items.append(item)
        self._bodies.add(item)

    def _draw_spot(self, kind: str) -> tuple[float, float]:
        x0, x1, y0, y1 = self.config.area(kind)
        x = x0 + (x1 - x0) * self.rng.random()
        y = y0 + (y1 - y0) * self.rng.random()
        return x, y

    def _settle(self) -> None:
        """Let the robots added since the last step enter, in (species, serial) order (and
        rebuild after the deaths of the last step)."""
        if not self._pending:
            if self._rebuild_due:
                self._rebuild()
            return
        pending, self._pending = self._pending, []
        self._pull()
        entered: list[Robot] = []
        try:
            # Hand-placed robots first (they draw nothing), so drawn spots avoid them too.
            for robot in sorted(pending, key=lambda r: (not r.explicit_position, r.order)):
                if not robot.explicit_position:
                    for _ in range(self.config.spawn_attempts):
                        robot.x, robot.y = self._draw_spot(robot.species)
                        if not self._bodies.robots_near(robot.x, robot.y, robot.radius):
                            break
                    else:
                        raise RuntimeError(
                            f"no free spot for {robot.species} {robot.serial} after "
                            f"{self.config.spawn_attempts} draws: the spawn area is too crowded"
                        )
                if math.isnan(robot.heading):
                    robot.heading = TWO_PI * self.rng.random()
                self._bodies.add(robot)
                entered.append(robot)
        finally:  # the robots that did enter stay consistent; the others are dropped
            # A new list: the last step's report of actions keeps the old one.
            self._robots = sorted(self._robots + entered, key=lambda r: r.order)
            self._rebuild()

    def _rebuild(self) -> None:
        """After the set of robots changed: slots, mirrored arrays, the networks' typed lists,
        per-robot speeds, the robots' numbers for the compiled moves."""
        self._pull()
        self._rebuild_due = False
        self._bodies.rebuild(self._items, self._robots)
        robots = self._robots
        self._energy = np.array([r.energy for r in robots], dtype=float)
        self._counts = np.array(
            [(r.age, r.plants, r.poison, r.prey, r.alive, _cause_code(r.cause)) for r in robots],
            dtype=np.int64,
        ).reshape(len(robots), moves.N_COUNTS)
        capacity = moves.event_capacity(len(robots), len(self._items))
        if len(self._values) < capacity:
            self._log, self._values = np.zeros((capacity, 4), np.int64), np.zeros(capacity)
        members, driven = [], []
        self._python_rows = []
        for k, robot in enumerate(self._robots):
            if robot.net_state is not None:
                members.append((k, robot.piece, *robot.net_state, robot.feed))
                driven.append(robot)
            else:
                self._python_rows.append(k)
        for robot, state in zip(driven, self._brains.pack(members), strict=True):
            robot.net_state = state  # views into the packed memory: always the live state
        self._speed = np.array([self.config.speed(r.species) for r in self._robots])
        # The passes' outputs, reused every step (readers get copies).
        n = len(self._robots)
        self._obs, self._hits = np.empty((n, OBSERVATION_LENGTH)), np.empty((n, N_RAYS), np.int64)
        self._actions = np.zeros((n, 2))
        self._draws_needed = moves.draws_needed(n, len(self._items))
        self._senses = None
        self._one_call = None
        if not self._python_rows and self.ray_path == self.move_path == "compiled":
            bodies, brains, cfg = self._bodies, self._brains, self.config
            # Every argument of passes.sense_think_act but the draws (ensure may replace them)
            # and the event log, fixed until the next rebuild.
            self._one_call = (
                (bodies.geo, bodies.kinds, len(self._items), bodies.heading, _ANGLES)
                + (cfg.range_limit, cfg.color_nothing, self._obs, self._hits)
                + (brains.table, brains.ints, brains.params, brains.clamps, brains.memory)
                + (brains.feed, brains.n_feed, self._speed, self._actions, self._energy)
                + (self._counts, self._params)
            )

    # -- sensing ----------------------------------------------------------------------------

    def _sense(self) -> tuple[np.ndarray, np.ndarray]:
        """(observations [robots, range(5) | color(5)], hit circle slot or -1 [robots, 5])."""
        if self._senses is None:
            if self.ray_path == "compiled":
                bodies, obs, hits = self._bodies, self._obs, self._hits
                rays.cast(
                    bodies.cx,
                    bodies.cy,
                    bodies.cr,
                    bodies.code,
                    len(self._items),
                    bodies.heading,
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
        """The rays through pymunk's `segment_query_first`: the reference for the compiled pass
        (`Bodies.cast_rays`)."""
        self._pull()
        return self._bodies.cast_rays(
            self._robots, self.config.range_limit, self.config.color_nothing
        )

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
        self._pull()
        return [self._info(r) for r in self._robots]

    def robot(self, species: str, serial: int) -> RobotInfo:
        self._settle()
        self._pull()
        return self._info(self._find(species, serial))

    def _info(self, r: Robot) -> RobotInfo:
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
            fitness(r, self.config),
            r.radius,
            r.sensors,
        )

    def _find(self, species: str, serial: int) -> Robot:
        for robot in self._robots:
            if robot.species == species and robot.serial == serial:
                return robot
        raise KeyError(f"no living {species} {serial}")

    def items(self, kind: str) -> np.ndarray:
        """[count, 2] positions of the plants or the poison, by index."""
        self._pull()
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
        if self.profile is None:
            self._settle()
            if self._one_call is not None:
                return self._advance_in_one_call(1)
        return self._step_by_passes(self.profile)

    def advance(self, max_steps: int) -> StepReport:
        """Steps until one ends a life, at most `max_steps`; returns the last step's report.
        The steps before it ended no life and their events are not reported: what a driver
        that only needs the deaths asks for, since a world of networks then takes its steps in
        one compiled call (`passes.advance`). The same numbers as as many `step()` calls."""
        self._settle()
        if self._one_call is None or self.profile is not None:
            report = self.step()
            for _ in range(max_steps - 1):
                if report.deaths:
                    break
                report = self.step()
            return report
        return self._advance_in_one_call(max_steps)

    def _advance_in_one_call(self, max_steps: int) -> StepReport:
        draws, taken = self._draws, 0
        self._last_actions = (self._robots, self._actions)
        while True:
            draws.ensure(self._draws_needed)
            steps, logged, dead = passes.advance(
                max_steps - taken,
                self._draws_needed,
                draws.pool,
                draws.used,
                self._log,
                self._values,
                *self._one_call,
            )
            taken += steps
            self.step_count += steps
            if dead or taken >= max_steps:
                break
        events, deaths = self._moved(logged, dead)
        self.last_report = StepReport(self.step_count, tuple(events), tuple(deaths))
        self._senses = None
        return self.last_report

    def _step_by_passes(self, profile: dict[str, float] | None) -> StepReport:
        """`step` as separate calls of its passes (and the Python controllers); with `profile`,
        each phase's seconds are added to it. The same numbers as the one call."""
        clock = time.perf_counter
        start = clock()
        self._settle()
        t0 = clock()
        obs = self._sense()[0]
        t1 = clock()
        self._think(obs)
        t2 = clock()
        self.step_count += 1
        events, deaths = self._move(self._actions)
        t3 = clock()
        self.last_report = StepReport(self.step_count, tuple(events), tuple(deaths))
        self._senses = None
        t4 = clock()
        if profile is None:
            return self.last_report
        profile["sense"] += t1 - t0
        profile["think"] += t2 - t1
        profile["move"] += t3 - t2
        profile["bookkeeping"] += (t0 - start) + (t4 - t3)  # entries, then events and deaths
        return self.last_report

    def _think(self, obs: np.ndarray) -> None:
        """Step 2: every network in one compiled call, then the Python controllers."""
        robots, actions = self._robots, self._actions
        self._brains.run(obs, actions)
        for k in self._python_rows:
            action = robots[k].controller(obs[k, robots[k].feed])
            actions[k] = np.asarray(action, dtype=float).reshape(2)
        # robots: entries make a new list. actions: the next step overwrites them, by when this
        # step's are no longer asked for.
        self._last_actions = (robots, actions)

    def _move(self, actions: np.ndarray) -> tuple[list[Event], list[Life]]:
        if self.move_path == "compiled":
            return self._act(actions)
        return self._act_with_pymunk(actions)

    def _act(self, actions: np.ndarray) -> tuple[list[Event], list[Life]]:
        """Steps 3 and 4 in one compiled call (`moves.act`), then `_moved`."""
        bodies, first = self._bodies, len(self._items)
        draws = self._draws
        draws.ensure(self._draws_needed)
        logged, dead = moves.act(
            bodies.geo,
            bodies.kinds,
            first,
            bodies.heading,
            self._speed,
            actions,
            self._energy,
            self._counts,
            self._params,
            draws.pool,
            draws.used,
            self._log,
            self._values,
        )
        return self._moved(logged, dead)

    def _moved(self, logged: int, dead: int) -> tuple[list[Event], list[Life]]:
        """After the compiled moves: the report's events and the deaths."""
        bodies, robots = self._bodies, self._robots
        self._stale = bodies.stale = True
        events = self._events(logged) if logged else []
        if not dead:
            return events, []
        self._pull()
        deaths: list[Life] = []
        survivors: list[Robot] = []
        for robot in robots:
            if robot.cause is None:
                survivors.append(robot)
                continue
            if bodies.holds(robot):
                bodies.remove(robot)
            robot.alive = False
            events.append(Event("died", robot.species, robot.serial, cause=robot.cause))
            deaths.append(finished_life(robot, self.config, self.step_count))
        self._robots = survivors
        self._rebuild_due = True  # at the next read or step, once with the entries
        return events, deaths

    def _events(self, logged: int) -> list[Event]:
        """The compiled moves' event log as Events."""
        robots, items = self._robots, self._items
        events = []
        for (kind, actor, other, other_id), value in zip(
            self._log[:logged].tolist(), self._values[:logged].tolist(), strict=True
        ):
            mover = robots[actor]
            if other == moves.OTHER_ITEM:
                item = items[other_id]
                target, target_id = item.kind, item.index
            else:
                target, target_id = robots[other].species, robots[other].serial
            events.append(
                Event(_EVENT_KINDS[kind], mover.species, mover.serial, target, target_id, value)
            )
        return events

    def _act_with_pymunk(self, actions: np.ndarray) -> tuple[list[Event], list[Life]]:
        """Steps 3 and 4 robot by robot through pymunk's queries (`rules.py`): the reference."""
        self._pull()
        cfg, robots, n = self.config, self._robots, len(self._robots)
        dx, dy, cost = np.empty(n), np.empty(n), np.empty(n)
        drive.plan(
            actions,
            self._bodies.heading,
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
        moved = zip(robots, self._bodies.heading.tolist(), dx.tolist(), dy.tolist(), strict=True)
        for robot, heading, ddx, ddy in moved:
            if robot.alive:
                self._rules.move(robot, heading, ddx, ddy, events)
        deaths, survivors = self._rules.charge(robots, cost.tolist(), self.step_count, events)
        if deaths:
            self._robots = survivors
            self._rebuild_due = True
        elif robots:  # the arrays follow the robots' numbers
            self._energy[:] = [r.energy for r in robots]
            self._counts[:] = [
                (r.age, r.plants, r.poison, r.prey, r.alive, _cause_code(r.cause)) for r in robots
            ]
        return events, deaths

    # -- state ------------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """Every number of the world as a JSON-ready dict (no pymunk object, no pickle).

        Controllers are not state: networks are passed again to `from_state`, with their
        working arrays (recurrent outputs, plastic weights) restored from here."""
        self._settle()
        self._pull()
        return codec.encode(self)

    @classmethod
    def from_state(
        cls,
        state: Mapping[str, Any],
        controllers: Mapping[tuple[str, int], Controller],
        *,
        rays: str = "compiled",
        moves: str = "compiled",
    ) -> World:
        """The world `state()` exported, continuing exactly. `controllers` maps (species, serial)
        of every robot to its controller (a network must be the one it had)."""
        return codec.decode(cls, state, controllers, rays, moves)

    def verify_geometry(self) -> None:
        """Assert that pymunk's bodies sit exactly at the world's numbers (a consistency check
        for tests and debugging)."""
        self._settle()
        self._pull()
        self._bodies.verify(self._items, self._robots)
