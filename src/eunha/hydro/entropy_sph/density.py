"""SPH density loop of the entropy-conserving scheme (Springel & Hernquist 2002; GADGET-2 form).

For every target particle ``i`` (with smoothing length ``h_i`` = kernel support radius, set by the
caller as the distance to the ``N_ngb``-th nearest gas particle counting ``i`` itself) this computes

* ``rho_i = sum_j m_j W(r_ij, h_i)``                         (self included)
* ``drho_i/dh_i = sum_j m_j dW/dh(r_ij, h_i)``               (at fixed positions)
* ``f_i = (1 + h_i / (d rho_i) drho_i/dh_i)^-1``             (paper eq. 19, generalised to d dims)
* ``div v_i = -(f_i/rho_i) sum_j m_j v_ij . grad_i W(r_ij, h_i)``
* ``|curl v|_i = (f_i/rho_i) |sum_j m_j v_ij x grad_i W(r_ij, h_i)|``

with ``x_ij = x_i - x_j`` (periodic minimum image), ``v_ij = v_i - v_j`` and
``grad_i W = dW/dr x_ij / r_ij``.  These are the standard SPH estimators times the grad-h factor
``f_i``: with it, ``div v = -(1/rho) drho/dt`` is the exact Lagrangian rate of the grad-h density
(Springel & Hernquist 2002), so ``sum_i m_i v_i . a_i^P = sum_i m_i P_i div v_i / rho_i`` holds to
round-off with :func:`~eunha.hydro.entropy_sph.sph_forces`; on a lattice it also removes the
lattice-sum bias of the gradient (2% at h = 2a).  The plain estimator is ``div_v / f_gradh``.
Both are used for the Balsara switch (and may be used to predict rho and h during drifts).

Guard on ``f``: the denominator ``x = 1 + h/(d rho) drho/dh`` tends to 0 when the density is
dominated by the self term (a lone particle: ``drho/dh -> -d rho / h``) and can become large when
many neighbours sit just inside ``h``.  ``f`` is therefore clipped to ``[f_min, f_max]``
(defaults 1/10 and 10; the value is ``f_max`` when ``x <= 1/f_max``, including ``x <= 0``, and
``f_min`` when ``x >= 1/f_min``); a non-finite ``x`` gives ``f = 1``.  For a uniform medium
``f = 1`` to a few per cent.  Measured on 20000 random (Poisson) particles with the exact kNN h: 3D
n_ngb = 32 gives f in [0.81, 3.25] (99.9% below 2.45), n_ngb = 48 [0.73, 2.30]; 2D n_ngb = 32 [0.58, 2.59];
2D n_ngb = 16 up to 4.5; only 1D random sets with 7 neighbours reach 30.  f never falls below 1/3.  So the clip
at 10 acts on no random 3D or 2D set at the usual neighbour numbers (the earlier clip at 3 acted on 5e-5 of the
3D n_ngb = 32 particles and on 0.4% of 2D n_ngb = 16, where it breaks the force's consistency with the
density); it remains a guard against self-dominated densities (tests/unit/test_review_findings.py).

Units: any consistent set; ``rho`` in M L^-d, ``drho_dh`` in M L^-(d+1), ``div_v``/``curl_v`` in
T^-1.  Whether quantities are comoving or physical is the caller's choice (the loop is unit-blind).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from eunha.hydro.kernels import kernel_id, kernel_norm, kernel_shape, kernel_shape_dq, min_image

__all__ = ["sph_density", "density_loop"]

#: Default lower clip of the grad-h factor f (see module docstring).
F_GRADH_MIN = 1.0 / 10.0
#: Default upper clip of the grad-h factor f (see module docstring).
F_GRADH_MAX = 10.0


@njit(cache=True, parallel=True)
def density_loop(
    pos, vel, mass, h, targets, ngb_idx, ncol, ndim, box, periodic, kid, f_min, f_max,
    rho, drho_dh, f_gradh, div_v, curl_v,
):
    """Numba density loop (see the module docstring for the estimators).

    Parameters
    ----------
    pos, vel : ndarray (N, 3) float64
        Positions and velocities of all gas particles.
    mass, h : ndarray (N,) float64
        Masses and smoothing lengths (support radii).
    targets : ndarray (n,) int64
        Original indices of the particles to update.
    ngb_idx : ndarray (n, >= ncol) int32 or int64
        Neighbour indices of ``targets[t]`` (self included); entries < 0 are skipped.
    ncol : int
        Number of leading columns of ``ngb_idx`` that are the neighbours.
    ndim : int
        Number of dimensions (1, 2, 3).
    box : ndarray (3,) float64
        Box lengths (axes with ``box <= 0`` are never wrapped).
    periodic : bool
        Minimum-image convention on.
    kid : int
        Kernel id (:mod:`eunha.hydro.kernels`).
    f_min, f_max : float
        Clip range of the grad-h factor.
    rho, drho_dh, f_gradh, div_v, curl_v : ndarray (n,) float64
        Outputs, overwritten.
    """
    n = targets.shape[0]
    k = ncol
    norm = kernel_norm(ndim, kid)
    for t in prange(n):
        i = targets[t]
        hi = h[i]
        hinv = 1.0 / hi
        hinvd = hinv
        if ndim >= 2:
            hinvd *= hinv
        if ndim >= 3:
            hinvd *= hinv
        wnorm = norm * hinvd
        gnorm = wnorm * hinv
        xi0 = pos[i, 0]
        xi1 = pos[i, 1]
        xi2 = pos[i, 2]
        vi0 = vel[i, 0]
        vi1 = vel[i, 1]
        vi2 = vel[i, 2]
        rho_s = 0.0
        drho_s = 0.0
        div_s = 0.0
        cx = 0.0
        cy = 0.0
        cz = 0.0
        for a in range(k):
            j = ngb_idx[t, a]
            if j < 0:
                continue
            dx = min_image(xi0 - pos[j, 0], box[0], periodic)
            dy = min_image(xi1 - pos[j, 1], box[1], periodic)
            dz = min_image(xi2 - pos[j, 2], box[2], periodic)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            q = r * hinv
            if q >= 1.0:
                continue
            fq = kernel_shape(q, ndim, kid)
            dfq = kernel_shape_dq(q, ndim, kid)
            mj = mass[j]
            rho_s += mj * fq
            drho_s += mj * (ndim * fq + q * dfq)
            if r > 0.0:
                fac = mj * dfq / r
                dv0 = vi0 - vel[j, 0]
                dv1 = vi1 - vel[j, 1]
                dv2 = vi2 - vel[j, 2]
                div_s += fac * (dv0 * dx + dv1 * dy + dv2 * dz)
                cx += fac * (dv1 * dz - dv2 * dy)
                cy += fac * (dv2 * dx - dv0 * dz)
                cz += fac * (dv0 * dy - dv1 * dx)
        rho_t = wnorm * rho_s
        drho_t = -gnorm * drho_s
        rho[t] = rho_t
        drho_dh[t] = drho_t
        if rho_t > 0.0:
            x = 1.0 + hi * drho_t / (ndim * rho_t)
            if not math.isfinite(x):
                f = 1.0
            elif x * f_max <= 1.0:
                f = f_max
            elif x * f_min >= 1.0:
                f = f_min
            else:
                f = 1.0 / x
            f_gradh[t] = f
            div_v[t] = -f * gnorm * div_s / rho_t
            curl_v[t] = f * gnorm * math.sqrt(cx * cx + cy * cy + cz * cz) / rho_t
        else:
            f_gradh[t] = 1.0
            div_v[t] = 0.0
            curl_v[t] = 0.0


def sph_density(
    pos: np.ndarray,
    vel: np.ndarray,
    mass: np.ndarray,
    h: np.ndarray,
    targets: np.ndarray,
    ngb_idx: np.ndarray,
    *,
    ndim: int,
    box: np.ndarray | None,
    periodic: bool,
    kernel: str | int = "cubic_spline",
    f_min: float = F_GRADH_MIN,
    f_max: float = F_GRADH_MAX,
    n_cols: int | None = None,
) -> dict[str, np.ndarray]:
    """SPH density, grad-h factor, velocity divergence and curl for a set of target particles.

    ``rho_i = sum_j m_j W(r_ij, h_i)`` (self included), ``f_i = (1 + h_i/(d rho_i) drho_i/dh_i)^-1``
    (paper eq. 19 with ``1/3 -> 1/d``), ``div v`` and ``|curl v|`` by the standard SPH estimators
    times ``f_i`` (so ``div v = -(1/rho) drho/dt``; module docstring).  ``h`` is the kernel
    support radius (GADGET convention).

    Parameters
    ----------
    pos, vel : ndarray (N, 3) float64
        Positions and velocities of all gas particles (unused axes zero in 1D/2D).
    mass, h : ndarray (N,) float64
        Masses and smoothing lengths (support radii) of all gas particles.
    targets : ndarray (n,) int64
        Original indices of the particles to update (any subset, e.g. the active ones).
    ngb_idx : ndarray (n, k) int32 or int64
        For each target, the original indices of its ``k`` nearest neighbours, self included,
        ``h[targets[t]]`` being the distance to the k-th.  Entries < 0 are ignored (padding).
    n_cols : int, optional
        Use only the first ``n_cols`` columns of ``ngb_idx`` (default all; a kNN table with one
        column more than the neighbours is passed without a copy).
    ndim : int
        1, 2 or 3.
    box : ndarray (3,) float64 or None
        Periodic box lengths (needed when ``periodic``).
    periodic : bool
        Use periodic minimum images.
    kernel : str or int
        ``"cubic_spline"`` (default, the paper's) or ``"wendland_c2"``.
    f_min, f_max : float
        Clip range of the grad-h factor ``f`` (module docstring).

    Returns
    -------
    dict
        ``rho``, ``drho_dh``, ``f_gradh``, ``div_v``, ``curl_v``: arrays (n,) float64 for the
        targets, in target order (the caller scatters them).
    """
    pos, vel, mass, h, box3, targets = _prepare_common(pos, vel, mass, h, box, periodic, targets)
    ngb_idx = _index_array(ngb_idx)
    if ngb_idx.ndim != 2 or ngb_idx.shape[0] != targets.shape[0]:
        raise ValueError(
            f"ngb_idx must be (n_targets, k); got {ngb_idx.shape} for {targets.shape[0]} targets"
        )
    ncol = ngb_idx.shape[1] if n_cols is None else int(n_cols)
    if not 0 < ncol <= ngb_idx.shape[1]:
        raise ValueError(f"n_cols = {n_cols} outside 1..{ngb_idx.shape[1]}")
    if ndim not in (1, 2, 3):
        raise ValueError(f"ndim must be 1, 2 or 3, got {ndim}")
    if not 0.0 < f_min <= 1.0 <= f_max:
        raise ValueError("need 0 < f_min <= 1 <= f_max")
    n = targets.shape[0]
    out = {name: np.empty(n) for name in ("rho", "drho_dh", "f_gradh", "div_v", "curl_v")}
    density_loop(
        pos, vel, mass, h, targets, ngb_idx, ncol, int(ndim), box3, bool(periodic), kernel_id(kernel),
        float(f_min), float(f_max),
        out["rho"], out["drho_dh"], out["f_gradh"], out["div_v"], out["curl_v"],
    )
    return out


def _index_array(idx) -> np.ndarray:
    """Neighbour indices as a C-contiguous int32 or int64 array (the tree's int32 tables pass without a copy)."""
    idx = np.asarray(idx)
    if idx.dtype not in (np.int32, np.int64):
        idx = idx.astype(np.int64)
    return np.ascontiguousarray(idx)


def _prepare_common(pos, vel, mass, h, box, periodic, targets):
    """Dtype/shape checks shared by the wrappers (no per-particle Python work)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    vel = np.ascontiguousarray(vel, dtype=np.float64)
    mass = np.ascontiguousarray(mass, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    npart = pos.shape[0]
    if pos.ndim != 2 or pos.shape[1] != 3 or vel.shape != pos.shape:
        raise ValueError("pos and vel must both be (N, 3)")
    if mass.shape != (npart,) or h.shape != (npart,):
        raise ValueError("mass and h must be (N,)")
    if targets.ndim != 1:
        raise ValueError("targets must be 1-D")
    if periodic:
        if box is None:
            raise ValueError("periodic=True needs box")
        box3 = np.ascontiguousarray(np.broadcast_to(np.asarray(box, dtype=np.float64), (3,)))
    else:
        box3 = np.zeros(3)
    return pos, vel, mass, h, box3, targets
