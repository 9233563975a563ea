r"""Sedov-Taylor point explosion: the self-similar solution (Sedov 1959).

An energy :math:`E` released at :math:`t = 0` at the origin of a cold (:math:`p_0 = 0`), uniform
(:math:`\rho_0`, i.e. :math:`\omega = 0`) ideal gas drives a strong shock at

.. math::  R(t) = \xi_0 \left(\frac{E t^2}{\rho_0}\right)^{1/(j+2)},
           \qquad U = \frac{dR}{dt} = \frac{2}{j+2}\frac{R}{t},

with :math:`j` = 1, 2, 3 for planar, cylindrical, spherical geometry (``ndim``).

Formulation
-----------
The closed-form solution of Sedov (1959, ch. IV) is used in the parametric form of Kamm (2000,
LA-UR-00-6055) and Kamm & Timmes (2007, "On efficient generation of numerically robust Sedov
solutions", LA-UR-07-2849), here for :math:`\omega = 0`. With the similarity velocity
:math:`V = u t / r` as parameter, running from :math:`V_0 = 2/((j+2)\gamma)` at the centre to
:math:`V_2 = 4/((j+2)(\gamma+1))` at the shock,

.. math::
    x_1 = aV,\quad x_2 = b(cV - 1),\quad x_3 = d(1 - eV),\quad x_4 = b(1 - cV/\gamma),

    a = \tfrac{(j+2)(\gamma+1)}{4},\ b = \tfrac{\gamma+1}{\gamma-1},\ c = \tfrac{(j+2)\gamma}{2},\
    d = \tfrac{(j+2)(\gamma+1)}{(j+2)(\gamma+1) - 2[2 + j(\gamma-1)]},\
    e = \tfrac{2 + j(\gamma-1)}{2},

and the profiles relative to the post-shock values (:math:`\lambda = r/R`)

.. math::
    \lambda = x_1^{-\alpha_0} x_2^{-\alpha_2} x_3^{-\alpha_1},\quad
    \frac{u}{u_2} = x_1\lambda,\quad
    \frac{\rho}{\rho_2} = x_2^{\alpha_3} x_3^{\alpha_4} x_4^{\alpha_5},\quad
    \frac{p}{p_2} = x_1^{j\alpha_0} x_3^{\alpha_4 - 2\alpha_1} x_4^{1 + \alpha_5},

    \alpha_0 = \tfrac{2}{j+2},\ \alpha_2 = -\tfrac{\gamma-1}{2(\gamma-1)+j},\
    \alpha_1 = \tfrac{(j+2)\gamma}{2 + j(\gamma-1)}
              \left[\tfrac{2j(2-\gamma)}{\gamma(j+2)^2} - \alpha_2\right],\
    \alpha_3 = \tfrac{j}{2(\gamma-1)+j},\ \alpha_4 = \tfrac{(j+2)\alpha_1}{2-\gamma},\
    \alpha_5 = -\tfrac{2}{2-\gamma}.

Post-shock (strong-shock Rankine-Hugoniot) values: :math:`\rho_2 = \rho_0(\gamma+1)/(\gamma-1)`,
:math:`u_2 = 2U/(\gamma+1)`, :math:`p_2 = 2\rho_0 U^2/(\gamma+1)`; all :math:`x_i = 1` there.

Robust parametrisation. Near the centre :math:`x_2 \to 0` and :math:`\lambda \propto
x_2^{-\alpha_2}` with a small exponent (0.105 for :math:`\gamma = 1.4, j = 3`), so
:math:`\lambda = 10^{-3}` needs :math:`V - V_0 \sim 10^{-29}`, far below the resolution of V in
double precision. Everything is therefore parametrised by :math:`q = \ln x_2 \in (-\infty, 0]`,
:math:`V = (1 + e^q/b)/c`, and evaluated in logarithms: :math:`\ln\lambda(q)` is smooth and
strictly increasing, is inverted per point by a safeguarded Newton iteration, and the density
:math:`\propto e^{\alpha_3 q}` goes to 0 at the centre without cancellation.

Energy. :math:`E = \sigma_j\int_0^R (\tfrac12\rho u^2 + p/(\gamma-1)) r^{j-1}dr` gives
:math:`E = \alpha\,\rho_0 R^{j+2}/t^2` with

.. math::  \alpha = \frac{8\sigma_j}{(j+2)^2(\gamma^2-1)}\int_0^1
           \left(\frac{\rho}{\rho_2}\frac{u^2}{u_2^2} + \frac{p}{p_2}\right)\lambda^{j-1}d\lambda,
           \qquad \xi_0 = \alpha^{-1/(j+2)},

the integral being done in q (smooth integrand, decaying like :math:`\lambda^j` as
:math:`q \to -\infty`) by adaptive quadrature.

Conventions
-----------
* Any consistent units (E, rho0, t, r).
* :math:`\sigma_j` = 2, :math:`2\pi`, :math:`4\pi` for j = 1, 2, 3: for the planar case ``E`` is
  the total energy per unit area of the symmetric slab (both sides, x < 0 and x > 0), as in a
  1D run with the energy deposited at one point. Kamm & Timmes integrate over one side only
  (their :math:`dV = dr`), so their planar alpha is half of ours: 0.538743 per side at
  :math:`\gamma = 1.4` (they print 0.538548, 3.6e-4 lower; a direct integration of the
  similarity ODEs reproduces our value to 1e-9). For cylindrical geometry E is per unit length.
* ``r`` is the (non-negative) distance from the explosion; ``v`` is the radial velocity. Points
  with ``r <= R`` get the post-shock solution, ``r > R`` the ambient state ``(rho0, 0, 0)``.
* Valid for :math:`\gamma > 1` (and :math:`\gamma < 7` for j = 3, beyond which the solution
  leaves the "standard" family). At :math:`\gamma = 2` the exponents :math:`\alpha_4, \alpha_5`
  are singular (Kamm & Timmes' singular case :math:`\omega = j(2-\gamma)`) although the solution
  is continuous in gamma; within ``GAMMA_SINGULAR_HALFWIDTH`` of 2, alpha and the shape functions
  u/u2, rho/rho2, p/p2 of lambda are the averages of the regular ones at :math:`2 \pm` that
  half-width (error ~1e-10), combined with the exact R(t) and post-shock values.
"""

