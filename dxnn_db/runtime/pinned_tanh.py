"""A float64 tanh in plain IEEE arithmetic: the same bits on every machine, and a loop of it
vectorises (no libm call, no data-dependent branch: every path is computed and one selected).

The substrate decode evaluates its CPPN's tanh neurons with it (docs/substrate.md, "The pinned
tanh", states the algorithm and its constants for a re-implementation bit for bit); ordinary
networks keep libm's `math.tanh` (runtime/activations.py). Measured against a correctly rounded
tanh (`benchmarks/pinned_tanh.py`): at most 1 ulp (see docs/substrate.md for the figure).

With a = |x|:
- a < SMALL (0.55): tanh(a) = a + a·(z·P(z)), z = a·a, P a degree-12 polynomial (Horner)
  fitted to (tanh(√z)/√z − 1)/z on [0, 0.5625], i.e. a < 0.75 (Chebyshev interpolation,
  mpmath, coefficients rounded to float64);
- else: with c = min(a, 22) and e^(2c) = 2^k·(1 + p): k = round(2c/ln 2) (by the 1.5·2^52
  trick), r = (2c − k·LN2_HI) − k·LN2_LO (Cody–Waite: k·LN2_HI and the first difference are
  exact), p = r + (r·r)·Q(r), Q a degree-10 polynomial fitted to (e^r − 1 − r)/r² on
  [−0.35, 0.35]; 2^k is a product of exact powers of two chosen by k's bits; then
  tanh = 1 − 2/((1 + 2^k) + 2^k·p), 1 + 2^k exact;
- the sign put back by copysign (so tanh(−0) = −0), NaN returned as it came.
numba compiles without fastmath, so no multiply-add is fused: each operation rounds once.
"""

from __future__ import annotations

import math

from ..jit import njit

SMALL = 0.55  # below it the odd polynomial, from it the exponential form
CUT = 22.0  # tanh(a) rounds to 1.0 from a ≈ 19.06 on; the exponential form is fed min(a, CUT)
INV_LN2 = 1.4426950408889634  # 0x1.71547652b82fep0
LN2_HI = 0.6931471803691238  # 0x1.62e42fee00000p-1: 21 trailing zero bits, k·LN2_HI exact
LN2_LO = 1.9082149292705877e-10  # 0x1.a39ef35793c76p-33: ln 2 − LN2_HI rounded
SPLITTER = 134217729.0  # 2^27 + 1, Veltkamp's constant
ROUNDER = 6755399441055744.0  # 1.5·2^52: (y + ROUNDER) − ROUNDER is y rounded to an integer

# P, lowest degree first: (tanh(√z)/√z − 1)/z ≈ P(z) on [0, 0.5625].
P0 = -0.3333333333333333  # -0x1.5555555555555p-2
P1 = 0.13333333333332661  # 0x1.111111111101fp-3
P2 = -0.05396825396758208  # -0x1.ba1ba1ba03fdep-5
P3 = 0.021869488509711037  # 0x1.664f487b7c37ep-6
P4 = -0.008863234987439102  # -0x1.226e3434333f1p-7
P5 = 0.0035921213885060418  # 0x1.d6d397c6172ccp-9
P6 = -0.0014557818253310693  # -0x1.7d9fdd51d36fap-10
P7 = 0.0005897469986953327  # 0x1.353280941795ap-11
P8 = -0.00023809406936979282  # -0x1.f351c7b8d9d91p-13
P9 = 9.42476297649358e-05  # 0x1.8b4d9f3447ab6p-14
P10 = -3.449472469998217e-05  # -0x1.215cdb73c8b35p-15
P11 = 1.0048053928129499e-05  # 0x1.51282042d0b9ap-17
P12 = -1.6408599646831444e-06  # -0x1.b87709c583a0fp-20

