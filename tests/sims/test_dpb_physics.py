"""DPB physics against /work/shared/specs/dpb.md: test vectors, rules, fitness definitions."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dxnn_db.sims.dpb import physics as P

RTOL, ATOL = 1e-9, 1e-12  # spec: 1e-9 relative; atol only matters for entries that are exactly 0
GOMEZ = P.params("gomez")
NEAT = P.params("neat")

# ---- spec test vectors (gomez variant) --------------------------------------------------------
DERIV_START_F10 = [0.0, 9.678658573139, 0.0, -13.45720260692, 0.0, -145.1798785971]
F10_AFTER = {
    1: [
        1.935873295396e-3,
        1.936015160651e-1,
        6.712011271316e-2,
        -2.694674952360e-1,
        -2.916808490353e-2,
        -2.930546610097,
    ],
    2: [
        7.745114068838e-3,
        3.873576268900e-1,
        5.902166030546e-2,
        -5.408510011126e-1,
        -1.183212427112e-1,
        -6.025157484138,
    ],
    5: [
        4.843715842378e-2,
        9.684847973452e-1,
        1.587908875643e-3,
        -1.381472794694,
        -8.018348059278e-1,
        -1.724102894313e1,
    ],
}
OTHER_START = [0.1, -0.2, 0.05, 0.3, -0.02, 0.5]
OTHER_AFTER_F2 = [
    9.638219599469e-2,
    -1.617949695414e-1,
    5.558008008243e-2,
    2.583056785455e-1,
    -1.625627732838e-2,
    -1.234571333089e-1,
]


def test_start_state_is_4_degrees() -> None:
    # the spec's literal, which is 1 ulp above math.radians(4.0)
    assert P.START_STATE.tolist() == [0.0, 0.0, 0.0698131700797732, 0.0, 0.0, 0.0]
    assert P.START_STATE[2] == pytest.approx(math.radians(4.0), rel=1e-15)


def test_derivatives_vector() -> None:
    out = np.full(6, np.nan)
    P.derivatives(P.START_STATE.copy(), 10.0, GOMEZ, out)
    np.testing.assert_allclose(out, DERIV_START_F10, rtol=RTOL, atol=ATOL)


def test_constant_force_vectors() -> None:
    s = P.START_STATE.copy()
    for step in range(1, 6):
        P.control_step(s, 10.0, GOMEZ)
        if step in F10_AFTER:
            np.testing.assert_allclose(s, F10_AFTER[step], rtol=RTOL, atol=ATOL)
        assert P.failed(s) == (step == 5)
    assert abs(s[4]) > P.ANGLE_LIMIT and abs(s[2]) <= P.ANGLE_LIMIT  # failed by θ2


def test_other_state_vector() -> None:
    s = np.array(OTHER_START)
    applied = P.control_step(s, 2.0, GOMEZ)
    assert applied == 2.0
    np.testing.assert_allclose(s, OTHER_AFTER_F2, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize(("force", "balanced"), [(0.0, 27), (-10.0, 4), (10.0, 4)])
def test_failure_steps(force: float, balanced: int) -> None:
    s = P.START_STATE.copy()
    assert P.run_constant_force(s, force, 100_000, GOMEZ) == balanced
    assert P.failed(s)  # the state is left at the failing step


def test_run_constant_force_stops_at_max_steps() -> None:
    s = P.START_STATE.copy()
    assert P.run_constant_force(s, 0.0, 10, GOMEZ) == 10
    assert not P.failed(s)


# ---- force rules ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("requested", "applied"),
    [
        (0.0, 0.0390625),
        (-0.0, 0.0390625),
        (0.01, 0.0390625),
        (0.0390624, 0.0390625),
        (-0.01, -0.0390625),
        (-0.0390624, -0.0390625),
        (0.0390625, 0.0390625),
        (-0.0390625, -0.0390625),
        (0.05, 0.05),
        (-3.0, -3.0),
        (10.0, 10.0),
        (15.0, 10.0),
        (-15.0, -10.0),
        (math.inf, 10.0),
        (-math.inf, -10.0),
        (math.nan, 10.0),
    ],
)
def test_force_rules_gomez(requested: float, applied: float) -> None:
    assert P.apply_force_rules(requested, GOMEZ) == applied


def test_min_force_gives_exactly_the_same_step() -> None:
    a, b = P.START_STATE.copy(), P.START_STATE.copy()
    P.control_step(a, 0.01, GOMEZ)
    P.control_step(b, 0.0390625, GOMEZ)
    assert np.array_equal(a, b)


def test_nan_force_is_plus_10() -> None:
    a, b = P.START_STATE.copy(), P.START_STATE.copy()
    assert P.control_step(a, math.nan, GOMEZ) == 10.0
    P.control_step(b, 10.0, GOMEZ)
    assert np.array_equal(a, b)
    np.testing.assert_allclose(a, F10_AFTER[1], rtol=RTOL, atol=ATOL)


# ---- neat variant -----------------------------------------------------------------------------
def test_neat_params_differ_only_in_cart_friction_and_min_force() -> None:
    differ = np.flatnonzero(GOMEZ != NEAT).tolist()
    assert differ == sorted([P.P_MU_C, P.P_MIN_FORCE])
    assert GOMEZ[P.P_MU_C] == 5e-4 and NEAT[P.P_MU_C] == 0.0
    assert GOMEZ[P.P_MIN_FORCE] == 1.0 and NEAT[P.P_MIN_FORCE] == 0.0


def test_neat_force_rules() -> None:
    assert P.apply_force_rules(0.01, NEAT) == 0.01
    assert P.apply_force_rules(0.0, NEAT) == 0.0
    assert P.apply_force_rules(15.0, NEAT) == 10.0
    assert P.apply_force_rules(-15.0, NEAT) == -10.0
    assert P.apply_force_rules(math.nan, NEAT) == 10.0


@pytest.mark.parametrize("xdot", [0.0, 0.3, -0.3])
def test_cart_friction_is_the_only_equation_difference(xdot: float) -> None:
    # gomez with force F equals neat with F - μc·sgn(ẋ), sgn(0) = +1
    s = np.array([0.1, xdot, 0.05, -0.2, 0.03, 0.4])
    g, n = np.empty(6), np.empty(6)
    P.derivatives(s, 2.0, GOMEZ, g)
    P.derivatives(s, 2.0 - 5e-4 * (1.0 if xdot >= 0 else -1.0), NEAT, n)
    np.testing.assert_allclose(g, n, rtol=1e-14, atol=1e-15)


def test_unknown_variant() -> None:
    with pytest.raises(ValueError):
        P.params("wieland")


# ---- independent pure-Python reference of the spec's equations and RK4 ------------------------
def _ref_derivs(s: list[float], f: float, mu_c: float) -> list[float]:
    g, big_m, mu_p = -9.8, 1.0, 2e-6
    _, xd, t1, t1d, t2, t2d = s
    poles = [(0.1, 0.5, t1, t1d), (0.01, 0.05, t2, t2d)]
    f_eff = sum(
        m * l * td**2 * math.sin(t)
        + 0.75 * m * math.cos(t) * (mu_p * td / (m * l) + g * math.sin(t))
        for m, l, t, td in poles
    )
    m_eff = sum(m * (1 - 0.75 * math.cos(t) ** 2) for m, _, t, _ in poles)
    xdd = (f - mu_c * (1.0 if xd >= 0 else -1.0) + f_eff) / (big_m + m_eff)
    tdd = [
        -(3 / (4 * l)) * (xdd * math.cos(t) + g * math.sin(t) + mu_p * td / (m * l))
        for m, l, t, td in poles
    ]
    return [xd, xdd, t1d, tdd[0], t2d, tdd[1]]


def _ref_control_step(s: list[float], f: float, mu_c: float) -> list[float]:
    h = 0.01
    for _ in range(2):
        k1 = _ref_derivs(s, f, mu_c)
        k2 = _ref_derivs([a + h / 2 * b for a, b in zip(s, k1, strict=True)], f, mu_c)
        k3 = _ref_derivs([a + h / 2 * b for a, b in zip(s, k2, strict=True)], f, mu_c)
        k4 = _ref_derivs([a + h * b for a, b in zip(s, k3, strict=True)], f, mu_c)
        s = [
            a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
            for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4, strict=True)
        ]
    return s


finite = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(finite, min_size=6, max_size=6),
    st.floats(-10.0, 10.0),
    st.sampled_from(["gomez", "neat"]),
)
def test_control_step_matches_reference(s0: list[float], force: float, variant: str) -> None:
    p = P.params(variant)
    s = np.array(s0)
    applied = P.control_step(s, force, p)
    expected = _ref_control_step(s0, applied, p[P.P_MU_C])
    np.testing.assert_allclose(s, expected, rtol=1e-12, atol=1e-12)


# ---- failure, observation ---------------------------------------------------------------------
@pytest.mark.parametrize(("index", "limit"), [(0, 2.4), (2, 0.628329), (4, 0.628329)])
def test_failure_bounds(index: int, limit: float) -> None:
    for value, fails in [
        (limit, False),
        (-limit, False),
        (np.nextafter(limit, 3.0), True),
        (-np.nextafter(limit, 3.0), True),
        (math.nan, True),
    ]:
        s = np.zeros(6)
        s[index] = value
        assert P.failed(s) == fails, (index, value)
    s = np.array([0.0, 100.0, 0.0, 100.0, 0.0, 100.0])  # velocities never fail
    assert not P.failed(s)


def test_observe() -> None:
    s = np.array([1.2, -3.0, 0.1, 2.5, -0.2, 8.0])
    out6, out3 = np.empty(6), np.empty(3)
    P.observe(s, True, out6)
    P.observe(s, False, out3)
    np.testing.assert_allclose(
        out6, [0.5, -0.3, 0.1 / 0.628329, 0.5, -0.2 / 0.628329, 0.5], rtol=1e-15
    )
    np.testing.assert_allclose(out3, [0.5, 0.1 / 0.52, -0.2 / 0.52], rtol=1e-15)


# ---- generalization starts --------------------------------------------------------------------
def test_generalization_starts() -> None:
    starts = P.generalization_starts()
    assert starts.shape == (625, 6) and starts.dtype == np.float64
    assert len({tuple(r) for r in starts}) == 625
    assert np.all(starts[:, 4:] == 0.0)
    v = np.array([0.05, 0.25, 0.5, 0.75, 0.95])
    levels = [
        4.32 * v - 2.16,
        2.70 * v - 1.35,
        0.12566304 * v - 0.06283152,
        0.30019504 * v - 0.15009752,
    ]
    for col, lv in enumerate(levels):
        np.testing.assert_allclose(np.unique(starts[:, col]), lv, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(starts[:, 0].min(), -1.944, rtol=1e-12)
    np.testing.assert_allclose(starts[:, 0].max(), 1.944, rtol=1e-12)
    np.testing.assert_allclose(starts[:, 1].max(), 1.215, rtol=1e-12)
    np.testing.assert_allclose(starts[:, 2].max(), 0.056548368, rtol=1e-12)
    np.testing.assert_allclose(starts[:, 3].max(), 0.135087768, rtol=1e-12)
    # documented order: x slowest, θ̇1 fastest
    for ix, ixd, it, itd in [(0, 0, 0, 0), (1, 2, 3, 4), (4, 4, 4, 4), (2, 0, 1, 3)]:
        row = starts[125 * ix + 25 * ixd + 5 * it + itd]
        np.testing.assert_allclose(
            row[:4], [levels[0][ix], levels[1][ixd], levels[2][it], levels[3][itd]], rtol=1e-15
        )


# ---- damped fitness ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("t", "wiggle_sum", "expected"),
    [
        (0, 0.0, 0.0),
        (50, 3.0, 0.005),  # t <= 100: f2 = 0
        (100, 3.0, 0.01),  # boundary: still f2 = 0
        (101, 0.75, 0.0101 + 0.9),  # f2 = 0.75 / 0.75 = 1
        (500, 7.5, 0.05 + 0.09),  # f2 = 0.1
        (1000, 75.0, 0.1 + 0.009),  # f2 = 0.01
    ],
)
def test_damped_fitness(t: int, wiggle_sum: float, expected: float) -> None:
    assert P.damped_fitness(t, wiggle_sum) == pytest.approx(expected, rel=1e-15)


def test_wiggle_ring_buffer_keeps_last_100() -> None:
    rng = np.random.default_rng(0)
    states = rng.normal(size=(250, 6))
    buf = np.zeros(P.WIGGLE_WINDOW)
    for k, s in enumerate(states, start=1):
        P.wiggle_record(buf, k, s)
        last = states[max(0, k - 100) : k]
        assert buf.sum() == pytest.approx(np.abs(last[:, :4]).sum(), rel=1e-13)
    assert P.wiggle(np.array([-1.0, 2.0, -3.0, 4.0, 50.0, 60.0])) == 10.0


# ---- usable from other compiled code (the episode loops) --------------------------------------
@numba.njit
def _damped_episode_compiled(state: np.ndarray, gains: np.ndarray, p: np.ndarray) -> float:
    obs = np.empty(6)
    buf = np.zeros(P.WIGGLE_WINDOW)
    t = 0
    for _ in range(P.DAMPED_STEPS):
        P.observe(state, True, obs)
        force = 0.0
        for i in range(6):  # no np.dot: in numba it needs scipy's BLAS
            force -= gains[i] * state[i]
        P.control_step(state, force, p)
        if P.failed(state):
            break
        t += 1
        P.wiggle_record(buf, t, state)
    return P.damped_fitness(t, buf.sum())


def test_functions_compose_in_njit() -> None:
    gains = np.array([5.0, 8.1, 120.6, 31.8, -68.9, -5.7])  # LQR: survives 1000 steps
    s = P.START_STATE.copy()
    got = _damped_episode_compiled(s, gains, GOMEZ)
    s, states = P.START_STATE.copy(), []
    for _ in range(1000):
        force = 0.0
        for i in range(6):  # same summation order: the minimum-force rule amplifies rounding
            force -= gains[i] * s[i]
        P.control_step(s, force, GOMEZ)
        assert not P.failed(s)
        states.append(s.copy())
    expected = 0.1 + 0.9 * 0.75 / np.abs(np.array(states[900:])[:, :4]).sum()
    assert got == pytest.approx(expected, rel=1e-12)


# ---- many states at once ----------------------------------------------------------------------
@settings(max_examples=50, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(finite, min_size=6, max_size=6),
            st.floats(-12.0, 12.0) | st.just(math.nan) | st.just(-0.0) | st.just(0.01),
        ),
        min_size=1,
        max_size=9,
    ),
    st.sampled_from(["gomez", "neat"]),
    st.integers(1, 4),
)
def test_control_steps_move_each_column_exactly_as_control_step(cases, variant, steps) -> None:
    """The batched step regroups the work, not the arithmetic: every column ends bit for bit
    where `control_step` takes that state (same machine, same functions), and the columns past m
    are left alone."""
    p = P.params(variant)
    m = len(cases) - 1 if len(cases) > 1 else 1
    states = np.array([state for state, _ in cases]).T.copy()
    untouched = states[:, m:].copy()
    scratch = np.empty((P.RK_SCRATCH, len(cases)))
    for _ in range(steps):
        force = np.array([f for _, f in cases])
        P.control_steps(states, m, force, p, scratch)
    for column, (state, f) in enumerate(cases[:m]):
        one = np.array(state)
        for _ in range(steps):
            applied = P.control_step(one, f, p)
        assert states[:, column].tobytes() == one.tobytes()
        assert force[column] == applied or (math.isnan(f) and applied == 10.0)
    assert states[:, m:].tobytes() == untouched.tobytes()
