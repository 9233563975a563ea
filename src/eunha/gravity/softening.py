"""Gravitational softening: the GADGET-2 cubic-spline kernel and the PM split functions.

Conventions used throughout :mod:`eunha.gravity`
-------------------------------------------------
For a source of mass ``m`` at distance ``r`` (separation vector ``d = x_target - x_source``)

* potential      ``phi = -G m psi(r)``
* acceleration   ``a   = +G m D1(r) d``  with ``D1 = psi'(r) / r``  (so ``D1 = -1/r^3`` for Newton)

Spline softening (Springel, Yoshida & White 2001; Springel 2005, GADGET-2) replaces the point
mass by the cubic-spline density kernel of support radius ``h``.  With ``u = r/h``::

    psi(r) = W(u) / h,
        W = 14/5 - 16/3 u^2 + 48/5 u^4 - 32/5 u^5                      0   <= u < 1/2
        W = 16/5 - 1/(15u) - 32/3 u^2 + 16 u^3 - 48/5 u^4 + 32/15 u^5  1/2 <= u < 1
        W = 1/u                                                         u >= 1

    -D1(r) = g(r) = K(u) / h^3,
        K = 32/3 - 192/5 u^2 + 32 u^3                                  0   <= u < 1/2
        K = 64/3 - 48 u + 192/5 u^2 - 32/3 u^3 - 1/(15 u^3)            1/2 <= u < 1
        K = 1/u^3                                                       u >= 1

The force is exactly Newtonian for ``r >= h``.  The *Plummer-equivalent* softening ``eps`` is
defined, as in GADGET, by equal potential depth at ``r = 0``: ``psi(0) = 2.8/h = 1/eps``, so

    **h = 2.8 eps**.

All public functions of :mod:`eunha.gravity` take the Plummer-equivalent ``eps``; a pair ``(i, j)``
is softened with ``h_ij = max(h_i, h_j)`` (symmetric, so pair forces are antisymmetric).
``eps = 0`` gives pure Newtonian gravity; then coincident particles exert no force on each other
(the pair is skipped, no NaN).

PM split (Bagla 2002; Springel 2005, eq. 21-22): the long-range part is the Newtonian potential
of a Gaussian-smoothed mass, ``psi_long = erf(r / 2 r_s) / r`` (Fourier factor ``exp(-k^2 r_s^2)``),
the short-range part is ``psi_short = psi_soft - psi_long``, which equals ``erfc(r/2r_s)/r`` beyond
the softening, with force factor ``erfc(r/2r_s) + r/(r_s sqrt(pi)) exp(-r^2/4r_s^2)`` times
Newton's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "PLUMMER_TO_SPLINE",
    "erfc_split_derivatives",
    "long_range_d1",
    "long_range_psi",
    "plummer_to_spline",
    "short_range_d1",
    "short_range_psi",
    "spline_g",
    "spline_h",
    "spline_psi",
]

#: h / eps: ratio of the spline support radius to the Plummer-equivalent softening (GADGET-2).
PLUMMER_TO_SPLINE = 2.8

_SQRT_PI = math.sqrt(math.pi)


def plummer_to_spline(eps):
    """Spline support radius ``h = 2.8 eps`` from the Plummer-equivalent softening ``eps``."""
    return PLUMMER_TO_SPLINE * np.asarray(eps, dtype=np.float64)


spline_h = plummer_to_spline


@njit(cache=True)
def spline_psi(r, h):
    """Softened ``psi(r)`` (potential is ``-G m psi``); ``1/r`` for ``r >= h``; ``0`` if ``r = h = 0``."""
    if r >= h:
        if r > 0.0:
            return 1.0 / r
        return 0.0
    u = r / h
    if u < 0.5:
        u2 = u * u
        return (2.8 - u2 * (16.0 / 3.0 - u2 * (9.6 - 6.4 * u))) / h
    return (
        3.2 - 1.0 / (15.0 * u) + u * u * (-32.0 / 3.0 + u * (16.0 - u * (9.6 - 32.0 / 15.0 * u)))
    ) / h


@njit(cache=True)
def spline_g(r, h):
    """Softened force factor ``g(r) = -psi'(r)/r`` (``1/r^3`` for ``r >= h``; ``0`` if ``r = 0, h = 0``)."""
    if r >= h:
        if r > 0.0:
            return 1.0 / (r * r * r)
        return 0.0
    u = r / h
    h3 = h * h * h
    if u < 0.5:
        return (32.0 / 3.0 + u * u * (-38.4 + 32.0 * u)) / h3
    return (64.0 / 3.0 - 48.0 * u + u * u * (38.4 - 32.0 / 3.0 * u) - 1.0 / (15.0 * u * u * u)) / h3


