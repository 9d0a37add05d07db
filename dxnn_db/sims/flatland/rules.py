"""The world's rules for the moves and the charges of one step (specs/flatland.md), robot by robot
over pymunk's contact queries.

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
- "Touching distance" is r1 + r2 + SLOP (1e-9), so rounding never leaves a hair of overlap.
- Each eaten plant or poison respawns at once (x, then y from the world Generator).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .bodies import Bodies, Item, Robot, touching_spot
from .config import PLANT, PREDATOR, PREY, FlatlandConfig
from .records import Event, Life, life_fitness


class Rules:
    """The moves and charges of one step over `bodies`; `draw_spot(kind)` gives a respawn spot."""

    def __init__(
        self,
        config: FlatlandConfig,
        bodies: Bodies,
        draw_spot: Callable[[str], tuple[float, float]],
    ) -> None:
        self.config, self.bodies, self.draw_spot = config, bodies, draw_spot

    def move(self, robot: Robot, heading: float, dx: float, dy: float, events: list[Event]) -> None:
        """Rotate, move, resolve the mover's contacts (module docstring)."""
        bodies = self.bodies
        robot.heading = heading
        x0, y0 = robot.x, robot.y
        bodies.place(robot, x0 + dx, y0 + dy)
        touching = bodies.touching(robot)
        if not touching:
            return
        rivals = [c for c in touching if isinstance(c, Robot) and c.species == robot.species]
        if rivals:
            self.contest(robot, rivals, x0, y0, events)
            touching = bodies.touching(robot)
        for other in touching:
            if isinstance(other, Item):
                if robot.species == PREY:
                    self.eat(robot, other, events)
                else:
                    self.push_item(robot, other, events)
            elif other.species != robot.species and other.alive:
                if robot.species == PREY:
                    self.predation(other, robot, events)
                    return  # the mover is dead
                self.predation(robot, other, events)

    def contest(
        self, robot: Robot, rivals: list[Robot], x0: float, y0: float, events: list[Event]
    ) -> None:
        """Same-species overlap: the stronger pushes; otherwise the mover is blocked."""
        bodies = self.bodies
        blocker = next((r for r in rivals if r.energy >= robot.energy), None)
        if blocker is None:
            moved: list[tuple[Robot, float, float]] = []
            for rival in rivals:
                moved.append((rival, rival.x, rival.y))
                distance = robot.radius + rival.radius
                spot = touching_spot(robot.x, robot.y, rival.x, rival.y, distance, robot.heading)
                bodies.place(rival, *spot)
                if any(isinstance(c, Robot) for c in bodies.touching(rival)):
                    blocker = rival  # it cannot give way: nobody is pushed
                    break
            if blocker is None:
                events.extend(
                    Event("pushed", robot.species, robot.serial, r.species, r.serial)
                    for r in rivals
                )
                return
            for rival, x, y in reversed(moved):
                bodies.place(rival, x, y)
        distance = robot.radius + blocker.radius
        back = touching_spot(
            blocker.x, blocker.y, robot.x, robot.y, distance, robot.heading + math.pi
        )
        bodies.place(robot, *back)
        if any(isinstance(c, Robot) and c.species == robot.species for c in bodies.touching(robot)):
            bodies.place(robot, x0, y0)
        events.append(
            Event("blocked", robot.species, robot.serial, blocker.species, blocker.serial)
        )

    def eat(self, robot: Robot, item: Item, events: list[Event]) -> None:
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
        self.bodies.place(item, *self.draw_spot(item.kind))

    def push_item(self, robot: Robot, item: Item, events: list[Event]) -> None:
        """A predator over a plant or poison pushes it out to touching distance (paper §8.4)."""
        distance = robot.radius + item.radius
        spot = touching_spot(robot.x, robot.y, item.x, item.y, distance, robot.heading)
        self.bodies.place(item, *spot)
        events.append(Event("pushed", robot.species, robot.serial, item.kind, item.index))

    def predation(self, predator: Robot, prey: Robot, events: list[Event]) -> None:
        """The prey dies; the predator gains its energy at this moment (paper), if positive."""
        before = predator.energy
        predator.energy = min(before + max(prey.energy, 0.0), self.config.energy_cap)
        predator.prey += 1
        prey.alive, prey.cause = False, "eaten"
        self.bodies.remove(prey)  # at once, so no later mover meets it
        gained = predator.energy - before
        events.append(Event("ate_prey", PREDATOR, predator.serial, PREY, prey.serial, gained))
        events.append(Event("eaten", PREY, prey.serial, PREDATOR, predator.serial, -prey.energy))

    def charge(
        self, robots: list[Robot], cost: list[float], step: int, events: list[Event]
    ) -> tuple[list[Life], list[Robot]]:
        """Energy and age of step `step`: (the deaths, reported and removed; the survivors)."""
        cfg = self.config
        deaths: list[Life] = []
        survivors: list[Robot] = []
        for robot, c in zip(robots, cost, strict=True):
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
                self.bodies.remove(robot)
                robot.alive = False
            events.append(Event("died", robot.species, robot.serial, cause=robot.cause))
            deaths.append(finished_life(robot, cfg, step))
        return deaths, survivors


def finished_life(robot: Robot, config: FlatlandConfig, step: int) -> Life:
    """The life a dead robot ends (its cause set), as the world reports it."""
    return Life(
        robot.species,
        robot.serial,
        robot.age,
        robot.plants,
        robot.poison,
        robot.prey,
        robot.energy,
        robot.cause,
        fitness(robot, config),
        step,
    )


def fitness(robot: Robot, config: FlatlandConfig) -> float:
    """The fitness of the robot's life so far."""
    return life_fitness(robot.species, robot.age, robot.plants, robot.prey, config.alive_steps)
