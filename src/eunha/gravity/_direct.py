"""Direct-summation reference (numba): softened Newtonian gravity of an isolated system.

O(N_target N_source); used as the reference for the tree.  Same kernel and conventions as
:mod:`eunha.gravity.softening` (spline kernel, ``h_ij = max(h_i, h_j)``, ``h = 2.8 eps``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .softening import spline_g, spline_psi

__all__ = ["direct_kernel", "direct_summation"]


@njit(cache=True, parallel=True)
def direct_kernel(tpos, th, tself, spos, smass, sh, G, acc, pot):
    """Fill ``acc`` (n,3) and ``pot`` (n,) for targets ``tpos`` from sources ``spos``.

    ``tself[t]`` is the source index of target ``t`` (skipped), or -1.  Pairs at zero distance
    with zero softening are skipped (no NaN).  Each target sums its sources in index order, so
    the result does not depend on the number of threads.
    """
    n = tpos.shape[0]
    ns = spos.shape[0]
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
            dx = xi - spos[j, 0]
            dy = yi - spos[j, 1]
            dz = zi - spos[j, 2]
            r2 = dx * dx + dy * dy + dz * dz
            h = sh[j]
            h = max(h, hi)
            if r2 == 0.0 and h == 0.0:
                continue
            r = np.sqrt(r2)
            gm = G * smass[j]
            g = spline_g(r, h)
            ax -= gm * g * dx
            ay -= gm * g * dy
            az -= gm * g * dz
            ph -= gm * spline_psi(r, h)
        acc[t, 0] = ax
        acc[t, 1] = ay
        acc[t, 2] = az
        pot[t] = ph


def direct_summation(positions, masses, softening, *, G=1.0, targets=None):
    """Softened direct-summation accelerations and potentials of an isolated system.

    Parameters
    ----------
    positions : (N, 3) float64
    masses : (N,) float64
    softening : float or (N,) float64
        Plummer-equivalent softening ``eps`` (spline support ``h = 2.8 eps``).
    G : float
        Gravitational constant in internal units.
    targets : None or (n,) int array
        Indices of the particles to evaluate (default: all).

    Returns
    -------
    acc : (n, 3) float64
        ``a_i = -G sum_{j != i} m_j g(r_ij) (x_i - x_j)`` (exact to round-off).
    pot : (n,) float64
        ``phi_i = -G sum_{j != i} m_j psi(r_ij)`` (self term excluded).
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    m = np.ascontiguousarray(masses, dtype=np.float64)
    n = pos.shape[0]
    h = np.ascontiguousarray(np.broadcast_to(2.8 * np.asarray(softening, np.float64), (n,)))
    if targets is None:
        tidx = np.arange(n, dtype=np.int64)
    else:
        tidx = np.ascontiguousarray(targets, dtype=np.int64)
    acc = np.empty((tidx.size, 3))
    pot = np.empty(tidx.size)
    direct_kernel(
        np.ascontiguousarray(pos[tidx]),
        np.ascontiguousarray(h[tidx]),
        tidx,
        pos,
        m,
        h,
        float(G),
        acc,
        pot,
    )
    return acc, pot
