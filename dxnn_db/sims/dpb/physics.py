"""Double pole balancing physics, compiled (docs/scapes.md gives every constant).

Wieland's cart with two poles, integrated with classic RK4 (step 0.01 s, 2 steps per 0.02 s control
step, force held). State s = (x, ẋ, θ1, θ̇1, θ2, θ̇2), float64 array of 6, SI units; θ from vertical,
θ > 0 leans toward +x; pole 1 is the long pole.

Every function except `params` and `generalization_starts` is `njit`-compiled and meant to be called
from other compiled code (episode loops); the constants travel as the float64 array `p` from
`params(variant)`, indexed by the P_* constants below.

Variants:
- "gomez" (default, the CoSyNE/ESP set-up the paper follows): cart friction μc = 5e-4 with
  sgn(0) = +1, and the minimum force |F| >= 10/256 N.
- "neat" (Stanley's NEAT reference code): cart friction μc = 0 (so sgn is irrelevant) and NO minimum
  force, since the spec assigns the minimum force to the gomez variant and NEAT's code has none.
  Everything else is identical: constants, equations, RK4, clipping to [-10, 10] and NaN -> +10
  (kept in both so a NaN never reaches the state).
"""

from __future__ import annotations

import math

import numpy as np

from dxnn_db.jit import njit

# Indices into the constants array returned by `params`.
P_G = 0  # gravity, negative (-9.8) as in the reference codes
P_M_CART = 1
P_M1 = 2
P_M2 = 3
P_L1 = 4  # half-lengths
P_L2 = 5
P_MU_P = 6  # hinge friction, both poles
P_MU_C = 7  # cart friction
P_MIN_FORCE = 8  # 1.0: apply |F| >= MIN_FORCE; 0.0: not
P_TAU = 9  # RK4 step, s
P_RK_STEPS = 10  # RK4 steps per control step
P_FORCE_MAX = 11
N_PARAMS = 12

VARIANTS = ("gomez", "neat")
MIN_FORCE = 10.0 / 256.0  # 0.0390625 N
TRACK_LIMIT = 2.4
ANGLE_LIMIT = 0.628329  # 36 degrees
START_STATE = np.array([0.0, 0.0, 0.0698131700797732, 0.0, 0.0, 0.0])  # θ1 = 4°
OBS_NV_ANGLE_SCALE = 0.52  # without velocities the angles use 0.52, as in Gomez's code
WIGGLE_WINDOW = 100  # damped fitness: states in the wiggle sum
DAMPED_STEPS = 1000
GENERALIZATION_LEVELS = (0.05, 0.25, 0.5, 0.75, 0.95)


def params(variant: str = "gomez") -> np.ndarray:
    """Constants of `variant` ("gomez" or "neat", see the module docstring) as a float64 array."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown DPB variant {variant!r}; expected one of {VARIANTS}")
    p = np.zeros(N_PARAMS)
    p[P_G] = -9.8
    p[P_M_CART] = 1.0
    p[P_M1] = 0.1
    p[P_M2] = 0.01
    p[P_L1] = 0.5
    p[P_L2] = 0.05
    p[P_MU_P] = 2e-6
    p[P_MU_C] = 5e-4 if variant == "gomez" else 0.0
    p[P_MIN_FORCE] = 1.0 if variant == "gomez" else 0.0
    p[P_TAU] = 0.01
    p[P_RK_STEPS] = 2.0
    p[P_FORCE_MAX] = 10.0
    return p


@njit
def apply_force_rules(force: float, p: np.ndarray) -> float:
    """The force applied: NaN -> +max, clip to [-max, max], then the minimum force if enabled."""
    fmax = p[P_FORCE_MAX]
    if math.isnan(force):
        return fmax
    f = min(max(force, -fmax), fmax)
    if p[P_MIN_FORCE] != 0.0:
        if 0.0 <= f < MIN_FORCE:  # -0.0 counts as 0 -> +MIN_FORCE
            f = MIN_FORCE
        elif -MIN_FORCE < f < 0.0:
            f = -MIN_FORCE
    return f


@njit
def _accelerations(
    xd: float, t1: float, t1d: float, t2: float, t2d: float, force: float, p: np.ndarray
) -> tuple[float, float, float]:
    """(ẍ, θ̈1, θ̈2) by the spec's equations; scalar so RK4 needs no scratch arrays."""
    return _accelerations_at(
        xd, t1d, t2d, math.sin(t1), math.cos(t1), math.sin(t2), math.cos(t2), force, p
    )


