"""The compiled thinking pass: one call steps the network of every network-driven robot.

Every robot keeps its own network and working state (`kernels.State`: buf, w), so a robot's
memory survives other robots entering and leaving. For the pass they are packed into a few flat
arrays (the networks' integer arrays in `ints`, their parameters in `params`, every working
state in `memory`), one row of `table` per network saying where its pieces start; `think`
rebuilds each `Net` as views of them and calls the same `kernels.step`. Flat arrays because
reading a `Net` out of a numba typed list, with its 11 arrays' reference counts, cost more than
stepping it. The robot's `net_state` becomes views into `memory`, so it always reads the live
state (the codec exports it from there). Packing is redone when the set of robots changes.
A robot's network reads the concatenation of its sensors in its genotype's sensor order,
gathered from the observation row [range(5) | color(5)].
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from dxnn_db.jit import njit
from dxnn_db.runtime.kernels import State, step
from dxnn_db.runtime.net import FIXED, Net

from .config import OBSERVATION_LENGTH, SENSOR_LENGTH, SENSOR_OFFSET

# Net's integer arrays, in its field order; their starts in `ints` are table columns.
_INT_FIELDS = ("edge_ptr", "edge_src", "edge_mod", "bias", "act", "lm", "lp", "out_src")
# Table columns: the robot's row, the Net's scalars, then where its pieces start and end.
ROW, N_INPUTS, N_NEURONS, PLASTIC, PARAMS, PARAMS_END, BUF, W, MEMORY_END = range(9)
INTS = 9  # the starts of the _INT_FIELDS, then the end of the last one
N_COLUMNS = INTS + len(_INT_FIELDS) + 1


def feed_indices(sensors: Sequence[str]) -> np.ndarray:
    """Indices into the full observation of what a network with these sensors reads, in order."""
    parts = []
    for name in sensors:
        if name not in SENSOR_LENGTH:
            raise ValueError(f"unknown Flatland sensor {name!r}; known: {', '.join(SENSOR_LENGTH)}")
        parts.append(np.arange(SENSOR_LENGTH[name]) + SENSOR_OFFSET[name])
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


@njit
def think(table, ints, params, clamps, memory, feed, n_feed, obs, actions):
    """Network j (table row j) drives robot table[j, ROW]: it reads
    obs[row, feed[j, :n_feed[j]]] and writes actions[row]."""
    x = np.empty(obs.shape[1])
    for j in range(table.shape[0]):
        t = table[j]
        i0 = INTS
        net = Net(
            t[N_INPUTS],
            t[N_NEURONS],
            params[t[PARAMS] : t[PARAMS_END]],
            ints[t[i0] : t[i0 + 1]],
            ints[t[i0 + 1] : t[i0 + 2]],
            ints[t[i0 + 2] : t[i0 + 3]],  # edge_mod as 0/1: step reads its truth
            ints[t[i0 + 3] : t[i0 + 4]],
            ints[t[i0 + 4] : t[i0 + 5]],
            ints[t[i0 + 5] : t[i0 + 6]],
            ints[t[i0 + 6] : t[i0 + 7]],
            ints[t[i0 + 7] : t[i0 + 8]],
            clamps[j],
            t[PLASTIC] != 0,
        )
        k = t[ROW]
        for i in range(n_feed[j]):
            x[i] = obs[k, feed[j, i]]
        step(net, memory[t[BUF] : t[W]], memory[t[W] : t[MEMORY_END]], x, actions[k])


class Piece(NamedTuple):
    """One network flattened once for packing: its integer arrays end to end, where each
    starts (and the end), its parameters and scalars."""

    ints: np.ndarray
    starts: np.ndarray  # len(_INT_FIELDS) + 1, relative to ints
    params: np.ndarray
    head: tuple[int, int, int]  # n_inputs, n_neurons, plastic
    clamp: float


def piece_of(net: Net) -> Piece:
    if net.rule.mode != FIXED:  # config validation refuses these before a run starts
        raise ValueError("Flatland robots cannot run a plastic substrate (iterative or abcn)")
    parts = [np.asarray(getattr(net, name)).astype(np.int64) for name in _INT_FIELDS]
    starts = np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)
    return Piece(
        np.concatenate(parts),
        starts,
        np.asarray(net.params, dtype=float),
        (int(net.n_inputs), int(net.n_neurons), int(bool(net.plastic))),
        float(net.weight_clamp),
    )


Member = tuple[int, Piece, np.ndarray, np.ndarray, np.ndarray]


class Brains:
    """The flat arrays `think` reads: every network-driven robot's network and state."""

    def __init__(self) -> None:
        self.pack([])

    def pack(self, members: Sequence[Member]) -> list[State]:
        """members: (robot row, piece_of(net), buf, w, feed indices) of every network-driven
        robot. Returns each member's working state as views into the packed memory (in order)."""
        n = len(members)
        table = np.zeros((n, N_COLUMNS), np.int64)
        self.feed = np.zeros((n, OBSERVATION_LENGTH), np.int64)
        self.n_feed = np.zeros(n, np.int64)
        if n == 0:
            self.table, self.ints, self.params = table, np.zeros(0, np.int64), np.zeros(0)
            self.clamps, self.memory = np.zeros(0), np.zeros(0)
            return []
        rows, pieces, bufs, ws, feeds = zip(*members, strict=True)
        table[:, ROW] = rows
        table[:, N_INPUTS : PLASTIC + 1] = [p.head for p in pieces]
        ends = np.cumsum([len(p.params) for p in pieces])
        table[:, PARAMS_END] = ends
        table[:, PARAMS] = ends - [len(p.params) for p in pieces]
        int_base = np.cumsum([0] + [len(p.ints) for p in pieces[:-1]])
        table[:, INTS:] = np.stack([p.starts for p in pieces]) + int_base[:, None]
        buf_len = np.array([len(b) for b in bufs])
        w_len = np.array([len(w) for w in ws])
        end = np.cumsum(buf_len + w_len)
        table[:, MEMORY_END] = end
        table[:, W] = end - w_len
        table[:, BUF] = end - w_len - buf_len
        for j, feed in enumerate(feeds):
            self.feed[j, : len(feed)] = feed
            self.n_feed[j] = len(feed)
        self.table = table
        self.ints = np.concatenate([p.ints for p in pieces])
        self.params = np.concatenate([p.params for p in pieces])
        self.clamps = np.array([p.clamp for p in pieces], dtype=float)
        self.memory = np.concatenate([a for pair in zip(bufs, ws, strict=True) for a in pair])
        memory = self.memory
        return [
            State(memory[b:w], memory[w:e]) for b, w, e in table[:, BUF : MEMORY_END + 1].tolist()
        ]

    def run(self, obs: np.ndarray, actions: np.ndarray) -> None:
        if len(self.table):
            think(
                self.table,
                self.ints,
                self.params,
                self.clamps,
                self.memory,
                self.feed,
                self.n_feed,
                obs,
                actions,
            )