from __future__ import annotations

import functools
import logging
import math

import numpy as np
from scipy import integrate

__all__ = ["sedov_xi0", "sedov_alpha", "sedov_shock_radius", "sedov_profile"]

logger = logging.getLogger(__name__)

#: Half-width around gamma = 2 replaced by the average of the neighbouring regular solutions:
#: round-off in the cancelling exponents grows like 1e-16 / |gamma - 2|, the averaging error like
#: |gamma - 2|^2; 1e-5 balances the two at ~1e-11.
GAMMA_SINGULAR_HALFWIDTH = 1.0e-5
#: The energy integral is truncated where lambda^j has fallen below this (relative contribution).
_TAIL_CUTOFF = 1.0e-30
#: Newton tolerance on q = ln x2 when inverting lambda(q).
_Q_TOL = 1.0e-13
_NEWTON_MAXITER = 100


def _check(gamma: float, ndim: int) -> None:
    if ndim not in (1, 2, 3):
        raise ValueError(f"ndim must be 1, 2 or 3, got {ndim}")
    if not (np.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma}")
    if ndim == 3 and gamma >= 7.0:
        raise ValueError("the standard spherical Sedov solution needs gamma < 7")


@functools.lru_cache(maxsize=64)
def _coefficients(gamma: float, j: int) -> dict:
    """Constants a..e and exponents alpha_0..alpha_5 (Kamm & Timmes 2007, omega = 0)."""
    g = gamma
    a = (j + 2) * (g + 1) / 4.0
    b = (g + 1) / (g - 1)
    c = (j + 2) * g / 2.0
    d = (j + 2) * (g + 1) / ((j + 2) * (g + 1) - 2.0 * (2.0 + j * (g - 1)))
    e = (2.0 + j * (g - 1)) / 2.0
    al0 = 2.0 / (j + 2)
    al2 = -(g - 1) / (2.0 * (g - 1) + j)
    al1 = (j + 2) * g / (2.0 + j * (g - 1)) * (2.0 * j * (2.0 - g) / (g * (j + 2) ** 2) - al2)
    al3 = j / (2.0 * (g - 1) + j)
    al4 = (j + 2) * al1 / (2.0 - g)
    al5 = -2.0 / (2.0 - g)
    v0 = 2.0 / ((j + 2) * g)
    # bound on |ln(lambda) + alpha_2 q| over q <= 0 (x1, x3 monotone in V): used for brackets
    bound = abs(al0 * math.log(a * v0)) + abs(al1 * math.log(d * (1.0 - e * v0)))
    return dict(a=a, b=b, c=c, d=d, e=e, al0=al0, al1=al1, al2=al2, al3=al3, al4=al4, al5=al5,
                j=j, gamma=g, bound=bound)


def _logs(q, k):
    """ln x1, ln x3, ln x4, dV/dq, V at q = ln x2 (arrays)."""
    ex = np.exp(q)
    v = (1.0 + ex / k["b"]) / k["c"]
    dv = ex / (k["b"] * k["c"])
    lx1 = np.log(k["a"] * v)
    lx3 = np.log(k["d"] * (1.0 - k["e"] * v))
    lx4 = np.log(k["b"] * (1.0 - k["c"] * v / k["gamma"]))
    return lx1, lx3, lx4, dv, v


