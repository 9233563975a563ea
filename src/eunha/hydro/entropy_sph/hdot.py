"""The rate of change of the nearest-neighbour smoothing length, dh_i/dt, for the energy correction.

``h_i`` is the distance to the N-th nearest gas particle (self included).  While the N-th neighbour n(i) is
unique, ``dh_i/dt = rhat_{in} . (v_i - v_n)``.  On a lattice (and wherever several particles sit at the N-th
distance) the N-th distance is shared by a *tied set* T; with c particles strictly closer than h_i, the N-th
smallest distance a moment later is the (N - c)-th smallest of the distances of T, so

    dh_i/dt = the (N - c)-th smallest of  rhat_{ij} . (v_i - v_j),  j in T

(the largest rate of T when the shell ends at the N-th neighbour, the smallest when it starts there).  Taking
the rate of whichever tied particle the search happened to return as the N-th instead is arbitrary.

Units: those of ``pos`` and ``vel`` (the kernel frame); distances and rates are minimum-image.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from eunha.hydro.kernels import min_image

__all__ = ["TIE_TOLERANCE", "nth_neighbour_rates", "tied_shell_rates"]

#: distances within this fraction of h of the N-th distance count as tied (lattice shells are equal to
#: round-off, ~1e-16 relative; a real separation on a perturbed lattice is >> 1e-10 h)
TIE_TOLERANCE = 1e-10


@njit(cache=True, parallel=True)
def nth_neighbour_rates(pos, vel, targets, n_th, box, periodic):
    """``rhat . (v_i - v_n)`` of every target i and its N-th neighbour n = ``n_th[t]`` (0 where r = 0), with
    the minimum image on the axes with ``box > 0`` when ``periodic`` -- dh_i/dt where the N-th neighbour is
    unique."""
    out = np.empty(targets.shape[0])
    for t in prange(targets.shape[0]):
        i = targets[t]
        j = n_th[t]
        r2 = 0.0
        w = 0.0
        for a in range(3):
            d = pos[i, a] - pos[j, a]
            if periodic and box[a] > 0.0:
                d -= box[a] * np.rint(d / box[a])
            r2 += d * d
            w += d * (vel[i, a] - vel[j, a])
        r = math.sqrt(r2)
        out[t] = w / r if r > 0.0 else 0.0
    return out


@njit(cache=True, parallel=True)
def tied_shell_rates(pos, vel, targets, offsets, nb_idx, h, n_ngb, tol, box, periodic):
    """dh/dt of each target from its candidate neighbours (CSR ``offsets``/``nb_idx`` holding at least every
    particle within h (1 + tol)); see the module docstring.  Returns (rates, tied_count) per target (each
    target independent: one thread per target)."""
    nt = targets.shape[0]
    rates = np.zeros(nt)
    tied_count = np.zeros(nt, dtype=np.int64)
    for t in prange(nt):
        i = targets[t]
        hi = h[i]
        lo = hi * (1.0 - tol)
        hi_tol = hi * (1.0 + tol)
        closer = 0
        m = 0
        buf = np.empty(offsets[t + 1] - offsets[t])
        for q in range(offsets[t], offsets[t + 1]):
            j = nb_idx[q]
            dx = min_image(pos[i, 0] - pos[j, 0], box[0], periodic)
            dy = min_image(pos[i, 1] - pos[j, 1], box[1], periodic)
            dz = min_image(pos[i, 2] - pos[j, 2], box[2], periodic)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            if r < lo:
                closer += 1
            elif r <= hi_tol and r > 0.0:
                buf[m] = (dx * (vel[i, 0] - vel[j, 0]) + dy * (vel[i, 1] - vel[j, 1])
                          + dz * (vel[i, 2] - vel[j, 2])) / r
                m += 1
        tied_count[t] = m
        if m == 0:
            continue
        # self counts among the N (it is at r = 0 < lo); the N-th is the (n_ngb - closer)-th of the tied set
        rank = n_ngb - closer - 1
        if rank < 0:
            rank = 0
        if rank > m - 1:
            rank = m - 1
        s = np.sort(buf[:m])
        rates[t] = s[rank]
    return rates, tied_count