# error_model="numpy": a division here never raises (its divisors are masses and lengths, and
# 1 + positive terms), so it needs no zero check, and without one the loop over many states in
# `_stage` compiles to vector instructions; the quotients are the same IEEE divisions.
@njit(error_model="numpy")
def _accelerations_at(
    xd: float,
    t1d: float,
    t2d: float,
    s1: float,
    c1: float,
    s2: float,
    c2: float,
    force: float,
    p: np.ndarray,
) -> tuple[float, float, float]:
    """`_accelerations` given the sines and cosines of the angles (the batched RK4 computes those
    in a loop of their own, so that the arithmetic here runs over many states at once)."""
    g = p[P_G]
    m1, m2, l1, l2, mup = p[P_M1], p[P_M2], p[P_L1], p[P_L2], p[P_MU_P]
    fric1 = mup * t1d / (m1 * l1)
    fric2 = mup * t2d / (m2 * l2)
    f1 = m1 * l1 * t1d * t1d * s1 + 0.75 * m1 * c1 * (fric1 + g * s1)
    f2 = m2 * l2 * t2d * t2d * s2 + 0.75 * m2 * c2 * (fric2 + g * s2)
    mt1 = m1 * (1.0 - 0.75 * c1 * c1)
    mt2 = m2 * (1.0 - 0.75 * c2 * c2)
    sgn = 1.0 if xd >= 0.0 else -1.0  # sgn(0) = +1
    xdd = (force - p[P_MU_C] * sgn + f1 + f2) / (p[P_M_CART] + mt1 + mt2)
    a1 = -0.75 / l1 * (xdd * c1 + g * s1 + fric1)
    a2 = -0.75 / l2 * (xdd * c2 + g * s2 + fric2)
    return xdd, a1, a2


@njit
def derivatives(state: np.ndarray, force: float, p: np.ndarray, out: np.ndarray) -> None:
    """Write ds/dt = (ẋ, ẍ, θ̇1, θ̈1, θ̇2, θ̈2) into `out`; `force` is used as given (no rules)."""
    xdd, a1, a2 = _accelerations(state[1], state[2], state[3], state[4], state[5], force, p)
    out[0] = state[1]
    out[1] = xdd
    out[2] = state[3]
    out[3] = a1
    out[4] = state[5]
    out[5] = a2


@njit
def _rk4_step(state: np.ndarray, force: float, h: float, p: np.ndarray) -> None:
    """One classic RK4 step in place, on scalars (no scratch arrays in the hot loop)."""
    x, xd, t1, t1d, t2, t2d = state[0], state[1], state[2], state[3], state[4], state[5]
    hh = 0.5 * h
    # k1 at s; the position derivatives of each k are the velocities of its evaluation point
    a1, b1, c1 = _accelerations(xd, t1, t1d, t2, t2d, force, p)
    # k2 at s + h/2·k1
    xd2, t1d2, t2d2 = xd + hh * a1, t1d + hh * b1, t2d + hh * c1
    a2, b2, c2 = _accelerations(xd2, t1 + hh * t1d, t1d2, t2 + hh * t2d, t2d2, force, p)
    # k3 at s + h/2·k2
    xd3, t1d3, t2d3 = xd + hh * a2, t1d + hh * b2, t2d + hh * c2
    a3, b3, c3 = _accelerations(xd3, t1 + hh * t1d2, t1d3, t2 + hh * t2d2, t2d3, force, p)
    # k4 at s + h·k3
    xd4, t1d4, t2d4 = xd + h * a3, t1d + h * b3, t2d + h * c3
    a4, b4, c4 = _accelerations(xd4, t1 + h * t1d3, t1d4, t2 + h * t2d3, t2d4, force, p)
    h6 = h / 6.0
    state[0] = x + h6 * (xd + 2.0 * xd2 + 2.0 * xd3 + xd4)
    state[1] = xd + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    state[2] = t1 + h6 * (t1d + 2.0 * t1d2 + 2.0 * t1d3 + t1d4)
    state[3] = t1d + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    state[4] = t2 + h6 * (t2d + 2.0 * t2d2 + 2.0 * t2d3 + t2d4)
    state[5] = t2d + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)


@njit
def control_step(state: np.ndarray, force: float, p: np.ndarray) -> float:
    """Advance `state` in place by one control step: force rules, then the RK4 steps with the
    force held. Returns the force actually applied."""
    f = apply_force_rules(force, p)
    h = p[P_TAU]
    for _ in range(int(p[P_RK_STEPS])):
        _rk4_step(state, f, h, p)
    return f


