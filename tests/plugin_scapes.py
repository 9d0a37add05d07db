"""A third-party scape, written as a user's own package would write it (tests of plug-ins)."""

from __future__ import annotations

import dxnn_db


class Parity(dxnn_db.Scape):
    """Odd parity of two inputs in {-1, 1} (XOR by another name)."""

    sensors = (dxnn_db.Port("bits", 2),)
    actuators = (dxnn_db.Port("parity", 1),)
    config_defaults = {"max_generations": 4}
    option_specs = {"tolerance": dxnn_db.Option(0.5, "largest error that counts as right")}

    def evaluate(self, net, episode_seed):
        network = dxnn_db.Network(net)
        worst, total = 0.0, 0.0
        for a in (-1.0, 1.0):
            for b in (-1.0, 1.0):
                network.reset()
                error = abs(network.step([a, b])[0] - (1.0 if a != b else -1.0))
                worst, total = max(worst, error), total + error * error
        return dxnn_db.Evaluation(1.0 / (total + 1e-5), goal=worst < self.options["tolerance"])


class NoPorts(dxnn_db.Scape):
    def evaluate(self, net, episode_seed):
        return dxnn_db.Evaluation(0.0)
