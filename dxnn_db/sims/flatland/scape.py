"""The Flatland scapes (flatland-food, flatland-poison, flatland-predprey): a run of one evolves in
a shared world (evolution/steady.py); as a private scape — `evaluate`, `dxnn eval`, the registry's
conformance test — a network lives one life as a prey alone in a fresh world of that experiment.
"""

from __future__ import annotations

from typing import Any

from ..base import Evaluation, Scape
from .config import PREY, FlatlandConfig
from .world import World


class FlatlandScape(Scape):
    def __init__(
        self, options: dict[str, Any] | None = None, *, species: tuple[str, ...], poison: int
    ):
        super().__init__(options)
        self.species = species
        constants = {
            "poison": poison,
            **{
                k: tuple(v) if isinstance(v, list) else v
                for k, v in self.options.get("world", {}).items()
            },
        }
        self.world_config = FlatlandConfig(**constants)

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        """One life of the network as a prey alone in a fresh world seeded by `episode_seed`."""
        import numpy as np

        world = World(self.world_config, rng=np.random.default_rng(episode_seed % 2**63))
        world.add_robot(PREY, 0, net)
        while True:
            report = world.step()
            if report.deaths:
                return Evaluation(report.deaths[0].fitness)
