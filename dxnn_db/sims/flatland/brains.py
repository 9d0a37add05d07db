"""The compiled thinking pass: one call steps the network of every network-driven robot.

Each robot keeps its own network and working state (`kernels.State`: buf, w), so a robot's
memory survives other robots entering and leaving. They travel to compiled code as numba typed
lists (all `Net`s share one numba type whatever their topology). Putting a `Net` into a typed
list costs about 10 µs (its 11 arrays are unboxed) and `pop`/`insert` far more, so a robot keeps
its place in the lists for life and a newcomer takes a place a dead robot left: a death or an
entry costs one assignment, not a rebuild. A robot's network reads the concatenation of its
sensors in its genotype's sensor order, gathered from the observation row [range(5) | color(5)].
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np
from numba.typed import List

from dxnn_db.jit import njit
from dxnn_db.runtime.kernels import step
from dxnn_db.runtime.phenotype import Net

from .config import OBSERVATION_LENGTH, SENSOR_LENGTH, SENSOR_OFFSET


def feed_indices(sensors: Sequence[str]) -> np.ndarray:
    """Indices into the full observation of what a network with these sensors reads, in order."""
    parts = []
    for name in sensors:
        if name not in SENSOR_LENGTH:
            raise ValueError(f"unknown Flatland sensor {name!r}; known: {', '.join(SENSOR_LENGTH)}")
        parts.append(np.arange(SENSOR_LENGTH[name]) + SENSOR_OFFSET[name])
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


@njit
def think(nets, bufs, ws, rows, feed, n_feed, obs, actions):
    """Network j drives robot rows[j] (none if -1): it reads obs[rows[j], feed[j, :n_feed[j]]]
    and writes actions[rows[j]]."""
    x = np.empty(obs.shape[1])
    for j in range(len(nets)):
        k = rows[j]
        if k < 0:
            continue
        for i in range(n_feed[j]):
            x[i] = obs[k, feed[j, i]]
        step(nets[j], bufs[j], ws[j], x, actions[k])


Member = tuple[Hashable, int, Net, np.ndarray, np.ndarray, np.ndarray]


class Brains:
    """The typed lists `think` reads, with a place per network-driven robot."""

    def __init__(self) -> None:
        self.nets: List | None = None  # typed lists, made with the first network
        self.bufs: List | None = None
        self.ws: List | None = None
        self.place: dict[Hashable, int] = {}
        self.free: list[int] = []
        self.rows = np.zeros(0, np.int64)
        self.feed = np.zeros((0, OBSERVATION_LENGTH), np.int64)
        self.n_feed = np.zeros(0, np.int64)

    def forget(self, key: Hashable) -> None:
        """Free the place of `key` (a robot that died or changes its network)."""
        if key in self.place:
            self.free.append(self.place.pop(key))

    def update(self, members: Sequence[Member]) -> None:
        """members: (key, robot row, net, buf, w, feed indices) of every network-driven robot.
        Keys not listed lose their places; new keys take free places (lowest first)."""
        for key in set(self.place) - {m[0] for m in members}:
            self.forget(key)
        self.free.sort()
        for key, _, net, buf, w, feed in members:
            if key in self.place:
                continue
            if self.nets is None:
                self.nets, self.bufs, self.ws = List([net]), List([buf]), List([w])
                j = 0
            elif self.free:
                j = self.free.pop(0)
                self.nets[j], self.bufs[j], self.ws[j] = net, buf, w
            else:
                j = len(self.nets)
                self.nets.append(net)
                self.bufs.append(buf)
                self.ws.append(w)
            self.place[key] = j
            if j == len(self.n_feed):  # a new place
                self.feed = np.vstack([self.feed, np.zeros((1, OBSERVATION_LENGTH), np.int64)])
                self.n_feed = np.append(self.n_feed, 0)
            self.feed[j] = 0
            self.feed[j, : len(feed)] = feed
            self.n_feed[j] = len(feed)
        self.rows = np.full(len(self.n_feed), -1, np.int64)
        for key, row, *_ in members:
            self.rows[self.place[key]] = row

    def run(self, obs: np.ndarray, actions: np.ndarray) -> None:
        if self.place:  # an empty typed list has no type for numba to compile against
            think(self.nets, self.bufs, self.ws, self.rows, self.feed, self.n_feed, obs, actions)
