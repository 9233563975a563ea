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

* ``table`` (default): exact integration on a lattice (Townsend 2009, ApJS 181, 391).  At fixed n_H and Z the time
  to go from u0 to u is t(u0, u) = int du / (du/dt), a function of the end points alone.  Per redshift and UV state
  the net rate is tabulated on columns of the lattice (log n_H every 0.1 dex over the CLOUDY tables' [-10, 4], Z /
  Z_sun at 0, 0.1, 0.3, 1, 3, 10 (clamped above)) at u nodes 0.02 dex apart, with the time to cross each cell
  between two nodes (Simpson's rule on 4 intervals in ln u: 4e-5 of a cell's time); inside a cell the time follows
  du/dt as the power law in u through the cell's end rates (1.5e-3 of a cell's time, measured).  A step walks the
  particle through the cells until its dt is used up and stops where the time left is spent.  The tabulated times
  do not depend on the step, so at a column N steps of dt/N end where one step of dt does and nothing adds up from
  step to step.  Where the net rate changes sign in a cell (an equilibrium, found by bisection in u), du/dt is
  taken linear between the equilibrium and the cell's node on the particle's side: a stable equilibrium is
  approached exponentially and never crossed, an unstable one is left.  Between columns, each of the (up to 4)
  columns around the particle's (log n_H, Z) advances it over dt n_H / n_H,column (at fixed rates per n_H^2 the
  time scales as 1 / n_H), and their results are interpolated bilinearly in log u (per step, as a map: after 16
  steps of 1 Myr from 1e6 K through the fast drop below 1e5 K, u within 1% of ``exact``).  Blocks of 8 cells of a
  column are computed when a particle first reaches them and kept while the redshift does not change (a static run
  computes the few it passes through; when z changes every step they are recomputed every step).  The hydro du/dt
  is not a source here (a constant source would be another axis of the table): the cooling acts on the state after
  the hydro's share of the step, as in the paper's tabulated update.  Cost: 5-6% of a hydro particle-step (up to
  10% on a loaded machine; examples/cooling/README.md);
* ``substeps``: the paper's eq. 34, T(t + dt) from ``substeps`` explicit sub-steps of dt/substeps in T,
  dT/dt = (du/dt) / (du/dT), evaluated for each particle, with the hydro du/dt as a source (cost: ``substeps``
  rate evaluations per particle and step, 5-17 hydro particle-steps).  A sub-step that would cross the
  equilibrium temperature (the sign of du/dt changes) stops at it (root by bisection), so stiff cooling cannot
  overshoot.  The explicit sub-steps lag through the metal-free gas's fast drop below 1e5 K (1.6-2.1%);
* ``exact``: the time to go from T0 to T is the integral of dT / (dT/dt) (the right-hand side does not depend on
  t over the step); it is summed with Simpson's rule on intervals of 1% in T until it reaches dt, and a
  stable equilibrium in the way is approached as the linearised solution.  Converged to ~1e-8 (the reference),
  with the hydro du/dt as a source.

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


#: lattice of the tabulated (``table``) integrator: log n_H every 0.1 dex over the CLOUDY tables' range (outside
#: it the time scales as 1 / n_H, exactly as the rates do there), log u every 0.02 dex, Z / Z_sun at these nodes
#: (clamped above the last); the cells of one (n_H, Z) column are computed in blocks of TABLE_BLOCK, each cell's
#: crossing time by Simpson's rule on TABLE_SIMPSON intervals in ln u
TABLE_DLOG_NH = 0.1
TABLE_LOG_NH = (-10.0, 4.0)
TABLE_DLOG_U = 0.02
TABLE_Z_NODES = np.array([0.0, 0.1, 0.3, 1.0, 3.0, 10.0])
TABLE_BLOCK = 8
TABLE_SIMPSON = 4
#: kinds of lattice cell: the net rate has one sign throughout (crossing time tabulated), a stable equilibrium
#: (approached from either side), an unstable one (left on either side), no rate at all
CELL_MONOTONE, CELL_SINK, CELL_SOURCE, CELL_FROZEN = 0, 1, 2, 3


