"""``Cooling: {model: cloudy_tables}``: the paper's radiative heating and cooling (section 5.1, eq. 34).

Rates per n_H^2 from the Grackle-format CLOUDY tables (:mod:`eunha.cooling.tables`): primordial + Z/Z_sun x metal,
Compton off the CMB; gas is UV-exposed (HM2012 table, photo-ionisation equilibrium for mu and n_e) after
``z_reionisation`` unless denser than ``self_shielding_nH_cm3``, otherwise collisional (no-UV table).  Per step,
each active gas particle's specific internal energy is advanced over the physical time it was just integrated
over, at its density of that step (fixed over the step, as in GADGET and SWIFT):

    du/dt = n_H^2 (Gamma - Lambda)(n_H, T, Z, z) / rho + (du/dt)_hydro,      n_H = X rho / m_H,

with T(u) = (gamma - 1) mu(n_H, T, z) m_H u / k_B.  The hydro rate of the step (the scheme's
``internal_energy_rate``: compression and dissipation) is a constant source: the integration starts from
u_now - (du/dt)_hydro dt (the state before the hydro's share of the step, which the leapfrog has already added)
and its result replaces u_now; where that start would fall below the floor the cooling acts on u_now alone
(operator splitting).  Three integrators (``Cooling.integrator``):

* ``table``, the paper's tabulated method: T(t + dt) from ``substeps`` explicit sub-steps of dt/substeps in T
  (eq. 34), dT/dt = (du/dt) / (du/dT), tabulated once per step size (one per time bin), redshift and UV state as
  a function of (log n_H, log u, Z/Z_sun) on a lattice of 0.1 dex x 0.02 dex x (0, 0.1, 0.3, 1, 3, 10 Z_sun)
  and interpolated trilinearly (log u) for each particle (the map is stored as u0 -> u(dt), so a particle needs
  no temperature).  A node is computed when a particle first needs it and
  kept while the redshift does not change (a static run computes each node once).  The hydro du/dt is not a
  source here (the map has no axis for it): the cooling acts on the state after the hydro's share of the step,
  as in the paper;
* ``substeps`` (default): the same sub-steps evaluated for each particle, without the table's interpolation
  error (1.3% in T with metals; the metal-free box reaches its fast drop 0.07% early, 13% in T at one snapshot) and
  with the hydro du/dt as a source (cost: ``substeps`` rate evaluations per particle and step).  In both, a
  sub-step that would cross the equilibrium temperature (the sign of du/dt changes) stops at it (root by
  bisection), so stiff cooling cannot overshoot;
* ``exact``: the time to go from T0 to T is the integral of dT / (dT/dt) (the right-hand side does not depend on
  t over the step); it is summed with Simpson's rule on intervals of 1% in T until it reaches dt, and a
  stable equilibrium in the way is approached as the linearised solution.  Converged to ~1e-8 (the reference).

The temperature never falls below ``temperature_floor_K``.  Values off the tables: ``eunha cooling rates`` and
the Python API refuse them naming the axis and the value; in a run the density is held at the table's edges
(log n_H in [-10, 4], as Grackle does) and T within [floor, 1e9 K], and gas above the UV table's last redshift
uses the no-UV table.  A missing table stops the run before its first step with a one-line error naming the
file, the directories searched and ``eunha data fetch``.  Energy bookkeeping: m (u_new - u_now) of each
particle goes to ``ctx.add_energy`` (radiated energy negative), so timesteps.txt's E_gained / E_lost close the
run's energy check.  Units: the run's internal units converted to cgs with ``Units`` (divided by h for the
h-scaled lengths and masses of cosmological runs); densities and energies physical.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..constants import BOLTZMANN_ERG_PER_K, PROTON_MASS_G, unit_triplet
from ..particles import METALLICITY
from .base import CoolingModel
from .tables import CoolingTables, electron_abundance_of, mu_of, net_du_dt, uv_exposed

__all__ = ["CloudyCooling"]

#: Simpson intervals of the exact integrator, in ln T
EXACT_DLNT = 0.01


@njit(cache=True)
def _mu(tabs, log_nH, T, z, exposed, X):
    return mu_of(tabs[0], tabs[1], tabs[2], tabs[3], tabs[4], tabs[5], log_nH, T, z, exposed, X)


@njit(cache=True)
def _rate(tabs, log_nH, T, Z_ratio, z, exposed, X):
    return net_du_dt(tabs[0], tabs[1], tabs[2], tabs[3], tabs[4], tabs[5], log_nH, T, Z_ratio, z, exposed, X)


@njit(cache=True)
def _u_of_T(tabs, log_nH, T, z, exposed, X, gamma):
    """u = k T / ((gamma - 1) mu m_H) [erg/g]."""
    return BOLTZMANN_ERG_PER_K * T / ((gamma - 1.0) * _mu(tabs, log_nH, T, z, exposed, X) * PROTON_MASS_G)


@njit(cache=True)
def _T_of_u(tabs, log_nH, u, z, exposed, X, gamma, T_lo, T_hi):
    """The T with T = c mu(T), c = (gamma - 1) m_H u / k (u(T) increases with T), clamped to [T_lo, T_hi].

    mu lies between the fully ionised 1 / (X (2 + 3 y)) and the neutral 1 / (X (1 + y)), y = (1 - X) / (4 X), so the
    root is bracketed by c times those (widened by 5%); the Illinois variant of regula falsi on
    g(T) = T - c mu(T) converges there in ~6-10 evaluations of mu to 1e-12 (relative)."""
    c = (gamma - 1.0) * PROTON_MASS_G * u / BOLTZMANN_ERG_PER_K
    y = (1.0 - X) / (4.0 * X)
    a = max(c * 0.95 / (X * (2.0 + 3.0 * y)), T_lo)
    b = min(c * 1.05 / (X * (1.0 + y)), T_hi)
    if b <= T_lo:
        return T_lo
    if a >= T_hi:
        return T_hi
    ga = a - c * _mu(tabs, log_nH, a, z, exposed, X)
    if ga >= 0.0:
        return a
    gb = b - c * _mu(tabs, log_nH, b, z, exposed, X)
    if gb <= 0.0:
        return b
    side = 0
    for _ in range(100):
        m = (a * gb - b * ga) / (gb - ga)
        gm = m - c * _mu(tabs, log_nH, m, z, exposed, X)
        if abs(gm) <= 1e-12 * m or (b - a) <= 1e-12 * m:
            return m
        if (gm > 0.0) == (gb > 0.0):
            b, gb = m, gm
            if side == 1:
                ga *= 0.5
            side = 1
        else:
            a, ga = m, gm
            if side == -1:
                gb *= 0.5
            side = -1
    return 0.5 * (a + b)


@njit(cache=True)
def _dT_dt(tabs, log_nH, T, Z_ratio, z, exposed, X, gamma, du_src):
    """dT/dt = (du/dt_rad + du_src) / (du/dT), du/dT by a centred difference of u(T) (1e-4 in ln T)."""
    eps = 1e-4
    u_p = _u_of_T(tabs, log_nH, T * math.exp(eps), z, exposed, X, gamma)
    u_m = _u_of_T(tabs, log_nH, T * math.exp(-eps), z, exposed, X, gamma)
    dudT = (u_p - u_m) / (T * (math.exp(eps) - math.exp(-eps)))
    return (_rate(tabs, log_nH, T, Z_ratio, z, exposed, X) + du_src) / dudT


@njit(cache=True)
def _root(tabs, log_nH, T0, T1, Z_ratio, z, exposed, X, gamma, du_src):
    """T between T0 and T1 where dT/dt changes sign (bisection in ln T)."""
    a, b = math.log(T0), math.log(T1)
    fa = _dT_dt(tabs, log_nH, T0, Z_ratio, z, exposed, X, gamma, du_src)
    for _ in range(60):
        m = 0.5 * (a + b)
        fm = _dT_dt(tabs, log_nH, math.exp(m), Z_ratio, z, exposed, X, gamma, du_src)
        if (fm > 0.0) == (fa > 0.0):
            a, fa = m, fm
        else:
            b = m
    return math.exp(0.5 * (a + b))


@njit(cache=True)
def _substeps(tabs, log_nH, T, Z_ratio, z, exposed, X, gamma, du_src, dt, n, T_lo, T_hi):
    """The paper's eq. 34: n explicit sub-steps of dt / n in T, stopping at an equilibrium in the way."""
    h = dt / n
    f = _dT_dt(tabs, log_nH, T, Z_ratio, z, exposed, X, gamma, du_src)
    for _ in range(n):
        if f == 0.0:
            break
        T_new = min(max(T + f * h, T_lo), T_hi)
        f_new = _dT_dt(tabs, log_nH, T_new, Z_ratio, z, exposed, X, gamma, du_src)
        if (f_new > 0.0) != (f > 0.0) and f_new != 0.0:
            return _root(tabs, log_nH, min(T, T_new), max(T, T_new), Z_ratio, z, exposed, X, gamma, du_src)
        if T_new == T_lo or T_new == T_hi:
            return T_new
        T, f = T_new, f_new
    return T