@njit(cache=True)
def long_range_psi(r, a):
    """Long-range ``psi_long = erf(a r)/r`` with ``a = 1/(2 r_s)`` (limit ``2a/sqrt(pi)`` at 0)."""
    x = a * r
    if x < 1e-4:
        return 2.0 * a / _SQRT_PI * (1.0 - x * x / 3.0)
    return math.erf(x) / r


@njit(cache=True)
def long_range_d1(r, a):
    """Long-range ``D1 = psi_long'/r = -(erf(ar) - 2ar/sqrt(pi) exp(-a^2 r^2)) / r^3``."""
    x = a * r
    if x < 1e-3:
        # series: erf(x) - 2x/sqrt(pi) e^{-x^2} = 2/sqrt(pi) (2x^3/3 - 2x^5/5 + ...)
        return -(2.0 / _SQRT_PI) * a * a * a * (2.0 / 3.0 - 0.4 * x * x)
    return -(math.erf(x) - 2.0 * x / _SQRT_PI * math.exp(-x * x)) / (r * r * r)


@njit(cache=True)
def short_range_psi(r, h, a):
    """Short-range ``psi_short = psi_soft(r, h) - erf(a r)/r`` (``erfc(ar)/r`` for ``r >= h``)."""
    if r >= h and r > 0.0:
        return math.erfc(a * r) / r
    return spline_psi(r, h) - long_range_psi(r, a)


@njit(cache=True)
def short_range_d1(r, h, a):
    """Short-range ``D1`` (acceleration ``G m D1 d``); ``-(erfc(ar) + 2ar/sqrt(pi) e^{-a^2r^2})/r^3``
    for ``r >= h``."""
    if r >= h and r > 0.0:
        x = a * r
        return -(math.erfc(x) + 2.0 * x / _SQRT_PI * math.exp(-x * x)) / (r * r * r)
    return -spline_g(r, h) - long_range_d1(r, a)


@njit(cache=True)
def erfc_split_derivatives(r, a):
    """Radial derivatives of ``psi = erfc(a r)/r`` for the multipole expansion.

    Returns ``(psi, D1, D2, D3)`` with ``D1 = psi'/r``, ``D2 = D1'/r``, ``D3 = D2'/r``, so that
    ``d_i psi = D1 x_i``, ``d_i d_j psi = D2 x_i x_j + D1 delta_ij`` and
    ``d_i d_j d_k psi = D3 x_i x_j x_k + D2 (delta_ij x_k + delta_ik x_j + delta_jk x_i)``.
    With ``E = 2a/sqrt(pi) exp(-a^2 r^2)`` and ``c = erfc(a r)``::

        D1 = -c/r^3 - E/r^2
        D2 = 3c/r^5 + 3E/r^4 + 2a^2 E/r^2
        D3 = -15c/r^7 - 15E/r^6 - 10a^2 E/r^4 - 4a^4 E/r^2

    ``a = 0`` gives the Newtonian values ``1/r, -1/r^3, 3/r^5, -15/r^7``.
    """
    x = a * r
    c = math.erfc(x)
    e = 2.0 * a / _SQRT_PI * math.exp(-x * x)
    ir = 1.0 / r
    ir2 = ir * ir
    a2 = a * a
    psi = c * ir
    d1 = -(c * ir + e) * ir2
    d2 = (3.0 * (c * ir + e) * ir2 + 2.0 * a2 * e) * ir2
    d3 = -((15.0 * (c * ir + e) * ir2 + 10.0 * a2 * e) * ir2 + 4.0 * a2 * a2 * e) * ir2
    return psi, d1, d2, d3
