"""The steps of a world whose robots are all network-driven, in one compiled call.

`sense_think_act` runs the compiled passes in the world's order (`rays.cast`, `brains.think`,
`moves.act`) on the same arrays, so it computes exactly what the three separate calls do;
`advance` runs it step after step until a step ends a life. One call instead of three a step,
and one for the many steps of a late run's long lives, because at Flatland's sizes entering
compiled code from Python (the dispatch, the attribute reads, the step's report) cost about as
much as the passes themselves. The separate calls stay for worlds with Python controllers and
for timing the phases (`World.profile`).
"""

from __future__ import annotations

from dxnn_db.jit import njit

from . import moves, rays
from .brains import think


@njit
def sense_think_act(
    pool,
    used,
    log,
    values,
    geo,
    kinds,
    first,
    heading,
    angles,
    limit,
    miss_code,
    obs,
    hits,
    table,
    ints,
    net_params,
    clamps,
    memory,
    feed,
    n_feed,
    speed,
    actions,
    energy,
    counts,
    params,
):
    """Steps 1-4 of the world's step (world.py); returns `moves.act`'s (events logged, robots
    dead)."""
    rays.cast(geo[0], geo[1], geo[2], geo[3], first, heading, angles, limit, miss_code, obs, hits)
    think(table, ints, net_params, clamps, memory, feed, n_feed, obs, actions)
    return moves.act(
        geo, kinds, first, heading, speed, actions, energy, counts, params, pool, used, log, values
    )


@njit
def advance(max_steps, needed, pool, used, log, values, *world):
    """`sense_think_act` up to max_steps times, stopping after a step in which a robot died or
    before one for which the pool holds fewer than `needed` unused doubles (a step may use that
    many). Returns (steps taken, the last step's events logged, robots dead in it)."""
    taken = 0
    logged = 0
    dead = 0
    while taken < max_steps and pool.shape[0] - used[0] >= needed:
        logged, dead = sense_think_act(pool, used, log, values, *world)
        taken += 1
        if dead:
            break
    return taken, logged, dead
