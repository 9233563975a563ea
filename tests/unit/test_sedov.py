"""Tests of the Sedov-Taylor solution (eunha.analysis.sedov)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from eunha.analysis.sedov import sedov_alpha, sedov_profile, sedov_shock_radius, sedov_xi0

# Literature: xi0 = 1.15167 for gamma = 5/3 (spherical), the value quoted with Sedov (1959) in
# most blast-wave code tests; alpha = 0.851072 for gamma = 1.4 (Kamm & Timmes 2007, LA-UR-07-2849,
# also ExactPack's SphericalSedov default E), i.e. xi0 = 0.851072^(-1/5) = 1.03278 ~ 1.0328.
XI0_53_SPH = 1.15167
ALPHA_14_SPH = 0.851072
XI0_14_SPH = 1.0328
# The literature values are printed to 5-6 digits; the brief asks for 1e-4 on xi0.
XI0_ATOL = 1.0e-4
ALPHA_RTOL = 2.0e-6  # 0.851072 is rounded at the 6th digit (ours: 0.85107185)
# Independent ODE integration (DOP853, rtol 1e-12) against the closed form: both converged.
ODE_RTOL = 1.0e-8
# Gauss-Legendre quadrature of the smooth profile in r: converged to round-off; 1e-9 << 1e-4
# asked, and far below the 1e-2 a wrong geometric factor or gamma-1 would give.
QUADRATURE_RTOL = 1.0e-9
# Post-shock values: exact at r = R up to round-off; the shock speed from a central difference
# of R(t) with relative step 1e-5 carries an O(1e-10) error.
JUMP_RTOL = 1.0e-8
# Finite-difference Euler residuals with relative step 1e-4: O(h^2) ~ 1e-7 truncation times
# curvature; a wrong exponent gives residuals of order 1e-2 or larger.
PDE_RESIDUAL_TOL = 1.0e-5
# Centre: rho ~ r^(j/(gamma-1)) and v ~ 2 r / ((j+2) gamma t); logarithmic slope measured
# between lambda = 1e-4 and 2e-4 where corrections are O(lambda^(...)) ~ 1e-4 or smaller.
CENTRE_RTOL = 1.0e-3

SIGMA = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}  # planar counts both sides of the slab
CASES = [(g, j) for j in (1, 2, 3) for g in (1.4, 5.0 / 3.0)]


def _ode_solution(gamma, j, lam_min=1e-4):
    """Integrate the similarity ODEs of the Euler equations inwards from the shock.

    rho = rho0 G, u = Rdot W, p = rho0 Rdot^2 P, lambda = r/R, R ~ t^delta, delta = 2/(j+2);
    strong-shock values at lambda = 1. Written independently of the closed form; unknowns
    (ln G, W, ln P) in s = ln(lambda). Returns the dense solution and alpha.
    """
    delta = 2.0 / (j + 2)
    k = (delta - 1.0) / delta

    def rhs(s, y):
        lam = math.exp(s)
        lg, w, lp, _ = y
        gg, pp = math.exp(lg), math.exp(lp)
        d = w - lam
        q = pp / gg
        a = (-k * w + (j - 1) * d * w / lam + 2.0 * k * q / d) / (gamma * q - d * d)  # (ln G)'
        b = -(j - 1) * w / lam - d * a  # W'
        c = gamma * a - 2.0 * k / d  # (ln P)'
        energy = (0.5 * gg * w * w + pp / (gamma - 1.0)) * lam ** (j - 1)
        return [lam * a, lam * b, lam * c, lam * energy]

    y0 = [math.log((gamma + 1) / (gamma - 1)), 2 / (gamma + 1), math.log(2 / (gamma + 1)), 0.0]
    sol = solve_ivp(rhs, [0.0, math.log(lam_min)], y0, method="DOP853", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    assert sol.success
    lg, w, lp, integral = sol.y[:, -1]
    tail = math.exp(lp) / (gamma - 1.0) * lam_min**j / j  # pressure is flat near the centre
    alpha = SIGMA[j] * delta**2 * (-integral + tail)
    return sol, alpha


def test_xi0_literature():
    assert abs(sedov_xi0(5.0 / 3.0, 3) - XI0_53_SPH) < XI0_ATOL
    assert abs(sedov_xi0(1.4, 3) - XI0_14_SPH) < XI0_ATOL
    np.testing.assert_allclose(sedov_alpha(1.4, 3), ALPHA_14_SPH, rtol=ALPHA_RTOL)
    assert sedov_xi0(1.4, 3) == pytest.approx(sedov_alpha(1.4, 3) ** -0.2, rel=1e-15)


@pytest.mark.parametrize("gamma,j", [*CASES, (2.0, 3), (2.0, 1), (1.2, 2), (3.0, 3)])
def test_alpha_and_profile_match_ode_integration(gamma, j):
    """Closed form (Kamm & Timmes) == direct integration of the similarity ODEs, incl. gamma=2."""
    sol, alpha_ode = _ode_solution(gamma, j)
    np.testing.assert_allclose(sedov_alpha(gamma, j), alpha_ode, rtol=ODE_RTOL)
    E, rho0, t = 2.5, 0.7, 1.3
    big_r = sedov_shock_radius(t, E, rho0, gamma, j)
    rdot = 2.0 / (j + 2) * big_r / t
    lam = np.array([0.05, 0.3, 0.6, 0.9, 0.99])
    lg, w, lp, _ = sol.sol(np.log(lam))
    rho, v, p = sedov_profile(lam * big_r, t, E, rho0, gamma, j)
    np.testing.assert_allclose(rho, rho0 * np.exp(lg), rtol=ODE_RTOL)
    np.testing.assert_allclose(v, rdot * w, rtol=ODE_RTOL)
    np.testing.assert_allclose(p, rho0 * rdot**2 * np.exp(lp), rtol=ODE_RTOL)


@pytest.mark.parametrize("gamma,j", CASES)
def test_post_shock_rankine_hugoniot(gamma, j):
    E, rho0, t = 1.7, 2.3, 0.8
    big_r = sedov_shock_radius(t, E, rho0, gamma, j)
    h = 1e-5 * t
    u_shock = (sedov_shock_radius(t + h, E, rho0, gamma, j)
               - sedov_shock_radius(t - h, E, rho0, gamma, j)) / (2 * h)
    rho, v, p = sedov_profile(np.array([big_r, big_r * (1 + 1e-12)]), t, E, rho0, gamma, j)
    np.testing.assert_allclose(rho[0], rho0 * (gamma + 1) / (gamma - 1), rtol=JUMP_RTOL)
    np.testing.assert_allclose(v[0], 2 * u_shock / (gamma + 1), rtol=JUMP_RTOL)
    np.testing.assert_allclose(p[0], 2 * rho0 * u_shock**2 / (gamma + 1), rtol=JUMP_RTOL)
    assert (rho[1], v[1], p[1]) == (rho0, 0.0, 0.0)  # cold ambient gas at rest outside


def _quad(fun, b, panels=200, order=32):
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, b, panels + 1)
    lo, hi = edges[:-1, None], edges[1:, None]
    xq = (0.5 * (hi - lo) * x + 0.5 * (hi + lo)).ravel()
    wq = (0.5 * (hi - lo) * w).ravel()
    return np.sum(wq * fun(xq))


@pytest.mark.parametrize("gamma,j", CASES)
def test_energy_and_mass_integrals(gamma, j):
    """Profile energy integrates to E; swept-up mass equals rho0 times the shocked volume."""
    E, rho0, t = 3.0, 0.5, 2.0
    big_r = sedov_shock_radius(t, E, rho0, gamma, j)

    def energy(r):
        rho, v, p = sedov_profile(r, t, E, rho0, gamma, j)
        return SIGMA[j] * r ** (j - 1) * (0.5 * rho * v * v + p / (gamma - 1))

    def mass(r):
        return SIGMA[j] * r ** (j - 1) * sedov_profile(r, t, E, rho0, gamma, j)[0]

    np.testing.assert_allclose(_quad(energy, big_r), E, rtol=QUADRATURE_RTOL)
    np.testing.assert_allclose(_quad(mass, big_r), rho0 * SIGMA[j] * big_r**j / j,
                               rtol=QUADRATURE_RTOL)


@pytest.mark.parametrize("gamma,j", [(1.4, 3), (5.0 / 3.0, 3), (1.4, 1), (5.0 / 3.0, 2)])
def test_centre(gamma, j):
    """rho -> 0 like r^(j/(gamma-1)); v -> V0 r/t; p finite; exact zeros at r = 0."""
    E, rho0, t = 1.0, 1.0, 1.0
    big_r = sedov_shock_radius(t, E, rho0, gamma, j)
    r = big_r * np.array([0.0, 1e-4, 2e-4])
    rho, v, p = sedov_profile(r, t, E, rho0, gamma, j)
    assert rho[0] == 0.0 and v[0] == 0.0 and 0.0 < p[0] < np.inf
    slope = math.log(rho[2] / rho[1]) / math.log(2.0)
    np.testing.assert_allclose(slope, j / (gamma - 1), rtol=CENTRE_RTOL)
    np.testing.assert_allclose(v[1:] / r[1:], 2.0 / ((j + 2) * gamma * t), rtol=CENTRE_RTOL)
    np.testing.assert_allclose(p[1:], p[0], rtol=CENTRE_RTOL)
    # far inside (V - V0 < 1e-100, unresolvable in V): still the power law, no NaN or zero
    rho_tiny = sedov_profile(np.array([1e-30 * big_r]), t, E, rho0, gamma, j)[0][0]
    np.testing.assert_allclose(rho_tiny, rho[1] * 1e-26 ** (j / (gamma - 1)), rtol=CENTRE_RTOL)
    # density increases monotonically from centre to shock
    rho_all = sedov_profile(np.linspace(0, big_r, 2001), t, E, rho0, gamma, j)[0]
    assert np.all(np.diff(rho_all) > 0)


@pytest.mark.parametrize("gamma,j", CASES)
def test_euler_equations_satisfied(gamma, j):
    """Finite-difference residuals of continuity, momentum and entropy in (r, t) vanish."""
    E, rho0, t = 1.0, 1.0, 1.0
    big_r = sedov_shock_radius(t, E, rho0, gamma, j)
    r = big_r * np.linspace(0.2, 0.97, 12)
    h = 1e-4

    def prof(rr, tt):
        return sedov_profile(rr, tt, E, rho0, gamma, j)

    rho, v, p = prof(r, t)
    tp, tm = prof(r, t * (1 + h)), prof(r, t * (1 - h))
    rp, rm = prof(r * (1 + h), t), prof(r * (1 - h), t)

    def d_t(i, fn=None):
        a, b = (tp[i], tm[i]) if fn is None else (fn(tp), fn(tm))
        return (a - b) / (2 * h * t)

    def d_r(a, b):
        return (a - b) / (2 * h * r)

    flux_p = rp[0] * rp[1] * (r * (1 + h)) ** (j - 1)
    flux_m = rm[0] * rm[1] * (r * (1 - h)) ** (j - 1)
    cont = d_t(0) + d_r(flux_p, flux_m) / r ** (j - 1)
    mom = d_t(1) + v * d_r(rp[1], rm[1]) + d_r(rp[2], rm[2]) / rho

    def ent(s):
        return s[2] / s[0] ** gamma

    entropy = d_t(None, ent) + v * d_r(ent(rp), ent(rm))
    assert np.max(np.abs(cont) / (rho / t)) < PDE_RESIDUAL_TOL
    assert np.max(np.abs(mom) / (v / t)) < PDE_RESIDUAL_TOL
    assert np.max(np.abs(entropy) / ((p / rho**gamma) / t)) < PDE_RESIDUAL_TOL


def test_scaling_and_validation():
    g = 1.4
    r1 = sedov_shock_radius(1.0, 1.0, 1.0, g, 3)
    assert sedov_shock_radius(4.0, 1.0, 1.0, g, 3) == pytest.approx(r1 * 4.0**0.4, rel=1e-14)
    assert sedov_shock_radius(1.0, 32.0, 1.0, g, 3) == pytest.approx(2.0 * r1, rel=1e-14)
    assert sedov_shock_radius(1.0, 1.0, 1.0, g, 1) == pytest.approx(sedov_xi0(g, 1), rel=1e-15)
    assert sedov_shock_radius(0.0, 1.0, 1.0, g, 3) == 0.0
    rho, v, p = sedov_profile(np.zeros((2, 3)), 1.0, 1.0, 1.0, g, 2)
    assert rho.shape == (2, 3)
    for bad in (
        dict(r=np.array([-0.1])),
        dict(t=0.0),
        dict(gamma=1.0),
        dict(ndim=4),
        dict(gamma=7.5),
    ):
        kw = dict(r=np.array([0.1]), t=1.0, E=1.0, rho0=1.0, gamma=g, ndim=3) | bad
        with pytest.raises(ValueError):
            sedov_profile(**kw)
