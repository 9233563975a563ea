r"""Exact solution of the Riemann problem for the 1D Euler equations of an ideal gas.

The solver follows the construction of Toro, *Riemann Solvers and Numerical Methods for Fluid
Dynamics* (3rd ed., Springer 2009), chapter 4; equation numbers below refer to that chapter.

Problem
-------
The 1D Euler equations for :math:`(\rho, u, p)` with the ideal-gas equation of state
:math:`e = p / ((\gamma - 1)\rho)` are solved for the initial data

.. math::  (\rho, u, p)(x, 0) = (\rho_L, u_L, p_L)  \text{ for } x < x_0, \qquad
           (\rho_R, u_R, p_R) \text{ for } x \ge x_0 .

The solution is self-similar in :math:`\xi = (x - x_0)/t`: a left wave (shock or rarefaction), a
contact discontinuity moving with :math:`u_*` and a right wave, separating the star region of
uniform pressure :math:`p_*` and velocity :math:`u_*` (with densities :math:`\rho_{*L}`,
:math:`\rho_{*R}`).

Method
------
* :math:`p_*` is the root of the pressure function (Toro eq. 4.5)
  :math:`f(p) = f_L(p) + f_R(p) + (u_R - u_L) = 0`, with :math:`f_K` of eq. 4.6-4.7
  (shock branch for :math:`p > p_K`, rarefaction branch for :math:`p \le p_K`), found by
  Newton-Raphson (eq. 4.43) from the adaptive initial guess of section 4.3.2 / 9.5.1 (PVRS,
  two-rarefaction or two-shock estimate), stopped on the relative change (eq. 4.44). Because
  :math:`f` is monotone and concave, Newton from a point at or below the root never overshoots;
  every iterate is kept positive and the root is additionally bracketed, so the iteration cannot
  diverge.
* :math:`u_* = \tfrac12 (u_L + u_R) + \tfrac12 [f_R(p_*) - f_L(p_*)]` (eq. 4.9).
* The wave pattern is sampled as in section 4.5 (eqs. 4.50-4.56, figures 4.14-4.15).
* Vacuum (section 4.6): a vacuum initial state (``rho == 0`` and ``p == 0`` on one side,
  sections 4.6.1-4.6.2) and the generation of vacuum when the pressure positivity condition
  :math:`(\Delta u)_{\rm crit} = 2(a_L + a_R)/(\gamma - 1) > u_R - u_L` (eq. 4.40) fails
  (section 4.6.3) are sampled exactly by :func:`sample`. :func:`solve_star_state` has no star
  state to return in those cases and raises :class:`VacuumError`.

Conventions
-----------
* Any consistent units; :math:`\gamma > 1`.
* At :math:`t = 0` the initial data are returned (left state for ``x < x0``).
* A point exactly on a discontinuity gets the state on its right (right-continuous convention).
* Inside a vacuum region :math:`\rho = p = 0` and the velocity, which is undefined there, is
  returned as 0.
* :func:`riemann_profile` and :func:`periodic_double_riemann` take the states as
  ``(rho, P, v)`` tuples, the order used by the EUNHA paper (section 6.1); :func:`sample` and
  :func:`solve_star_state` take them as ``rho, u, p`` in Toro's order.
"""

from __future__ import annotations

import logging
import math

import numpy as np

__all__ = [
    "VacuumError",
    "solve_star_state",
    "wave_speed_bounds",
    "sample",
    "riemann_profile",
    "periodic_double_riemann",
]

logger = logging.getLogger(__name__)

#: Relative-change tolerance on p in the Newton iteration (Toro eq. 4.44); close to round-off.
NEWTON_TOL = 1.0e-14
#: Maximum number of Newton iterations (convergence is quadratic; 20-30 is typical from far away).
NEWTON_MAXITER = 200


class VacuumError(ValueError):
    """The Riemann problem has no star state: a vacuum is present or generated (Toro 4.6)."""


