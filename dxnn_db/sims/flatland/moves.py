"""The compiled move phase: the drive, every robot's move with its contacts, and the charges of one
step in one call, over the circles mirrored into arrays.

It computes what `rules.py` computes robot by robot over pymunk's queries (the reference, kept
as `World(moves="pymunk")`), number for number: the tests drive random crowded worlds through
both and require identical states and reports. To be identical it follows the arithmetic of
each side term for term:
- contact is Chipmunk's circle-circle test (cpCollision.c, CircleToCircle): with d = centre b −
  centre a, d.x·d.x + d.y·d.y < (r_a + r_b)²; every contact list is in slot order, the
  canonical order the reference sorts pymunk's results into;
- `hypot` is CPython's `math.hypot` for two coordinates (Modules/mathmodule.c, vector_norm:
  power-of-two scaling, exact squares, compensated sum, one corrected square root), which the
  reference's touching spots use; a test compares the two on random inputs;
- respawn spots are `lo + (hi − lo)·u` with u the world Generator's next doubles, taken from a
  pool the world draws ahead and rewinds to what was used (`world.py`), since passing a
  Generator to compiled code costs more than a whole step.

Layout (built by `World._rebuild`): circles by slot, items first, then robots by row
(slot = first + row): `geo` [4, slots] x, y, radius, colour code; `kinds` [slots] (PLANT_K,
POISON_K, PREY_K, PREDATOR_K); robots by row: `heading`, `speed`, `energy`, `counts` [rows, 6]
(AGE, PLANTS, POISON, PREY, ALIVE, CAUSE). Events go to `log` [capacity, 4] (kind, actor row,
other, other id) and `values`; other is OTHER_ITEM (other id = the item's slot) or the other
robot's row.
"""

from __future__ import annotations

import math

import numpy as np

from dxnn_db.jit import njit

from . import drive

PLANT_K, POISON_K, PREY_K, PREDATOR_K = 0, 1, 2, 3
AGE, PLANTS, POISON, PREY, ALIVE, CAUSE = range(6)
N_COUNTS = 6
NO_CAUSE, CAUSE_ENERGY, CAUSE_AGE, CAUSE_EATEN = -1, 0, 1, 2
ATE_PLANT, ATE_POISON, ATE_PREY, EATEN, PUSHED, BLOCKED = range(6)
OTHER_ITEM = -1
# params: the configuration's numbers the phase reads, in this order.
PARAMS = (
    "max_turn_deg",
    "speed_cost",
    "turn_cost",
    "use_cost",
    "plant_energy",
    "poison_energy",
    "energy_cap",
    "max_age",
)
SLOP = 1e-9  # added to touching distance, so rounding never leaves a hair of overlap
_SPLITTER = 134217729.0  # 2**27 + 1, Veltkamp-Dekker
_DBL_MIN = 2.2250738585072014e-308


def params_of(config) -> np.ndarray:
    """The numbers `act` reads: PARAMS, then the plants' area (poison shares it)."""
    return np.array([float(getattr(config, name)) for name in PARAMS] + list(config.plant_area))


def event_capacity(rows: int, items: int) -> int:
    """Most events one step's moves can log: per mover, a push or block of each robot and the
    block itself, one per item, two per predation."""
    return rows * (3 * rows + items + 1) + 1


def draws_needed(rows: int, items: int) -> int:
    """Most Generator doubles one step's moves can use: each mover eats each item at most once,
    two draws per respawn."""
    return 2 * rows * items


@njit
def _product(x, y):
    """(hi, lo) with hi + lo = x·y exactly."""
    hi = x * y
    c = _SPLITTER * x
    xh = c - (c - x)
    xl = x - xh
    c = _SPLITTER * y
    yh = c - (c - y)
    yl = y - yh
    return hi, ((xh * yh - hi) + xh * yl + xl * yh) + xl * yl


