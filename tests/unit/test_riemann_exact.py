"""Tests of the exact Riemann solver (eunha.analysis.riemann_exact) against Toro, chapter 4."""

import numpy as np
import pytest

from eunha.analysis.riemann_exact import (
    VacuumError,
    periodic_double_riemann,
    riemann_profile,
    sample,
    solve_star_state,
    wave_speed_bounds,
)

GAMMA = 1.4

# Toro (2009) table 4.1 (initial data, rho, u, p) and table 4.2 (exact p*, u*, rho*L, rho*R).
# Table 4.2 values are kept as printed (strings) so that the tolerance can be set in units of
# their last digit.
TORO_TESTS = {
    1: ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), ("0.30313", "0.92745", "0.42632", "0.26557"), 0.25),
    2: ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), ("0.00189", "0.00000", "0.02185", "0.02185"), 0.15),
    3: ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), ("460.894", "19.5975", "0.57506", "5.99924"), 0.012),
    4: ((1.0, 0.0, 0.01), (1.0, 0.0, 100.0), ("46.0950", "-6.19633", "5.99242", "0.57511"), 0.035),
    5: (
        (5.99924, 19.5975, 460.894),
        (5.99242, -6.19633, 46.0950),
        ("1691.64", "8.68975", "14.2823", "31.0426"),
        0.035,
    ),
}
# Extra problems exercising vacuum: generated vacuum (eq. 4.40 fails), vacuum right / left.
VACUUM_TESTS = {
    "generated": ((1.0, -4.0, 0.4), (1.0, 4.0, 0.4), 0.1),
    "right_vacuum": ((1.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.1),
    "left_vacuum": ((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), 0.1),
}

# p*, u* of the same five problems from a 40-digit mpmath root of Toro eq. 4.5 (computed once,
# off-line, with mpmath.findroot on f_L + f_R + du written out independently).
MPMATH_STAR = {
    1: (0.30313017805064682, 0.92745262004894995),
    2: (0.001893873420054763, 0.0),
    3: (460.89378749138354, 19.597451388723052),
    4: (46.095044248867966, -6.1963282497870359),
    5: (1691.6469553991261, 8.6897744116323806),
}

# Toro's table sometimes truncates rather than rounds (rho*R = 0.2655737 printed 0.26557) and its
# test-5 entries are off in the last digit (u* = 8.6897744 printed 8.68975): allow 3 units of the
# last printed digit (a wrong factor anywhere changes the leading digits).
TABLE_LAST_DIGIT_UNITS = 3.0
# Newton is iterated to round-off (relative change < 1e-14): agreement with mpmath to 1e-12.
NEWTON_RTOL = 1.0e-12
# Conservation: the profile is integrated exactly up to quadrature error (~1e-12); 1e-6 of the
# integral of |q| leaves room while a wrong shock speed or star state gives > 1e-3.
CONSERVATION_RTOL = 1.0e-6
# Mirror symmetry and the periodic patch evaluate the same formulas: only round-off differences.
ROUNDOFF_RTOL = 1.0e-12
# Riemann invariants inside a fan are analytic identities: round-off.
FAN_RTOL = 1.0e-10


def _conserved(rho, u, p):
    return np.array([rho, rho * u, p / (GAMMA - 1.0) + 0.5 * rho * u * u])


def _flux(rho, u, p):
    e = p / (GAMMA - 1.0) + 0.5 * rho * u * u
    return np.array([rho * u, rho * u * u + p, u * (e + p)])


def _find_jumps(f, a, b, n=20001, rel=1.0e-3):
    """Locate the discontinuities of the piecewise-smooth vector function f on [a, b].

    Scan a grid for steps much larger than smooth variation, then bisect each to round-off.
    Independent of the solver's internal wave speeds.
    """
    x = np.linspace(a, b, n)
    q = f(x)
    scale = np.abs(q).max(axis=1, keepdims=True) + 1e-300
    step = np.abs(np.diff(q, axis=1)) / scale
    idx = np.nonzero(step.max(axis=0) > rel)[0]
    jumps = []
    for i in idx:
        lo, hi = x[i], x[i + 1]
        q_lo = f(np.array([lo]))[:, 0]
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            q_mid = f(np.array([mid]))[:, 0]
            if np.max(np.abs(q_mid - q_lo) / scale[:, 0]) > 0.5 * step[:, i].max():
                hi = mid
            else:
                lo = mid
        jumps.append(hi)
    return np.array(jumps)


def _integrate_piecewise(f, a, b, breaks, panels=2000, order=8):
    """Composite Gauss-Legendre integral of f on [a, b] with panel edges at ``breaks``."""
    edges = np.unique(np.concatenate([np.linspace(a, b, panels + 1), breaks]))
    nodes, weights = np.polynomial.legendre.leggauss(order)
    lo, hi = edges[:-1, None], edges[1:, None]
    xq = 0.5 * (hi - lo) * nodes[None, :] + 0.5 * (hi + lo)
    wq = 0.5 * (hi - lo) * weights[None, :]
    vals = f(xq.ravel()).reshape(3, *xq.shape)
    return (vals * wq[None]).sum(axis=(1, 2)), (np.abs(vals) * wq[None]).sum(axis=(1, 2))


@pytest.mark.parametrize("num", sorted(TORO_TESTS))
def test_toro_star_states(num):
    (rl, ul, pl), (rr, ur, pr), printed, t = TORO_TESTS[num]
    p_s, u_s = solve_star_state(rl, ul, pl, rr, ur, pr, GAMMA)
    p_mp, u_mp = MPMATH_STAR[num]
    np.testing.assert_allclose(p_s, p_mp, rtol=NEWTON_RTOL)
    np.testing.assert_allclose(u_s, u_mp, rtol=NEWTON_RTOL, atol=1e-14)
    # star densities: sample just either side of the contact
    eps = 1e-9
    rho, u, p = sample(np.array([u_s * t - eps, u_s * t + eps]), t, rl, ul, pl, rr, ur, pr, GAMMA)
    for value, text in zip((p_s, u_s, rho[0], rho[1]), printed):
        unit = 10.0 ** -len(text.split(".")[1])
        assert abs(value - float(text)) <= TABLE_LAST_DIGIT_UNITS * unit, (value, text)
    np.testing.assert_allclose(p, p_s, rtol=1e-12)
    np.testing.assert_allclose(u, u_s, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("case", [*sorted(TORO_TESTS), *sorted(VACUUM_TESTS)])
def test_conservation(case):
    """Integrals of mass, momentum, energy over [-X, X] equal initial ones plus boundary fluxes."""
    if case in TORO_TESTS:
        left, right, _, t = TORO_TESTS[case]
    else:
        left, right, t = VACUUM_TESTS[case]
    s_min, s_max = wave_speed_bounds(*left, *right, GAMMA)
    half = 1.5 * max(abs(s_min), abs(s_max)) * t + 0.1  # boundaries stay undisturbed

    def f(x):
        return _conserved(*sample(x, t, *left, *right, GAMMA))

    breaks = _find_jumps(f, -half, half)
    total, scale = _integrate_piecewise(f, -half, half, breaks)
    expected = half * (_conserved(*left) + _conserved(*right)) + t * (
        _flux(*left) - _flux(*right)
    )
    np.testing.assert_array_less(np.abs(total - expected), CONSERVATION_RTOL * scale)


def test_conservation_detects_wrong_solution():
    """The conservation check above is sensitive: shifting the time by 1e-3 breaks it."""
    left, right, _, t = TORO_TESTS[1]
    half = 1.0

    def f(x):
        return _conserved(*sample(x, t * (1 + 1e-3), *left, *right, GAMMA))

    total, scale = _integrate_piecewise(f, -half, half, _find_jumps(f, -half, half))
    expected = half * (_conserved(*left) + _conserved(*right)) + t * (
        _flux(*left) - _flux(*right)
    )
    assert np.any(np.abs(total - expected) > 100 * CONSERVATION_RTOL * scale)


@pytest.mark.parametrize("case", [1, 3, 4, 5, "generated", "right_vacuum"])
def test_mirror_symmetry(case):
    """Mirror problem (rho_R, -u_R, p_R | rho_L, -u_L, p_L) gives rho(-x), -u(-x), p(-x)."""
    if case in TORO_TESTS:
        (rl, ul, pl), (rr, ur, pr), _, t = TORO_TESTS[case]
    else:
        (rl, ul, pl), (rr, ur, pr), t = VACUUM_TESTS[case]
    rng = np.random.default_rng(1234)
    x = rng.uniform(-1.0, 1.0, 4000)
    rho, u, p = sample(x, t, rl, ul, pl, rr, ur, pr, GAMMA)
    rho_m, u_m, p_m = sample(-x, t, rr, -ur, pr, rl, -ul, pl, GAMMA)
    np.testing.assert_allclose(rho_m, rho, rtol=ROUNDOFF_RTOL, atol=1e-300)
    np.testing.assert_allclose(u_m, -u, rtol=ROUNDOFF_RTOL, atol=1e-12 * max(abs(ul), abs(ur), 1))
    np.testing.assert_allclose(p_m, p, rtol=ROUNDOFF_RTOL, atol=1e-300)


def test_rarefaction_fan_invariants():
    """In the left fan of Sod: u + 2a/(g-1) and p/rho^g are constant, and u - a = x/t."""
    (rl, ul, pl), (rr, ur, pr), _, t = TORO_TESTS[1]
    a_l = np.sqrt(GAMMA * pl / rl)
    p_s, u_s = solve_star_state(rl, ul, pl, rr, ur, pr, GAMMA)
    a_tail = a_l * (p_s / pl) ** ((GAMMA - 1) / (2 * GAMMA))
    xi = np.linspace(ul - a_l, u_s - a_tail, 50)[1:-1]
    rho, u, p = sample(xi * t, t, rl, ul, pl, rr, ur, pr, GAMMA)
    a = np.sqrt(GAMMA * p / rho)
    np.testing.assert_allclose(u + 2 * a / (GAMMA - 1), ul + 2 * a_l / (GAMMA - 1), rtol=FAN_RTOL)
    np.testing.assert_allclose(p / rho**GAMMA, pl / rl**GAMMA, rtol=FAN_RTOL)
    np.testing.assert_allclose(u - a, xi, rtol=FAN_RTOL, atol=FAN_RTOL)
    assert np.all(np.diff(rho) < 0) and np.all(np.diff(u) > 0)


def test_sod_shock_jump():
    """Right shock of Sod satisfies the Rankine-Hugoniot mass and momentum conditions."""
    (rl, ul, pl), (rr, ur, pr), _, t = TORO_TESTS[1]
    s_max = wave_speed_bounds(rl, ul, pl, rr, ur, pr, GAMMA)[1]
    x = np.array([s_max * t - 1e-9, s_max * t + 1e-9])
    rho, u, p = sample(x, t, rl, ul, pl, rr, ur, pr, GAMMA)
    m = rho * (u - s_max)
    np.testing.assert_allclose(m[0], m[1], rtol=1e-7)
    np.testing.assert_allclose(m[0] * u[0] + p[0], m[1] * u[1] + p[1], rtol=1e-7)
    assert rho[0] > 2 * rho[1]  # it really is a shock, not the undisturbed state


def test_initial_data_at_t0_and_shape():
    x = np.linspace(-1, 1, 12).reshape(3, 4)
    rho, u, p = sample(x, 0.0, 1.0, 0.5, 1.0, 0.125, -0.5, 0.1, GAMMA, x0=0.1)
    assert rho.shape == x.shape
    np.testing.assert_array_equal(rho, np.where(x < 0.1, 1.0, 0.125))
    np.testing.assert_array_equal(u, np.where(x < 0.1, 0.5, -0.5))


def test_vacuum_generation():
    (rl, ul, pl), (rr, ur, pr), t = VACUUM_TESTS["generated"]
    with pytest.raises(VacuumError):
        solve_star_state(rl, ul, pl, rr, ur, pr, GAMMA)
    a = np.sqrt(GAMMA * pl / rl)
    front = ul + 2 * a / (GAMMA - 1)  # Toro eq. 4.83: S*L = -4 + 5 a = -0.26 < 0
    # front < 0: x/t slightly below it is inside the left fan, slightly above it is vacuum
    x = np.array([0.0, front * t * 1.001, front * t * 0.99])
    rho, u, p = sample(x, t, rl, ul, pl, rr, ur, pr, GAMMA)
    assert rho[0] == 0.0 and p[0] == 0.0 and u[0] == 0.0
    assert rho[1] > 0 and rho[2] == 0.0
    # just below the critical velocity jump: tiny but positive p*
    du_crit = 4 * a / (GAMMA - 1)
    p_s, u_s = solve_star_state(1.0, -0.5 * du_crit * 0.999, 0.4, 1.0, 0.5 * du_crit * 0.999, 0.4,
                                GAMMA)
    assert 0.0 < p_s < 1e-10 and abs(u_s) < 1e-12


def test_vacuum_right_state_front():
    (rl, ul, pl), (rr, ur, pr), t = VACUUM_TESTS["right_vacuum"]
    a = np.sqrt(GAMMA * pl / rl)
    s_min, s_max = wave_speed_bounds(rl, ul, pl, rr, ur, pr, GAMMA)
    assert s_min == pytest.approx(-a) and s_max == pytest.approx(2 * a / (GAMMA - 1))
    with pytest.raises(VacuumError):
        solve_star_state(rl, ul, pl, rr, ur, pr, GAMMA)


def test_invalid_states():
    with pytest.raises(ValueError):
        solve_star_state(1.0, 0.0, -1.0, 1.0, 0.0, 1.0, GAMMA)
    with pytest.raises(ValueError):
        sample(np.zeros(3), 0.1, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, GAMMA)  # rho = 0 but p > 0
    with pytest.raises(ValueError):
        solve_star_state(1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        sample(np.zeros(3), -0.1, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, GAMMA)


def test_riemann_profile_argument_order():
    """riemann_profile takes (rho, P, v) tuples as in the paper."""
    x = np.linspace(0.0, 1.0, 101)
    ref = sample(x, 0.1, 1.0, 0.3, 1.0, 0.125, -0.2, 0.1, GAMMA, x0=0.5)
    got = riemann_profile(x, 0.1, (1.0, 1.0, 0.3), (0.125, 0.1, -0.2), GAMMA, 0.5)
    for g, r in zip(got, ref):
        np.testing.assert_array_equal(g, r)


def test_periodic_double_matches_single():
    left, right = (1.0, 1.0, 0.0), (0.125, 0.1, 0.0)  # paper problem 1, (rho, P, v)
    t = 0.2
    x = np.linspace(0.0, 2.0, 2001, endpoint=False)
    rho, u, p = periodic_double_riemann(x, t, left, right, GAMMA)
    near_one = np.abs(x - 1.0) < 0.5
    single = riemann_profile(x, t, left, right, GAMMA, 1.0)
    for got, ref in zip((rho, u, p), single):
        np.testing.assert_allclose(got[near_one], ref[near_one], rtol=ROUNDOFF_RTOL)
    # near x = 0 == 2 it is the swapped problem centred on 0
    xs = np.where(x >= 1.5, x - 2.0, x)
    near_zero = np.abs(xs) < 0.5
    swapped = riemann_profile(xs, t, right, left, GAMMA, 0.0)
    for got, ref in zip((rho, u, p), swapped):
        np.testing.assert_allclose(got[near_zero], ref[near_zero], rtol=ROUNDOFF_RTOL, atol=1e-15)
    # the fans are really there (not just initial data)
    assert np.ptp(u[near_one]) > 0.5 and np.ptp(u[near_zero]) > 0.5
    # periodic in x
    rho2, _, _ = periodic_double_riemann(x + 2.0, t, left, right, GAMMA)
    np.testing.assert_allclose(rho2, rho, rtol=ROUNDOFF_RTOL)


def test_periodic_double_moving_and_overlap():
    """A uniformly advected pair is the translated solution; overlapping fans raise."""
    left, right = (1.0, 1.0, 0.0), (0.125, 0.1, 0.0)
    adv = 3.0  # supersonic bulk flow: every wave moves right
    t = 0.2
    x = np.linspace(0.0, 2.0, 1001, endpoint=False)
    rest = periodic_double_riemann(np.mod(x - adv * t, 2.0), t, left, right, GAMMA)
    moving = periodic_double_riemann(x, t, (1.0, 1.0, adv), (0.125, 0.1, adv), GAMMA)
    np.testing.assert_allclose(moving[0], rest[0], rtol=1e-9)
    np.testing.assert_allclose(moving[1], rest[1] + adv, rtol=1e-9)
    with pytest.raises(ValueError, match="overlap"):
        periodic_double_riemann(x, 0.3, left, right, GAMMA)  # Sod fans meet at t ~ 0.285
    # the paper's own set-up, box [0, 1) with the discontinuity at 0.5, at t = 0.05
    rho, _, _ = periodic_double_riemann(x / 2, 0.05, left, right, GAMMA, x_disc=(0.0, 0.5), box=1.0)
    assert np.all(rho > 0.1)