# ------------------------------------------------------------------------------------------
# checks and the pressure function
# ------------------------------------------------------------------------------------------
def _check_state(rho: float, p: float, side: str) -> bool:
    """Validate one state; return True if it is the vacuum state (rho == p == 0)."""
    if not (np.isfinite(rho) and np.isfinite(p)):
        raise ValueError(f"{side} state must be finite, got rho={rho}, p={p}")
    if rho == 0.0 and p == 0.0:
        return True
    if rho <= 0.0 or p <= 0.0:
        raise ValueError(
            f"{side} state must have rho > 0 and p > 0 (or rho = p = 0 for vacuum), "
            f"got rho={rho}, p={p}"
        )
    return False


def _check_gamma(gamma: float) -> None:
    if not (np.isfinite(gamma) and gamma > 1.0):
        raise ValueError(f"gamma must be > 1, got {gamma}")


def _f_and_df(p: float, rho_k: float, p_k: float, a_k: float, gamma: float) -> tuple[float, float]:
    r"""Toro's :math:`f_K(p)` and :math:`f_K'(p)` (eqs. 4.6, 4.7 and 4.37).

    Shock branch (:math:`p > p_K`):
    :math:`f_K = (p - p_K)\sqrt{A_K/(p + B_K)}`, :math:`A_K = 2/((\gamma+1)\rho_K)`,
    :math:`B_K = p_K(\gamma-1)/(\gamma+1)`.
    Rarefaction branch (:math:`p \le p_K`):
    :math:`f_K = \frac{2 a_K}{\gamma-1}\left[(p/p_K)^{(\gamma-1)/(2\gamma)} - 1\right]`.
    """
    if p > p_k:
        a_coef = 2.0 / ((gamma + 1.0) * rho_k)
        b_coef = p_k * (gamma - 1.0) / (gamma + 1.0)
        q = math.sqrt(a_coef / (p + b_coef))
        f = (p - p_k) * q
        df = q * (1.0 - 0.5 * (p - p_k) / (p + b_coef))
    else:
        z = (gamma - 1.0) / (2.0 * gamma)
        pr = p / p_k
        f = 2.0 * a_k / (gamma - 1.0) * (pr**z - 1.0)
        df = pr ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho_k * a_k)
    return f, df


def _initial_guess(rho_l, u_l, p_l, a_l, rho_r, u_r, p_r, a_r, gamma) -> float:
    """Adaptive initial guess for p* (Toro section 9.5.1, eqs. 4.46-4.48 and 9.28-9.31).

    PVRS estimate when it is safely between p_L and p_R and the pressure ratio is small,
    otherwise the two-rarefaction (p* below both) or two-shock (p* above) estimate.
    """
    p_min, p_max = min(p_l, p_r), max(p_l, p_r)
    # PVRS, eq. 9.28: p = (p_L + p_R)/2 - (u_R - u_L) rho_bar a_bar / 2 with arithmetic means
    p_pv = max(0.0, 0.5 * (p_l + p_r) - 0.125 * (u_r - u_l) * (rho_l + rho_r) * (a_l + a_r))
    if p_max / p_min <= 2.0 and p_min <= p_pv <= p_max:
        return p_pv
    if p_pv < p_min:
        # two-rarefaction approximation, eq. 4.46
        z = (gamma - 1.0) / (2.0 * gamma)
        num = a_l + a_r - 0.5 * (gamma - 1.0) * (u_r - u_l)
        den = a_l / p_l**z + a_r / p_r**z
        return (num / den) ** (1.0 / z)
    # two-shock approximation, eq. 4.48, evaluated at the PVRS pressure
    g_l = math.sqrt((2.0 / ((gamma + 1.0) * rho_l)) / (p_pv + (gamma - 1.0) / (gamma + 1.0) * p_l))
    g_r = math.sqrt((2.0 / ((gamma + 1.0) * rho_r)) / (p_pv + (gamma - 1.0) / (gamma + 1.0) * p_r))
    return (g_l * p_l + g_r * p_r - (u_r - u_l)) / (g_l + g_r)