@njit
def hypot(a, b):
    """CPython's math.hypot(a, b), step for step (module docstring)."""
    x = abs(a)
    y = abs(b)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if x != x or y != y:
        return math.nan
    big = max(x, y)
    if big == 0.0:
        return big
    unit = 1.0
    _, e = math.frexp(big)
    if e < -1023:  # subnormal: scale to normal first
        x /= _DBL_MIN
        y /= _DBL_MIN
        unit = _DBL_MIN
        _, e = math.frexp(max(x, y))
    scale = math.ldexp(1.0, -e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for v in (x * scale, y * scale):
        hi, lo = _product(v, v)
        total = csum + hi
        frac2 += (csum - total) + hi
        csum = total
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _product(-h, h)
    total = csum + hi
    frac2 += (csum - total) + hi
    csum = total
    frac1 += lo
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return unit * (h / scale)


@njit
def _touching_spot(ax, ay, bx, by, distance, heading):
    """bodies.touching_spot: b moved out from a along a→b to distance + SLOP."""
    dx = bx - ax
    dy = by - ay
    d = hypot(dx, dy)
    if d == 0.0:
        dx = math.cos(heading)
        dy = math.sin(heading)
        d = 1.0
    scale = (distance + SLOP) / d
    return ax + dx * scale, ay + dy * scale


@njit
def _contact(cx, cy, cr, a, b):
    """Chipmunk's CircleToCircle test of circle a (the query) against b."""
    mindist = cr[a] + cr[b]
    dx = cx[b] - cx[a]
    dy = cy[b] - cy[a]
    return dx * dx + dy * dy < mindist * mindist


@njit
def _present(kinds, counts, first, j):
    """Whether slot j is in the space: every item, and the robots not eaten this step."""
    return kinds[j] < PREY_K or counts[j - first, ALIVE] != 0


@njit
def _touching(cx, cy, cr, kinds, counts, first, s, out):
    """The slots overlapping slot s, ascending, into out; returns how many."""
    m = 0
    for j in range(cx.shape[0]):
        if j != s and _present(kinds, counts, first, j) and _contact(cx, cy, cr, s, j):
            out[m] = j
            m += 1
    return m


@njit
def _overlaps_robot(cx, cy, cr, kinds, counts, first, s, species):
    """Whether slot s overlaps a present robot (of kind `species`, or any if -1)."""
    for j in range(first, cx.shape[0]):
        if j == s or not _present(kinds, counts, first, j):
            continue
        if (species < 0 or kinds[j] == species) and _contact(cx, cy, cr, s, j):
            return True
    return False


@njit
def _log(log, values, n, kind, actor, other, other_id, value):
    log[n, 0] = kind
    log[n, 1] = actor
    log[n, 2] = other
    log[n, 3] = other_id
    values[n] = value
    return n + 1


@njit
def _min(a, b):
    """Python's min(a, b): a unless b < a."""
    return b if b < a else a


@njit
def _contest(geo, kinds, counts, energy, first, heading, s, rivals, nr, x0, y0, log, values, n):
    """rules.Rules.contest over the arrays; returns the event count."""
    cx = geo[0]
    cy = geo[1]
    cr = geo[2]
    k = s - first
    blocker = -1
    for i in range(nr):
        if energy[rivals[i] - first] >= energy[k]:
            blocker = rivals[i]
            break
    if blocker < 0:
        moved = np.empty((nr, 2))
        tried = 0
        for i in range(nr):
            r = rivals[i]
            moved[i, 0] = cx[r]
            moved[i, 1] = cy[r]
            tried = i + 1
            x, y = _touching_spot(cx[s], cy[s], cx[r], cy[r], cr[s] + cr[r], heading[k])
            cx[r] = x
            cy[r] = y
            if _overlaps_robot(cx, cy, cr, kinds, counts, first, r, -1):
                blocker = r  # it cannot give way: nobody is pushed
                break
        if blocker < 0:
            for i in range(nr):
                n = _log(log, values, n, PUSHED, k, rivals[i] - first, 0, 0.0)
            return n
        for i in range(tried - 1, -1, -1):
            cx[rivals[i]] = moved[i, 0]
            cy[rivals[i]] = moved[i, 1]
    b = blocker
    x, y = _touching_spot(cx[b], cy[b], cx[s], cy[s], cr[s] + cr[b], heading[k] + math.pi)
    cx[s] = x
    cy[s] = y
    if _overlaps_robot(cx, cy, cr, kinds, counts, first, s, kinds[s]):
        cx[s] = x0
        cy[s] = y0
    return _log(log, values, n, BLOCKED, k, b - first, 0, 0.0)


@njit
def _predation(counts, energy, first, predator, prey, cap, log, values, n):
    """rules.Rules.predation: the prey (a row) dies, the predator (a row) gains its energy."""
    before = energy[predator]
    gain = 0.0 if energy[prey] < 0.0 else energy[prey]  # Python's max(e, 0.0)
    energy[predator] = _min(before + gain, cap)
    counts[predator, PREY] += 1
    counts[prey, ALIVE] = 0
    counts[prey, CAUSE] = CAUSE_EATEN
    n = _log(log, values, n, ATE_PREY, predator, prey, 0, energy[predator] - before)
    return _log(log, values, n, EATEN, prey, predator, 0, -energy[prey])


@njit
def act(
    geo, kinds, first, heading, speed, actions, energy, counts, params, pool, used, log, values
):
    """Drive, move and charge every robot (the world's steps 3 and 4). Clips `actions` and turns
    `heading` in place, moves the circles in `geo`, eats, pushes, respawns from pool[used[0]:]
    (advancing used[0]), charges `energy` and `counts`. Returns (events logged, robots dead)."""
    n_rows = heading.shape[0]
    dx = np.empty(n_rows)
    dy = np.empty(n_rows)
    cost = np.empty(n_rows)
    drive.plan(actions, heading, speed, params[0], params[1], params[2], params[3], dx, dy, cost)
    cx = geo[0]
    cy = geo[1]
    cr = geo[2]
    plant_energy, poison_energy, cap, max_age = params[4], params[5], params[6], params[7]
    ax0, ax1, ay0, ay1 = params[8], params[9], params[10], params[11]
    touch = np.empty(cx.shape[0], np.int64)
    rivals = np.empty(cx.shape[0], np.int64)
    n = 0
    u = used[0]
    for k in range(n_rows):
        if counts[k, ALIVE] == 0:
            continue
        s = first + k
        mine = kinds[s]
        x0 = cx[s]
        y0 = cy[s]
        cx[s] = x0 + dx[k]
        cy[s] = y0 + dy[k]
        m = _touching(cx, cy, cr, kinds, counts, first, s, touch)
        if m == 0:
            continue
        nr = 0
        for i in range(m):
            if kinds[touch[i]] == mine:
                rivals[nr] = touch[i]
                nr += 1
        if nr:
            n = _contest(
                geo, kinds, counts, energy, first, heading, s, rivals, nr, x0, y0, log, values, n
            )
            m = _touching(cx, cy, cr, kinds, counts, first, s, touch)
        for i in range(m):
            j = touch[i]
            kj = kinds[j]
            if kj < PREY_K:
                if mine == PREY_K:  # eat it; it respawns at once
                    before = energy[k]
                    gain = plant_energy if kj == PLANT_K else poison_energy
                    energy[k] = _min(before + gain, cap)
                    counts[k, PLANTS if kj == PLANT_K else POISON] += 1
                    kind = ATE_PLANT if kj == PLANT_K else ATE_POISON
                    n = _log(log, values, n, kind, k, OTHER_ITEM, j, energy[k] - before)
                    cx[j] = ax0 + (ax1 - ax0) * pool[u]
                    cy[j] = ay0 + (ay1 - ay0) * pool[u + 1]
                    u += 2
                else:  # a predator pushes it out to touching distance
                    x, y = _touching_spot(cx[s], cy[s], cx[j], cy[j], cr[s] + cr[j], heading[k])
                    cx[j] = x
                    cy[j] = y
                    n = _log(log, values, n, PUSHED, k, OTHER_ITEM, j, 0.0)
            elif kj != mine and counts[j - first, ALIVE] != 0:
                if mine == PREY_K:
                    n = _predation(counts, energy, first, j - first, k, cap, log, values, n)
                    break  # the mover is dead
                n = _predation(counts, energy, first, k, j - first, cap, log, values, n)
    used[0] = u
    dead = 0
    for k in range(n_rows):
        counts[k, AGE] += 1  # it used its drive this step, also if it was eaten during it
        if counts[k, ALIVE] != 0:
            energy[k] -= cost[k]
            if energy[k] <= 0.0:
                counts[k, CAUSE] = CAUSE_ENERGY
            elif counts[k, AGE] >= max_age:
                counts[k, CAUSE] = CAUSE_AGE
        if counts[k, CAUSE] != NO_CAUSE:
            dead += 1
    return n, dead