def _ln_lambda(q, k):
    lx1, lx3, _, dv, v = _logs(q, k)
    val = -k["al0"] * lx1 - k["al2"] * q - k["al1"] * lx3
    der = -k["al0"] * dv / v - k["al2"] + k["al1"] * k["e"] * dv / (1.0 - k["e"] * v)
    return val, der


def _ratios(q, k):
    """lambda, u/u2, rho/rho2, p/p2 as functions of q (arrays; q may be -inf)."""
    lx1, lx3, lx4, _, _ = _logs(q, k)
    j = k["j"]
    with np.errstate(invalid="ignore"):
        ln_lam = -k["al0"] * lx1 - k["al2"] * q - k["al1"] * lx3
        ln_g = k["al3"] * q + k["al4"] * lx3 + k["al5"] * lx4
    lam = np.exp(ln_lam)
    f = np.exp(lx1) * lam
    gg = np.exp(ln_g)
    h = np.exp(j * k["al0"] * lx1 + (k["al4"] - 2.0 * k["al1"]) * lx3 + (1.0 + k["al5"]) * lx4)
    return lam, f, gg, h


def _invert_lambda(lam, k):
    """q = ln x2 such that lambda(q) = lam, for 0 < lam <= 1 (safeguarded vectorised Newton)."""
    target = np.log(lam)
    slope = -k["al2"]  # > 0: ln(lambda) = slope * q + O(bound)
    lo = (target - k["bound"]) / slope - 1.0
    hi = np.minimum((target + k["bound"]) / slope + 1.0, 0.0)
    q = np.clip(target / slope, lo, hi)
    active = np.ones(q.shape, dtype=bool)
    for _ in range(_NEWTON_MAXITER):
        val, der = _ln_lambda(q[active], k)
        res = val - target[active]
        qa, la, ha = q[active], lo[active], hi[active]
        la = np.where(res < 0.0, qa, la)
        ha = np.where(res > 0.0, qa, ha)
        step = res / der
        q_new = qa - step
        outside = ~((q_new >= la) & (q_new <= ha))
        q_new = np.where(outside, 0.5 * (la + ha), q_new)
        done = (np.abs(q_new - qa) <= _Q_TOL * (1.0 + np.abs(qa))) | (res == 0.0)
        q[active], lo[active], hi[active] = q_new, la, ha
        idx = np.flatnonzero(active)
        active[idx[done]] = False
        if not active.any():
            break
    else:
        raise RuntimeError("inversion of lambda(V) did not converge")
    return q


def _sigma(j: int) -> float:
    return {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}[j]


def _alpha_regular(gamma: float, j: int) -> float:
    k = _coefficients(gamma, j)
    q_min = math.log(_TAIL_CUTOFF) / (j * -k["al2"]) - k["bound"] / -k["al2"]

    def integrand(q):
        lam, f, gg, h = _ratios(np.array([q]), k)
        _, der = _ln_lambda(np.array([q]), k)
        return float(((gg * f * f + h) * lam**j * der)[0])

    val, err = integrate.quad(integrand, q_min, 0.0, epsabs=0.0, epsrel=1e-13, limit=500)
    logger.debug("Sedov energy integral j=%d gamma=%g: %.15g (+- %.1e)", j, gamma, val, err)
    return 8.0 * _sigma(j) * val / ((j + 2) ** 2 * (gamma**2 - 1.0))


@functools.lru_cache(maxsize=64)
def sedov_alpha(gamma: float, ndim: int = 3) -> float:
    r"""Energy constant :math:`\alpha` with :math:`E = \alpha \rho_0 R^{j+2} / t^2`.

    Computed by integrating the self-similar profile (see the module docstring); not tabulated.

    Parameters
    ----------
    gamma : float
        Adiabatic index (> 1; < 7 for ndim = 3).
    ndim : int
        j = 1 (planar, E per unit area of the whole slab), 2 (cylindrical, E per unit length),
        3 (spherical).

    Returns
    -------
    float
        Dimensionless alpha, e.g. 0.851072 for gamma = 1.4, ndim = 3 (Kamm & Timmes 2007).
    """
    gamma = float(gamma)
    _check(gamma, ndim)
    if abs(gamma - 2.0) < GAMMA_SINGULAR_HALFWIDTH:
        w = GAMMA_SINGULAR_HALFWIDTH
        return 0.5 * (_alpha_regular(2.0 - w, ndim) + _alpha_regular(2.0 + w, ndim))
    return _alpha_regular(gamma, ndim)


