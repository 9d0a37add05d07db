"""Genotypes dropped into a fresh world, for `dxnn replay`: each genotype becomes a robot whose
network reads the sensors its core lists, in sensor-number order."""

from __future__ import annotations

from collections.abc import Sequence

from ...errors import UserError
from ...genotype import Genotype
from ...runtime.phenotype import DEFAULT_WEIGHT_CLAMP, compile_genotype
from .config import ACTUATORS, PREDATOR, PREY, SENSOR_LENGTH, FlatlandConfig
from .world import World


def check_morphology(genotype: Genotype) -> None:
    """A Flatland robot's genotype: sensors among range/color (5 each), one two_wheels actuator."""
    sensors = [(s.name, s.vector_length) for s in genotype.scape_sensors]
    actuators = [(a.name, a.vector_length) for a in genotype.scape_actuators]
    if any(SENSOR_LENGTH.get(name) != length for name, length in sensors) or actuators != list(
        ACTUATORS
    ):
        raise UserError(
            f"{genotype.label} is not a Flatland robot: its sensors {sensors} and actuators "
            f"{actuators} must be range/color (5 each) and two_wheels (2)"
        )


def world_of_genotypes(
    prey: Sequence[Genotype],
    predators: Sequence[Genotype] = (),
    *,
    config: FlatlandConfig | None = None,
    seed: int = 0,
    weight_clamp: float = DEFAULT_WEIGHT_CLAMP,
) -> World:
    """A new world with one robot per genotype, serials in the order given (prey, then
    predators), spawned and headed by the world's seeded Generator."""
    if not prey and not predators:
        raise UserError("a replay needs at least one genotype (give --prey or --predator files)")
    world = World(config, seed)
    for species, genotypes in ((PREY, prey), (PREDATOR, predators)):
        for serial, genotype in enumerate(genotypes):
            check_morphology(genotype)
            net = compile_genotype(genotype, weight_clamp).agent_net
            sensors = [s.name for s in genotype.scape_sensors]
            world.add_robot(species, serial, net, sensors=sensors)
    return world