def solve_star_state(
    rho_l: float,
    u_l: float,
    p_l: float,
    rho_r: float,
    u_r: float,
    p_r: float,
    gamma: float,
) -> tuple[float, float]:
    r"""Pressure and velocity of the star region (Toro sections 4.2-4.3).

    Solves :math:`f(p_*) = f_L(p_*) + f_R(p_*) + u_R - u_L = 0` (eq. 4.5) by Newton-Raphson
    (eq. 4.43) and returns :math:`u_*` from eq. 4.9.

    Parameters
    ----------
    rho_l, u_l, p_l : float
        Left state: density, velocity, pressure (any consistent units).
    rho_r, u_r, p_r : float
        Right state.
    gamma : float
        Adiabatic index, > 1.

    Returns
    -------
    p_star, u_star : float
        Star-region pressure and velocity, same units as the input.

    Raises
    ------
    VacuumError
        If either state is vacuum (``rho = p = 0``) or the pressure positivity condition
        :math:`2(a_L + a_R)/(\gamma-1) > u_R - u_L` (eq. 4.40) fails, so that vacuum is generated
        and no star state exists. :func:`sample` handles these cases.
    ValueError
        For a non-physical state (negative density or pressure, or only one of them zero)
        or gamma <= 1.
    RuntimeError
        If Newton's method did not converge (not expected for valid input).
    """
    _check_gamma(gamma)
    vac_l = _check_state(rho_l, p_l, "left")
    vac_r = _check_state(rho_r, p_r, "right")
    if vac_l or vac_r:
        raise VacuumError("a vacuum initial state has no star region (Toro section 4.6)")
    a_l = math.sqrt(gamma * p_l / rho_l)
    a_r = math.sqrt(gamma * p_r / rho_r)
    du = u_r - u_l
    du_crit = 2.0 * (a_l + a_r) / (gamma - 1.0)
    if du_crit <= du:
        raise VacuumError(
            f"pressure positivity condition (Toro eq. 4.40) fails: (du)_crit = {du_crit:.6g} <= "
            f"u_R - u_L = {du:.6g}; vacuum is generated between the two rarefactions"
        )

    def func(p: float) -> tuple[float, float]:
        fl, dfl = _f_and_df(p, rho_l, p_l, a_l, gamma)
        fr, dfr = _f_and_df(p, rho_r, p_r, a_r, gamma)
        return fl + fr + du, dfl + dfr

    # f is monotone increasing and concave with f(0) = du - du_crit < 0 (Toro 4.3.1), so the
    # root is unique and Newton iterates never overshoot it. Keep a bracket lo < p* < hi and
    # bisect whenever a Newton step leaves it (e.g. would make p negative).
    lo, hi = 0.0, math.inf
    p = max(_initial_guess(rho_l, u_l, p_l, a_l, rho_r, u_r, p_r, a_r, gamma), 1e-300)
    converged = False
    it = 0
    for it in range(NEWTON_MAXITER):
        f, df = func(p)
        if f == 0.0:
            converged = True
            break
        if f < 0.0:
            lo = max(lo, p)
        else:
            hi = min(hi, p)
        p_new = p - f / df
        if not (lo < p_new < hi):
            p_new = 0.5 * (lo + hi) if math.isfinite(hi) else 2.0 * p
        change = 2.0 * abs(p_new - p) / (p_new + p)  # eq. 4.44
        p = p_new
        if change < NEWTON_TOL:
            converged = True
            break
    if not converged:
        raise RuntimeError(f"Newton iteration for p* did not converge in {NEWTON_MAXITER} steps")
    logger.debug("p* = %.15g after %d Newton iterations", p, it + 1)
    fl, _ = _f_and_df(p, rho_l, p_l, a_l, gamma)
    fr, _ = _f_and_df(p, rho_r, p_r, a_r, gamma)
    u_star = 0.5 * (u_l + u_r) + 0.5 * (fr - fl)
    return p, u_star


