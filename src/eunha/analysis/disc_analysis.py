r"""Disc-galaxy analysis on arrays: centres and orientation, Kennicutt-Schmidt surface densities in square
patches and annuli, power-law fits, the n_H-T phase diagram and SPH-kernel projected maps.

Everything here is a pure function of numpy arrays in one consistent set of units (the callers in
:mod:`eunha.analysis.disc_command` pass kpc, Msun, yr and K); the snapshot reading, unit conversion, figures
and tables are there.

Centre and orientation
----------------------
:func:`shrinking_sphere_centre` (Power et al. 2003): start from the centre of mass of all particles with the
radius that holds them all, then repeatedly take the centre of mass of the particles within ``r`` of the last
centre with ``r`` shrunk by ``shrink`` (0.9) each time, until fewer than ``min_particles`` (100, or 1% of them
when that is larger) remain.  :func:`angular_momentum_axis` is the direction of ``sum m x x v``;
:func:`rotation_to_z` the rotation taking an axis onto +z (Rodrigues' formula).

Kennicutt-Schmidt
-----------------
Face-on (the line of sight is z after the rotation), per square patch of side ``p`` on a grid with edges at
``k p`` (k integer, so the centre is a patch corner) and per annulus [R_in, R_out):

.. math:: \Sigma_{\rm gas} = \frac{\sum_{\rm cell} m_{\rm gas}}{A}, \qquad
   \Sigma_{\rm SFR} = \frac{\sum_{\rm cell, 0 \le age < t_*} m_*}{t_* A}\ \ {\rm (stars)}
   \quad{\rm or}\quad \frac{\sum_{\rm cell} \dot m_{\rm gas}}{A}\ \ {\rm (gas)},

A = p^2 or pi (R_out^2 - R_in^2).  The Kennicutt (1998) relation :func:`kennicutt98`,
Sigma_SFR = 2.5e-4 (Sigma_gas / Msun pc^-2)^1.4 Msun yr^-1 kpc^-2, and the offset of a point from it in dex,
log10 Sigma_SFR - log10 K98(Sigma_gas) (:func:`ks_offset_dex`).  :func:`fit_power_law`: ordinary least squares
of y = log10 Sigma_SFR on x = log10 Sigma_gas, slope b = S_xy / S_xx with standard error
sqrt(s^2 / S_xx), s^2 = sum(residual^2) / (n - 2).

Phase diagram
-------------
:func:`temperature_from_u`: T = (gamma - 1) mu m_H u / k_B (u in erg/g, m_H the proton mass, as the cooling
models use); :func:`hydrogen_density` n_H = X rho / m_H [cm^-3]; :func:`phase_histogram` the mass in bins of
(log10 n_H, log10 T).

SPH projection
--------------
The kernel is eunha's cubic spline (:mod:`eunha.hydro.kernels`, support radius h) integrated along the line
of sight:

.. math:: \Sigma(R) = \int m W(\sqrt{R^2 + z^2}, h)\, dz = \frac{m}{h^2} g(R/h), \qquad
   g(q) = \sigma_3 \int_{-\sqrt{1-q^2}}^{\sqrt{1-q^2}} F(\sqrt{q^2 + s^2})\, ds,

tabulated by :func:`projected_kernel_table` (Gauss-Legendre on both sides of the kernel's break at r = h/2;
2 pi int_0^1 g q dq = 1 to 1e-12) and interpolated linearly.  :func:`sph_project` evaluates g at the pixel
centres within h of each particle and divides by the sum of those values over the whole footprint (the pixels
outside the map included), so each particle deposits exactly its weight, minus only the part of its footprint
that lies outside the map.  A particle whose footprint holds no pixel centre (h below about half a pixel)
puts all its weight into the pixel it is in.  So mass is conserved exactly at any resolution, and for
h >> pixel the renormalisation is a correction of O((pixel / h)^2).  Own deposition rather than yt or
swiftsimio: no extra dependency, exact mass conservation, and the kernel is the one the run used.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "KENNICUTT98_AMPLITUDE",
    "KENNICUTT98_SCATTER_DEX",
    "KENNICUTT98_SLOPE",
    "angular_momentum_axis",
    "annulus_sums",
    "fit_power_law",
    "hydrogen_density",
    "kennicutt98",
    "ks_offset_dex",
    "patch_edges",
    "patch_sums",
    "phase_histogram",
    "projected_kernel",
    "projected_kernel_table",
    "rotation_to_z",
    "shrinking_sphere_centre",
    "sph_project",
    "temperature_from_u",
    "young_star_sfr",
]

#: Kennicutt (1998, ApJ 498, 541, eq. 4): Sigma_SFR = A Sigma_gas^N, Msun yr^-1 kpc^-2 with Sigma_gas in
#: Msun pc^-2 (Salpeter IMF); the band drawn about it
KENNICUTT98_AMPLITUDE = 2.5e-4
KENNICUTT98_SLOPE = 1.4
KENNICUTT98_SCATTER_DEX = 0.3

#: footprints wider than this many pixels in radius take the analytic kernel sum h^2 / (dx dy) as their total
#: (the pixel sum differs from it by < 1e-6 there, measured in tests/unit/test_disc_analysis.py) instead of the
#: summed one: a particle far outside the map with a huge h then costs nothing
WIDE_FOOTPRINT_PIXELS = 64
#: points of the projected-kernel table in q = R / h on [0, 1]
KERNEL_TABLE_POINTS = 2049

_BOLTZMANN = 1.380649e-16
_PROTON = 1.67262192369e-24


# --------------------------------------------------------------------------------------------- centre, axes


def shrinking_sphere_centre(pos, mass, shrink: float = 0.9, min_particles: int = 100) -> np.ndarray:
    """Shrinking-sphere centre (Power et al. 2003) of particles ``pos`` (N, 3) with masses ``mass`` (N,).

    Starts at the centre of mass with the radius enclosing every particle; each iteration keeps the particles
    within ``r`` of the current centre, moves the centre to their centre of mass and sets r -> shrink r;
    stops when fewer than max(min_particles, N / 100) would remain.  Same units as ``pos``.
    """
    pos = np.asarray(pos, dtype=np.float64)
    mass = np.asarray(mass, dtype=np.float64)
    if pos.shape[0] == 0:
        raise ValueError("no particles for the centre")
    c = np.average(pos, axis=0, weights=mass)
    r = float(np.sqrt(np.max(np.sum((pos - c) ** 2, axis=1)))) * (1.0 + 1e-12)
    n_min = max(int(min_particles), pos.shape[0] // 100, 1)
    sel_pos, sel_m = pos, mass
    for _ in range(1000):
        r *= shrink
        d2 = np.sum((sel_pos - c) ** 2, axis=1)
        keep = d2 < r * r
        if np.count_nonzero(keep) < n_min or not np.sum(sel_m[keep]) > 0:
            break
        sel_pos, sel_m = sel_pos[keep], sel_m[keep]
        c = np.average(sel_pos, axis=0, weights=sel_m)
    return c


def angular_momentum_axis(pos, vel, mass) -> np.ndarray:
    """Unit vector of the total angular momentum sum m (x x v) (positions relative to the centre)."""
    L = np.sum(np.asarray(mass)[:, None] * np.cross(np.asarray(pos), np.asarray(vel)), axis=0)
    n = float(np.linalg.norm(L))
    if not n > 0:
        raise ValueError("the gas has no angular momentum: cannot align the disc")
    return L / n


def rotation_to_z(axis) -> np.ndarray:
    """Rotation matrix R (3, 3) with R @ axis/|axis| = (0, 0, 1) (Rodrigues; the identity for +z, a rotation by
    pi about x for -z).  Apply to row vectors as ``pos @ R.T``."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(a, z)
    s, c = float(np.linalg.norm(v)), float(np.dot(a, z))
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = v / s
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