@njit
def failed(state: np.ndarray) -> bool:
    """|x| > 2.4 or |θ1| > 0.628329 or |θ2| > 0.628329 (written with <= so a NaN state fails)."""
    return not (
        abs(state[0]) <= TRACK_LIMIT
        and abs(state[2]) <= ANGLE_LIMIT
        and abs(state[4]) <= ANGLE_LIMIT
    )


@njit
def observe(state: np.ndarray, velocities: bool, out: np.ndarray) -> None:
    """Write the scaled observation: 6 values with velocities, else 3 (x, θ1, θ2)."""
    if velocities:
        out[0] = state[0] / 2.4
        out[1] = state[1] / 10.0
        out[2] = state[2] / ANGLE_LIMIT
        out[3] = state[3] / 5.0
        out[4] = state[4] / ANGLE_LIMIT
        out[5] = state[5] / 16.0
    else:
        out[0] = state[0] / 2.4
        out[1] = state[2] / OBS_NV_ANGLE_SCALE
        out[2] = state[4] / OBS_NV_ANGLE_SCALE


@njit
def run_constant_force(state: np.ndarray, force: float, max_steps: int, p: np.ndarray) -> int:
    """Open-loop episode: hold `force` until failure or `max_steps`; returns steps balanced.

    `state` is advanced in place and ends as the failing state (or the state after max_steps).
    """
    for step in range(1, max_steps + 1):
        control_step(state, force, p)
        if failed(state):
            return step - 1
    return max_steps


# ---- many states at once -----------------------------------------------------------------------
# The same step for m states side by side: `states` is (6, S) (one column per state, rows as in
# `state`) and its first m columns are advanced. Each column goes through exactly the arithmetic
# of `control_step` (the same functions, in the same order), so a state's trajectory is bit for
# bit the one `control_step` gives it; only the work is regrouped: one loop over the states per
# RK4 stage, with the sines and cosines in a loop of their own. `scratch` is (RK_SCRATCH, S).
RK_SCRATCH = 27


@njit
def _sines(m, t1, t2, s1, c1, s2, c2):
    for i in range(m):
        a, b = t1[i], t2[i]  # read once, so the compiler can pair each sine with its cosine
        s1[i], c1[i], s2[i], c2[i] = math.sin(a), math.cos(a), math.sin(b), math.cos(b)


@njit(error_model="numpy")
def _stage(m, xd, t1d, t2d, s1, c1, s2, c2, force, p, a, b, c):
    for i in range(m):
        a[i], b[i], c[i] = _accelerations_at(
            xd[i], t1d[i], t2d[i], s1[i], c1[i], s2[i], c2[i], force[i], p
        )


