"""The differential drive, compiled: actions -> new headings, displacements and energy costs of
every robot in one call (one numpy call per quantity would cost more than the whole pass).

Per robot, action [wl, wr] clipped to [-1, 1] (NaN counts as 0):
speed = (wl + wr)/2 · v_max, turn = (wr − wl)/2 · max_turn (code); the robot rotates first, then
moves `speed` along its new heading (code); cost = |speed|·speed_cost + |turn|/90°·turn_cost +
use_cost (paper).
"""

from __future__ import annotations

import math

from dxnn_db.jit import njit

TWO_PI = 2.0 * math.pi


@njit
def _wheel(value):
    if value != value:  # NaN
        return 0.0
    return min(max(value, -1.0), 1.0)


@njit
def plan(actions, headings, v_max, max_turn_deg, speed_cost, turn_cost, use_cost, dx, dy, cost):
    """Clip `actions` in place; turn `headings` in place (kept in [0, 2π)); fill dx, dy, cost."""
    for k in range(actions.shape[0]):
        wl = _wheel(actions[k, 0])
        wr = _wheel(actions[k, 1])
        actions[k, 0] = wl
        actions[k, 1] = wr
        speed = (wl + wr) / 2.0 * v_max[k]
        turn_deg = (wr - wl) / 2.0 * max_turn_deg
        h = (headings[k] + math.radians(turn_deg)) % TWO_PI
        headings[k] = h
        dx[k] = speed * math.cos(h)
        dy[k] = speed * math.sin(h)
        cost[k] = abs(speed) * speed_cost + abs(turn_deg) / 90.0 * turn_cost + use_cost
