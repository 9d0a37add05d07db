"""Accuracy and speed of the pinned tanh (runtime/pinned_tanh.py, docs/substrate.md).

    python benchmarks/pinned_tanh.py [--points 12000000] [--mpmath 200000]

Error in ulps of the true value: every point against numpy's long-double tanh (x86's 64-bit
significand: its own error is about 2^-11 of a float64 ulp, shown by the mpmath check), and a
random subset of --mpmath points against mpmath at 40 digits (if mpmath is installed). The points:
uniform over ±25, uniform over ±1, dense within 10^-3 of 0.55 (the branch point), 0.5, 1, 19.06
(where tanh rounds to 1) and 22 (the cut), within 10^-9 of each of the 63 points where the
exponent k of the reduction steps, log-uniform from 10^-320 (subnormals) to 25, and ±0,
±inf, NaN (checked exactly). Beside it: the platform's `math.tanh` on the same points, and the
time per element of a loop of each.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from dxnn_db.jit import njit
from dxnn_db.runtime.pinned_tanh import SMALL, pinned_tanh_many


@njit(cache=True)
def _libm_many(x, out, m):
    for c in range(m):
        out[c] = math.tanh(x[c])


def points(n: int, rng) -> np.ndarray:
    k = n // 6
    near = np.concatenate([rng.normal(v, 1e-3, k // 5) for v in (SMALL, 0.5, 1.0, 19.06, 22.0)])
    # where k = round(2a/ln 2) steps (the reduced argument's ends): a = (j + 1/2)·ln 2 / 2
    steps = (np.arange(1, 64) + 0.5) * math.log(2.0) / 2.0
    near = np.concatenate([near, rng.normal(np.repeat(steps, k // 63), 1e-9)])
    tiny = np.exp(rng.uniform(math.log(1e-320), math.log(25.0), k))
    parts = [rng.uniform(-25, 25, 2 * k), rng.uniform(-1, 1, 2 * k), near, tiny]
    x = np.concatenate(parts)
    return x * rng.choice([-1.0, 1.0], x.size)


def ulp_errors(y: np.ndarray, reference: np.ndarray) -> np.ndarray:
    _, exponent = np.frexp(reference)
    spacing = np.ldexp(np.ones_like(reference), np.maximum(exponent - 53, -1074))
    return np.abs(y.astype(np.longdouble) - reference) / spacing


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--points", type=int, default=12_000_000)
    parser.add_argument("--mpmath", type=int, default=200_000)
    args = parser.parse_args()
    rng = np.random.default_rng(25)
    x = points(args.points, rng)
    ours, libm = np.empty_like(x), np.empty_like(x)
    pinned_tanh_many(x, ours, x.size)
    _libm_many(x, libm, x.size)
    reference = np.tanh(x.astype(np.longdouble))
    e_ours, e_libm = ulp_errors(ours, reference), ulp_errors(libm, reference)
    print(f"{x.size:,} points, error in ulps against long-double tanh")
    print(f"{'range of |x|':18}{'points':>12}{'pinned max':>12}{'libm max':>10}")
    for lo, hi in ((0, 1e-8), (1e-8, SMALL), (SMALL, 2), (2, 19.06), (19.06, 30)):
        chosen = (np.abs(x) >= lo) & (np.abs(x) < hi)
        print(
            f"[{lo:g}, {hi:g}){'':{18 - len(f'[{lo:g}, {hi:g})')}}{chosen.sum():12,}"
            f"{e_ours[chosen].max():12.3f}{e_libm[chosen].max():10.3f}"
        )
    print(f"{'all':18}{x.size:12,}{e_ours.max():12.3f}{e_libm.max():10.3f}")
    print(f"equal to libm's result: {np.mean(ours == libm):.1%}")
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan])
    got = np.empty_like(special)
    pinned_tanh_many(special, got, special.size)
    exact = (
        got[0] == 0 and math.copysign(1, got[0]) == 1 and got[1] == 0
        and math.copysign(1, got[1]) == -1 and got[2] == 1 and got[3] == -1 and math.isnan(got[4])
    )  # fmt: skip
    odd = np.empty_like(x)
    pinned_tanh_many(-x, odd, x.size)
    print(
        f"tanh(±0) = ±0, ±inf → ±1, NaN → NaN: {exact}; odd exactly: {np.array_equal(odd, -ours)}"
    )
    try:
        import mpmath
    except ImportError:
        print("mpmath not installed: no mpmath check")
    else:
        mpmath.mp.dps = 40
        chosen = rng.choice(x.size, min(args.mpmath, x.size), replace=False)
        worst = worst_ld = 0.0
        for i in chosen.tolist():
            true = mpmath.tanh(mpmath.mpf(float(x[i])))
            spacing = math.ulp(abs(float(true))) if true != 0 else math.ulp(0.0)
            worst = max(worst, float(abs(mpmath.mpf(float(ours[i])) - true)) / spacing)
            ld = mpmath.mpf(float(reference[i])) + mpmath.mpf(
                float(reference[i] - float(reference[i]))
            )
            worst_ld = max(worst_ld, float(abs(ld - true)) / spacing)
        print(
            f"mpmath (40 digits) on {chosen.size:,} of them: pinned max {worst:.3f} ulp; "
            f"the long-double reference itself within {worst_ld:.2e} ulp"
        )
    a = rng.uniform(-2.0, 2.0, 4096)
    out = np.empty_like(a)
    for name, loop in (("pinned", pinned_tanh_many), ("libm", _libm_many)):
        loop(a, out, a.size)
        samples = []
        for _ in range(15):
            start = time.thread_time()
            for _ in range(200):
                loop(a, out, a.size)
            samples.append((time.thread_time() - start) / 200 / a.size * 1e9)
        print(f"{name} loop: {sorted(samples)[7]:.2f} ns per element (CPU, median of 15)")


if __name__ == "__main__":
    main()