def sedov_xi0(gamma: float, ndim: int = 3) -> float:
    r"""Dimensionless shock-radius constant :math:`\xi_0 = \alpha^{-1/(j+2)}`.

    :math:`R = \xi_0 (E t^2/\rho_0)^{1/(j+2)}`; e.g. :math:`\xi_0` = 1.15167 for gamma = 5/3 and
    1.03278 for gamma = 1.4 (spherical).

    Parameters
    ----------
    gamma : float
        Adiabatic index.
    ndim : int
        Geometry j (1, 2, 3), see :func:`sedov_alpha` for the energy convention.

    Returns
    -------
    float
    """
    return sedov_alpha(gamma, ndim) ** (-1.0 / (ndim + 2))


def sedov_shock_radius(t: float, E: float, rho0: float, gamma: float, ndim: int = 3) -> float:
    r"""Shock radius :math:`R(t) = \xi_0 (E t^2 / \rho_0)^{1/(j+2)}`.

    Parameters
    ----------
    t : float
        Time since the explosion, >= 0.
    E : float
        Explosion energy (per unit area for ndim = 1, per unit length for ndim = 2), > 0.
    rho0 : float
        Ambient density, > 0.
    gamma : float
        Adiabatic index.
    ndim : int
        Geometry j.

    Returns
    -------
    float
        R in the length unit implied by E, rho0 and t.
    """
    if not (t >= 0.0 and E > 0.0 and rho0 > 0.0):
        raise ValueError(f"need t >= 0, E > 0, rho0 > 0; got t={t}, E={E}, rho0={rho0}")
    return sedov_xi0(gamma, ndim) * (E * t * t / rho0) ** (1.0 / (ndim + 2))


def sedov_profile(
    r: np.ndarray,
    t: float,
    E: float,
    rho0: float,
    gamma: float,
    ndim: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Density, radial velocity and pressure of the Sedov-Taylor blast wave.

    Parameters
    ----------
    r : array_like
        Distances from the explosion centre, >= 0 (any shape).
    t : float
        Time since the explosion, > 0.
    E : float
        Explosion energy (see :func:`sedov_alpha` for the planar/cylindrical convention).
    rho0 : float
        Uniform ambient density; the ambient gas is cold (p0 = 0) and at rest.
    gamma : float
        Adiabatic index.
    ndim : int
        Geometry j: 1 planar, 2 cylindrical, 3 spherical.

    Returns
    -------
    rho, v, p : ndarray
        Arrays shaped like ``r``. Inside the shock (``r <= R``) the self-similar solution
        (module docstring); at ``r = R`` the strong-shock values
        :math:`\rho_2 = \rho_0(\gamma+1)/(\gamma-1)`, :math:`v_2 = 2U/(\gamma+1)`,
        :math:`p_2 = 2\rho_0U^2/(\gamma+1)`; at ``r = 0`` density and velocity are 0 and the
        pressure is finite; outside ``(rho0, 0, 0)``.
    """
    r = np.asarray(r, dtype=np.float64)
    gamma = float(gamma)
    _check(gamma, ndim)
    if not (t > 0.0):
        raise ValueError(f"t must be > 0, got {t}")
    if np.any(~np.isfinite(r)) or np.any(r < 0.0):
        raise ValueError("r must be finite and >= 0")
    j = ndim
    big_r = sedov_shock_radius(t, E, rho0, gamma, ndim)
    u_shock = 2.0 / (j + 2) * big_r / t
    rho2 = rho0 * (gamma + 1.0) / (gamma - 1.0)
    u2 = 2.0 * u_shock / (gamma + 1.0)
    p2 = 2.0 * rho0 * u_shock**2 / (gamma + 1.0)

    rho = np.full(r.shape, rho0, dtype=np.float64)
    v = np.zeros(r.shape, dtype=np.float64)
    p = np.zeros(r.shape, dtype=np.float64)
    lam = r / big_r
    inside = lam <= 1.0
    if np.any(inside):
        f, gg, h = _shape(lam[inside], gamma, j)
        rho[inside] = rho2 * gg
        v[inside] = u2 * f
        p[inside] = p2 * h
    return rho, v, p


def _shape(lam: np.ndarray, gamma: float, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u/u2, rho/rho2, p/p2 at lambda = r/R in [0, 1] (averaged across the gamma = 2 gap)."""
    if abs(gamma - 2.0) < GAMMA_SINGULAR_HALFWIDTH:
        w = GAMMA_SINGULAR_HALFWIDTH
        lo = _shape(lam, 2.0 - w, j)
        hi = _shape(lam, 2.0 + w, j)
        return tuple(0.5 * (a + b) for a, b in zip(lo, hi))  # type: ignore[return-value]
    k = _coefficients(gamma, j)
    q = np.full(lam.shape, -np.inf)
    q[lam == 1.0] = 0.0  # exactly at the shock: all x_i = 1
    mid = (lam > 0.0) & (lam < 1.0)
    if np.any(mid):
        q[mid] = _invert_lambda(lam[mid], k)
    _, f, gg, h = _ratios(q, k)
    return f, gg, h