@njit(cache=True)
def _exact(tabs, log_nH, T, Z_ratio, z, exposed, X, gamma, du_src, dt, T_lo, T_hi):
    """T after dt: t(T) = int dT / (dT/dt) by Simpson's rule on intervals of EXACT_DLNT in ln T until it reaches dt;
    an equilibrium in the way is approached as the linearised solution x(t) = x* + (x - x*) exp(lambda t)."""
    f0 = _dT_dt(tabs, log_nH, T, Z_ratio, z, exposed, X, gamma, du_src)
    if f0 == 0.0:
        return T
    s = 1.0 if f0 > 0.0 else -1.0
    x = math.log(T)
    x_lo, x_hi = math.log(T_lo), math.log(T_hi)
    g0 = T / f0  # dt/dx at x (x = ln T: dx/dt = f / T)
    t = 0.0
    while True:
        x1 = x + s * EXACT_DLNT
        if x1 <= x_lo or x1 >= x_hi:
            x1 = min(max(x1, x_lo), x_hi)
            if x1 == x:
                return math.exp(x)
        fm = _dT_dt(tabs, log_nH, math.exp(0.5 * (x + x1)), Z_ratio, z, exposed, X, gamma, du_src)
        f1 = _dT_dt(tabs, log_nH, math.exp(x1), Z_ratio, z, exposed, X, gamma, du_src)
        if (fm > 0.0) != (s > 0.0) or (f1 > 0.0) != (s > 0.0) or fm == 0.0 or f1 == 0.0:
            # an equilibrium between x and x1: the linearised approach to it over the remaining time
            Tr = _root(tabs, log_nH, math.exp(min(x, x1)), math.exp(max(x, x1)), Z_ratio, z, exposed, X, gamma,
                       du_src)
            xr = math.log(Tr)
            d = 1e-6
            lam = (_dT_dt(tabs, log_nH, Tr * math.exp(d), Z_ratio, z, exposed, X, gamma, du_src) / (Tr * math.exp(d))
                   - _dT_dt(tabs, log_nH, Tr * math.exp(-d), Z_ratio, z, exposed, X, gamma, du_src)
                   / (Tr * math.exp(-d))) / (2.0 * d)
            # time from x to near xr is long: take the linear relaxation from x over the remaining time
            if lam < 0.0:
                return math.exp(xr + (x - xr) * math.exp(lam * (dt - t)))
            return math.exp(xr)
        gm = math.exp(0.5 * (x + x1)) / fm
        g1 = math.exp(x1) / f1
        dx = x1 - x
        step_t = dx / 6.0 * (g0 + 4.0 * gm + g1)
        if t + step_t >= dt:
            # the end lies in this interval: bisect on the Simpson time of the sub-interval [x, x + xi]
            need = dt - t
            lo, hi = 0.0, dx
            for _ in range(40):
                xi = 0.5 * (lo + hi)
                fq = _dT_dt(tabs, log_nH, math.exp(x + 0.5 * xi), Z_ratio, z, exposed, X, gamma, du_src)
                fe = _dT_dt(tabs, log_nH, math.exp(x + xi), Z_ratio, z, exposed, X, gamma, du_src)
                t_xi = xi / 6.0 * (g0 + 4.0 * math.exp(x + 0.5 * xi) / fq + math.exp(x + xi) / fe)
                if t_xi < need:
                    lo = xi
                else:
                    hi = xi
            return math.exp(x + 0.5 * (lo + hi))
        t += step_t
        x, g0 = x1, g1
        if x1 == x_lo or x1 == x_hi:
            return math.exp(x)


