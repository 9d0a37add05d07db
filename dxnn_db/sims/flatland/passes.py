"""The whole step of a world whose robots are all network-driven, in one compiled call.

`sense_think_act` runs the compiled passes in the world's order (`rays.cast`, `brains.think`,
`moves.act`) on the same arrays, so it computes exactly what the three separate calls do; one
call instead of three because, at Flatland's sizes, entering compiled code from Python (the
dispatch and the attribute reads of three calls) cost about as much as the passes themselves.
The separate calls stay for worlds with Python controllers and for timing the phases
(`World.profile`).
"""

from __future__ import annotations

from dxnn_db.jit import njit

from . import moves, rays
from .brains import think


@njit
def sense_think_act(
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
    pool,
    used,
    log,
    values,
):
    """Steps 1-4 of the world's step (world.py); returns `moves.act`'s (events logged, robots
    dead)."""
    rays.cast(geo[0], geo[1], geo[2], geo[3], first, heading, angles, limit, miss_code, obs, hits)
    think(table, ints, net_params, clamps, memory, feed, n_feed, obs, actions)
    return moves.act(
        geo, kinds, first, heading, speed, actions, energy, counts, params, pool, used, log, values
    )