# ------------------------------------------------------------------------------------------
# wave pattern
# ------------------------------------------------------------------------------------------
def _pattern(rho_l, u_l, p_l, rho_r, u_r, p_r, gamma) -> dict:
    """Classify the solution and collect wave speeds and star states (all plain floats)."""
    _check_gamma(gamma)
    vac_l = _check_state(rho_l, p_l, "left")
    vac_r = _check_state(rho_r, p_r, "right")
    if vac_l and vac_r:
        return {"kind": "all_vacuum"}
    a_l = math.sqrt(gamma * p_l / rho_l) if not vac_l else 0.0
    a_r = math.sqrt(gamma * p_r / rho_r) if not vac_r else 0.0
    g1 = gamma - 1.0
    if vac_r:  # Toro 4.6.1: left rarefaction into a right vacuum
        return {"kind": "right_vacuum", "head_l": u_l - a_l, "front_l": u_l + 2.0 * a_l / g1,
                "a_l": a_l, "a_r": a_r}
    if vac_l:  # Toro 4.6.2: right rarefaction into a left vacuum
        return {"kind": "left_vacuum", "head_r": u_r + a_r, "front_r": u_r - 2.0 * a_r / g1,
                "a_l": a_l, "a_r": a_r}
    if 2.0 * (a_l + a_r) / g1 <= u_r - u_l:  # eq. 4.40 fails: generated vacuum, Toro 4.6.3
        return {"kind": "generated_vacuum", "head_l": u_l - a_l, "front_l": u_l + 2.0 * a_l / g1,
                "head_r": u_r + a_r, "front_r": u_r - 2.0 * a_r / g1, "a_l": a_l, "a_r": a_r}
    p_s, u_s = solve_star_state(rho_l, u_l, p_l, rho_r, u_r, p_r, gamma)
    out = {"kind": "star", "p_star": p_s, "u_star": u_s, "a_l": a_l, "a_r": a_r}
    gr = g1 / (gamma + 1.0)
    # left wave
    if p_s > p_l:  # shock: eqs. 4.50 and 4.52
        ratio = p_s / p_l
        out["shock_l"] = True
        out["rho_sl"] = rho_l * (ratio + gr) / (gr * ratio + 1.0)
        s = u_l - a_l * math.sqrt((gamma + 1.0) / (2.0 * gamma) * ratio + g1 / (2.0 * gamma))
        out["s_l"] = out["head_l"] = out["tail_l"] = s
    else:  # rarefaction: eqs. 4.53-4.55
        out["shock_l"] = False
        out["rho_sl"] = rho_l * (p_s / p_l) ** (1.0 / gamma)
        a_sl = a_l * (p_s / p_l) ** (g1 / (2.0 * gamma))
        out["head_l"] = u_l - a_l
        out["tail_l"] = u_s - a_sl
    # right wave
    if p_s > p_r:  # shock: eqs. 4.57 and 4.59
        ratio = p_s / p_r
        out["shock_r"] = True
        out["rho_sr"] = rho_r * (ratio + gr) / (gr * ratio + 1.0)
        s = u_r + a_r * math.sqrt((gamma + 1.0) / (2.0 * gamma) * ratio + g1 / (2.0 * gamma))
        out["s_r"] = out["head_r"] = out["tail_r"] = s
    else:  # rarefaction: eqs. 4.60-4.62
        out["shock_r"] = False
        out["rho_sr"] = rho_r * (p_s / p_r) ** (1.0 / gamma)
        a_sr = a_r * (p_s / p_r) ** (g1 / (2.0 * gamma))
        out["head_r"] = u_r + a_r
        out["tail_r"] = u_s + a_sr
    return out


def wave_speed_bounds(
    rho_l: float,
    u_l: float,
    p_l: float,
    rho_r: float,
    u_r: float,
    p_r: float,
    gamma: float,
) -> tuple[float, float]:
    """Slowest and fastest signal speeds of the Riemann fan.

    Outside ``s_min * t <= x - x0 <= s_max * t`` the solution equals the initial data. The speeds
    are the left shock speed S_L (Toro eq. 4.52) or left rarefaction head u_L - a_L (eq. 4.55)
    and the right shock speed S_R (eq. 4.59) or right rarefaction head u_R + a_R (eq. 4.62);
    with a vacuum initial state the vacuum front speed u_K -/+ 2 a_K/(gamma-1) (Toro 4.6)
    bounds that side.

    Returns
    -------
    s_min, s_max : float
        Same units as the velocities. For two vacuum states both are 0.
    """
    w = _pattern(rho_l, u_l, p_l, rho_r, u_r, p_r, gamma)
    kind = w["kind"]
    if kind == "all_vacuum":
        return 0.0, 0.0
    if kind == "right_vacuum":
        return w["head_l"], w["front_l"]
    if kind == "left_vacuum":
        return w["front_r"], w["head_r"]
    return w["head_l"], w["head_r"]