@njit(cache=True, parallel=True)
def _cool(tabs, log_nH, u0, Z_ratio, z, exposed, X, gamma, du_src, dt, method, n_sub, T_lo, T_hi):
    """New u [erg/g] of every particle after dt [s]: method 0 = substeps, 1 = exact."""
    n = u0.shape[0]
    out = np.empty(n)
    for i in prange(n):
        src = du_src[i]
        start = u0[i] - src * dt[i]
        if start <= _u_of_T(tabs, log_nH[i], T_lo, z, exposed[i], X, gamma):
            start, src = u0[i], 0.0  # operator splitting where the hydro share exceeds the start
        T = _T_of_u(tabs, log_nH[i], start, z, exposed[i], X, gamma, T_lo, T_hi)
        if method == 0:
            T = _substeps(tabs, log_nH[i], T, Z_ratio[i], z, exposed[i], X, gamma, src, dt[i], n_sub, T_lo, T_hi)
        else:
            T = _exact(tabs, log_nH[i], T, Z_ratio[i], z, exposed[i], X, gamma, src, dt[i], T_lo, T_hi)
        out[i] = _u_of_T(tabs, log_nH[i], T, z, exposed[i], X, gamma)
    return out


@njit(cache=True, parallel=True)
def _temperatures(tabs, log_nH, u, z, exposed, X, gamma, T_lo, T_hi):
    """T [K] and n_e / n_H of every particle."""
    n = u.shape[0]
    T = np.empty(n)
    xe = np.empty(n)
    for i in prange(n):
        T[i] = _T_of_u(tabs, log_nH[i], u[i], z, exposed[i], X, gamma, T_lo, T_hi)
        xe[i] = electron_abundance_of(tabs[0], tabs[1], tabs[2], tabs[3], tabs[4], tabs[5], log_nH[i], T[i], z,
                                      exposed[i], X)
    return T, xe