# --------------------------------------------------------------------------------------------- Kennicutt-Schmidt


def patch_edges(patch: float, half_width: float) -> np.ndarray:
    """Edges k p of square patches of side p covering [-half_width, half_width] (k = -n .. n,
    n = ceil(half_width / p))."""
    if not patch > 0 or not half_width > 0:
        raise ValueError(f"patch size ({patch}) and half width ({half_width}) must be positive")
    n = math.ceil(half_width / patch * (1.0 - 1e-12))
    return np.arange(-n, n + 1, dtype=np.float64) * patch


def patch_sums(x, y, weights, edges) -> np.ndarray:
    """Sums of ``weights`` (K, N) (or (N,)) over the square cells ``edges`` x ``edges``: array (K, n, n), index
    [k, i, j] for x in [edges[i], edges[i+1]), y in [edges[j], edges[j+1]); particles outside are dropped."""
    w = np.atleast_2d(np.asarray(weights, dtype=np.float64))
    out = np.empty((w.shape[0], edges.size - 1, edges.size - 1))
    for k in range(w.shape[0]):
        out[k] = np.histogram2d(x, y, bins=(edges, edges), weights=w[k])[0]
    return out


def annulus_sums(R, weights, edges) -> np.ndarray:
    """Sums of ``weights`` (K, N) (or (N,)) over the annuli [edges[i], edges[i+1]) of cylindrical radius R:
    array (K, n_annuli)."""
    w = np.atleast_2d(np.asarray(weights, dtype=np.float64))
    return np.stack([np.histogram(R, bins=edges, weights=wk)[0] for wk in w])