def _fan_left(xi, rho_k, u_k, p_k, a_k, gamma):
    """State inside a left rarefaction fan at x/t = xi (Toro eq. 4.56)."""
    g1 = gamma - 1.0
    base = 2.0 / (gamma + 1.0) + g1 / ((gamma + 1.0) * a_k) * (u_k - xi)
    base = np.maximum(base, 0.0)
    rho = rho_k * base ** (2.0 / g1)
    u = 2.0 / (gamma + 1.0) * (a_k + 0.5 * g1 * u_k + xi)
    p = p_k * base ** (2.0 * gamma / g1)
    return rho, u, p


def _fan_right(xi, rho_k, u_k, p_k, a_k, gamma):
    """State inside a right rarefaction fan at x/t = xi (Toro eq. 4.63)."""
    g1 = gamma - 1.0
    base = 2.0 / (gamma + 1.0) - g1 / ((gamma + 1.0) * a_k) * (u_k - xi)
    base = np.maximum(base, 0.0)
    rho = rho_k * base ** (2.0 / g1)
    u = 2.0 / (gamma + 1.0) * (-a_k + 0.5 * g1 * u_k + xi)
    p = p_k * base ** (2.0 * gamma / g1)
    return rho, u, p


def sample(
    x: np.ndarray,
    t: float,
    rho_l: float,
    u_l: float,
    p_l: float,
    rho_r: float,
    u_r: float,
    p_r: float,
    gamma: float,
    x0: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Sample the exact Riemann solution at positions ``x`` and time ``t`` (Toro section 4.5).

    Parameters
    ----------
    x : array_like
        Positions (any shape).
    t : float
        Time, >= 0. At ``t = 0`` the initial data are returned.
    rho_l, u_l, p_l, rho_r, u_r, p_r : float
        Left and right states (density, velocity, pressure). A side may be vacuum
        (``rho = p = 0``, Toro section 4.6.1-4.6.2).
    gamma : float
        Adiabatic index, > 1.
    x0 : float
        Initial position of the discontinuity.

    Returns
    -------
    rho, u, p : ndarray
        Density, velocity and pressure, arrays shaped like ``x``. In vacuum regions
        (Toro section 4.6) ``rho = p = 0`` and ``u = 0`` by convention.

    Notes
    -----
    Regions, in terms of :math:`\xi = (x - x_0)/t`: left state; left fan (eq. 4.56) between the
    head :math:`u_L - a_L` and tail :math:`u_* - a_{*L}` (eq. 4.55), or a shock at :math:`S_L`
    (eq. 4.52); left star state :math:`(\rho_{*L}, u_*, p_*)` (eqs. 4.50 or 4.53) up to the
    contact at :math:`u_*`; the mirror images on the right (eqs. 4.57-4.63).
    """
    x = np.asarray(x, dtype=np.float64)
    if not (np.isfinite(t) and t >= 0.0):
        raise ValueError(f"t must be finite and >= 0, got {t}")
    w = _pattern(rho_l, u_l, p_l, rho_r, u_r, p_r, gamma)
    rho = np.full_like(x, np.nan)  # NaN positions stay NaN
    u = np.full_like(x, np.nan)
    p = np.full_like(x, np.nan)

    def fill(mask, r, v, q):
        rho[mask] = r if np.ndim(r) == 0 else r[mask]
        u[mask] = v if np.ndim(v) == 0 else v[mask]
        p[mask] = q if np.ndim(q) == 0 else q[mask]

    if t == 0.0:
        left = x < x0
        fill(left, rho_l, u_l, p_l)
        fill(~left, rho_r, u_r, p_r)
        return rho, u, p

    kind = w["kind"]
    if kind == "all_vacuum":
        fill(np.ones(x.shape, bool), 0.0, 0.0, 0.0)
        return rho, u, p
    xi = (x - x0) / t
    a_l, a_r = w["a_l"], w["a_r"]

    if kind in ("right_vacuum", "generated_vacuum"):
        # left rarefaction running into vacuum (Toro 4.6.1): fan of eq. 4.56
        m_l = xi < w["head_l"]
        m_fan = (xi >= w["head_l"]) & (xi < w["front_l"])
        fill(m_l, rho_l, u_l, p_l)
        fr, fu, fp = _fan_left(xi, rho_l, u_l, p_l, a_l, gamma)
        fill(m_fan, fr, fu, fp)
        if kind == "right_vacuum":
            fill(xi >= w["front_l"], 0.0, 0.0, 0.0)
            return rho, u, p
        # generated vacuum (Toro 4.6.3) between the fronts S*L and S*R
        m_vac = (xi >= w["front_l"]) & (xi < w["front_r"])
        m_rfan = (xi >= w["front_r"]) & (xi < w["head_r"])
        fill(m_vac, 0.0, 0.0, 0.0)
        fr, fu, fp = _fan_right(xi, rho_r, u_r, p_r, a_r, gamma)
        fill(m_rfan, fr, fu, fp)
        fill(xi >= w["head_r"], rho_r, u_r, p_r)
        return rho, u, p

    if kind == "left_vacuum":  # Toro 4.6.2
        fill(xi < w["front_r"], 0.0, 0.0, 0.0)
        m_rfan = (xi >= w["front_r"]) & (xi < w["head_r"])
        fr, fu, fp = _fan_right(xi, rho_r, u_r, p_r, a_r, gamma)
        fill(m_rfan, fr, fu, fp)
        fill(xi >= w["head_r"], rho_r, u_r, p_r)
        return rho, u, p

    # full wave pattern with a star region (figures 4.14 and 4.15)
    p_s, u_s = w["p_star"], w["u_star"]
    left_of_contact = xi < u_s
    # left side
    m = left_of_contact & (xi < w["head_l"])
    fill(m, rho_l, u_l, p_l)
    if not w["shock_l"]:
        m = left_of_contact & (xi >= w["head_l"]) & (xi < w["tail_l"])
        fr, fu, fp = _fan_left(xi, rho_l, u_l, p_l, a_l, gamma)
        fill(m, fr, fu, fp)
    m = left_of_contact & (xi >= w["tail_l"])
    fill(m, w["rho_sl"], u_s, p_s)
    # right side
    right_of_contact = ~left_of_contact
    m = right_of_contact & (xi < w["tail_r"])
    fill(m, w["rho_sr"], u_s, p_s)
    if not w["shock_r"]:
        m = right_of_contact & (xi >= w["tail_r"]) & (xi < w["head_r"])
        fr, fu, fp = _fan_right(xi, rho_r, u_r, p_r, a_r, gamma)
        fill(m, fr, fu, fp)
    m = right_of_contact & (xi >= w["head_r"])
    fill(m, rho_r, u_r, p_r)
    return rho, u, p


def riemann_profile(
    x: np.ndarray,
    t: float,
    left: tuple[float, float, float],
    right: tuple[float, float, float],
    gamma: float,
    x0: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact Riemann solution with the states given as ``(rho, P, v)`` tuples.

    Thin wrapper of :func:`sample` using the order of the EUNHA paper (section 6.1,
    "(rho, P, v) = (1, 1, 0)_L and (0.125, 0.1, 0)_R").

    Parameters
    ----------
    x : array_like
        Positions.
    t : float
        Time, >= 0.
    left, right : tuple of 3 floats
        ``(rho, P, v)``: density, pressure, velocity of the left (``x < x0``) and right state.
    gamma : float
        Adiabatic index.
    x0 : float
        Initial position of the discontinuity.

    Returns
    -------
    rho, u, p : ndarray
        Density, velocity, pressure (note: returned in the order rho, v, P), shaped like ``x``.
    """
    rho_l, p_l, u_l = (float(v) for v in left)
    rho_r, p_r, u_r = (float(v) for v in right)
    return sample(x, t, rho_l, u_l, p_l, rho_r, u_r, p_r, gamma, x0=x0)


def periodic_double_riemann(
    x: np.ndarray,
    t: float,
    left: tuple[float, float, float],
    right: tuple[float, float, float],
    gamma: float,
    x_disc: tuple[float, float] = (0.0, 1.0),
    box: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Exact solution of the periodic shock tube with two discontinuities.

    Initial data in the periodic box :math:`[0, L)` (``L = box``): the ``left`` state on
    :math:`[x_a, x_b)` and the ``right`` state on :math:`[x_b, x_a + L)` (modulo L), with
    ``(x_a, x_b) = x_disc``. With the defaults (``x_disc = (0, 1)``, ``box = 2``) this is the set-up
    of our examples: left state on [0, 1), right state on [1, 2), discontinuities at x = 1
    (left | right, problem A) and at x = 0 == 2 (right | left, problem B).

    While the two wave fans do not overlap the solution is the patch of the two single Riemann
    solutions: A centred on :math:`x_b` and B (states swapped) centred on :math:`x_a`; each is
    used between gap points lying in the undisturbed regions between the fans, where both give the
    same constant state.

    Parameters
    ----------
    x : array_like
        Positions (wrapped periodically into the box; any values allowed).
    t : float
        Time, >= 0.
    left, right : tuple of 3 floats
        ``(rho, P, v)`` of the two states (paper order).
    gamma : float
        Adiabatic index.
    x_disc : (float, float)
        ``(x_a, x_b)``: where the left state starts and where it ends, ``0 < x_b - x_a < box``.
    box : float
        Period L.

    Returns
    -------
    rho, u, p : ndarray
        Density, velocity, pressure shaped like ``x``.

    Raises
    ------
    ValueError
        If at time ``t`` the fans overlap, i.e. if
        :math:`x_a + s^B_{max} t > x_b + s^A_{min} t` or
        :math:`x_b + s^A_{max} t > x_a + L + s^B_{min} t`, with the fastest signal speeds of
        :func:`wave_speed_bounds`; the single-Riemann solution is then no longer exact.
    """
    x = np.asarray(x, dtype=np.float64)
    x_a, x_b = float(x_disc[0]), float(x_disc[1])
    length_left = x_b - x_a
    if not (box > 0.0 and 0.0 < length_left < box):
        raise ValueError(f"need box > 0 and 0 < x_disc[1] - x_disc[0] < box, got {x_disc}, {box}")
    if not (np.isfinite(t) and t >= 0.0):
        raise ValueError(f"t must be finite and >= 0, got {t}")
    rho_l, p_l, u_l = (float(v) for v in left)
    rho_r, p_r, u_r = (float(v) for v in right)
    a_min, a_max = wave_speed_bounds(rho_l, u_l, p_l, rho_r, u_r, p_r, gamma)  # at x_b
    b_min, b_max = wave_speed_bounds(rho_r, u_r, p_r, rho_l, u_l, p_l, gamma)  # at x_a
    # coordinates s = x - x_a: B's fan [b_min t, b_max t], A's fan [Ll + a_min t, Ll + a_max t]
    gap_left_lo, gap_left_hi = b_max * t, length_left + a_min * t
    gap_right_lo, gap_right_hi = length_left + a_max * t, box + b_min * t
    if gap_left_lo > gap_left_hi or gap_right_lo > gap_right_hi:
        raise ValueError(
            f"the two Riemann fans overlap at t = {t:g} (speeds A: [{a_min:.6g}, {a_max:.6g}], "
            f"B: [{b_min:.6g}, {b_max:.6g}]); the double-Riemann solution is no longer exact"
        )
    m1 = 0.5 * (gap_left_lo + gap_left_hi)
    m2 = 0.5 * (gap_right_lo + gap_right_hi)
    origin = m2 - box  # s in [origin, m1) -> problem B, [m1, m2) -> problem A
    s = np.mod(x - x_a - origin, box) + origin
    rho = np.empty_like(x)
    u = np.empty_like(x)
    p = np.empty_like(x)
    in_b = s < m1
    if np.any(in_b):
        r_, u_, p_ = sample(s[in_b], t, rho_r, u_r, p_r, rho_l, u_l, p_l, gamma, x0=0.0)
        rho[in_b], u[in_b], p[in_b] = r_, u_, p_
    in_a = ~in_b
    if np.any(in_a):
        r_, u_, p_ = sample(s[in_a], t, rho_l, u_l, p_l, rho_r, u_r, p_r, gamma, x0=length_left)
        rho[in_a], u[in_a], p[in_a] = r_, u_, p_
    return rho, u, p