@njit(cache=True, parallel=True)
def _cooling_times(tabs, log_nH, u, Z_ratio, z, exposed, X, gamma, T_lo, T_hi):
    """u / |du/dt_rad| [s] of every particle (inf where the net rate is 0)."""
    n = u.shape[0]
    out = np.empty(n)
    for i in prange(n):
        T = _T_of_u(tabs, log_nH[i], u[i], z, exposed[i], X, gamma, T_lo, T_hi)
        r = _rate(tabs, log_nH[i], T, Z_ratio[i], z, exposed[i], X)
        out[i] = u[i] / abs(r) if r != 0.0 else np.inf
    return out


#: axes of the tabulated update (the paper's eq. 34 map, stored as u0 -> u(dt) so that a particle needs no T(u)):
#: log n_H every 0.1 dex, log u every 0.02 dex (0.02 dex in T at fixed mu), Z / Z_sun at these nodes (clamped
#: above the last)
TABLE_DLOG_NH = 0.1
TABLE_DLOG_U = 0.02
TABLE_Z_NODES = np.array([0.0, 0.1, 0.3, 1.0, 3.0, 10.0])


@njit(cache=True, parallel=True)
def _table_fill(tabs, table, ii, jj, kk, lognH0, logu0, Z_nodes, z, exposed, X, gamma, dt, n_sub, T_lo, T_hi):
    """log10 u(dt) [erg/g] at the nodes (ii, jj, kk) of ``table`` (axes log n_H, log u, Z) from the paper's
    sub-steps in T (no hydro source)."""
    for q in prange(ii.shape[0]):
        i, j, k = ii[q], jj[q], kk[q]
        log_nH = lognH0 + i * TABLE_DLOG_NH
        T0 = _T_of_u(tabs, log_nH, 10.0 ** (logu0 + j * TABLE_DLOG_U), z, exposed, X, gamma, T_lo, T_hi)
        T = _substeps(tabs, log_nH, T0, Z_nodes[k], z, exposed, X, gamma, 0.0, dt, n_sub, T_lo, T_hi)
        table[i, j, k] = math.log10(_u_of_T(tabs, log_nH, T, z, exposed, X, gamma))


