"""The run's clock: what one interval of the integer timeline means for the leapfrog.

The timeline (:mod:`eunha.timestep.timeline`) is a line of integer ticks between ``t_begin`` and ``t_end`` of a
*timeline variable* tau.  The clock turns an interval [tau_1, tau_2] into the factors of the kick-drift-kick
leapfrog:

=====================  =================================  ============================================
factor                 Newtonian run (tau = t)            cosmological run (tau = ln a)
=====================  =================================  ============================================
``drift``              t_2 - t_1                          int dt / a^2 = int da / (a^3 H)
``gravkick``           t_2 - t_1                          int dt / a   = int da / (a^2 H)
``hydrokick``          t_2 - t_1                          int dt / a^(3(gamma-1)) = int da / (a^(3 gamma - 2) H)
``physical_time``      t_2 - t_1                          int dt       = int da / (a H)
=====================  =================================  ============================================

Cosmological variables (GADGET-2, Springel 2005, section 3; the paper's eqs. 5-8 are the same equations, see
:mod:`eunha.cosmology`): comoving positions x, canonical momenta per unit mass p = a^2 dx/dt = a v_pec (the
``vel`` array), comoving gravitational acceleration g = -grad_x phi_c with phi_c = -G sum m / |x - x_j|
(peculiar, mass-neutral periodic potential), and the comoving hydro acceleration g_h = -grad_x P_c / rho_c with
rho_c = a^3 rho and P_c = A rho_c^gamma.  Then

    dx/dt = p / a^2,   dp/dt = g / a + g_h / a^(3(gamma-1)),   dA/dt = (viscous entropy production),

so x advances by p * drift, p by g * gravkick + g_h * hydrokick and A by dA/dt * physical_time.  Every factor is
computed by Gauss-Legendre quadrature over the exact interval (no table differences), and
:meth:`Clock.timeline_step` turns a physical time-step criterion dt into the timeline variable
(d ln a = H dt).  Time steps in ln a are GADGET's choice: at fixed d ln a the relative change of the
expansion per step is the same at every redshift.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Clock", "ComovingClock", "make_clock"]


def _unique_pairs(t0, t1):
    """Unique (t0, t1) pairs of two broadcastable arrays and the inverse map (factors are computed once per
    distinct interval: in a block-step run there are only as many as occupied time bins)."""
    t0 = np.asarray(t0, dtype=np.float64)
    t1 = np.asarray(t1, dtype=np.float64)
    if t0.ndim == 0 and t1.ndim == 0:
        return t0.reshape(1), t1.reshape(1), None, ()
    shape = np.broadcast_shapes(t0.shape, t1.shape)
    if t1.ndim == 0 or t0.ndim == 0:
        # one end is common (predictions to one time): unique over the other end only
        vary, fixed = (t0, t1) if t1.ndim == 0 else (t1, t0)
        u, inverse = np.unique(vary.ravel(), return_inverse=True)
        f = np.full(u.size, float(fixed))
        return (u, f, inverse, shape) if t1.ndim == 0 else (f, u, inverse, shape)
    a, b = np.broadcast_arrays(t0, t1)
    # complex numbers sort by real then imaginary part: a 1D unique of (t0, t1) pairs, much faster than axis=0
    u, inverse = np.unique((a + 1j * b).ravel(), return_inverse=True)
    return u.real.copy(), u.imag.copy(), inverse.ravel(), shape


def _expand(values, inverse, shape):
    if inverse is None:
        return float(values[0])
    return values[inverse].reshape(shape)


class Clock:
    """Newtonian clock: tau = t and every factor is the time difference.

    All methods take scalars or arrays of timeline values and return the same shape.
    """

    comoving = False

    def a(self, tau):
        """Scale factor at ``tau`` (1 in a Newtonian run)."""
        return np.ones_like(np.asarray(tau, dtype=np.float64)) if np.ndim(tau) else 1.0

    def hubble(self, tau):
        """Hubble rate H in inverse internal time units (0 in a Newtonian run)."""
        return 0.0 * np.asarray(tau, dtype=np.float64) if np.ndim(tau) else 0.0

    def _factor(self, name, t0, t1):
        return np.asarray(t1, dtype=np.float64) - np.asarray(t0, dtype=np.float64) if (
            np.ndim(t0) or np.ndim(t1)) else float(t1) - float(t0)

    def drift(self, t0, t1):
        """x(t1) = x(t0) + vel * drift."""
        return self._factor("drift", t0, t1)

    def gravkick(self, t0, t1):
        """vel += acc * gravkick (gravitational and external accelerations)."""
        return self._factor("gravkick", t0, t1)

    def hydrokick(self, t0, t1):
        """vel += acc_hydro * hydrokick (SPH accelerations)."""
        return self._factor("hydrokick", t0, t1)

    def physical_time(self, t0, t1):
        """Physical time elapsed between t0 and t1 (entropy kicks, density predictions)."""
        return self._factor("physical_time", t0, t1)

    def timeline_step(self, dt_physical, tau):
        """A physical time step at ``tau`` expressed in the timeline variable."""
        return dt_physical

    def time_of(self, tau) -> float:
        """The time a user reads (simulation time; the scale factor in cosmological runs)."""
        return float(tau)

    def tau_of(self, time: float) -> float:
        """Inverse of :meth:`time_of`."""
        return float(time)

    def describe(self, tau) -> str:
        """Short text for progress lines."""
        return f"t = {float(tau):.6g}"


class ComovingClock(Clock):
    """Cosmological clock: tau = ln a, factors from :class:`eunha.cosmology.Cosmology`.

    Parameters
    ----------
    cosmology : the background.
    units : the run's ``Units`` section (internal time unit for the factors).
    h_scaled_units : internal units carry 1/h (H0 = 100 in km/s per length unit).
    gamma : adiabatic index (hydro kick exponent).
    """

    comoving = True

    def __init__(self, cosmology, units, h_scaled_units: bool, gamma: float):
        self.cosmology = cosmology
        self.units = units
        self.h_scaled_units = bool(h_scaled_units)
        self.gamma = float(gamma)
        self._H0 = cosmology.H0_internal(units, self.h_scaled_units)

    def a(self, tau):
        return np.exp(tau) if np.ndim(tau) else float(np.exp(tau))

    def hubble(self, tau):
        e = self.cosmology.E(self.a(tau))
        return self._H0 * (np.asarray(e) if np.ndim(tau) else float(e))

    def _factor(self, name, t0, t1):
        u0, u1, inverse, shape = _unique_pairs(t0, t1)
        a0, a1 = np.exp(u0), np.exp(u1)
        c = self.cosmology
        kw = dict(units=self.units, h_scaled_units=self.h_scaled_units)
        if name == "drift":
            val = c.drift_factor(a0, a1, **kw)
        elif name == "gravkick":
            val = c.gravkick_factor(a0, a1, **kw)
        elif name == "hydrokick":
            val = c.hydrokick_factor(a0, a1, gamma=self.gamma, **kw)
        else:
            val = c.time_between(a0, a1, **kw)
        val = np.where(u0 == u1, 0.0, np.atleast_1d(np.asarray(val, dtype=np.float64)))
        return _expand(val, inverse, shape)

    def timeline_step(self, dt_physical, tau):
        return np.asarray(dt_physical) * self.hubble(tau)

    def time_of(self, tau) -> float:
        return float(np.exp(tau))

    def tau_of(self, time: float) -> float:
        return float(np.log(time))

    def describe(self, tau) -> str:
        a = float(np.exp(tau))
        return f"a = {a:.5f} z = {1.0 / a - 1.0:.4f}"


def make_clock(params) -> Clock:
    """The clock a run's parameters describe."""
    if params.Cosmology.enabled:
        return ComovingClock(params.Cosmology.model(), params.Units, params.Cosmology.h_scaled_units,
                             params.Hydro.gamma)
    return Clock()
