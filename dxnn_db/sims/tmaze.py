"""Sher's discrete T-maze (docs/tmaze.md): 100 trials per evaluation, the two rewards swap once.

The maze has four sectors: the base (where every trial starts, facing north), the junction above
it, and the ends of the right (east) and left (west) arms. The right arm holds the high reward (1)
and the left the low (0.2) until trial `swap` = 35 + U{1..30} (0-based: the first trial with the
rewards exchanged), drawn per evaluation from a Generator keyed by the episode seed. At each step
the agent senses three range values (what it sees ahead, as in Sher's sector table) and the reward
of its sector (0 except at an arm's end), then acts: turn right and move, turn left and move, or
move forward. Moving into a wall is a crash (−0.4) and ends the trial; any action at an arm's end
collects that arm's reward and ends the trial. The fitness starts at 50; the optimum is 149.2
(every trial high but the one exploratory trial after the swap). The network is reset when the
evaluation starts and runs through all 100 trials: its state (and a plastic substrate's learned
weights) carries the memory of where the high reward was.

Two morphologies (option `ports`): "book" — the one that made Sher's published curves (BOOK
Ch_16/Ch_17 morphology.erl): sensors `tmaze_reward` (1) and `tmaze_range` (3), actuator
`tmaze_turn` (3 values [left, forward, right]: the strictly largest of left or right turns that
way, anything else goes forward); "dxnn2" — DXNN2's: one sensor `tmaze_all` (4: range, then
reward), actuator `tmaze_move` (1 value: > 0.33 right, < −0.33 left, else forward).

Fitness is accumulated in tenths as an integer, so 149.2 is exactly the float 1492 / 10.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from ..jit import njit
from ..runtime.kernels import new_state, reset, step
from .base import Evaluation, Scape
from .ports import Port

TRIALS = 100
START = 500  # tenths: the fitness an evaluation starts with (50)
HIGH, LOW, CRASH = 10, 2, -4  # tenths: 1, 0.2, -0.4
SWAP_AFTER, SWAP_SPAN = 35, 30  # swap = 35 + U{1..30}
OPTIMUM_TENTHS = START + (TRIALS - 1) * HIGH + LOW  # 1492
OPTIMUM = OPTIMUM_TENTHS / 10
TURN_THRESHOLD = 0.33

# Sectors (Sher's ids): base [0,0], junction [0,1], right end [1,1], left end [-1,1].
BASE, JUNCTION, RIGHT_END, LEFT_END = 0, 1, 2, 3
# Headings: index k is 90·k degrees (0 east, 1 north, 2 west, 3 south); a trial starts north.
NORTH = 1
# NEXT[sector, heading]: the sector a move that way reaches, −1 for a wall (Sher's sector table).
NEXT = np.array(
    [
        [-1, JUNCTION, -1, -1],
        [RIGHT_END, -1, LEFT_END, BASE],
        [-1, -1, JUNCTION, -1],
        [JUNCTION, -1, -1, -1],
    ],
    dtype=np.int64,
)
# RANGE[sector, heading]: the three range values sensed there facing that way (Sher's table).
RANGE = np.array(
    [
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]],
        [[0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 1, 1]],
        [[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2]],
        [[0, 2, 0], [0, 0, 2], [0, 0, 0], [2, 0, 0]],
    ],
    dtype=np.float64,
)
RANGE.setflags(write=False)
NEXT.setflags(write=False)

PORTS = ("book", "dxnn2")
BOOK, DXNN2 = 0, 1
SENSORS = {
    "book": (Port("tmaze_reward", 1), Port("tmaze_range", 3)),
    "dxnn2": (Port("tmaze_all", 4),),
}
ACTUATORS = {"book": (Port("tmaze_turn", 3),), "dxnn2": (Port("tmaze_move", 1),)}

# Actions
FORWARD, RIGHT, LEFT = 0, 1, 2
# The maze's state: one int64 array, so compiled code and a Python policy share every rule.
POSITION, HEADING, TRIAL, FITNESS, SWAP, RIGHT_REWARD, LEFT_REWARD, CRASHES, HIGHS, LOWS = range(10)
STEPS = 10  # set by run_swap: the evaluation's steps
STATE_LENGTH = 11


def swap_trial(episode_seed: int, network_key: int | None = None) -> int:
    """The first trial (0-based) with the rewards exchanged: 35 + U{1..30}, from the episode seed
    and `network_key`, a digest of the network (option swap = "evaluation", the default: as Sher,
    a new draw for every network evaluated, yet the same for the same network in any process), or
    from the episode seed alone (swap = "phase": every evaluation of a tuning phase gets the same,
    which lets tuning fit a network to that one swap trial, e.g. by counting trials)."""
    words = [episode_seed % 2**63, 0x7A] + ([] if network_key is None else [network_key])
    rng = np.random.default_rng(np.random.SeedSequence(words))
    return SWAP_AFTER + int(rng.integers(1, SWAP_SPAN + 1))


def network_key(net) -> int:
    """A digest of what the network computes with: its parameters and, for a plastic substrate,
    its rule (an iterative substrate's weights start at 0: its CPPN is in the rule), as
    little-endian bytes; never Python's salted hash()."""
    digest = hashlib.blake2b(digest_size=8)
    digest.update(np.ascontiguousarray(net.params, dtype="<f8").tobytes())
    for value in getattr(net, "rule", ()):
        if isinstance(value, np.ndarray):
            digest.update(np.ascontiguousarray(value, dtype="<f8").tobytes())
        else:
            digest.update(repr(value).encode())
    return int.from_bytes(digest.digest(), "little")


@njit
def start(state, swap):
    """An evaluation's first state: the base, facing north, fitness 50, trial 0."""
    state[POSITION] = BASE
    state[HEADING] = NORTH
    state[TRIAL] = 0
    state[FITNESS] = START
    state[SWAP] = swap
    state[RIGHT_REWARD] = HIGH
    state[LEFT_REWARD] = LOW
    state[CRASHES] = 0
    state[HIGHS] = 0
    state[LOWS] = 0


@njit
def reward_here(state):
    """The reward of the agent's sector, in tenths (0 except at an arm's end)."""
    if state[POSITION] == RIGHT_END:
        return state[RIGHT_REWARD]
    if state[POSITION] == LEFT_END:
        return state[LEFT_REWARD]
    return 0


@njit
def sense(state, ports, x):
    """The network's inputs at this step: "book" [reward, range×3], "dxnn2" [range×3, reward]."""
    r = reward_here(state) / 10.0
    seen = RANGE[state[POSITION], state[HEADING]]
    if ports == BOOK:
        x[0] = r
        for k in range(3):
            x[1 + k] = seen[k]
    else:
        for k in range(3):
            x[k] = seen[k]
        x[3] = r


@njit
def action_of(out, ports):
    """What the outputs ask: book [L, F, R] — left or right only when strictly the largest
    (Sher's dtm_SubstrateSendOutput); dxnn2 one value thresholded at ±0.33 (dtm_sim)."""
    if ports == BOOK:
        left, ahead, right = out[0], out[1], out[2]
        if left > ahead and left > right:
            return LEFT
        if right > ahead and right > left:
            return RIGHT
        return FORWARD
    if out[0] > TURN_THRESHOLD:
        return RIGHT
    if out[0] < -TURN_THRESHOLD:
        return LEFT
    return FORWARD


@njit
def _end_trial(state, gain):
    state[FITNESS] += gain
    state[TRIAL] += 1
    state[POSITION] = BASE
    state[HEADING] = NORTH
    if state[TRIAL] == state[SWAP]:  # Sher swaps when the run index reaches the switch event
        high = state[RIGHT_REWARD]
        state[RIGHT_REWARD] = state[LEFT_REWARD]
        state[LEFT_REWARD] = high


@njit
def act(state, action):
    """One move; returns whether it ended the trial. At an arm's end any action collects the
    reward; otherwise the agent turns (right: heading −90°, left: +90°) and moves one sector,
    a wall being a crash."""
    position = state[POSITION]
    if position >= RIGHT_END:  # an arm's end (RIGHT_END or LEFT_END)
        gain = reward_here(state)
        if gain == HIGH:
            state[HIGHS] += 1
        else:
            state[LOWS] += 1
        _end_trial(state, gain)
        return True
    heading = state[HEADING]
    if action == RIGHT:
        heading = (heading + 3) % 4
    elif action == LEFT:
        heading = (heading + 1) % 4
    state[HEADING] = heading
    target = NEXT[position, heading]
    if target < 0:
        state[CRASHES] += 1
        _end_trial(state, CRASH)
        return True
    state[POSITION] = target
    return False


MAX_STEPS = 3 * TRIALS  # a trial ends within 3 steps


@njit
def episode(net, buf, w, ports, state, x, out, record):
    """One evaluation: the network reset once, then stepped through all the trials; the inputs
    of each step go to the rows of `record` while it has rows (none: nothing recorded). Returns
    the number of steps."""
    reset(net, buf, w)
    steps = 0
    while state[TRIAL] < TRIALS:
        sense(state, ports, x)
        if steps < record.shape[0]:
            record[steps, :] = x
        step(net, buf, w, x, out)
        act(state, action_of(out, ports))
        steps += 1
    return steps


def run(net, episode_seed: int, ports: str = "book", swap: str = "evaluation") -> np.ndarray:
    """The final maze state of one evaluation of `net` (fitness in tenths at FITNESS)."""
    key = network_key(net) if swap == "evaluation" else None
    return run_swap(net, swap_trial(episode_seed, key), ports)


def run_swap(net, swap: int, ports: str = "book", record: np.ndarray | None = None) -> np.ndarray:
    """The final maze state of one evaluation of `net` whose rewards swap at trial `swap` (the
    inputs of its steps into `record`, (MAX_STEPS, inputs), when given)."""
    inputs = sum(p.vector_length for p in SENSORS[ports])
    outputs = sum(p.vector_length for p in ACTUATORS[ports])
    if net.n_inputs != inputs or net.n_outputs != outputs:
        raise ValueError(
            f"tmaze (ports {ports!r}) needs a network of {inputs} inputs and {outputs} outputs, "
            f"got {net.n_inputs} -> {net.n_outputs}"
        )
    state = np.zeros(STATE_LENGTH, dtype=np.int64)
    start(state, swap)
    buffers = new_state(net)
    code = BOOK if ports == "book" else DXNN2
    if record is None:
        record = np.zeros((0, inputs))
    steps = episode(
        net, buffers.buf, buffers.w, code, state, np.zeros(inputs), np.zeros(outputs), record
    )
    state[STEPS] = steps
    return state


def fitness_of(state: np.ndarray) -> float:
    return int(state[FITNESS]) / 10


SWAPS = tuple(range(SWAP_AFTER + 1, SWAP_AFTER + SWAP_SPAN + 1))  # every possible swap trial


def sweep(net, ports: str = "book") -> list[float]:
    """The fitness of `net` at every possible swap trial (36 … 65): a network that adapts scores
    149.2 at all 30; one tuned to a single swap trial (e.g. by counting trials) does not."""
    return [fitness_of(run_swap(net, swap, ports)) for swap in SWAPS]


class TMaze(Scape):
    """The discrete T-maze (see the module); one evaluation is the 100 trials."""

    def __init__(self, options: dict[str, Any] | None = None):
        super().__init__(
            {"ports": "book", "goal": "optimum", "swap": "evaluation", **(options or {})}
        )

    def evaluate(self, net, episode_seed: int) -> Evaluation:
        state = run(net, episode_seed, self.options["ports"], self.options["swap"])
        goal = self.options["goal"] == "optimum" and state[FITNESS] >= OPTIMUM_TENTHS
        return Evaluation(fitness=fitness_of(state), goal=bool(goal))

    def episode_inputs(self, net, episode_seed: int) -> np.ndarray:
        """The inputs `net` reads, step by step, in the evaluation `evaluate` would run."""
        ports = self.options["ports"]
        key = network_key(net) if self.options["swap"] == "evaluation" else None
        record = np.zeros((MAX_STEPS, sum(p.vector_length for p in SENSORS[ports])))
        state = run_swap(net, swap_trial(episode_seed, key), ports, record)
        return record[: state[STEPS]]

    def solution_report(self, net) -> dict[str, Any]:
        """The run's champion at every possible swap trial: whether it adapts or was lucky."""
        tenths = [int(run_swap(net, s, self.options["ports"])[FITNESS]) for s in SWAPS]
        return {
            "swap_sweep_mean": sum(tenths) / (10 * len(tenths)),  # exact for exact tenths
            "swap_sweep_optimal": sum(t >= OPTIMUM_TENTHS for t in tenths),
            "swap_sweep_trials": len(tenths),
        }