@njit(cache=True, parallel=True)
def _table_lookup(table, xi, xj, xk):
    """Trilinear interpolation of ``table`` at fractional node coordinates (xi, xj, xk) (within the table)."""
    n = xi.shape[0]
    out = np.empty(n)
    for q in prange(n):
        i, j, k = int(xi[q]), int(xj[q]), int(xk[q])
        fi, fj, fk = xi[q] - i, xj[q] - j, xk[q] - k
        acc = 0.0
        for a in range(2):
            wa = fi if a else 1.0 - fi
            for b in range(2):
                wb = fj if b else 1.0 - fj
                for c in range(2):
                    wc = fk if c else 1.0 - fk
                    w = wa * wb * wc
                    if w != 0.0:
                        acc += w * table[i + a, j + b, k + c]
        out[q] = acc
    return out


class _StepTable:
    """The tabulated update of one step size, redshift and UV state: log u(dt) on a fixed lattice of
    (log n_H, log u, Z / Z_sun) nodes, each node computed when a particle first needs it (NaN until then)."""

    def __init__(self, log_nH_range, u_range):
        self.lognH0 = math.floor(log_nH_range[0] / TABLE_DLOG_NH) * TABLE_DLOG_NH
        n_nH = int(round((log_nH_range[1] - self.lognH0) / TABLE_DLOG_NH)) + 2
        self.logu0 = math.floor(math.log10(u_range[0]) / TABLE_DLOG_U) * TABLE_DLOG_U
        n_u = int(math.ceil((math.log10(u_range[1]) - self.logu0) / TABLE_DLOG_U)) + 2
        self.table = np.full((n_nH, n_u, TABLE_Z_NODES.size), np.nan)
        self.log_nH_max = self.lognH0 + (n_nH - 2) * TABLE_DLOG_NH

    def covers(self, log_nH) -> bool:
        return bool(np.all(log_nH >= self.lognH0) and np.all(log_nH <= self.log_nH_max))

    def evaluate(self, tabs, log_nH, u, Z, z, exposed, X, gamma, dt, n_sub, T_lo, T_hi) -> np.ndarray:
        """u(dt) [erg/g] of particles at (log_nH, u, Z) (one dt, z and UV state)."""
        _, n_u, n_Z = self.table.shape
        xi = (log_nH - self.lognH0) / TABLE_DLOG_NH
        xj = np.clip((np.log10(u) - self.logu0) / TABLE_DLOG_U, 0.0, n_u - 1.000001)
        zc = np.clip(Z, 0.0, TABLE_Z_NODES[-1])
        k = np.clip(np.searchsorted(TABLE_Z_NODES, zc, side="right") - 1, 0, n_Z - 2)
        xk = np.minimum(k + (zc - TABLE_Z_NODES[k]) / (TABLE_Z_NODES[k + 1] - TABLE_Z_NODES[k]), n_Z - 1.000001)
        i0, j0, k0 = xi.astype(np.int64), xj.astype(np.int64), xk.astype(np.int64)
        base = (i0 * n_u + j0) * n_Z + k0
        flat = np.concatenate([base + (a * n_u + b) * n_Z + c for a in (0, 1) for b in (0, 1) for c in (0, 1)])
        missing = np.unique(flat[np.isnan(self.table.ravel()[flat])])
        if missing.size:
            mi, rest = np.divmod(missing, n_u * n_Z)
            mj, mk = np.divmod(rest, n_Z)
            _table_fill(tabs, self.table, mi, mj, mk, self.lognH0, self.logu0, TABLE_Z_NODES, z, exposed, X, gamma,
                        dt, n_sub, T_lo, T_hi)
        return 10.0 ** _table_lookup(self.table, xi, xj, xk)


