"""The pinned tanh of the substrate decode (runtime/pinned_tanh.py, docs/substrate.md "The
pinned tanh"): accurate against a correctly rounded tanh, exact at its special values, odd, the
same bits in compiled and in plain-Python form, and the same bits as on the machine it was
documented on."""

from __future__ import annotations

import decimal
import hashlib
import math

import numpy as np

from dxnn_db.runtime.pinned_tanh import CUT, SMALL, pinned_tanh, pinned_tanh_many

# Measured over 14 million points against a correctly rounded tanh (benchmarks/pinned_tanh.py):
# at most 0.786 ulp. A libm tanh need not be correctly rounded (glibc's was up to 2.1 ulp there).
BOUND_ULPS = 0.8
LIBM_BOUND_ULPS = 4.0


def pinned(x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    pinned_tanh_many(x, out, len(x))
    return out


def ulp(value: float) -> float:
    return math.ulp(abs(value)) if value != 0.0 else math.ulp(0.0)


def exact_tanh(x: float) -> decimal.Decimal:
    """tanh(x) to 60 digits (decimal's exp is correctly rounded at its precision): for |x| < 1e-5
    its odd series, else (e^2x − 1)/(e^2x + 1)."""
    with decimal.localcontext() as context:
        context.prec = 60
        d = decimal.Decimal(x)
        if abs(d) < decimal.Decimal("1e-5"):
            d2 = d * d
            return d * (1 - d2 / 3 + 2 * d2 * d2 / 15 - 17 * d2 * d2 * d2 / 315)
        e = (2 * d).exp()
        return (e - 1) / (e + 1)


def sample() -> np.ndarray:
    rng = np.random.default_rng(2026)
    near_cuts = np.concatenate([rng.normal(v, 1e-3, 2000) for v in (SMALL, 0.5, 1.0, CUT, 19.06)])
    steps = (np.arange(1, 64) + 0.5) * math.log(2.0) / 2.0  # where the reduction's k steps
    near_cuts = np.concatenate([near_cuts, rng.normal(np.repeat(steps, 40), 1e-9)])
    return np.concatenate(
        [
            rng.uniform(-CUT - 3, CUT + 3, 6000),
            rng.uniform(-1.0, 1.0, 4000),
            np.exp(rng.uniform(-700.0, 3.0, 4000)) * rng.choice([-1.0, 1.0], 4000),
            near_cuts * rng.choice([-1.0, 1.0], near_cuts.size),
        ]
    )


def test_within_its_bound_of_a_correctly_rounded_tanh():
    x = sample()
    y = pinned(x)
    worst = 0.0
    for xi, yi in zip(x.tolist(), y.tolist(), strict=True):
        exact = exact_tanh(xi)
        error = abs(decimal.Decimal(yi) - exact) / decimal.Decimal(ulp(float(exact)))
        worst = max(worst, float(error))
    assert worst <= BOUND_ULPS


def test_close_to_libm():
    x = sample()
    y = pinned(x)
    libm = np.array([math.tanh(v) for v in x.tolist()])
    spacing = np.array([ulp(v) for v in libm.tolist()])
    assert np.all(np.abs(y - libm) <= LIBM_BOUND_ULPS * spacing)


def test_special_values_exact():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e-300, CUT, -CUT, 1e300])
    y = pinned(x)
    assert y[0] == 0.0 and math.copysign(1.0, y[0]) == 1.0
    assert y[1] == 0.0 and math.copysign(1.0, y[1]) == -1.0  # tanh(−0) = −0
    assert y[2] == 1.0 and y[3] == -1.0
    assert math.isnan(y[4])
    assert y[5] == 5e-324 and y[6] == -5e-324 and y[7] == 1e-300  # tanh(x) rounds to x
    assert y[8] == 1.0 and y[9] == -1.0 and y[10] == 1.0