@njit
def _rk4_steps(states, m, force, h, p, scratch):
    """`_rk4_step` on the first m columns (see the section's comment)."""
    x, xd, t1, t1d, t2, t2d = states[0], states[1], states[2], states[3], states[4], states[5]
    a1, b1, c1 = scratch[0], scratch[1], scratch[2]  # the accelerations of k1..k4
    a2, b2, c2 = scratch[3], scratch[4], scratch[5]
    a3, b3, c3 = scratch[6], scratch[7], scratch[8]
    a4, b4, c4 = scratch[9], scratch[10], scratch[11]
    xd2, t1d2, t2d2 = scratch[12], scratch[13], scratch[14]  # the velocities of k2..k4
    xd3, t1d3, t2d3 = scratch[15], scratch[16], scratch[17]
    xd4, t1d4, t2d4 = scratch[18], scratch[19], scratch[20]
    u1, u2 = scratch[21], scratch[22]  # the angles of a stage's evaluation point
    s1, k1, s2, k2 = scratch[23], scratch[24], scratch[25], scratch[26]  # their sines, cosines
    hh = 0.5 * h
    # k1 at s
    _sines(m, t1, t2, s1, k1, s2, k2)
    _stage(m, xd, t1d, t2d, s1, k1, s2, k2, force, p, a1, b1, c1)
    # k2 at s + h/2·k1
    for i in range(m):
        xd2[i], t1d2[i], t2d2[i] = xd[i] + hh * a1[i], t1d[i] + hh * b1[i], t2d[i] + hh * c1[i]
        u1[i], u2[i] = t1[i] + hh * t1d[i], t2[i] + hh * t2d[i]
    _sines(m, u1, u2, s1, k1, s2, k2)
    _stage(m, xd2, t1d2, t2d2, s1, k1, s2, k2, force, p, a2, b2, c2)
    # k3 at s + h/2·k2
    for i in range(m):
        xd3[i], t1d3[i], t2d3[i] = xd[i] + hh * a2[i], t1d[i] + hh * b2[i], t2d[i] + hh * c2[i]
        u1[i], u2[i] = t1[i] + hh * t1d2[i], t2[i] + hh * t2d2[i]
    _sines(m, u1, u2, s1, k1, s2, k2)
    _stage(m, xd3, t1d3, t2d3, s1, k1, s2, k2, force, p, a3, b3, c3)
    # k4 at s + h·k3
    for i in range(m):
        xd4[i], t1d4[i], t2d4[i] = xd[i] + h * a3[i], t1d[i] + h * b3[i], t2d[i] + h * c3[i]
        u1[i], u2[i] = t1[i] + h * t1d3[i], t2[i] + h * t2d3[i]
    _sines(m, u1, u2, s1, k1, s2, k2)
    _stage(m, xd4, t1d4, t2d4, s1, k1, s2, k2, force, p, a4, b4, c4)
    h6 = h / 6.0
    for i in range(m):  # each position moves with the velocity before that velocity's update
        x[i] = x[i] + h6 * (xd[i] + 2.0 * xd2[i] + 2.0 * xd3[i] + xd4[i])
        xd[i] = xd[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
        t1[i] = t1[i] + h6 * (t1d[i] + 2.0 * t1d2[i] + 2.0 * t1d3[i] + t1d4[i])
        t1d[i] = t1d[i] + h6 * (b1[i] + 2.0 * b2[i] + 2.0 * b3[i] + b4[i])
        t2[i] = t2[i] + h6 * (t2d[i] + 2.0 * t2d2[i] + 2.0 * t2d3[i] + t2d4[i])
        t2d[i] = t2d[i] + h6 * (c1[i] + 2.0 * c2[i] + 2.0 * c3[i] + c4[i])


@njit
def control_steps(states, m, force, p, scratch):
    """`control_step` on the first m columns of `states` (6, S), column i pushed by force[i]
    (overwritten by the force applied)."""
    for i in range(m):
        force[i] = apply_force_rules(force[i], p)
    h = p[P_TAU]
    for _ in range(int(p[P_RK_STEPS])):
        _rk4_steps(states, m, force, h, p, scratch)


# ---- damped (Gruau) fitness -------------------------------------------------------------------
# f2 uses the last WIGGLE_WINDOW balanced post-step states: with a failure at step t+1 these are
# the states after steps t-99..t (the failing state itself is excluded); on survival of 1000 steps,
# the states after steps 901..1000. An episode loop therefore calls `wiggle_record` only after a
# step that did not fail, and sums the ring buffer at the end.


@njit
def wiggle(state: np.ndarray) -> float:
    """|x| + |ẋ| + |θ1| + |θ̇1| of one state, raw SI units."""
    return abs(state[0]) + abs(state[1]) + abs(state[2]) + abs(state[3])


@njit
def wiggle_record(buf: np.ndarray, steps_balanced: int, state: np.ndarray) -> None:
    """Store the wiggle of the state after balanced step `steps_balanced` (1-based) in the ring
    buffer `buf` (WIGGLE_WINDOW zeros at episode start); `buf.sum()` is then the window's sum."""
    buf[(steps_balanced - 1) % WIGGLE_WINDOW] = wiggle(state)


@njit
def damped_f2(steps_balanced: int, wiggle_sum: float) -> float:
    """f2 = 0 if t <= 100 else 0.75 / wiggle_sum (the gym env pays 0.9·f2 on the last step)."""
    return 0.0 if steps_balanced <= WIGGLE_WINDOW else 0.75 / wiggle_sum


@njit
def damped_fitness(steps_balanced: int, wiggle_sum: float) -> float:
    """0.1·f1 + 0.9·f2 with f1 = t/1000 and f2 from `damped_f2`."""
    return 0.1 * (steps_balanced / DAMPED_STEPS) + 0.9 * damped_f2(steps_balanced, wiggle_sum)


def generalization_starts() -> np.ndarray:
    """The 625 generalization starts, shape (625, 6), θ2 = θ̇2 = 0.

    Row order: x varies slowest, then ẋ, then θ1, with θ̇1 fastest, each over v = 0.05, 0.25, 0.5,
    0.75, 0.95 (row = 125·i_x + 25·i_ẋ + 5·i_θ1 + i_θ̇1).
    """
    v = np.array(GENERALIZATION_LEVELS)
    xs = 4.32 * v - 2.16
    xds = 2.70 * v - 1.35
    t1s = 0.12566304 * v - 0.06283152
    t1ds = 0.30019504 * v - 0.15009752
    out = np.zeros((625, 6))
    row = 0
    for x in xs:
        for xd in xds:
            for t1 in t1s:
                for t1d in t1ds:
                    out[row, :4] = (x, xd, t1, t1d)
                    row += 1
    return out
