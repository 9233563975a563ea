"""Ewald summation for periodic boxes: the reference for the TreePM force.

The periodic potential of a unit point mass at the origin in a cube of side ``L`` filled with a
uniform neutralising background (Hernquist, Bouchet & Suto 1991, eq. 2.10-2.14) is
``phi = -G psi_E`` with::

    psi_E(x) = sum_n erfc(alpha |x - nL|) / |x - nL|
             + (4 pi / L^3) sum_{k != 0} exp(-k^2 / 4 alpha^2) / k^2 cos(k.x)  -  pi / (alpha^2 L^3)

(``k = 2 pi h / L``, ``h`` integer vectors) and the acceleration is ``a = G grad psi_E``::

    grad psi_E = - sum_n (x_n / r_n^3) [erfc(alpha r_n) + 2 alpha r_n / sqrt(pi) exp(-alpha^2 r_n^2)]
                 - (4 pi / L^3) sum_{k != 0} (k / k^2) exp(-k^2 / 4 alpha^2) sin(k.x).

With ``alpha = 2/L`` the real sum over ``|n_i| <= 3`` and the Fourier sum over ``|h|^2 <= 10``
converge to ~1e-12 (checked in the tests against larger sums).  The constant is chosen so that
``psi_E`` has zero mean over the box (the PM convention, k = 0 mode removed).  The self term
``c = lim_{x->0} (psi_E - 1/|x|) = -2.8372975 / L`` (the Madelung constant of the simple cubic
lattice) is the interaction of a particle with its own images and the background.

For N-body references the smooth correction ``psi_E - 1/r`` (and its gradient) is tabulated on
a grid over one octant ``[0, L/2]^3`` and interpolated trilinearly (the field has reflection
symmetry); the table is validated against the direct sums in
``tests/consistency/test_gravity_ewald.py``.  The pair term uses the nearest image with the
spline softening of :mod:`eunha.gravity.softening` (valid for ``h < L/2``).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numba import njit, prange

from .softening import long_range_d1, long_range_psi, spline_g, spline_psi

__all__ = [
    "EWALD_MADELUNG",
    "ewald_correction",
    "ewald_correction_table",
    "ewald_self_constant",
    "ewald_sum",
    "ewald_summation",
]

log = logging.getLogger(__name__)

#: ``-L * c``: the Madelung constant of the simple cubic lattice with neutralising background.
EWALD_MADELUNG = 2.8372974794806

_SQRT_PI = math.sqrt(math.pi)


def _lattice(nmax, r2max):
    """Integer vectors with ``|n_i| <= nmax`` and ``|n|^2 <= r2max`` (float64, (K,3))."""
    g = np.arange(-nmax, nmax + 1)
    n = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    n2 = (n * n).sum(axis=1)
    return np.ascontiguousarray(n[n2 <= r2max], dtype=np.float64)


@njit(cache=True)
def _ewald_point(x, y, z, L, alpha, nvec, hvec, correction):
    """Ewald ``psi_E`` and ``grad psi_E`` at ``(x,y,z)`` for a unit mass at the origin.

    With ``correction`` the nearest (n = 0) Newtonian term ``1/r`` and ``-x/r^3`` is removed
    (analytically, so the result is regular at the origin).
    """
    psi = 0.0
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for q in range(nvec.shape[0]):
        dx = x - nvec[q, 0] * L
        dy = y - nvec[q, 1] * L
        dz = z - nvec[q, 2] * L
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        is_zero = nvec[q, 0] == 0.0 and nvec[q, 1] == 0.0 and nvec[q, 2] == 0.0
        if is_zero and correction:
            # erfc(ar)/r - 1/r = -erf(ar)/r ; its gradient is -D1_long * x
            psi -= long_range_psi(r, alpha)
            d1 = -long_range_d1(r, alpha)
        else:
            if r == 0.0:
                continue
            ar = alpha * r
            psi += math.erfc(ar) / r
            d1 = -(math.erfc(ar) + 2.0 * ar / _SQRT_PI * math.exp(-ar * ar)) / (r * r * r)
        fx += d1 * dx
        fy += d1 * dy
        fz += d1 * dz
    pre = 4.0 * math.pi / (L * L * L)
    twopi_l = 2.0 * math.pi / L
    for q in range(hvec.shape[0]):
        kx = twopi_l * hvec[q, 0]
        ky = twopi_l * hvec[q, 1]
        kz = twopi_l * hvec[q, 2]
        k2 = kx * kx + ky * ky + kz * kz
        if k2 == 0.0:
            continue
        w = pre * math.exp(-k2 / (4.0 * alpha * alpha)) / k2
        ph = kx * x + ky * y + kz * z
        psi += w * math.cos(ph)
        s = w * math.sin(ph)
        fx -= s * kx
        fy -= s * ky
        fz -= s * kz
    psi -= math.pi / (alpha * alpha * L * L * L)
    return psi, fx, fy, fz


@njit(cache=True, parallel=True)
def _ewald_many(d, L, alpha, nvec, hvec, correction, psi, grad):
    for i in prange(d.shape[0]):
        p, fx, fy, fz = _ewald_point(d[i, 0], d[i, 1], d[i, 2], L, alpha, nvec, hvec, correction)
        psi[i] = p
        grad[i, 0] = fx
        grad[i, 1] = fy
        grad[i, 2] = fz


def ewald_sum(separations, box_size, *, correction=False, nreal=3, hmax2=10, alpha=None):
    """Direct Ewald sums for unit masses: ``psi_E`` and ``grad psi_E`` at each separation.

    Parameters
    ----------
    separations : (n, 3) float64
        ``x_target - x_source`` (any image: reduced to the minimum image first).
    box_size : float
        Box side ``L``.
    correction : bool
        Subtract the nearest-image Newtonian part (``1/r`` and ``-x/r^3`` of the minimum
        image).
    nreal : int
        Real-space images ``|n_i| <= nreal``.
    hmax2 : int
        Fourier modes ``|h|^2 <= hmax2``.
    alpha : float, optional
        Splitting parameter (default ``2/L``).

    Returns
    -------
    psi : (n,) float64
        Potential is ``-G m psi``.
    grad : (n, 3) float64
        Acceleration is ``G m grad``.
    """
    L = float(box_size)
    if alpha is None:
        alpha = 2.0 / L
    d = np.atleast_2d(np.asarray(separations, dtype=np.float64))
    d = np.ascontiguousarray(d - L * np.round(d / L))  # the real sum assumes the primary cell
    nvec = _lattice(nreal, 3 * nreal * nreal)
    hvec = _lattice(math.isqrt(hmax2) + 1, hmax2)
    psi = np.empty(d.shape[0])
    grad = np.empty((d.shape[0], 3))
    _ewald_many(d, L, float(alpha), nvec, hvec, bool(correction), psi, grad)
    return psi, grad


def ewald_self_constant(box_size, **kw):
    """Self term ``c = lim_{x->0} (psi_E(x) - 1/|x|)``; equals ``-2.8372975 / L``."""
    psi, _ = ewald_sum(np.zeros((1, 3)), box_size, correction=True, **kw)
    return float(psi[0])


_TABLES: dict[int, np.ndarray] = {}


def ewald_correction_table(n=64):
    """Correction field ``psi_E - 1/r`` and ``grad psi_E + x/r^3`` for ``L = 1`` on ``[0, 1/2]^3``.

    Returns a (n+1, n+1, n+1, 4) float64 array (psi, gx, gy, gz) on the nodes ``i / (2n)``;
    computed once per process and cached.
    """
    n = int(n)
    if n not in _TABLES:
        log.info("computing Ewald correction table with %d^3 cells", n)
        g = np.arange(n + 1) / (2.0 * n)
        pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        psi, grad = ewald_sum(pts, 1.0, correction=True)
        tab = np.empty((n + 1, n + 1, n + 1, 4))
        tab[..., 0] = psi.reshape(n + 1, n + 1, n + 1)
        tab[..., 1:] = grad.reshape(n + 1, n + 1, n + 1, 3)
        _TABLES[n] = tab
    return _TABLES[n]


@njit(cache=True)
def _interp_correction(dx, dy, dz, L, tab):
    """Trilinear interpolation of the correction at a minimum-image separation."""
    n = tab.shape[0] - 1
    scale = 2.0 * n / L
    sx = 1.0
    sy = 1.0
    sz = 1.0
    if dx < 0.0:
        dx = -dx
        sx = -1.0
    if dy < 0.0:
        dy = -dy
        sy = -1.0
    if dz < 0.0:
        dz = -dz
        sz = -1.0
    ux = dx * scale
    uy = dy * scale
    uz = dz * scale
    ix = min(int(ux), n - 1)
    iy = min(int(uy), n - 1)
    iz = min(int(uz), n - 1)
    tx = ux - ix
    ty = uy - iy
    tz = uz - iz
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    out3 = 0.0
    for a in range(2):
        wa = tx if a == 1 else 1.0 - tx
        for b in range(2):
            wb = wa * (ty if b == 1 else 1.0 - ty)
            for c in range(2):
                w = wb * (tz if c == 1 else 1.0 - tz)
                out0 += w * tab[ix + a, iy + b, iz + c, 0]
                out1 += w * tab[ix + a, iy + b, iz + c, 1]
                out2 += w * tab[ix + a, iy + b, iz + c, 2]
                out3 += w * tab[ix + a, iy + b, iz + c, 3]
    il = 1.0 / L
    il2 = il * il
    return out0 * il, sx * out1 * il2, sy * out2 * il2, sz * out3 * il2


@njit(cache=True, parallel=True)
def _ewald_interp_many(d, L, tab, psi, grad):
    for i in prange(d.shape[0]):
        p, gx, gy, gz = _interp_correction(d[i, 0], d[i, 1], d[i, 2], L, tab)
        psi[i] = p
        grad[i, 0] = gx
        grad[i, 1] = gy
        grad[i, 2] = gz


def ewald_correction(separations, box_size, *, table_size=64):
    """Tabulated correction ``(psi_E - 1/r, grad psi_E + x/r^3)`` at minimum-image separations."""
    L = float(box_size)
    d = np.ascontiguousarray(np.atleast_2d(separations), dtype=np.float64)
    d = d - L * np.round(d / L)
    psi = np.empty(d.shape[0])
    grad = np.empty((d.shape[0], 3))
    _ewald_interp_many(d, L, ewald_correction_table(table_size), psi, grad)
    return psi, grad


@njit(cache=True, parallel=True)
def _ewald_nbody(tpos, th, tself, pos, mass, h, L, G, tab, acc, pot):
    n = tpos.shape[0]
    ns = pos.shape[0]
    half = 0.5 * L
    for t in prange(n):
        xi = tpos[t, 0]
        yi = tpos[t, 1]
        zi = tpos[t, 2]
        hi = th[t]
        me = tself[t]
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        for j in range(ns):
            if j == me:
                continue
            dx = xi - pos[j, 0]
            dy = yi - pos[j, 1]
            dz = zi - pos[j, 2]
            dx -= L * math.floor(dx / L + 0.5)
            dy -= L * math.floor(dy / L + 0.5)
            dz -= L * math.floor(dz / L + 0.5)
            if dx > half:
                dx -= L
            if dy > half:
                dy -= L
            if dz > half:
                dz -= L
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            hh = h[j]
            hh = max(hh, hi)
            cp, cx, cy, cz = _interp_correction(dx, dy, dz, L, tab)
            gm = G * mass[j]
            if r > 0.0 or hh > 0.0:
                g = spline_g(r, hh)
                ax -= gm * g * dx
                ay -= gm * g * dy
                az -= gm * g * dz
                ph -= gm * spline_psi(r, hh)
            ax += gm * cx
            ay += gm * cy
            az += gm * cz
            ph -= gm * cp
        acc[t, 0] = ax
        acc[t, 1] = ay
        acc[t, 2] = az
        pot[t] = ph


def ewald_summation(
    positions,
    masses,
    box_size,
    softening=0.0,
    *,
    G=1.0,
    targets=None,
    table_size=64,
    self_term=True,
):
    """Periodic reference accelerations and potentials by Ewald summation.

    ``a_i = G sum_{j != i} m_j [ -g_soft(r) d + grad psi_corr(d) ]`` with ``d`` the minimum-image
    separation ``x_i - x_j``, ``g_soft`` the spline kernel (``h = 2.8 eps``) and
    ``psi_corr = psi_E - 1/r`` from the validated correction table; O(n_target N).

    Parameters
    ----------
    positions : (N, 3) float64
        Positions (any values; reduced periodically).
    masses : (N,) float64
    box_size : float
    softening : float or (N,) float64
        Plummer-equivalent softening ``eps`` (must satisfy ``2.8 eps < L/2``).
    G : float
    targets : None or (n,) int array
        Particles to evaluate (default all).
    table_size : int
        Correction-table cells per octant side (64: interpolation error of the force
        ~1e-6 of the typical pair force, see the tests).
    self_term : bool
        Add ``-G m_i c`` (``c = -2.8373/L``) to each potential: the particle's interaction with
        its own images and the background, so that ``0.5 sum m_i phi_i`` is the total energy.

    Returns
    -------
    acc : (n, 3) float64
    pot : (n,) float64
    """
    L = float(box_size)
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    m = np.ascontiguousarray(masses, dtype=np.float64)
    n = pos.shape[0]
    h = np.ascontiguousarray(np.broadcast_to(2.8 * np.asarray(softening, np.float64), (n,)))
    tidx = (
        np.arange(n, dtype=np.int64)
        if targets is None
        else np.ascontiguousarray(targets, dtype=np.int64)
    )
    tab = ewald_correction_table(table_size)
    acc = np.empty((tidx.size, 3))
    pot = np.empty(tidx.size)
    _ewald_nbody(
        np.ascontiguousarray(pos[tidx]),
        np.ascontiguousarray(h[tidx]),
        tidx,
        pos,
        m,
        h,
        L,
        float(G),
        tab,
        acc,
        pot,
    )
    if self_term:
        pot += G * m[tidx] * EWALD_MADELUNG / L
    return acc, pot
