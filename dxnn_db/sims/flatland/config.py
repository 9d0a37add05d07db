"""Flatland's constants: species, ports (sensor and actuator names with their lengths) and the
world's configuration with the spec's defaults (specs/flatland.md). Imports nothing heavy, so the
scape registry can declare the morphology without loading pymunk or numba.

Sources are marked as in the spec: (paper) the paper's §8, (code) Sher's Erlang code, (ours).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

PREY = "prey"
PREDATOR = "predator"
SPECIES = (PREY, PREDATOR)  # also the move order: all prey, then all predators (ours)

PLANT = "plant"
POISON = "poison"
ITEM_KINDS = (PLANT, POISON)

# The morphology. Resolution 5 over a 90° arc (paper) is part of the ports' vector lengths, so it
# is a constant here rather than a configuration value: a population's genotypes depend on it.
N_RAYS = 5
RAY_ANGLES_DEG = (45.0, 22.5, 0.0, -22.5, -45.0)  # relative to the heading, left to right
RAY_ANGLES = tuple(math.radians(a) for a in RAY_ANGLES_DEG)
RANGE_SENSOR = "range"
COLOR_SENSOR = "color"
DRIVE_ACTUATOR = "two_wheels"
SENSORS: tuple[tuple[str, int], ...] = ((RANGE_SENSOR, N_RAYS), (COLOR_SENSOR, N_RAYS))
ACTUATORS: tuple[tuple[str, int], ...] = ((DRIVE_ACTUATOR, 2),)
SENSOR_LENGTH = dict(SENSORS)
# Where each sensor's values sit in the full observation [range(5) | color(5)].
SENSOR_OFFSET = {RANGE_SENSOR: 0, COLOR_SENSOR: N_RAYS}
OBSERVATION_LENGTH = 2 * N_RAYS

Area = tuple[float, float, float, float]  # (x_min, x_max, y_min, y_max)


@dataclass(frozen=True)
class FlatlandConfig:
    """Every constant of the world, with the spec's default and its source."""

    plant_area: Area = (0.0, 800.0, 0.0, 500.0)  # plants and poison spawn and respawn here (paper)
    prey_area: Area = (0.0, 800.0, 0.0, 500.0)  # (paper)
    predator_area: Area = (800.0, 1400.0, 0.0, 500.0)  # (paper)
    prey_radius: float = 10.0  # (code)
    predator_radius: float = 6.0  # (code)
    plant_radius: float = 3.0  # (code)
    poison_radius: float = 3.0  # (code)
    plants: int = 10  # (code)
    poison: int = 0  # 10 in the dangerous food gathering experiment (paper)
    plant_energy: float = 500.0  # (paper)
    poison_energy: float = -2000.0  # (paper)
    prey_speed: float = 1.0  # v_max, units per step (code)
    predator_speed: float = 0.9  # (code)
    max_turn_deg: float = 90.0  # turn per step at full differential (code)
    speed_cost: float = 1.0  # energy per unit/step of |speed| (paper: 1 per 1 m/s)
    turn_cost: float = 1.0  # energy per 90° of |turn| (paper)
    use_cost: float = 0.1  # energy per use of the drive, even standing still (paper)
    start_energy: float = 1000.0  # (paper)
    energy_cap: float = 10_000.0  # (code)
    max_age: int = 20_000  # death at this age (paper)
    alive_steps: int = 1000  # AlivePoints = min(steps lived, alive_steps) / alive_steps (paper)
    range_limit: float = 400.0  # rays' length; range = distance / range_limit (ours)
    color_poison: float = -1.0  # colour codes (paper Fig. 10, code)
    color_plant: float = -0.5
    color_prey: float = 0.0
    color_predator: float = 0.5
    color_nothing: float = 1.0
    spawn_attempts: int = 10_000  # redraws of a robot's spawn spot while it overlaps a robot (ours)

    def __post_init__(self) -> None:
        for name in ("plant_area", "prey_area", "predator_area"):
            area = tuple(float(v) for v in getattr(self, name))
            if len(area) != 4 or not (area[0] < area[1] and area[2] < area[3]):
                raise ValueError(f"{name} must be (x_min, x_max, y_min, y_max) with min < max")
            object.__setattr__(self, name, area)
        for name in ("prey_radius", "predator_radius", "plant_radius", "poison_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        for name, least in (
            ("plants", 0),
            ("poison", 0),
            ("max_age", 1),
            ("alive_steps", 1),
            ("spawn_attempts", 1),
        ):
            value = getattr(self, name)
            if int(value) != value or value < least:
                raise ValueError(f"{name} must be a whole number >= {least}")
        if not (self.range_limit > 0 and self.start_energy > 0 and self.energy_cap > 0):
            raise ValueError("range_limit, start_energy and energy_cap must be positive")

    def radius(self, kind: str) -> float:
        """Radius of a species or item kind."""
        return getattr(self, f"{kind}_radius")

    def color(self, kind: str) -> float:
        return getattr(self, f"color_{kind}")

    def speed(self, species: str) -> float:
        return getattr(self, f"{species}_speed")

    def area(self, kind: str) -> Area:
        """Spawn area of a species or item kind (poison shares the plants' area)."""
        return self.plant_area if kind in ITEM_KINDS else getattr(self, f"{kind}_area")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (areas as lists)."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in asdict(self).items()
        }

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> FlatlandConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown Flatland configuration keys: {', '.join(sorted(unknown))}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


DANGEROUS = FlatlandConfig(poison=10)  # the dangerous food gathering experiment (paper §8.3)