@njit(cache=True)
def _net_rate_at_u(tabs, log_nH, u, Z_ratio, z, exposed, X, gamma, T_lo, T_hi):
    """Radiative du/dt [erg/g/s] of gas with specific internal energy u [erg/g] (T clamped to [T_lo, T_hi])."""
    T = _T_of_u(tabs, log_nH, u, z, exposed, X, gamma, T_lo, T_hi)
    return _rate(tabs, log_nH, T, Z_ratio, z, exposed, X)


@njit(cache=True)
def _root_in_u(tabs, log_nH, ua, ub, La, Z_ratio, z, exposed, X, gamma, T_lo, T_hi):
    """u between ua and ub where the net rate changes sign (it is La at ua): bisection in ln u to 1e-13."""
    a, b = math.log(ua), math.log(ub)
    pa = La > 0.0
    for _ in range(48):
        m = 0.5 * (a + b)
        Lm = _net_rate_at_u(tabs, log_nH, math.exp(m), Z_ratio, z, exposed, X, gamma, T_lo, T_hi)
        if Lm == 0.0:
            return math.exp(m)
        if (Lm > 0.0) == pa:
            a = m
        else:
            b = m
    return math.exp(0.5 * (a + b))


@njit(cache=True, parallel=True)
def _table_fill(tabs, node_L, cell_t, cell_b, cell_e, cell_kind, cell_root, done, blocks, lognH0, logu0, Z_nodes,
                z, exposed, X, gamma, T_lo, T_hi):
    """Compute the lattice blocks ``blocks`` (flat indices of ``done``, shape (n_nH, n_blocks, n_Z)): the net
    rate at their u nodes, and for each cell its kind and either the time to cross it (monotone cells, Simpson in
    ln u of 1 / |d ln u / dt|) with the exponent of the power law in u through its end rates (the shape of the
    time inside the cell), or the equilibrium u in it (bisection)."""
    n_u, n_Z = node_L.shape[1], node_L.shape[2]
    n_b = done.shape[1]
    m2 = 2 * TABLE_SIMPSON
    h = TABLE_DLOG_U * math.log(10.0)
    for q in prange(blocks.shape[0]):
        i, rest = divmod(blocks[q], n_b * n_Z)
        b, k = divmod(rest, n_Z)
        log_nH = lognH0 + i * TABLE_DLOG_NH
        Zr = Z_nodes[k]
        j0 = b * TABLE_BLOCK
        j1 = min(j0 + TABLE_BLOCK, n_u - 1)  # cells j0 .. j1-1, nodes j0 .. j1
        for j in range(j0, j1 + 1):
            node_L[i, j, k] = _net_rate_at_u(tabs, log_nH, 10.0 ** (logu0 + j * TABLE_DLOG_U), Zr, z, exposed, X,
                                             gamma, T_lo, T_hi)
        us = np.empty(m2 + 1)
        Ls = np.empty(m2 + 1)
        for j in range(j0, j1):
            for s in range(m2 + 1):
                us[s] = 10.0 ** (logu0 + (j + s / m2) * TABLE_DLOG_U)
            Ls[0], Ls[m2] = node_L[i, j, k], node_L[i, j + 1, k]
            for s in range(1, m2):
                Ls[s] = _net_rate_at_u(tabs, log_nH, us[s], Zr, z, exposed, X, gamma, T_lo, T_hi)
            lo, hi = Ls[0], Ls[m2]
            monotone = (lo > 0.0 and hi > 0.0) or (lo < 0.0 and hi < 0.0)
            if monotone:
                for s in range(1, m2):
                    if (Ls[s] > 0.0) != (lo > 0.0) or Ls[s] == 0.0:
                        monotone = False
                        break
            cell_t[i, j, k] = np.nan
            cell_b[i, j, k] = 0.0
            cell_e[i, j, k] = 0.0
            cell_root[i, j, k] = np.nan
            if monotone:
                acc = 0.0
                for s in range(m2 + 1):
                    wgt = 1.0 if s == 0 or s == m2 else (4.0 if s % 2 == 1 else 2.0)
                    acc += wgt * us[s] / abs(Ls[s])
                cell_t[i, j, k] = acc * h / (3.0 * m2)
                bh = h - math.log(hi / lo)  # (1 - alpha) h for L ~ u^alpha
                cell_b[i, j, k] = bh
                cell_e[i, j, k] = math.expm1(bh)
                cell_kind[i, j, k] = CELL_MONOTONE
            elif lo == 0.0 and hi == 0.0:
                cell_kind[i, j, k] = CELL_FROZEN
            elif hi < 0.0 or lo > 0.0:
                # a stable equilibrium: cooling above it, heating below; the highest one seen from above
                # (cooling at the top), else the lowest one seen from below
                if hi < 0.0:
                    s = m2
                    while s > 0 and Ls[s - 1] < 0.0:
                        s -= 1
                    # the sign changes between samples s-1 (>= 0) and s (< 0)
                    r = us[s - 1] if Ls[s - 1] == 0.0 else _root_in_u(tabs, log_nH, us[s], us[s - 1], Ls[s], Zr,
                                                                        z, exposed, X, gamma, T_lo, T_hi)
                else:
                    s = 0
                    while s < m2 and Ls[s + 1] > 0.0:
                        s += 1
                    r = us[s + 1] if Ls[s + 1] == 0.0 else _root_in_u(tabs, log_nH, us[s], us[s + 1], Ls[s], Zr,
                                                                        z, exposed, X, gamma, T_lo, T_hi)
                cell_root[i, j, k] = r
                cell_kind[i, j, k] = CELL_SINK
            else:
                # lo <= 0 <= hi: an unstable equilibrium (heating above, cooling below), left on either side
                s = 0
                while s < m2 - 1 and not Ls[s + 1] > 0.0:
                    s += 1
                if Ls[s] == 0.0 or not Ls[s + 1] > 0.0:
                    r = us[s] if Ls[s] == 0.0 else us[s + 1]
                else:
                    r = _root_in_u(tabs, log_nH, us[s], us[s + 1], Ls[s], Zr, z, exposed, X, gamma, T_lo, T_hi)
                cell_root[i, j, k] = r
                cell_kind[i, j, k] = CELL_SOURCE
        done[i, b, k] = True