def test_odd_symmetry_exact_and_monotone():
    x = np.abs(sample())
    assert np.array_equal(pinned(-x), -pinned(x))
    grid = np.linspace(0.0, 25.0, 200_001)
    assert np.all(np.diff(pinned(grid)) >= 0.0)
    assert np.all(np.abs(pinned(sample())) <= 1.0)


def test_plain_python_gives_the_compiled_bits():
    """The algorithm is plain IEEE arithmetic: CPython running the same function gets the
    compiled loop's bits (no fused multiply-add, no libm in either)."""
    x = sample()[::4]
    python = np.array([pinned_tanh.py_func(v) for v in x.tolist()])
    assert python.tobytes() == pinned(x).tobytes()


def test_the_same_bits_as_where_it_was_documented():
    """A digest of its outputs on fixed points (their bits, platform independent): any machine,
    compiler or numba version that changes one bit fails here."""
    # Points made by exact or correctly rounded operations only (no libm in making them).
    steps = np.arange(-25 * 4096, 25 * 4096 + 1) / 4096.0
    tiny = np.ldexp(1.0 + np.arange(997) / 997.0, np.arange(997) % 1000 - 990)
    x = np.concatenate([steps, steps / 3.0, tiny])
    digest = hashlib.sha256(pinned(x).astype("<f8").tobytes()).hexdigest()
    assert digest == "5988f534d63b0952269d9dd0a5073fda98d369195a4e9ec26bb5d0ee1c31133d"


def documented_constants() -> dict[str, float]:
    """The constants table of docs/substrate.md, "The pinned tanh", read as float.fromhex."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "substrate.md").read_text()
    section = text[text.index("### The pinned tanh") : text.index("**Accuracy**")]
    found = re.findall(r"\| (\w+) \| (-?0x[0-9a-f.]+p-?\d+)", section)
    return {name: float.fromhex(value) for name, value in found}


def from_the_docs(x: float, c: dict[str, float]) -> float:
    """docs/substrate.md's listing, transcribed line by line (plain Python floats)."""
    a = abs(x)
    z = a * a
    p = c["P12"]
    for i in range(11, -1, -1):
        p = p * z + c[f"P{i}"]
    small = a + a * (z * p)
    cc = a if a < 22.0 else 22.0
    y = cc + cc
    kf = (y * c["INV_LN2"] + c["ROUNDER"]) - c["ROUNDER"]
    r = (y - kf * c["LN2_HI"]) - kf * c["LN2_LO"]
    q = c["Q10"]
    for i in range(9, -1, -1):
        q = q * r + c[f"Q{i}"]
    em1 = r + (r * r) * q
    k = int(kf)
    scale = 1.0
    factors = (2.0, 4.0, 16.0, 256.0, 65536.0, 4294967296.0)
    for bit, factor in zip((1, 2, 4, 8, 16, 32), factors, strict=True):
        scale = scale * factor if k & bit else scale
    big = 1.0 + scale
    small_part = scale * em1
    d = big + small_part
    d_lo = (big - d) + small_part
    qt = 2.0 / d

    def split(v):
        t = c["SPLITTER"] * v
        hi = t - (t - v)
        return hi, v - hi

    qh, ql = split(qt)
    dh, dl = split(d)
    prod = qt * d
    prod_lo = ((qh * dh - prod) + qh * dl + ql * dh) + ql * dl
    res = (2.0 - prod) - prod_lo
    q_lo = (res - qt * d_lo) / d
    s = 1.0 - qt
    s_lo = (1.0 - s) - qt
    large = s + (s_lo - q_lo)
    t = small if a < 0.55 else large
    t = t if a == a else x
    return math.copysign(t, x)


def test_the_docs_listing_and_constants_give_its_bits():
    """An outsider's implementation from docs/substrate.md alone gives the compiled bits: the
    promise that a decode can be re-implemented bit for bit (issue 25 item 7)."""
    constants = documented_constants()
    assert len(constants) == 5 + 13 + 11
    x = sample()[::3]
    theirs = np.array([from_the_docs(v, constants) for v in x.tolist()])
    assert theirs.tobytes() == pinned(x).tobytes()
