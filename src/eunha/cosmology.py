r"""Background cosmology: expansion rate, growth factors, cosmic time, drift and kick factors.

Friedmann background with matter, radiation (smooth, optional), curvature and a
cosmological constant::

    E(a)^2 = H(a)^2 / H0^2 = Omega_r a^-4 + Omega_m a^-3 + Omega_k a^-2 + Omega_lambda,
    Omega_k = 1 - Omega_m - Omega_r - Omega_lambda        (non-flat models allowed).

``a`` is the ordinary scale factor, ``a = 1`` today.  The paper's scale factor (section 2) is
``a_paper = a_m * a`` with ``a_m`` its value today; the functions :meth:`Cosmology.B_paper`
and :meth:`Cosmology.Omega_i_paper` take ``a_paper`` and ``a_m``.

Units
-----
Dimensionless functions (``E``, growth factors, ``Omega_m(a)``) need no units.  ``H(a)`` is in
km/s/Mpc.  Time-like results (cosmic time, drift and kick factors) are in units of ``1/H0``
unless a unit system is passed as ``units=``: any object with ``length_in_cm``, ``mass_in_g``
and ``velocity_in_cm_per_s`` (the parameter file's ``Units`` section, the GADGET convention),
a mapping with these keys or a 3-tuple.  The internal time unit is ``length / velocity`` and
``H0_internal = H0[s^-1] * length_in_cm / velocity_in_cm_per_s``.  With ``h_scaled_units=True``
the unit system is taken to be written in ``h``-scaled units (lengths in e.g. Mpc/h with
``length_in_cm`` the value of the unscaled unit, GADGET's habit); then ``H0 = 100`` km/s/Mpc
and the internal time unit is really ``length_in_cm / (h velocity_in_cm_per_s)`` seconds
(e.g. 0.978/h Gyr for kpc/h and km/s).  Newton's constant in internal units is :func:`eunha.constants.gravitational_constant_internal`.

Comoving equations of motion: the paper's eqs. 5-8 and GADGET's drift/kick factors
-----------------------------------------------------------------------------------
Let ``x`` be the comoving position, ``r = a x`` (``a_m = 1``), and ``g = a_r - (a''/a) r``
(dots are ``d/dt``) the physical *peculiar* acceleration, the right-hand side of eq. 5 apart
from ``a_m / (a adot^2 l_b)``.  GADGET uses the canonical momentum ``p = a^2 xdot`` and the
comoving peculiar potential ``phi`` (``phi = G m / |x|``-like; the physical one is ``phi / a``)
with ``g = -grad_x phi / a^2``; Hamilton's equations are::

    dx/dt = p / a^2,    dp/dt = -grad_x phi / a = a g.                                  (G)

Write both with ``d/dt = adot d/da`` and primes for ``d/da``: ``xdot = adot x'`` and
``d(a^2 xdot)/dt = adot d(a^2 adot x')/da = a^2 adot^2 x'' + (2 a adot^2 + a^2 addot) x'``.
The second equation of (G) divided by ``a^2 adot^2`` is::

    x'' + [(2 adot^2 + a addot) / (a adot^2)] x' = g / (a adot^2),

which is the paper's eq. 5 (with ``x = (l_b / a_m) x_s`` and ``a_m = 1``; ``a_m != 1`` only
rescales ``a``).  Eq. 5 is therefore ``d(a^2 adot x')/da = a g / adot``, i.e. ``dp/da = a g /
adot`` with ``p = a^2 adot x' = a^2 xdot``: integrating eq. 5 in ``a`` is integrating (G) in
``a``.  Over a step with ``p`` (resp. ``grad phi``) held fixed, (G) gives GADGET's factors::

    x(a2) - x(a1) = p * int_{t1}^{t2} dt / a^2 = p * int_{a1}^{a2} da / (a^3 H)       (drift)
    p(a2) - p(a1) = -grad phi * int dt / a    = -grad phi * int da / (a^2 H)          (kick)

The gravity prefactor of eq. 7, ``1 / (a^3 B(a)) = I(a) = (a_m/a)^3 G Omega_m rho_c0 / adot^2``,
is the same ``1 / adot^2`` factor (eq. 6): with ``adot = a H`` and ``rho_c0 = 3 H0^2 / (8 pi
G)``, ``B(a) = (8 pi / 3) a^2 E^2(a / a_m) / (Omega_m a_m^3)``, which for ``Omega_r = 0`` is
eq. 8 with the ``Omega_i`` of eq. 9 (``Omega_i`` is ``Omega_m`` at ``a_paper = 1``).

Hydrodynamics (entropy SPH with comoving density ``rho_c = a^3 rho`` and comoving pressure
``P_c = A rho_c^gamma``): the physical acceleration ``-grad_r P / rho = -a^{-1} a^{-3(gamma-1)}
grad_x P_c / rho_c``, so ``dp/dt = a g = -a^{-3(gamma-1)} grad_x P_c / rho_c`` and the hydro
kick factor is ``int da / (a^{3(gamma-1)+1} H)`` (GADGET-2's ``get_hydrokick_factor``; for
``gamma = 5/3`` it equals the drift factor).  The entropy ``A`` needs no factor.  The peculiar
velocity is ``v = a xdot = p / a``; GADGET snapshots store ``p / a^{3/2}``.

Growth factors and the 2LPT sign convention
-------------------------------------------
Linear growth (pressureless matter; radiation, if any, is smooth) in ``ln a``::

    D'' + (2 + dlnH/dlna) D' - (3/2) Omega_m(a) D = S,       ' = d/dlna,
    S = 0 for D1,    S = -(3/2) Omega_m(a) D1^2 for D2,

the ``D2`` equation of Bouchet et al. (1995) and Scoccimarro (1998).  Solved with
``solve_ivp`` (DOP853, rtol 1e-12) from ``a_start`` (1e-7, or 1e-4 ``a_eq`` with radiation),
started on the growing mode (``D1 = a``, ``D2 = -3/7 a^2`` in matter domination, with their
first-order curvature corrections; with radiation the exact matter+radiation solution ``D1 = a + 2 a_eq / 3`` of Meszaros and the
power series of ``D2`` in ``a / a_eq`` that vanishes as ``a -> 0``), tabulated on a fine
``ln a`` grid and evaluated by cubic Hermite interpolation with the exact derivatives.
Unnormalised ``D1 -> a`` at early times (matter domination); normalised ``D1(1) = 1``.  ``D2``
is normalised consistently: ``D2_norm = D2_unnorm / D1_unnorm(1)^2``, so that ``D2 ~ -3/7
D1^2 Omega_m(a)^(-1/143)`` in both normalisations.  ``f_i = dln D_i / dln a`` (``f2 ~ 2
Omega_m^(6/11)``).

**Sign convention** (Scoccimarro 1998; Crocce, Pueblas & Scoccimarro 2006): ``D2 < 0`` and::

    x(q, a) = q - D1(a) grad_q phi1(q) + D2(a) grad_q phi2(q),
    lap_q phi1 = delta_lin(q)       (the linear density contrast for D1 = 1),
    lap_q phi2 = mu2(phi1) = sum_{i>j} [phi1_ii phi1_jj - (phi1_ij)^2],
    a dx/dt   = a H(a) [-f1 D1 grad phi1 + f2 D2 grad phi2]          (peculiar velocity),

so that ``grad_q . Psi2 = D2 mu2(phi1)`` solves the second-order Lagrangian equation with the
source above, and the density to second order (``1/det(I + dPsi/dq) - 1``, evaluated at
the Lagrangian position ``q``) is ``delta = D1 delta_lin + D1^2 delta_lin^2 - (D1^2 + D2) mu2``.

References: Heath (1977) integral for ``D1``; Bouchet et al. 1995, A&A 296, 575; Scoccimarro
1998, MNRAS 299, 1097; Springel 2005 (GADGET-2) for canonical momenta.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from eunha.constants import HUBBLE_100_PER_S, time_unit_s

__all__ = ["Cosmology", "GrowthFactors"]

logger = logging.getLogger(__name__)

#: Largest scale factor of the tables (growth, time); beyond it a ValueError is raised.
A_MAX = 4.0
#: Earliest start of the growth integration without radiation (curvature/Lambda corrections
#: to the matter-dominated growing mode are O(a_start) and O(a_start^3) there).
_A_START = 1.0e-7
#: Start at this fraction of a_eq with radiation (the D2 series in a/a_eq converges for < 1).
_A_START_OVER_AEQ = 1.0e-4
#: Spacing of the growth/time tables in ln a (Hermite error ~ h^4/384 ~ 1e-12 relative).
_TABLE_DLNA = 4.0e-3
#: Relative tolerance of the growth ODE integration.
_ODE_RTOL = 1.0e-12
#: Gauss-Legendre points per panel and largest panel width in ln a for the time integrals.
_GL_POINTS = 10
_GL_PANEL = 0.2
#: Terms of the D2 power series in y = a/a_eq used for the start with radiation.
_D2_SERIES_TERMS = 12

_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_POINTS)


class GrowthFactors(tuple):
    """``(D1, f1, D2, f2)`` at some scale factors (a plain tuple with named fields)."""

    __slots__ = ()

    def __new__(cls, D1, f1, D2, f2):
        return super().__new__(cls, (D1, f1, D2, f2))

    D1 = property(lambda self: self[0], doc="Linear growth factor.")
    f1 = property(lambda self: self[1], doc="dln D1 / dln a.")
    D2 = property(lambda self: self[2], doc="Second-order growth factor (negative).")
    f2 = property(lambda self: self[3], doc="dln D2 / dln a.")


def _as_float_or_array(template: Any, value: np.ndarray):
    """Return a Python float when ``template`` is a scalar, else the array."""
    if np.ndim(template) == 0:
        return float(value)
    return value


@dataclass(frozen=True, kw_only=True)
class Cosmology:
    """Friedmann-Lemaitre background cosmology (see the module docstring for conventions).

    Parameters
    ----------
    Omega_m
        Total matter density parameter today (CDM + baryons).
    Omega_lambda
        Cosmological-constant density parameter today.
    h
        ``H0 = 100 h`` km/s/Mpc.
    Omega_b
        Baryon density parameter today (part of ``Omega_m``); used for particle masses.
    Omega_r
        Radiation density parameter today (smooth; default 0 as in the paper).
    sigma8, n_s
        Normalisation and spectral index of the linear power spectrum; stored for the
        initial-condition generator, not used here.

    Notes
    -----
    ``Omega_k = 1 - Omega_m - Omega_r - Omega_lambda`` is derived.  Models whose ``E^2`` is not
    positive for ``0 < a <= A_MAX`` (recollapse or bounce) are rejected.  Tables (growth and
    time) are built lazily on first use and cached on the instance.
    """

    Omega_m: float
    Omega_lambda: float
    h: float
    Omega_b: float = 0.0
    Omega_r: float = 0.0
    sigma8: float | None = None
    n_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("Omega_m", "Omega_lambda", "h", "Omega_b", "Omega_r"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
        if self.Omega_m <= 0.0:
            raise ValueError(f"Omega_m must be positive, got {self.Omega_m}")
        if self.h <= 0.0:
            raise ValueError(f"h must be positive, got {self.h}")
        if self.Omega_r < 0.0:
            raise ValueError(f"Omega_r must be >= 0, got {self.Omega_r}")
        if not 0.0 <= self.Omega_b <= self.Omega_m:
            raise ValueError(f"need 0 <= Omega_b <= Omega_m, got {self.Omega_b}")
        a = np.geomspace(1e-3, A_MAX, 2001)
        if np.any(self.E2(a) <= 0.0):
            raise ValueError("E(a)^2 <= 0 for some 0 < a <= A_MAX: no monotonic expansion")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def wmap5(cls) -> Cosmology:
        """The paper's WMAP-5 cosmology (Omega_m 0.26, Omega_L 0.74, Omega_b 0.044, h 0.72,
        sigma8 0.76, n_s 0.96)."""
        return cls(Omega_m=0.26, Omega_lambda=0.74, Omega_b=0.044, h=0.72, sigma8=0.76, n_s=0.96)

    # ------------------------------------------------------------------ expansion rate
    @property
    def Omega_k(self) -> float:
        """Curvature density parameter ``1 - Omega_m - Omega_r - Omega_lambda``."""
        return 1.0 - self.Omega_m - self.Omega_r - self.Omega_lambda

    @property
    def Omega_cdm(self) -> float:
        """Cold dark matter density parameter ``Omega_m - Omega_b``."""
        return self.Omega_m - self.Omega_b

    @property
    def H0(self) -> float:
        """Hubble constant in km/s/Mpc."""
        return 100.0 * self.h

    def E2(self, a):
        """``E(a)^2 = H^2/H0^2 = Omega_r a^-4 + Omega_m a^-3 + Omega_k a^-2 + Omega_lambda``."""
        a = np.asarray(a, dtype=np.float64)
        ia = 1.0 / a
        val = self.Omega_lambda + ia * ia * (self.Omega_k + ia * (self.Omega_m + ia * self.Omega_r))
        return _as_float_or_array(a, val)

    def E(self, a):
        """Dimensionless expansion rate ``E(a) = H(a) / H0``."""
        return _as_float_or_array(a, np.sqrt(np.asarray(self.E2(a))))

    def H(self, a):
        """Hubble rate ``H(a)`` in km/s/Mpc."""
        return _as_float_or_array(a, self.H0 * np.asarray(self.E(a)))

    def dlnH_dlna(self, a):
        """``dln H / dln a = -(4 Omega_r a^-4 + 3 Omega_m a^-3 + 2 Omega_k a^-2) / (2 E^2)``."""
        a = np.asarray(a, dtype=np.float64)
        ia = 1.0 / a
        num = ia * ia * (2.0 * self.Omega_k + ia * (3.0 * self.Omega_m + ia * 4.0 * self.Omega_r))
        return _as_float_or_array(a, -0.5 * num / np.asarray(self.E2(a)))

    def H0_internal(self, units: Any, h_scaled_units: bool = False) -> float:
        """``H0`` in inverse internal time units.

        ``H0 [s^-1] * length_in_cm / velocity_in_cm_per_s`` with ``H0 = 100 h`` km/s/Mpc, or
        ``100`` km/s/Mpc when ``h_scaled_units`` (lengths in units containing ``1/h``; e.g. for
        GADGET's Mpc/h, km/s units this gives 100).
        """
        hh = 1.0 if h_scaled_units else self.h
        return hh * HUBBLE_100_PER_S * time_unit_s(units)

    def hubble_internal(self, a, units: Any, h_scaled_units: bool = False):
        """``H(a) = H0_internal E(a)`` in inverse internal time units (see :meth:`H0_internal`)."""
        return _as_float_or_array(
            a, self.H0_internal(units, h_scaled_units) * np.asarray(self.E(a))
        )

    def hubble_time(self, units: Any | None = None, h_scaled_units: bool = False) -> float:
        """``1/H0`` in internal time units (1 when ``units`` is None)."""
        if units is None:
            return 1.0
        return 1.0 / self.H0_internal(units, h_scaled_units)

    # density parameters at a
    def Omega_m_of_a(self, a):
        """``Omega_m(a) = Omega_m a^-3 / E(a)^2``."""
        a = np.asarray(a, dtype=np.float64)
        return _as_float_or_array(a, self.Omega_m / (a**3 * np.asarray(self.E2(a))))

    def Omega_lambda_of_a(self, a):
        """``Omega_lambda(a) = Omega_lambda / E(a)^2``."""
        a = np.asarray(a, dtype=np.float64)
        return _as_float_or_array(a, self.Omega_lambda / np.asarray(self.E2(a)))

    def Omega_r_of_a(self, a):
        """``Omega_r(a) = Omega_r a^-4 / E(a)^2``."""
        a = np.asarray(a, dtype=np.float64)
        return _as_float_or_array(a, self.Omega_r / (a**4 * np.asarray(self.E2(a))))

    def Omega_k_of_a(self, a):
        """``Omega_k(a) = Omega_k a^-2 / E(a)^2``."""
        a = np.asarray(a, dtype=np.float64)
        return _as_float_or_array(a, self.Omega_k / (a**2 * np.asarray(self.E2(a))))

    # ------------------------------------------------------------------ the paper's B(a)
    def B_paper(self, a_paper, a_m: float = 1.0):
        """The paper's ``B(a)`` (eq. 8), with ``1 / (a^3 B)`` the gravity prefactor of eq. 7.

        ``B(a) = (8 pi / 3) (1/a + 1/Omega_i - 1 + (Omega_L/Omega_m)(a^2 - 1)/a_m^3)``
        for ``Omega_r = 0``, with ``Omega_i`` from eq. 9; in general
        ``B = (8 pi / 3) a^2 E^2(a / a_m) / (Omega_m a_m^3)`` (the two agree for
        ``Omega_r = 0``; the general form adds the radiation term).

        Parameters
        ----------
        a_paper
            The paper's scale factor, ``a_m`` times the ordinary one.
        a_m
            Its value today (the GOTPM convention is ``a = 1`` at the start, ``a_m = 1 + z_i``).
        """
        a = np.asarray(a_paper, dtype=np.float64)
        val = (8.0 * math.pi / 3.0) * a**2 * np.asarray(self.E2(a / a_m)) / (self.Omega_m * a_m**3)
        return _as_float_or_array(a_paper, val)

    def Omega_i_paper(self, a_m: float) -> float:
        """Eq. 9: ``Omega_i = [1 + (Omega_L/Omega_m) a_m^-3 + (1/Omega_m - 1 - Omega_L/Omega_m)
        a_m^-1]^-1``, the matter density parameter at ``a_paper = 1`` (i.e. ``a = 1/a_m``).

        Evaluated as ``Omega_m(1/a_m)``, which includes radiation when ``Omega_r > 0``.
        """
        return float(self.Omega_m_of_a(1.0 / a_m))

    # ------------------------------------------------------------------ growth
    @cached_property
    def _a_start(self) -> float:
        if self.Omega_r > 0.0:
            return min(_A_START, _A_START_OVER_AEQ * self.Omega_r / self.Omega_m)
        return _A_START

    def _initial_state(self) -> np.ndarray:
        """``(u, u', w, w')`` with ``u = D1/a``, ``w = D2/a^2`` at ``a_start``."""
        a0 = self._a_start
        if self.Omega_r == 0.0:
            # matter domination with the first-order curvature correction, eps = Omega_k/Omega_m:
            # u = 1 - (4/7) eps a, w = -3/7 + (10/21) eps a (Lambda enters at O(a^3)).
            eps = self.Omega_k / self.Omega_m
            b1 = -4.0 / 7.0 * eps * a0
            b2 = 10.0 / 21.0 * eps * a0
            return np.array([1.0 + b1, b1, -3.0 / 7.0 + b2, b2])
        aeq = self.Omega_r / self.Omega_m
        y = a0 / aeq
        # D1 = aeq (y + 2/3): exact growing mode of matter + smooth radiation (Meszaros).
        u = 1.0 + 2.0 / (3.0 * y)
        du = -2.0 / (3.0 * y)
        # D2 = aeq^2 sum_n c_n y^n: (1+y) D'' + (y/2) D' - (3/2) y D = -(3/2) y (y + 2/3)^2,
        # ' = d/dln y; c_0 = 0 (D2 -> 0 for a -> 0), recursion from the y^m coefficients.
        rhs = {1: -2.0 / 3.0, 2: -2.0, 3: -1.5}
        c = [0.0]
        for m in range(1, _D2_SERIES_TERMS + 1):
            k = m - 1
            c.append((rhs.get(m, 0.0) - (k * k + 0.5 * k - 1.5) * c[k]) / (m * m))
        d2 = sum(c[n] * y**n for n in range(1, len(c)))
        dd2 = sum(n * c[n] * y**n for n in range(1, len(c)))
        # w = D2 / a^2 = (aeq^2 / a^2) s(y) = s / y^2; w' = (s' - 2 s) / y^2.
        w = d2 / y**2
        dw = (dd2 - 2.0 * d2) / y**2
        return np.array([u, du, w, dw])

    def _growth_rhs(self, x, s):
        a = math.exp(x)
        e2 = float(self.E2(a))
        om = self.Omega_m / (a**3 * e2)
        q = 2.0 + float(self.dlnH_dlna(a))
        u, du, w, dw = s
        ddu = -(2.0 + q) * du - (1.0 + q - 1.5 * om) * u
        ddw = -(4.0 + q) * dw - (4.0 + 2.0 * q - 1.5 * om) * w - 1.5 * om * u * u
        return np.array([du, ddu, dw, ddw])

    @cached_property
    def _tables(self) -> dict[str, Any]:
        """Growth and time tables on a uniform ln a grid, with Hermite splines."""
        x0 = math.log(self._a_start)
        x1 = math.log(A_MAX)
        n = math.ceil((x1 - x0) / _TABLE_DLNA) + 1
        x = np.linspace(x0, x1, n)
        sol = solve_ivp(
            self._growth_rhs,
            (x0, x1),
            self._initial_state(),
            method="DOP853",
            t_eval=x,
            rtol=_ODE_RTOL,
            atol=1e-14,
        )
        if not sol.success:  # pragma: no cover - defensive
            raise RuntimeError(f"growth integration failed: {sol.message}")
        u, du, w, dw = sol.y
        dds = np.array([self._growth_rhs(xi, si) for xi, si in zip(x, sol.y.T, strict=True)])
        ddu, ddw = dds[:, 1], dds[:, 3]
        a = np.exp(x)
        d1 = a * u
        d1p = a * (u + du)
        d1pp = a * (u + 2.0 * du + ddu)
        d2 = a * a * w
        d2p = a * a * (2.0 * w + dw)
        d2pp = a * a * (4.0 * w + 4.0 * dw + ddw)
        # cosmic time in 1/H0: t(a_start) from the matter+radiation solution, then
        # one Gauss-Legendre panel per table interval of dt/dlna = 1/E.
        t0 = self._early_time(self._a_start)
        dt = self._integrate_lna(lambda aa: 1.0 / (aa * np.asarray(self.E(aa))), a[:-1], a[1:])
        t = np.concatenate([[t0], t0 + np.cumsum(dt)])
        tp = 1.0 / np.asarray(self.E(a))
        norm = float(CubicHermiteSpline(x, d1, d1p)(0.0))
        logger.debug("growth tables: %d points, a_start=%g, D1(1)=%.15g", n, a[0], norm)
        return {
            "x": x,
            "D1": CubicHermiteSpline(x, d1, d1p),
            "dD1": CubicHermiteSpline(x, d1p, d1pp),
            "D2": CubicHermiteSpline(x, d2, d2p),
            "dD2": CubicHermiteSpline(x, d2p, d2pp),
            "t": CubicHermiteSpline(x, t, tp),
            "norm": norm,
        }

    def _lna(self, a) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        if np.any(a <= 0.0) or np.any(a > A_MAX * (1.0 + 1e-12)):
            raise ValueError(f"scale factor outside (0, {A_MAX}]")
        x = np.log(a)
        tab = self._tables
        if np.any(x < tab["x"][0]):
            raise ValueError(f"growth factors are tabulated from a = {math.exp(tab['x'][0]):g}")
        return x

    def D1(self, a, normalised: bool = True):
        """Linear growth factor ``D1(a)``; ``D1(1) = 1`` or, unnormalised, ``D1 -> a`` early."""
        x = self._lna(a)
        val = self._tables["D1"](x)
        if normalised:
            val = val / self._tables["norm"]
        return _as_float_or_array(a, val)

    def f1(self, a):
        """Linear growth rate ``f1 = dln D1 / dln a``."""
        x = self._lna(a)
        return _as_float_or_array(a, self._tables["dD1"](x) / self._tables["D1"](x))

    def D2(self, a, normalised: bool = True):
        """Second-order growth factor (negative, ``~ -3/7 D1^2 Omega_m^(-1/143)``).

        Normalised consistently with :meth:`D1`: ``D2 / D1^2`` does not depend on ``normalised``.
        """
        x = self._lna(a)
        val = self._tables["D2"](x)
        if normalised:
            val = val / self._tables["norm"] ** 2
        return _as_float_or_array(a, val)

    def f2(self, a):
        """Second-order growth rate ``f2 = dln D2 / dln a`` (``~ 2 Omega_m^(6/11)``)."""
        x = self._lna(a)
        return _as_float_or_array(a, self._tables["dD2"](x) / self._tables["D2"](x))

    def growth(self, a, normalised: bool = True) -> GrowthFactors:
        """``(D1, f1, D2, f2)`` at ``a`` (see the module docstring for the 2LPT convention)."""
        return GrowthFactors(self.D1(a, normalised), self.f1(a), self.D2(a, normalised), self.f2(a))

    # ------------------------------------------------------------------ time
    def _early_time(self, a: float) -> float:
        """``H0 t`` for matter + radiation only (valid where curvature and Lambda are negligible).

        ``H0 t = 2 / (3 Om^2) [(Om a - 2 Or) sqrt(Om a + Or) + 2 Or^(3/2)]``, written without
        cancellation for ``x = Om a / Or < 1``.
        """
        om, orad = self.Omega_m, self.Omega_r
        if orad == 0.0:
            return 2.0 / 3.0 * a**1.5 / math.sqrt(om)
        xx = om * a / orad
        if xx < 1.0:
            g = xx * xx * (xx - 3.0) / ((xx - 2.0) * math.sqrt(1.0 + xx) - 2.0)
        else:
            g = (xx - 2.0) * math.sqrt(1.0 + xx) + 2.0
        return 2.0 * orad**1.5 / (3.0 * om * om) * g

    def _integrate_lna(self, integrand, a1, a2) -> np.ndarray:
        """``int_{a1}^{a2} integrand(a) da`` by composite Gauss-Legendre in ``ln a``.

        Panels of at most ``_GL_PANEL`` in ``ln a`` with ``_GL_POINTS`` nodes each: the
        integrands are smooth power laws in ``a`` so this is exact to round-off.
        """
        a1 = np.asarray(a1, dtype=np.float64)
        a2 = np.asarray(a2, dtype=np.float64)
        a1, a2 = np.broadcast_arrays(a1, a2)
        if np.any(a1 <= 0.0) or np.any(a2 <= 0.0):
            raise ValueError("scale factors must be positive")
        x1 = np.log(a1)
        dx = np.log(a2) - x1
        span = float(np.max(np.abs(dx))) if dx.size else 0.0
        m = max(1, math.ceil(span / _GL_PANEL))
        tnode = ((np.arange(m)[:, None] + 0.5 * (1.0 + _GL_X[None, :])) / m).ravel()
        wnode = np.tile(_GL_W, m) / (2.0 * m)
        xs = x1[..., None] + dx[..., None] * tnode
        aa = np.exp(xs)
        vals = integrand(aa) * aa
        return dx * np.sum(vals * wnode, axis=-1)

    def _time_like(self, value, units, h_scaled_units):
        return value * self.hubble_time(units, h_scaled_units)

    def cosmic_time(self, a, units: Any | None = None, h_scaled_units: bool = False):
        """Cosmic time ``t(a) = int_0^a da / (a H)``; in ``1/H0`` or internal units.

        Einstein-de Sitter: ``2/(3 H0) a^(3/2)``.
        """
        a_arr = np.asarray(a, dtype=np.float64)
        if np.any(a_arr <= 0.0) or np.any(a_arr > A_MAX * (1.0 + 1e-12)):
            raise ValueError(f"scale factor outside (0, {A_MAX}]")
        tab = self._tables
        x = np.log(a_arr)
        early = x < tab["x"][0]
        val = np.asarray(tab["t"](np.where(early, tab["x"][0], x)), dtype=np.float64)
        if np.any(early):
            val = np.where(early, np.vectorize(self._early_time)(np.where(early, a_arr, 1.0)), val)
        return _as_float_or_array(a, self._time_like(val, units, h_scaled_units))

    def age(self, units: Any | None = None, h_scaled_units: bool = False) -> float:
        """Age of the universe ``t(a = 1)``."""
        return float(self.cosmic_time(1.0, units, h_scaled_units))

    def lookback_time(self, a, units: Any | None = None, h_scaled_units: bool = False):
        """Lookback time ``t(1) - t(a)``."""
        return _as_float_or_array(
            a,
            self.age(units, h_scaled_units)
            - np.asarray(self.cosmic_time(a, units, h_scaled_units)),
        )

    def time_between(self, a1, a2, units: Any | None = None, h_scaled_units: bool = False):
        """``int_{a1}^{a2} da / (a H)`` computed directly (no table difference)."""
        val = self._integrate_lna(lambda aa: 1.0 / (aa * np.asarray(self.E(aa))), a1, a2)
        return self._finish(val, units, h_scaled_units)

    # ------------------------------------------------------------------ drift / kick
    def drift_factor(self, a1, a2, units: Any | None = None, h_scaled_units: bool = False):
        """Drift factor ``int_{t1}^{t2} dt / a^2 = int_{a1}^{a2} da / (a^3 H)``.

        ``x(a2) = x(a1) + p * drift`` for the canonical momentum ``p = a^2 dx/dt`` (comoving
        ``x``).  In ``1/H0`` (``units=None``) or internal time units.  EdS:
        ``2 (a1^-1/2 - a2^-1/2) / H0``.
        """
        val = self._integrate_lna(lambda aa: 1.0 / (aa**3 * np.asarray(self.E(aa))), a1, a2)
        return self._finish(val, units, h_scaled_units)

    def gravkick_factor(self, a1, a2, units: Any | None = None, h_scaled_units: bool = False):
        """Gravity kick factor ``int dt / a = int_{a1}^{a2} da / (a^2 H)``.

        ``p(a2) = p(a1) - grad_x phi * kick`` with ``phi`` the comoving peculiar potential
        (physical peculiar potential ``phi / a``).  EdS: ``2 (a2^1/2 - a1^1/2) / H0``.
        """
        val = self._integrate_lna(lambda aa: 1.0 / (aa**2 * np.asarray(self.E(aa))), a1, a2)
        return self._finish(val, units, h_scaled_units)

    kick_factor = gravkick_factor

    def hydrokick_factor(
        self,
        a1,
        a2,
        gamma: float = 5.0 / 3.0,
        units: Any | None = None,
        h_scaled_units: bool = False,
    ):
        """Hydro kick factor ``int_{a1}^{a2} da / (a^{3(gamma-1)+1} H)`` (GADGET-2 convention).

        ``p(a2) = p(a1) - (grad_x P_c / rho_c) * hydrokick`` with comoving density
        ``rho_c = a^3 rho`` and comoving pressure ``P_c = A rho_c^gamma`` (derivation in the
        module docstring); for ``gamma = 5/3`` it equals :meth:`drift_factor`.
        """
        expo = 3.0 * (gamma - 1.0) + 1.0
        val = self._integrate_lna(lambda aa: 1.0 / (aa**expo * np.asarray(self.E(aa))), a1, a2)
        return self._finish(val, units, h_scaled_units)

    def _finish(self, val, units, h_scaled_units):
        val = self._time_like(val, units, h_scaled_units)
        if np.ndim(val) == 0:
            return float(val)
        return val