@njit(cache=True, error_model="numpy")
def _cell_fraction(bh, e, f):
    """Fraction of a monotone cell's crossing time spent between its lower node and the fraction f (in log u) of
    the cell, for du/dt a power law in u through the end rates: expm1(bh f) / expm1(bh) (e = expm1(bh))."""
    if abs(bh) < 1e-9:
        return f
    return math.expm1(bh * f) / e


@njit(cache=True, error_model="numpy")
def _cell_position(bh, e, F):
    """Inverse of :func:`_cell_fraction`: the fraction in log u where the time fraction is F."""
    if abs(bh) < 1e-9:
        return F
    return min(max(math.log1p(F * e) / bh, 0.0), 1.0)


@njit(cache=True, error_model="numpy")
def _advance(node_L, cell_t, cell_b, cell_e, cell_kind, cell_root, done, i, k, logu0, lu, dt):
    """log10 u after the time dt [s] of gas at log10 u = ``lu`` in the lattice column (i, k): the time to
    cross each cell is tabulated, so the particle walks through the cells until dt is used up and stops inside
    the last one where the time spent in it, on the cell's power-law shape, equals what is left; a stable
    equilibrium is approached as u_eq + (u - u_eq) exp(-|L_node| t / |u_node - u_eq|) (exact for du/dt linear
    between the equilibrium and the cell's node on the particle's side) and never crossed.  Returns
    (log10 u, -1), or (nan, block) if the walk reached a block not yet computed."""
    n_u = node_L.shape[1]
    pos = (lu - logu0) / TABLE_DLOG_U
    j = min(max(int(pos), 0), n_u - 2)
    f = min(max(pos - j, 0.0), 1.0)
    t = dt
    while True:
        b = j // TABLE_BLOCK
        if not done[i, b, k]:
            return np.nan, b
        kind = cell_kind[i, j, k]
        if kind == CELL_MONOTONE:
            Y = cell_t[i, j, k]
            bh = cell_b[i, j, k]
            e = cell_e[i, j, k]
            F = _cell_fraction(bh, e, f)
            if node_L[i, j, k] < 0.0:  # cooling: towards the lower node
                tau = Y * F
                if tau >= t:
                    f = _cell_position(bh, e, (tau - t) / Y)
                    break
                t -= tau
                if j == 0:
                    f = 0.0
                    break
                j -= 1
                f = 1.0
            else:  # heating: towards the upper node
                tau = Y * (1.0 - F)
                if tau >= t:
                    f = _cell_position(bh, e, F + t / Y)
                    break
                t -= tau
                if j == n_u - 2:
                    f = 1.0
                    break
                j += 1
                f = 0.0
        elif kind == CELL_FROZEN:
            break
        else:
            r = cell_root[i, j, k]
            u_lo = 10.0 ** (logu0 + j * TABLE_DLOG_U)
            u_hi = 10.0 ** (logu0 + (j + 1) * TABLE_DLOG_U)
            u = 10.0 ** (logu0 + (j + f) * TABLE_DLOG_U)
            if u > r:
                u_b, L_b = u_hi, node_L[i, j + 1, k]
            elif u < r:
                u_b, L_b = u_lo, node_L[i, j, k]
            else:
                break
            lam = abs(L_b) / abs(u_b - r) if u_b != r else 0.0
            if kind == CELL_SINK:
                return math.log10(r + (u - r) * math.exp(-lam * t)), -1
            # an unstable equilibrium: away from it, into the neighbouring cell with the time left
            if lam == 0.0:
                break
            t_exit = math.log((u_b - r) / (u - r)) / lam
            if t_exit >= t:
                return math.log10(r + (u - r) * math.exp(lam * t)), -1
            t -= t_exit
            if u > r:
                if j == n_u - 2:
                    f = 1.0
                    break
                j += 1
                f = 0.0
            else:
                if j == 0:
                    f = 0.0
                    break
                j -= 1
                f = 1.0
    return logu0 + (j + f) * TABLE_DLOG_U, -1