def young_star_sfr(mass, age, age_max: float) -> np.ndarray:
    """Each star's contribution to the SFR averaged over the last ``age_max``: m / age_max for
    0 <= age < age_max, else 0 (units of mass / units of age)."""
    if not age_max > 0:
        raise ValueError(f"the age limit must be positive, got {age_max}")
    age = np.asarray(age, dtype=np.float64)
    young = (age >= 0.0) & (age < age_max)
    return np.where(young, np.asarray(mass, dtype=np.float64) / age_max, 0.0)


def kennicutt98(sigma_gas):
    """Kennicutt (1998): Sigma_SFR [Msun yr^-1 kpc^-2] = 2.5e-4 (Sigma_gas [Msun pc^-2])^1.4."""
    return KENNICUTT98_AMPLITUDE * np.asarray(sigma_gas, dtype=np.float64) ** KENNICUTT98_SLOPE


def ks_offset_dex(sigma_gas, sigma_sfr):
    """log10 Sigma_SFR - log10 K98(Sigma_gas) [dex]; NaN where either is not positive."""
    g = np.asarray(sigma_gas, dtype=np.float64)
    s = np.asarray(sigma_sfr, dtype=np.float64)
    ok = (g > 0) & (s > 0)
    out = np.full(np.broadcast(g, s).shape, np.nan)
    out[ok] = np.log10(s[ok]) - np.log10(kennicutt98(g[ok]))
    return out


def fit_power_law(sigma_gas, sigma_sfr, gas_threshold: float = 0.0) -> dict:
    """Least-squares fit log10 Sigma_SFR = log10 A + N log10 Sigma_gas over the points with Sigma_SFR > 0 and
    Sigma_gas > ``gas_threshold``.

    Returns ``{"slope", "slope_err", "log_amplitude", "log_amplitude_err", "scatter_dex", "n_fit", "n_zero"}``:
    N = S_xy / S_xx, its standard error sqrt(s^2 / S_xx) with s^2 = sum(r^2) / (n - 2), the intercept's
    sqrt(s^2 (1/n + xbar^2 / S_xx)), s itself, the points fitted, and the points above the threshold with
    Sigma_SFR = 0.  NaN where fewer than 3 points (2 for the slope without its error).
    """
    g = np.asarray(sigma_gas, dtype=np.float64)
    s = np.asarray(sigma_sfr, dtype=np.float64)
    above = g > gas_threshold
    use = above & (s > 0)
    n = int(np.count_nonzero(use))
    out = {"slope": math.nan, "slope_err": math.nan, "log_amplitude": math.nan, "log_amplitude_err": math.nan,
           "scatter_dex": math.nan, "n_fit": n, "n_zero": int(np.count_nonzero(above & ~(s > 0)))}
    if n < 2:
        return out
    x, y = np.log10(g[use]), np.log10(s[use])
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    if not sxx > 0:
        return out
    b = float(np.sum((x - xm) * (y - ym)) / sxx)
    a = float(ym - b * xm)
    out.update(slope=b, log_amplitude=a)
    if n > 2:
        s2 = float(np.sum((y - a - b * x) ** 2)) / (n - 2)
        out.update(slope_err=math.sqrt(s2 / sxx), log_amplitude_err=math.sqrt(s2 * (1.0 / n + xm * xm / sxx)),
                   scatter_dex=math.sqrt(s2))
    return out


# --------------------------------------------------------------------------------------------- phase diagram


