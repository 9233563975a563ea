"""Unit tests of the gravitational softening kernel and the TreePM split functions."""

import math

import numpy as np
import pytest
import scipy.special

from eunha.gravity.softening import (
    PLUMMER_TO_SPLINE,
    erfc_split_derivatives,
    long_range_d1,
    long_range_psi,
    short_range_d1,
    short_range_psi,
    spline_g,
    spline_psi,
)
from eunha.gravity.treepm import short_range_polys

# Polynomial pieces are evaluated in double precision: continuity holds to round-off.
CONTINUITY_TOL = 1e-12
# Central finite differences with step 1e-5 of smooth functions: truncation ~1e-10 relative.
FD_TOL = 1e-6
# The Chebyshev fits of degree 18 are accurate to 1.2e-7 absolute (see short_range_polys).
POLY_TOL = 2e-7


def test_plummer_equivalence():
    """psi(0) = 2.8 / h = 1 / eps: the Plummer-equivalent definition of GADGET."""
    eps = 0.37
    h = PLUMMER_TO_SPLINE * eps
    assert PLUMMER_TO_SPLINE == 2.8
    assert spline_psi(0.0, h) == pytest.approx(1.0 / eps, rel=1e-14)


@pytest.mark.parametrize("u", [0.5, 1.0])
def test_kernel_continuity(u):
    h = 1.3
    r = u * h
    for f in (spline_psi, spline_g):
        lo = f(r * (1 - 1e-13), h)
        hi = f(r * (1 + 1e-13), h)
        assert abs(lo - hi) <= CONTINUITY_TOL * abs(hi)


def test_newtonian_beyond_h_and_force_is_gradient():
    h = 0.8
    for r in (0.8, 1.0, 3.0):
        assert spline_psi(r, h) == pytest.approx(1.0 / r, rel=1e-15)
        assert spline_g(r, h) == pytest.approx(1.0 / r**3, rel=1e-15)
    # g = -psi'(r) / r everywhere
    d = 1e-5
    for r in np.linspace(0.05, 1.2, 23):
        dpsi = (spline_psi(r + d, h) - spline_psi(r - d, h)) / (2 * d)
        assert -dpsi / r == pytest.approx(spline_g(r, h), rel=FD_TOL)


def test_softened_force_is_finite_and_bounded():
    """The softened force never exceeds the Newtonian one and vanishes at r = 0."""
    h = 1.0
    r = np.linspace(1e-6, 2.0, 500)
    g = np.array([spline_g(x, h) for x in r])
    assert np.all(np.isfinite(g))
    assert np.all(g * r <= 1.0 / r**2 * (1 + 1e-12))
    assert spline_g(0.0, 0.0) == 0.0 and spline_psi(0.0, 0.0) == 0.0


def test_split_sums_to_softened_kernel():
    """psi_short + psi_long = psi_soft and the same for the force, inside and beyond h."""
    h, rs = 0.3, 0.2
    a = 0.5 / rs
    for r in (1e-7, 0.05, 0.2, 0.29, 0.31, 0.9, 2.0):
        assert short_range_psi(r, h, a) + long_range_psi(r, a) == pytest.approx(
            spline_psi(r, h), rel=1e-12
        )
        assert short_range_d1(r, h, a) + long_range_d1(r, a) == pytest.approx(
            -spline_g(r, h), rel=1e-9
        )
    # GADGET-2 form of the truncated force beyond the softening
    r = 0.5
    x = r / (2 * rs)
    fac = math.erfc(x) + r / (rs * math.sqrt(math.pi)) * math.exp(-x * x)
    assert -short_range_d1(r, 0.0, a) * r**3 == pytest.approx(fac, rel=1e-14)


def test_erfc_split_derivatives():
    """D1 = psi'/r, D2 = D1'/r, D3 = D2'/r by finite differences; a = 0 gives Newton."""
    a = 1.7
    d = 1e-5
    for r in (0.1, 0.5, 1.0, 2.0):

        def col(rr, k):
            return erfc_split_derivatives(rr, a)[k]

        for k in range(3):
            deriv = (col(r + d, k) - col(r - d, k)) / (2 * d) / r
            assert deriv == pytest.approx(col(r, k + 1), rel=FD_TOL)
    psi, d1, d2, d3 = erfc_split_derivatives(2.0, 0.0)
    assert (psi, d1, d2, d3) == pytest.approx((0.5, -1 / 8, 3 / 32, -15 / 128), rel=1e-15)


def test_short_range_polynomials():
    from eunha.gravity._tree_walk import _poly

    p = short_range_polys()
    x = np.linspace(0.0, 4.0, 4001)
    exact = (
        scipy.special.erfc(x),
        np.exp(-x * x),
        scipy.special.erfc(x) + 2 / math.sqrt(math.pi) * x * np.exp(-x * x),
    )
    for row in range(3):
        v = np.array([_poly(p[row], xx) for xx in x])
        assert np.abs(v - exact[row]).max() < POLY_TOL
        assert _poly(p[row], 4.5) == 0.0