@njit(cache=True, parallel=True, error_model="numpy")
def _table_step(node_L, cell_t, cell_b, cell_e, cell_kind, cell_root, done, lu_floor, lu_ceil, lognH0, logu0,
                Z_nodes, sel, log_nH, u, Z, dt, out, missing):
    """u after dt of the particles ``sel``: for each of the (up to 4) lattice columns around the particle's
    (log n_H, Z) the column's exact-time walk (:func:`_advance`) over dt n_H / n_H,node (the rates per n_H^2 being
    those of the node, the time scales as 1 / n_H), the results interpolated bilinearly in log u; ``missing[q]``
    is the flat index of a block that is not computed yet (the particle is then left for a second pass), else -1."""
    n_nH, n_Z = node_L.shape[0], node_L.shape[2]
    n_b = done.shape[1]
    step_down = 10.0 ** -TABLE_DLOG_NH
    for q in prange(sel.shape[0]):
        p = sel[q]
        xi = min(max((log_nH[p] - lognH0) / TABLE_DLOG_NH, 0.0), n_nH - 1.0)
        i0 = min(int(xi), n_nH - 2)
        fi = xi - i0
        ratio = 10.0 ** (log_nH[p] - (lognH0 + i0 * TABLE_DLOG_NH))  # n_H / n_H of the lower column
        zc = min(max(Z[p], 0.0), Z_nodes[n_Z - 1])
        k0 = 0
        while k0 < n_Z - 2 and zc >= Z_nodes[k0 + 1]:
            k0 += 1
        fk = min((zc - Z_nodes[k0]) / (Z_nodes[k0 + 1] - Z_nodes[k0]), 1.0)
        lu0 = math.log10(u[p])
        acc = 0.0
        miss = -1
        for a in range(2):
            wa = fi if a else 1.0 - fi
            if wa == 0.0:
                continue
            i = i0 + a
            dt_i = dt[p] * (ratio * step_down if a else ratio)
            lu = min(max(lu0, lu_floor[i]), lu_ceil[i])
            for c in range(2):
                wc = fk if c else 1.0 - fk
                if wc == 0.0:
                    continue
                k = k0 + c
                lu1, blk = _advance(node_L, cell_t, cell_b, cell_e, cell_kind, cell_root, done, i, k, logu0, lu,
                                    dt_i)
                if blk >= 0:
                    miss = (i * n_b + blk) * n_Z + k
                    break
                acc += wa * wc * min(max(lu1, lu_floor[i]), lu_ceil[i])
            if miss >= 0:
                break
        missing[q] = miss
        if miss < 0:
            out[p] = 10.0 ** acc