# Q, lowest degree first: (e^r − 1 − r)/r² ≈ Q(r) on [−0.35, 0.35].
Q0 = 0.5  # 0x1.0000000000000p-1
Q1 = 0.1666666666666667  # 0x1.5555555555557p-3
Q2 = 0.04166666666666667  # 0x1.5555555555556p-5
Q3 = 0.008333333333325551  # 0x1.111111110ff8bp-7
Q4 = 0.0013888888888883332  # 0x1.6c16c16c16214p-10
Q5 = 0.00019841269876840357  # 0x1.a01a01ac9de9ep-13
Q6 = 2.480158732699005e-05  # 0x1.a01a01a74077ap-16
Q7 = 2.755725286336732e-06  # 0x1.71ddfff6573d6p-19
Q8 = 2.755727183153613e-07  # 0x1.27e4da1e12fb1p-22
Q9 = 2.5106262550879078e-08  # 0x1.af5282aacdb2ep-26
Q10 = 2.0915433598076003e-09  # 0x1.1f75a3caadff5p-29


@njit(cache=True, inline="always", error_model="numpy")
def pinned_tanh(x):
    """tanh(x) in float64 by the module's algorithm: the same bits on every IEEE machine."""
    a = abs(x)
    z = a * a
    p = P12
    p = p * z + P11
    p = p * z + P10
    p = p * z + P9
    p = p * z + P8
    p = p * z + P7
    p = p * z + P6
    p = p * z + P5
    p = p * z + P4
    p = p * z + P3
    p = p * z + P2
    p = p * z + P1
    p = p * z + P0
    small = a + a * (z * p)
    c = a if a < CUT else CUT  # NaN too: every value below stays finite
    y = c + c
    kf = (y * INV_LN2 + ROUNDER) - ROUNDER
    r = (y - kf * LN2_HI) - kf * LN2_LO
    q = Q10
    q = q * r + Q9
    q = q * r + Q8
    q = q * r + Q7
    q = q * r + Q6
    q = q * r + Q5
    q = q * r + Q4
    q = q * r + Q3
    q = q * r + Q2
    q = q * r + Q1
    q = q * r + Q0
    em1 = r + (r * r) * q  # e^r − 1
    k = int(kf)  # 0 … 63
    scale = 2.0 if k & 1 else 1.0
    scale *= 4.0 if k & 2 else 1.0
    scale *= 16.0 if k & 4 else 1.0
    scale *= 256.0 if k & 8 else 1.0
    scale *= 65536.0 if k & 16 else 1.0
    scale *= 4294967296.0 if k & 32 else 1.0
    large = _one_minus_two_over(1.0 + scale, scale * em1)
    t = small if a < SMALL else large
    t = t if a == a else x  # NaN in, NaN out
    return math.copysign(t, x)


@njit(cache=True, inline="always", error_model="numpy")
def _split(v):
    """Veltkamp's split of v into hi + lo, each of at most 26 significant bits (exact)."""
    t = SPLITTER * v
    hi = t - (t - v)
    return hi, v - hi


@njit(cache=True, inline="always", error_model="numpy")
def _one_minus_two_over(big, small):
    """1 − 2/(big + small) for big ≥ 1 > |small|/big, to about 2^-60 before the last rounding:
    the denominator's rounding error (Fast2Sum) and the quotient's (Dekker's exact product
    q·d, no fused multiply-add) are carried as corrections."""
    d = big + small
    d_lo = (big - d) + small  # d + d_lo = big + small exactly
    q = 2.0 / d
    q_hi, q_tail = _split(q)
    d_hi, d_tail = _split(d)
    product = q * d
    product_lo = ((q_hi * d_hi - product) + q_hi * d_tail + q_tail * d_hi) + q_tail * d_tail
    residual = (2.0 - product) - product_lo  # 2 − q·d; 2 − product is exact (Sterbenz)
    q_lo = (residual - q * d_lo) / d  # 2/(d + d_lo) ≈ q + q_lo
    s = 1.0 - q
    s_lo = (1.0 - s) - q  # s + s_lo = 1 − q exactly (Fast2Sum, 1 ≥ q)
    return s + (s_lo - q_lo)


@njit(cache=True, error_model="numpy")
def pinned_tanh_many(x, out, m):
    """out[c] = pinned_tanh(x[c]) for c < m: a loop LLVM vectorises."""
    for c in range(m):
        out[c] = pinned_tanh(x[c])