def temperature_from_u(u_cgs, mu, gamma: float = 5.0 / 3.0):
    """T [K] = (gamma - 1) mu m_H u / k_B of the specific internal energy ``u_cgs`` [erg g^-1]."""
    return (gamma - 1.0) * np.asarray(mu) * _PROTON * np.asarray(u_cgs, dtype=np.float64) / _BOLTZMANN


def hydrogen_density(rho_cgs, X: float):
    """n_H = X rho / m_H [cm^-3] of the physical density ``rho_cgs`` [g cm^-3]."""
    return X * np.asarray(rho_cgs, dtype=np.float64) / _PROTON


def phase_histogram(log_nH, log_T, mass, bins=100, ranges=None):
    """Mass in bins of (log10 n_H, log10 T): ``(H, nH_edges, T_edges)`` with H[i, j] the mass in
    [nH_edges[i], nH_edges[i+1]) x [T_edges[j], T_edges[j+1]); ``ranges`` ((lo, hi), (lo, hi)) or None (the
    data's extent, widened by 1e-6 dex so that the extremes fall inside)."""
    log_nH = np.asarray(log_nH, dtype=np.float64)
    log_T = np.asarray(log_T, dtype=np.float64)
    if ranges is None:
        ranges = [(float(v.min()) - 1e-6, float(v.max()) + 1e-6) if v.size else (0.0, 1.0) for v in (log_nH, log_T)]
        ranges = [(lo, hi) if hi > lo + 2e-6 else (lo - 0.5, hi + 0.5) for lo, hi in ranges]
    H, xe, ye = np.histogram2d(log_nH, log_T, bins=bins, range=ranges, weights=np.asarray(mass, dtype=np.float64))
    return H, xe, ye


# --------------------------------------------------------------------------------------------- projection


def projected_kernel_table(n: int = KERNEL_TABLE_POINTS) -> np.ndarray:
    r"""g(q) on q = linspace(0, 1, n): the cubic spline's (support radius 1, sigma_3 = 8/pi) line-of-sight
    integral (module docstring), 40-point Gauss-Legendre on s in [0, sqrt(1/4 - q^2)] and
    [sqrt(max(0, 1/4 - q^2)), sqrt(1 - q^2)]; g(1) = 0."""
    q = np.linspace(0.0, 1.0, n)
    xg, wg = np.polynomial.legendre.leggauss(40)

    def F(r):
        return np.where(r < 0.5, 1.0 - 6.0 * r**2 + 6.0 * r**3, np.where(r < 1.0, 2.0 * (1.0 - r) ** 3, 0.0))

    out = np.zeros(n)
    for i, qi in enumerate(q):
        s_end = math.sqrt(max(1.0 - qi * qi, 0.0))
        s_mid = math.sqrt(max(0.25 - qi * qi, 0.0))
        total = 0.0
        for lo, hi in ((0.0, s_mid), (s_mid, s_end)):
            if hi > lo:
                s = 0.5 * (hi - lo) * xg + 0.5 * (hi + lo)
                total += 0.5 * (hi - lo) * float(np.sum(wg * F(np.sqrt(qi * qi + s * s))))
        out[i] = 2.0 * (8.0 / math.pi) * total
    out[-1] = 0.0
    return out


_TABLE = None


def _kernel_table() -> np.ndarray:
    global _TABLE
    if _TABLE is None:
        _TABLE = projected_kernel_table()
    return _TABLE


def projected_kernel(R, h):
    """Sigma per unit mass [1 / length^2] at projected distance R of a particle of smoothing length h:
    g(R/h) / h^2 (linear interpolation of :func:`projected_kernel_table`), 0 for R >= h."""
    tab = _kernel_table()
    q = np.asarray(R, dtype=np.float64) / np.asarray(h, dtype=np.float64)
    g = np.interp(q, np.linspace(0.0, 1.0, tab.size), tab, right=0.0)
    return g / np.asarray(h, dtype=np.float64) ** 2


@njit(cache=True, inline="always")
def _table_at(table, q, nt):
    """Linear interpolation of the projected kernel ``table`` (nt + 1 points on [0, 1]) at q in [0, 1)."""
    t = q * nt
    it = int(t)
    if it >= nt:
        it = nt - 1
    f = t - it
    return table[it] * (1.0 - f) + table[it + 1] * f