@njit(cache=True, parallel=True)
def _table_bounds(tabs, lognH0, n_nH, z, exposed, X, gamma, T_lo, T_hi):
    """log10 u at T_lo and T_hi at each n_H node."""
    lo = np.empty(n_nH)
    hi = np.empty(n_nH)
    for i in prange(n_nH):
        log_nH = lognH0 + i * TABLE_DLOG_NH
        lo[i] = math.log10(_u_of_T(tabs, log_nH, T_lo, z, exposed, X, gamma))
        hi[i] = math.log10(_u_of_T(tabs, log_nH, T_hi, z, exposed, X, gamma))
    return lo, hi


class _CoolingTimeTable:
    """The tabulated integrator of one redshift and UV state (Townsend 2009's exact integration on a lattice):
    per (log n_H, Z) column, the net rate at u nodes 0.02 dex apart and the time to cross each cell between
    them (or the equilibrium in it).  A step walks the particle through the cells for its dt, so the same
    tabulated times are used whichever step sizes the run takes and interpolation errors do not add up from
    step to step.  Blocks of cells are computed when a particle first reaches them (a static run computes the
    few blocks its gas passes through)."""

    def __init__(self, tabs, z, exposed, X, gamma, T_lo, T_hi):
        self.tabs, self.z, self.exposed, self.X, self.gamma = tabs, z, bool(exposed), X, gamma
        self.T_lo, self.T_hi = T_lo, T_hi
        self.lognH0 = TABLE_LOG_NH[0]
        n_nH = round((TABLE_LOG_NH[1] - TABLE_LOG_NH[0]) / TABLE_DLOG_NH) + 1
        # the u axis spans [T_lo, T_hi] at either extreme of mu (neutral, fully ionised)
        y = (1.0 - X) / (4.0 * X)
        kT = BOLTZMANN_ERG_PER_K / ((gamma - 1.0) * PROTON_MASS_G)
        u_lo, u_hi = kT * T_lo * X * (1.0 + y), kT * T_hi * X * (2.0 + 3.0 * y)
        self.logu0 = math.floor(math.log10(u_lo) / TABLE_DLOG_U) * TABLE_DLOG_U
        n_u = math.ceil((math.log10(u_hi) - self.logu0) / TABLE_DLOG_U) + 2
        n_b = (n_u - 2) // TABLE_BLOCK + 1
        shape = (n_nH, n_u, TABLE_Z_NODES.size)
        self.node_L = np.zeros(shape)
        self.cell_t = np.full(shape, np.nan)
        self.cell_b = np.zeros(shape)
        self.cell_e = np.zeros(shape)
        self.cell_kind = np.zeros(shape, dtype=np.int8)
        self.cell_root = np.full(shape, np.nan)
        self.done = np.zeros((n_nH, n_b, TABLE_Z_NODES.size), dtype=np.bool_)
        self.lu_floor, self.lu_ceil = _table_bounds(tabs, self.lognH0, n_nH, z, self.exposed, X, gamma, T_lo, T_hi)
        self.blocks_computed = 0

    def advance(self, log_nH, u, Z, dt) -> np.ndarray:
        """u after dt [s] of particles at (log_nH, u [erg/g], Z / Z_sun)."""
        out = np.empty_like(u)
        sel = np.arange(u.size)
        missing = np.empty(u.size, dtype=np.int64)
        while sel.size:
            _table_step(self.node_L, self.cell_t, self.cell_b, self.cell_e, self.cell_kind, self.cell_root, self.done,
                        self.lu_floor, self.lu_ceil, self.lognH0, self.logu0, TABLE_Z_NODES, sel, log_nH, u, Z, dt,
                        out, missing[:sel.size])
            left = missing[:sel.size] >= 0
            if not left.any():
                break
            blocks = np.unique(missing[:sel.size][left])
            _table_fill(self.tabs, self.node_L, self.cell_t, self.cell_b, self.cell_e, self.cell_kind,
                        self.cell_root, self.done, blocks, self.lognH0, self.logu0, TABLE_Z_NODES, self.z,
                        self.exposed, self.X, self.gamma, self.T_lo, self.T_hi)
            self.blocks_computed += blocks.size
            sel = sel[left]
        return out