class CloudyCooling(CoolingModel):
    """The paper's tabulated radiative heating and cooling (module docstring)."""

    name = "cloudy_tables"

    def __init__(self, section, params):
        super().__init__(section, params)
        self.tables = None
        self._step_tables, self._table_z = {}, None
        length, mass, velocity = unit_triplet(params.Units)
        c = params.Cosmology
        if c.enabled and c.h_scaled_units:  # internal lengths and masses carry 1/h
            length, mass = length / c.h, mass / c.h
        self.u_cgs = velocity**2
        self.rho_cgs = mass / length**3
        self.t_s = length / velocity
        self.gamma = float(params.Hydro.gamma)

    def fields(self):
        return {"gas": (METALLICITY,)}

    def check(self, particles, hydro):
        self._hydro = hydro
        if "gas" in particles and hydro is None:
            raise ValueError("Cooling.model cloudy_tables needs hydrodynamics (Hydro.enabled) for the gas")
        s = self.section
        self.tables = CoolingTables.load(s.tables_dir, hydrogen_mass_fraction=s.hydrogen_mass_fraction,
                                         solar_metallicity=s.solar_metallicity)
        self._tabs = tuple(self.tables.table_arrays())
        self.T_lo = max(float(s.temperature_floor_K), float(self.tables.T_min))
        self.T_hi = float(self.tables.T_max)

    # -- the gas state in cgs ---------------------------------------------------------------------------------
    def _state(self, ps, idx, hydro, a, z, values=None):
        s = self.section
        rho = hydro.physical_density(ps, idx, a) if values is None else values["rho"][idx] / a**3
        rho_cgs = rho * self.rho_cgs
        n_H = self.tables.hydrogen_number_density(rho_cgs)
        exposed = np.asarray(uv_exposed(n_H, z, s.z_reionisation, s.self_shielding_nH_cm3), dtype=np.bool_)
        exposed = np.broadcast_to(exposed, n_H.shape).copy()
        Z = ps.data["metallicity"][idx] / s.solar_metallicity
        u = hydro.physical_internal_energy(ps, idx, a, values) * self.u_cgs
        return np.log10(n_H), np.ascontiguousarray(u, dtype=np.float64), np.ascontiguousarray(Z, dtype=np.float64), \
            exposed

    def apply(self, ctx):
        gas = ctx.particles.get("gas")
        if gas is None or ctx.active["gas"].size == 0:
            return
        idx = ctx.active["gas"]
        hydro, a, z = ctx.hydro, ctx.a, float(max(ctx.redshift, 0.0))
        log_nH, u, Z, exposed = self._state(gas, idx, hydro, a, z)
        du_src = hydro.internal_energy_rate(gas, idx, a) * (self.u_cgs / self.t_s)
        dt = np.ascontiguousarray(ctx.dt["gas"], dtype=np.float64) * self.t_s
        if self.section.integrator == "table":
            u_new = self._tabulated(log_nH, u, Z, z, exposed, dt)
        else:
            method = 0 if self.section.integrator == "substeps" else 1
            u_new = _cool(self._tabs, log_nH, u, Z, z, exposed, self.tables.hydrogen_mass_fraction, self.gamma,
                          np.ascontiguousarray(du_src, dtype=np.float64), dt, method, int(self.section.substeps),
                          self.T_lo, self.T_hi)
        u_new_int = u_new / self.u_cgs
        u_old_int = u / self.u_cgs
        hydro.set_physical_internal_energy(gas, idx, u_new_int, a)
        ctx.add_energy(gas.mass[idx] * (u_new_int - u_old_int))

    def _tabulated(self, log_nH, u, Z, z, exposed, dt) -> np.ndarray:
        """The paper's tabulated eq. 34: one table per (step size, redshift, UV state), kept while the redshift
        stays (static runs: for the whole run)."""
        X, gamma = self.tables.hydrogen_mass_fraction, self.gamma
        if self._table_z != z:
            self._step_tables, self._table_z = {}, z
        # the table's u axis spans the tables' T range at either extreme of mu
        y = (1.0 - X) / (4.0 * X)
        kT = BOLTZMANN_ERG_PER_K / ((gamma - 1.0) * PROTON_MASS_G)
        u_range = (kT * self.T_lo * X * (1.0 + y), kT * self.T_hi * X * (2.0 + 3.0 * y))
        u_new = np.empty_like(u)
        for step in np.unique(dt):
            for uv in (False, True):
                sel = np.flatnonzero((dt == step) & (exposed == uv))
                if sel.size == 0:
                    continue
                key = (float(step), uv)
                table = self._step_tables.get(key)
                if table is None or not table.covers(log_nH[sel]):
                    lo = min(float(log_nH[sel].min()), table.lognH0 if table else np.inf)
                    hi = max(float(log_nH[sel].max()), table.log_nH_max if table else -np.inf)
                    table = self._step_tables[key] = _StepTable((lo, hi), u_range)
                u_new[sel] = table.evaluate(self._tabs, log_nH[sel], u[sel], Z[sel], z, uv, X, gamma, float(step),
                                            int(self.section.substeps), self.T_lo, self.T_hi)
        return u_new

    def timestep(self, ps, idx, a):
        f = self.section.timestep_factor
        if f is None or ps.kind != "gas" or idx.size == 0 or self.tables is None:
            return None
        z = 1.0 / a - 1.0 if self.params.Cosmology.enabled else 0.0
        log_nH, u, Z, exposed = self._state(ps, idx, self._hydro, a, max(z, 0.0))
        t_cool = _cooling_times(self._tabs, log_nH, u, Z, max(z, 0.0), exposed, self.tables.hydrogen_mass_fraction,
                                self.gamma, self.T_lo, self.T_hi)
        return f * t_cool / self.t_s

    def temperature(self, ps, idx, hydro, a, redshift):
        """T (K) from u with the tables' molecular weight at the particles' (n_H, z, UV state)."""
        z = float(max(redshift, 0.0))
        log_nH, u, _, exposed = self._state(ps, idx, hydro, a, z)
        T, _ = _temperatures(self._tabs, log_nH, u, z, exposed, self.tables.hydrogen_mass_fraction, self.gamma,
                             self.T_lo, self.T_hi)
        return T

    def snapshot_outputs(self, ps, state, a):
        if ps.kind != "gas" or self.tables is None:
            return {}
        from ..io.snapshot import SnapshotDataset

        z = 1.0 / a - 1.0 if self.params.Cosmology.enabled else 0.0
        idx = np.arange(ps.n)
        log_nH, u, _, exposed = self._state(ps, idx, self._hydro, a, max(z, 0.0), values=state)
        T, xe = _temperatures(self._tabs, log_nH, u, max(z, 0.0), exposed, self.tables.hydrogen_mass_fraction,
                              self.gamma, self.T_lo, self.T_hi)
        X = self.tables.hydrogen_mass_fraction
        return {
            "Temperature": SnapshotDataset(T, (0, 0, 0, 1), 0.0, "Temperature (K) from u with the cooling tables' "
                                           "molecular weight"),
            "ElectronAbundance": SnapshotDataset(xe, (0, 0, 0, 0), 0.0, "Electron number per hydrogen atom n_e/n_H "
                                                 "(cooling tables: CIE, or photo-ionisation equilibrium where UV-exposed)",
                                                 {"Hydrogen mass fraction": X}),
        }
