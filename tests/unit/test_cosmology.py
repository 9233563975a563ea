"""Background cosmology: closed forms (EdS, matter+radiation), the Heath integral, the flat-LCDM
age, quadrature for non-flat models, drift/kick factors, the paper's B(a) (eqs. 8-9), units."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from eunha import constants
from eunha.cosmology import A_MAX, Cosmology

#: Closed forms against the tabulated ODE solution: Hermite interpolation (~1e-12) and the
#: DOP853 tolerance (1e-12) leave a few 1e-12; 1e-10 is well above that and far below any bug.
EXACT_RTOL = 1e-10
#: Heath (1977) integral for D1 (exact for matter+curvature+Lambda); brief asks 1e-6, measured ~1e-12.
HEATH_RTOL = 1e-9
#: Analytic flat-LCDM age (brief: 1e-8; measured ~2e-13).
AGE_RTOL = 1e-8
#: Quadrature references (scipy.quad at epsrel 1e-13) for times and drift/kick factors.
QUAD_RTOL = 1e-10
#: Linder's f = Omega_m(a)^0.55 is a fit good to < 1% for Omega_m >= 0.25 (measured 0.79% at a=1).
GROWTH_INDEX_RTOL = 0.01
#: Bouchet et al. (1995) fits D2 ~ -3/7 D1^2 Omega^-1/143 and f2 ~ 2 Omega^(6/11): ~1% fits
#: (measured 0.02% and 0.26% for WMAP-5 at a = 1).
BOUCHET_RTOL = 0.01
#: Independent solve_ivp of the D2 equation in plain variables (rtol 1e-11) vs the tables.
INDEPENDENT_ODE_RTOL = 1e-8
#: CODATA/IAU-derived numbers quoted to the digits given in the literature.
CONST_RTOL = 1e-6

WMAP5 = Cosmology.wmap5()
EDS = Cosmology(Omega_m=1.0, Omega_lambda=0.0, h=0.7)
OPEN = Cosmology(Omega_m=0.3, Omega_lambda=0.0, h=0.7)
CLOSED = Cosmology(Omega_m=0.4, Omega_lambda=0.75, h=0.7)
A_TEST = np.array([1e-4, 1e-3, 0.01, 0.1, 0.3, 0.5, 0.8, 1.0, 2.0])


def _quad(f, a, b):
    return quad(f, a, b, epsabs=0.0, epsrel=1e-13, limit=400)[0]


# ------------------------------------------------------------------ basic properties
def test_omega_k_and_validation():
    assert CLOSED.Omega_k == pytest.approx(-0.15, abs=1e-15)
    assert WMAP5.Omega_k == pytest.approx(0.0, abs=1e-15)
    assert WMAP5.E(1.0) == pytest.approx(1.0, rel=1e-15)
    assert WMAP5.H(1.0) == pytest.approx(72.0, rel=1e-15)
    with pytest.raises(ValueError):
        Cosmology(Omega_m=0.0, Omega_lambda=0.7, h=0.7)
    with pytest.raises(ValueError):  # recollapses at a = 1.5 < A_MAX
        Cosmology(Omega_m=3.0, Omega_lambda=0.0, h=0.7)
    with pytest.raises(ValueError):
        Cosmology(Omega_m=0.3, Omega_lambda=0.7, h=0.7, Omega_b=0.4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        WMAP5.h = 0.5  # type: ignore[misc]
    with pytest.raises(ValueError):
        WMAP5.D1(A_MAX * 1.01)


def test_dlnH_dlna_matches_finite_difference():
    a = np.array([1e-3, 0.2, 1.0, 3.0])
    eps = 1e-6
    for c in (WMAP5, CLOSED, Cosmology(Omega_m=0.3, Omega_lambda=0.7, h=0.7, Omega_r=1e-4)):
        fd = (np.log(c.E(a * math.exp(eps))) - np.log(c.E(a * math.exp(-eps)))) / (2 * eps)
        np.testing.assert_allclose(c.dlnH_dlna(a), fd, rtol=1e-8)


# ------------------------------------------------------------------ Einstein-de Sitter
def test_eds_growth_closed_forms():
    np.testing.assert_allclose(EDS.D1(A_TEST, normalised=False), A_TEST, rtol=EXACT_RTOL)
    np.testing.assert_allclose(EDS.D1(A_TEST), A_TEST, rtol=EXACT_RTOL)
    np.testing.assert_allclose(EDS.f1(A_TEST), 1.0, rtol=EXACT_RTOL)
    np.testing.assert_allclose(EDS.D2(A_TEST), -3.0 / 7.0 * A_TEST**2, rtol=EXACT_RTOL)
    np.testing.assert_allclose(EDS.f2(A_TEST), 2.0, rtol=EXACT_RTOL)
    g = EDS.growth(0.5)
    assert g.D1 == pytest.approx(0.5, rel=EXACT_RTOL)
    assert g.D2 == pytest.approx(-3.0 / 28.0, rel=EXACT_RTOL)
    assert isinstance(EDS.D1(0.5), float)


def test_eds_time_and_drift_kick_closed_forms():
    np.testing.assert_allclose(EDS.cosmic_time(A_TEST), 2.0 / 3.0 * A_TEST**1.5, rtol=EXACT_RTOL)
    a1 = np.array([0.01, 0.1, 0.5, 0.9])
    a2 = np.array([0.02, 0.5, 1.0, 3.0])
    np.testing.assert_allclose(
        EDS.drift_factor(a1, a2), 2.0 * (a1**-0.5 - a2**-0.5), rtol=EXACT_RTOL
    )
    np.testing.assert_allclose(
        EDS.gravkick_factor(a1, a2), 2.0 * (a2**0.5 - a1**0.5), rtol=EXACT_RTOL
    )
    # hydro kick: int a^(3/2 - 3(gamma-1) - 1) da; gamma = 5/3 equals the drift factor
    np.testing.assert_allclose(
        EDS.hydrokick_factor(a1, a2, gamma=5.0 / 3.0), EDS.drift_factor(a1, a2), rtol=1e-14
    )
    gam = 1.4
    e = 1.5 - 3.0 * (gam - 1.0) - 1.0 + 1.0
    np.testing.assert_allclose(
        EDS.hydrokick_factor(a1, a2, gamma=gam), (a2**e - a1**e) / e, rtol=EXACT_RTOL
    )
    np.testing.assert_allclose(
        EDS.time_between(a1, a2), 2.0 / 3.0 * (a2**1.5 - a1**1.5), rtol=EXACT_RTOL
    )


# ------------------------------------------------------------------ LCDM growth
@pytest.mark.parametrize("cosmo", [WMAP5, OPEN, CLOSED], ids=["wmap5", "open", "closed"])
def test_d1_against_heath_integral(cosmo):
    """D1 = (5 Omega_m / 2) E(a) int_0^a da / (a E)^3 (unnormalised, D1 -> a early)."""
    a = np.array([0.01, 0.1, 0.5, 1.0, 2.0])
    heath = np.array(
        [
            2.5 * cosmo.Omega_m * cosmo.E(x) * _quad(lambda y: (y * cosmo.E(y)) ** -3, 0, x)
            for x in a
        ]
    )
    np.testing.assert_allclose(cosmo.D1(a, normalised=False), heath, rtol=HEATH_RTOL)
    np.testing.assert_allclose(cosmo.D1(a), heath / heath[3], rtol=HEATH_RTOL)
    # f1 from the same integral: dlnD/dlna = dlnE/dlna + 1 / (a^2 E^3 int)
    ints = heath / (2.5 * cosmo.Omega_m * np.asarray(cosmo.E(a)))
    f_heath = cosmo.dlnH_dlna(a) + 1.0 / (a**2 * np.asarray(cosmo.E(a)) ** 3 * ints)
    np.testing.assert_allclose(cosmo.f1(a), f_heath, rtol=HEATH_RTOL)


def test_growth_rate_and_second_order_fits():
    a = np.array([0.05, 0.3, 0.6, 1.0])
    om = WMAP5.Omega_m_of_a(a)
    np.testing.assert_allclose(WMAP5.f1(a), om**0.55, rtol=GROWTH_INDEX_RTOL)
    d1, d2 = WMAP5.D1(a), WMAP5.D2(a)
    np.testing.assert_allclose(d2 / d1**2, -3.0 / 7.0 * om ** (-1.0 / 143.0), rtol=BOUCHET_RTOL)
    np.testing.assert_allclose(WMAP5.f2(a), 2.0 * om ** (6.0 / 11.0), rtol=BOUCHET_RTOL)
    # the normalisation of D2 follows D1^2
    np.testing.assert_allclose(
        WMAP5.D2(a, normalised=False) / WMAP5.D1(a, normalised=False) ** 2, d2 / d1**2, rtol=1e-13
    )
    assert np.all(d2 < 0.0)  # the sign convention of the module docstring


def _independent_growth(cosmo, a0, state0, a_out):
    """Plain-variable D1, D1', D2, D2' (d/dlna) from a0, for comparison with the tables."""

    def rhs(x, s):
        a = math.exp(x)
        om = cosmo.Omega_m_of_a(a)
        q = 2.0 + cosmo.dlnH_dlna(a)
        d1, p1, d2, p2 = s
        return [p1, -q * p1 + 1.5 * om * d1, p2, -q * p2 + 1.5 * om * d2 - 1.5 * om * d1 * d1]

    sol = solve_ivp(
        rhs,
        (math.log(a0), math.log(a_out[-1])),
        state0,
        method="DOP853",
        t_eval=np.log(a_out),
        rtol=1e-11,
        atol=1e-300,
    )
    return sol.y


def test_d2_independent_ode_lcdm():
    a = np.array([0.01, 0.2, 1.0, 2.0])
    a0 = 1e-9
    y = _independent_growth(CLOSED, a0, [a0, a0, -3 / 7 * a0**2, -6 / 7 * a0**2], a)
    np.testing.assert_allclose(CLOSED.D2(a, normalised=False), y[2], rtol=INDEPENDENT_ODE_RTOL)
    np.testing.assert_allclose(CLOSED.f2(a), y[3] / y[2], rtol=INDEPENDENT_ODE_RTOL)


def test_radiation_meszaros_and_time():
    """Matter + radiation (flat, no Lambda): D1 = a + 2 a_eq / 3 and the exact t(a)."""
    o_r = 1e-3
    c = Cosmology(Omega_m=1.0 - o_r, Omega_lambda=0.0, h=0.7, Omega_r=o_r)
    aeq = o_r / c.Omega_m
    a = np.array([1e-6, 1e-4, aeq, 0.01, 0.5, 1.0])
    np.testing.assert_allclose(c.D1(a, normalised=False), a + 2.0 * aeq / 3.0, rtol=EXACT_RTOL)
    x = c.Omega_m * a / o_r
    sq = np.sqrt(1.0 + x)
    # g(x) = (x - 2) sqrt(1 + x) + 2, written without cancellation
    g = x * x * (x - 3.0) / ((x - 2.0) * sq - 2.0)
    t_exact = 2.0 * o_r**1.5 / (3.0 * c.Omega_m**2) * g
    np.testing.assert_allclose(c.cosmic_time(a), t_exact, rtol=EXACT_RTOL)
    # D2 from an independent integration started deep in the radiation era on the series
    # D2 ~ -(2/3) a_eq a (c_0 = 0): it must tend to -3/7 D1^2 at a >> a_eq
    a0 = 1e-6 * aeq
    y = _independent_growth(
        c, a0, [a0 + 2 * aeq / 3, a0, -2 / 3 * aeq * a0, -2 / 3 * aeq * a0], a[1:]
    )
    np.testing.assert_allclose(c.D2(a[1:], normalised=False), y[2], rtol=INDEPENDENT_ODE_RTOL)
    assert c.D2(1.0) / c.D1(1.0) ** 2 == pytest.approx(-3.0 / 7.0, rel=5 * aeq)


# ------------------------------------------------------------------ times
def test_wmap5_age_against_flat_lcdm_formula():
    om, ol = 0.26, 0.74
    h0t = 2.0 / (3.0 * math.sqrt(ol)) * math.asinh(math.sqrt(ol / om))
    assert WMAP5.age() == pytest.approx(h0t, rel=AGE_RTOL)
    a = np.array([0.01, 0.3, 0.7])
    t_a = 2.0 / (3.0 * math.sqrt(ol)) * np.arcsinh(np.sqrt(ol / om) * a**1.5)
    np.testing.assert_allclose(WMAP5.cosmic_time(a), t_a, rtol=AGE_RTOL)
    np.testing.assert_allclose(WMAP5.lookback_time(a), h0t - t_a, rtol=AGE_RTOL)
    # in Gyr: 1/H0 = Mpc / (100 h km/s)
    t_gyr = h0t * constants.MPC_CM / (72.0 * constants.KM_CM) / constants.GYR_S
    units = {"length_in_cm": constants.MPC_CM, "mass_in_g": 1.0, "velocity_in_cm_per_s": 1e5}
    t_int = WMAP5.age(units)  # internal time unit = Mpc / (km/s)
    t_unit = constants.time_unit_s(units)
    assert t_int * t_unit / constants.GYR_S == pytest.approx(t_gyr, rel=AGE_RTOL)
    assert 13.6 < t_gyr < 13.7


@pytest.mark.parametrize("cosmo", [OPEN, CLOSED], ids=["open", "closed"])
def test_nonflat_time_and_factors_against_quadrature(cosmo):
    for a in (0.05, 0.4, 1.0, 1.7):
        ref = _quad(lambda x: 1.0 / (x * cosmo.E(x)), 0.0, a)
        assert cosmo.cosmic_time(a) == pytest.approx(ref, rel=QUAD_RTOL)
    a1, a2 = 0.02, 1.3
    e = cosmo.E
    assert cosmo.drift_factor(a1, a2) == pytest.approx(
        _quad(lambda x: 1.0 / (x**3 * e(x)), a1, a2), rel=QUAD_RTOL
    )
    assert cosmo.gravkick_factor(a1, a2) == pytest.approx(
        _quad(lambda x: 1.0 / (x**2 * e(x)), a1, a2), rel=QUAD_RTOL
    )
    assert cosmo.hydrokick_factor(a1, a2, gamma=1.4) == pytest.approx(
        _quad(lambda x: 1.0 / (x ** (3 * 0.4 + 1) * e(x)), a1, a2), rel=QUAD_RTOL
    )
    # additivity and reversal; vectorised use
    m = 0.31
    assert cosmo.drift_factor(a1, a2) == pytest.approx(
        cosmo.drift_factor(a1, m) + cosmo.drift_factor(m, a2), rel=1e-13
    )
    assert cosmo.kick_factor(a2, a1) == pytest.approx(-cosmo.kick_factor(a1, a2), rel=1e-14)
    v = cosmo.drift_factor(np.full(3, a1), np.array([0.1, 0.5, a2]))
    assert v.shape == (3,) and v[2] == pytest.approx(cosmo.drift_factor(a1, a2), rel=1e-14)


# ------------------------------------------------------------------ eqs. 5-9
def test_paper_eq5_equals_canonical_drift_kick():
    """Integrate eq. 5 in a with a constant comoving force F = -grad phi (g = F / a^2) and
    compare with p(a) = p0 + F kick(a0, a), x(a) = x0 + int p da / (a^3 H) (GADGET)."""
    c = CLOSED
    a0, a1 = 0.05, 1.0
    x0, p0, force = 0.3, 0.7, -0.4
    # eq. 5 with H0 = 1: x'' + (3 + dlnH/dlna)/a x' = g / (a adot^2), adot = a E, g = F / a^2
    adot = lambda a: a * c.E(a)

    def rhs(a, s):
        _x, xp = s
        return [xp, -(3.0 + c.dlnH_dlna(a)) / a * xp + force / a**2 / (a * adot(a) ** 2)]

    xp0 = p0 / (a0**2 * adot(a0))  # p = a^2 xdot = a^2 adot x'
    sol = solve_ivp(rhs, (a0, a1), [x0, xp0], method="DOP853", rtol=1e-12, atol=1e-14)
    x_eq5, xp_eq5 = sol.y[:, -1]
    p_can = p0 + force * c.kick_factor(a0, a1)
    inner = _quad(lambda a: c.kick_factor(a0, a) / (a**3 * c.E(a)), a0, a1)
    x_can = x0 + p0 * c.drift_factor(a0, a1) + force * inner
    assert x_eq5 == pytest.approx(x_can, rel=1e-9)
    assert xp_eq5 * a1**2 * adot(a1) == pytest.approx(p_can, rel=1e-9)


def test_paper_B_and_Omega_i():
    """Eqs. 8-9 literally (a_m = 1 + z_i with z_i = 150) and 1/(a^3 B) = I(a) (eq. 6)."""
    for c in (WMAP5, OPEN, CLOSED):
        om, ol = c.Omega_m, c.Omega_lambda
        a_m = 151.0
        omega_i = 1.0 / (1.0 + ol / om / a_m**3 + (1.0 / om - 1.0 - ol / om) / a_m)
        assert c.Omega_i_paper(a_m) == pytest.approx(omega_i, rel=1e-13)
        a = np.array([1.0, 3.0, 40.0, 151.0])
        b_lit = 8 * math.pi / 3 * (1 / a + 1 / omega_i - 1 + ol / om * (a**2 - 1) / a_m**3)
        np.testing.assert_allclose(c.B_paper(a, a_m), b_lit, rtol=1e-12)
        # I(a) = (a_m/a)^3 G Om rho_c0 / adot^2, adot = a H0 E(a/a_m) (paper's a), H0 = 1,
        # G rho_c0 = 3 / (8 pi)
        i_a = (a_m / a) ** 3 * (3 * om / (8 * math.pi)) / (a * c.E(a / a_m)) ** 2
        np.testing.assert_allclose(1.0 / (a**3 * c.B_paper(a, a_m)), i_a, rtol=1e-13)
    assert WMAP5.Omega_i_paper(1.0) == pytest.approx(0.26, rel=1e-14)


# ------------------------------------------------------------------ units and constants
def test_units_and_constants():
    gadget = {
        "length_in_cm": constants.KPC_CM,
        "mass_in_g": 1.98841e43,
        "velocity_in_cm_per_s": 1e5,
    }
    # G = 43009.1 kpc (km/s)^2 / 1e10 Msun
    assert constants.gravitational_constant_internal(gadget) == pytest.approx(43009.1, rel=3e-6)
    # H0 = 0.1 h km/s/kpc, time unit kpc/(km/s)
    assert WMAP5.H0_internal(gadget) == pytest.approx(0.072, rel=1e-13)
    assert WMAP5.H0_internal(gadget, h_scaled_units=True) == pytest.approx(0.1, rel=1e-13)
    assert WMAP5.hubble_internal(0.5, gadget) == pytest.approx(0.072 * WMAP5.E(0.5), rel=1e-14)
    assert WMAP5.drift_factor(0.5, 1.0, gadget) == pytest.approx(
        WMAP5.drift_factor(0.5, 1.0) / 0.072, rel=1e-13
    )
    assert constants.PARSEC_CM == pytest.approx(3.0856775814913673e18, rel=1e-15)
    assert constants.SOLAR_MASS_G == pytest.approx(1.98841e33, rel=CONST_RTOL)
    assert constants.STEFAN_BOLTZMANN_CGS == pytest.approx(5.670374419e-5, rel=1e-9)
    assert constants.critical_density_cgs(1.0) == pytest.approx(1.87834e-29, rel=1e-5)
    with pytest.raises(ValueError):
        constants.unit_triplet((1.0, 0.0, 1.0))