class CloudyCooling(CoolingModel):
    """The paper's tabulated radiative heating and cooling (module docstring)."""

    name = "cloudy_tables"

    def __init__(self, section, params):
        super().__init__(section, params)
        self.tables = None
        self._time_tables, self._table_z = {}, None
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
        dt = np.ascontiguousarray(ctx.dt["gas"], dtype=np.float64) * self.t_s
        if self.section.integrator == "table":
            u_new = self._tabulated(log_nH, u, Z, z, exposed, dt)
        else:
            du_src = hydro.internal_energy_rate(gas, idx, a) * (self.u_cgs / self.t_s)
            method = 0 if self.section.integrator == "substeps" else 1
            u_new = _cool(self._tabs, log_nH, u, Z, z, exposed, self.tables.hydrogen_mass_fraction, self.gamma,
                          np.ascontiguousarray(du_src, dtype=np.float64), dt, method, int(self.section.substeps),
                          self.T_lo, self.T_hi)
        u_new_int = u_new / self.u_cgs
        u_old_int = u / self.u_cgs
        hydro.set_physical_internal_energy(gas, idx, u_new_int, a)
        ctx.add_energy(gas.mass[idx] * (u_new_int - u_old_int))

    def _tabulated(self, log_nH, u, Z, z, exposed, dt) -> np.ndarray:
        """The tabulated integrator: one lattice per UV state, kept while the redshift stays (static runs: for
        the whole run)."""
        if self._table_z != z:
            self._time_tables, self._table_z = {}, z
        u_new = np.empty_like(u)
        for uv in (False, True):
            sel = np.flatnonzero(exposed == uv)
            if sel.size == 0:
                continue
            table = self._time_tables.get(uv)
            if table is None:
                table = self._time_tables[uv] = _CoolingTimeTable(self._tabs, z, uv, self.tables.hydrogen_mass_fraction,
                                                                   self.gamma, self.T_lo, self.T_hi)
            if sel.size == u.size:
                u_new[:] = table.advance(log_nH, u, Z, dt)
            else:
                u_new[sel] = table.advance(np.ascontiguousarray(log_nH[sel]), np.ascontiguousarray(u[sel]),
                                           np.ascontiguousarray(Z[sel]), np.ascontiguousarray(dt[sel]))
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
