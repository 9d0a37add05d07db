"""The compiled sensing pass: every robot's 5 rays against every circle of the world in one call.

pymunk holds the geometry; the world mirrors its circles (centres, radii, colour codes) into
arrays for this pass, because five `segment_query_first` calls per robot cost about 24 µs through
Python while this pass costs well under a microsecond per robot at Flatland's sizes (tens of
circles, so a brute-force loop beats any index). The hit test is Chipmunk's own circle segment
query (cpShape.c, CircleSegmentQuery with radius 0), so the two agree to rounding; the tests
compare them on random scenes. One difference is deliberate (spec): a circle containing the
ray's origin (the origin inside or on its boundary) is not seen, where Chipmunk reports it at
distance 0.
"""

from __future__ import annotations

import math

import numpy as np

from dxnn_db.jit import njit

CULL_MARGIN = 1e-6


@njit
def cast(cx, cy, cr, code, first, headings, angles, limit, miss_code, obs, hits):
    """Robot k is circle first + k; its ray i leaves its centre at headings[k] + angles[i].

    With R rays: obs[k, i] = distance to the nearest circle boundary hit / limit (1.0 on a miss),
    obs[k, R + i] = that circle's code (miss_code on a miss), hits[k, i] = its index or -1.
    Ties go to the lower circle index. The caster and every circle containing the origin (on or
    inside its boundary, by Chipmunk's point-query distance) are skipped.

    A circle lying wholly outside the rays' cone (more than CULL_MARGIN beyond one of its two
    sides, the leftmost and the rightmost ray) is skipped before the hit test: no ray can hit
    it, and the margin dwarfs the test's rounding (about 1e-12 here), so the hits are the same;
    it halves the pass when the rays span less than a half-turn. The sides' normals are the
    outer rays' directions turned a quarter-turn, so they cost no trigonometry of their own.
    """
    n = cx.shape[0]
    n_rays = angles.shape[0]
    spread = 0.0
    leftmost = 0
    rightmost = 0
    for i in range(n_rays):
        spread = max(spread, abs(angles[i]))
        if angles[i] > angles[leftmost]:
            leftmost = i
        if angles[i] < angles[rightmost]:
            rightmost = i
    cull = spread < 0.5 * math.pi
    ex = np.empty(n_rays)
    ey = np.empty(n_rays)
    cos_a = np.empty(n_rays)
    sin_a = np.empty(n_rays)
    best_t = np.empty(n_rays)
    best = np.empty(n_rays, np.int64)
    for k in range(n - first):
        own = first + k
        ox = cx[own]
        oy = cy[own]
        for i in range(n_rays):
            a = headings[k] + angles[i]
            cos_a[i] = math.cos(a)
            sin_a[i] = math.sin(a)
            ex[i] = ox + limit * cos_a[i]
            ey[i] = oy + limit * sin_a[i]
            best_t[i] = 2.0
            best[i] = -1
        # Outward normals of the cone's two sides.
        lx, ly = -sin_a[leftmost], cos_a[leftmost]
        rx, ry = sin_a[rightmost], -cos_a[rightmost]
        for j in range(n):  # ascending, with a strict "<" below: ties go to the lower index
            if j == own:
                continue
            dax = ox - cx[j]
            day = oy - cy[j]
            r = cr[j]
            da2 = dax * dax + day * day
            reach = limit + r
            if da2 > reach * reach:  # out of reach of every ray
                continue
            if math.sqrt(da2) - r <= 0.0:  # contains the origin
                continue
            if cull and (
                -(dax * lx + day * ly) > r + CULL_MARGIN or -(dax * rx + day * ry) > r + CULL_MARGIN
            ):
                continue  # wholly outside the cone of the rays
            for i in range(n_rays):
                dbx = ex[i] - cx[j]
                dby = ey[i] - cy[j]
                dadb = dax * dbx + day * dby
                # Chipmunk's CircleSegmentQuery, term for term.
                qa = da2 - 2.0 * dadb + (dbx * dbx + dby * dby)
                qb = dadb - da2
                det = qb * qb - qa * (da2 - r * r)
                if det >= 0.0:
                    t = (-qb - math.sqrt(det)) / qa
                    if 0.0 <= t <= 1.0 and t < best_t[i]:
                        best_t[i] = t
                        best[i] = j
        for i in range(n_rays):
            if best[i] >= 0:
                obs[k, i] = best_t[i]
                obs[k, n_rays + i] = code[best[i]]
            else:
                obs[k, i] = 1.0
                obs[k, n_rays + i] = miss_code
            hits[k, i] = best[i]