@njit(cache=True)
def _deposit(x, y, h, w, x0, y0, dx, dy, nx, ny, table, big):
    """Maps (K, nx, ny) of sum_p w[k, p] W_p(pixel) / (dx dy), each particle's footprint normalised to 1
    (module docstring); pixel (i, j) covers [x0 + i dx, x0 + (i+1) dx) x [y0 + j dy, ...)."""
    nk = w.shape[0]
    out = np.zeros((nk, nx, ny))
    nt = table.shape[0] - 1
    inv_area = 1.0 / (dx * dy)
    for p in range(x.shape[0]):
        fx = (x[p] - x0) / dx
        fy = (y[p] - y0) / dy
        hp = max(h[p], 0.0)
        rx = hp / dx
        ry = hp / dy
        if fx + rx < -0.5 or fy + ry < -0.5 or fx - rx > nx + 0.5 or fy - ry > ny + 0.5:
            continue
        i_lo = int(math.ceil(fx - rx - 0.5))  # noqa: RUF046 (numba)
        i_hi = int(math.floor(fx + rx - 0.5))  # noqa: RUF046 (numba)
        j_lo = int(math.ceil(fy - ry - 0.5))  # noqa: RUF046 (numba)
        j_hi = int(math.floor(fy + ry - 0.5))  # noqa: RUF046 (numba)
        total = 0.0
        if rx > big and ry > big:
            # wide footprint: the pixel sum is the integral, (h^2 / (dx dy)) int g 2 pi q dq, to < 1e-6
            total = hp * hp * inv_area
        elif hp > 0.0:
            for i in range(i_lo, i_hi + 1):
                ddx = (i + 0.5 - fx) * dx
                for j in range(j_lo, j_hi + 1):
                    ddy = (j + 0.5 - fy) * dy
                    q = math.sqrt(ddx * ddx + ddy * ddy) / hp
                    if q < 1.0:
                        total += _table_at(table, q, nt)
        if not total > 0.0:
            # no pixel centre inside the kernel: everything into the pixel holding the particle
            i = int(math.floor(fx))  # noqa: RUF046 (numba)
            j = int(math.floor(fy))  # noqa: RUF046 (numba)
            if 0 <= i < nx and 0 <= j < ny:
                for k in range(nk):
                    out[k, i, j] += w[k, p] * inv_area
            continue
        norm = inv_area / total
        for i in range(max(i_lo, 0), min(i_hi, nx - 1) + 1):
            ddx = (i + 0.5 - fx) * dx
            for j in range(max(j_lo, 0), min(j_hi, ny - 1) + 1):
                ddy = (j + 0.5 - fy) * dy
                q = math.sqrt(ddx * ddx + ddy * ddy) / hp
                if q < 1.0:
                    g = _table_at(table, q, nt) * norm
                    for k in range(nk):
                        out[k, i, j] += w[k, p] * g
    return out


def sph_project(x, y, h, weights, extent, pixels) -> np.ndarray:
    """SPH-kernel projection of particles at (x, y) with smoothing lengths (support radii) ``h``.

    Parameters
    ----------
    x, y, h : (N,) arrays in one length unit.
    weights : (N,) or (K, N): the quantities to project (masses; masses times temperature ...).
    extent : (x_min, x_max, y_min, y_max) of the map.
    pixels : (nx, ny) or one int for both.

    Returns
    -------
    (K, nx, ny) array (K = 1 for 1D ``weights``): sum_p w_p W_p / pixel area, i.e. weight per unit area; index
    [k, i, j] is the pixel at x_min + (i + 1/2) dx, y_min + (j + 1/2) dy.  sum(map) dx dy equals the weights of
    the particles whose footprints lie inside the map exactly (module docstring).
    """
    if np.ndim(pixels) == 0:
        pixels = (int(pixels), int(pixels))
    nx, ny = int(pixels[0]), int(pixels[1])
    if nx < 1 or ny < 1:
        raise ValueError(f"the map needs at least one pixel per side, got {nx} x {ny}")
    x0, x1, y0, y1 = (float(v) for v in extent)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"empty map extent {extent}")
    w = np.ascontiguousarray(np.atleast_2d(np.asarray(weights, dtype=np.float64)))
    return _deposit(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64),
                    np.ascontiguousarray(h, dtype=np.float64), w, x0, y0, (x1 - x0) / nx, (y1 - y0) / ny, nx, ny,
                    _kernel_table(), float(WIDE_FOOTPRINT_PIXELS))
