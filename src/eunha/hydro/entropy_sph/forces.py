"""SPH force loop of the entropy-conserving scheme (Springel & Hernquist 2002; GADGET-2 form).

Equation of state ``P = A rho^gamma``, sound speed ``c = sqrt(gamma P / rho)`` (paper eq. 23).
For every target ``i``, summing over neighbours ``j != i`` with ``r_ij < max(h_i, h_j)``
(``h`` = kernel support radius; ``x_ij = x_i - x_j`` minimum image, ``v_ij = v_i - v_j``,
``grad_i W(r, h) = dW/dr(r, h) x_ij / r_ij``):

Pressure force with grad-h terms (paper eq. 18)::

    a_i^P = - sum_j m_j [f_i P_i/rho_i^2 grad_i W(r_ij, h_i) + f_j P_j/rho_j^2 grad_i W(r_ij, h_j)]

Artificial viscosity (Monaghan 1997; paper eqs. 20-24), for approaching pairs only::

    w_ij   = v_ij . x_ij / r_ij + H r_ij                 (H = ``hubble_flow``; 0 if not comoving)
    v_sig  = c_i + c_j - 3 w_ij                               (w_ij < 0)
    Pi_ij  = - alpha/2 v_sig w_ij / rho_ij * (B_i + B_j)/2,   rho_ij = (rho_i + rho_j)/2
    a_i^V  = - sum_j m_j Pi_ij grad_i Wbar_ij,   grad_i Wbar = (grad_i W(h_i) + grad_i W(h_j))/2
    dA_i/dt = (gamma - 1) / (2 rho_i^(gamma-1)) sum_j m_j Pi_ij w_ij Wbar'_ij,
    Wbar'_ij = (dW/dr(r_ij, h_i) + dW/dr(r_ij, h_j)) / 2

where ``B`` is the Balsara factor (pass ones to disable).  ``w_ij Wbar'_ij`` is
``v_ij . grad_i Wbar_ij`` with the relative velocity along the pair taken as ``w_ij``, i.e. with
the Hubble flow included (the heating is by the physical velocity difference); for
``hubble_flow = 0`` it is exactly ``v_ij . grad_i Wbar_ij``.  The entropy changes only through
viscosity, and the viscous heating equals minus the viscous work, pair by pair.

Courant signal velocity (paper eq. 28): ``vsig_i = max(2 c_i, max_j (c_i + c_j - 3 min(0, w_ij)))``
over neighbours ``j != i``.

Momentum: the scalar pair factor is computed from commutative operations only (``r``, ``w_ij``,
the bracket, ``Pi_ij`` are bitwise the same for (i, j) and (j, i)), and the direction
``x_ij / r_ij`` is exactly odd, so ``m_i a_i^(j) = -m_j a_j^(i)`` up to one rounding of the mass
product; total momentum is conserved to round-off when the neighbour lists are symmetric (they are,
for ``r_ij < max(h_i, h_j)``).

Units: any consistent set (the loop is unit-blind); cosmological factors of the paper's eqs. 18, 21
and 24 are applied by the caller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from eunha.hydro.entropy_sph.density import _index_array, _prepare_common
from eunha.hydro.kernels import kernel_id, kernel_norm, kernel_shape_dq, min_image

__all__ = [
    "sph_forces", "balsara_switch", "pressure", "sound_speed", "force_loop", "particle_state", "listed_particles",
]

#: Default small-number term of the Balsara switch, in units of c/h (GADGET-2's choice).
BALSARA_EPS = 1.0e-4


def pressure(entropy: np.ndarray, rho: np.ndarray, gamma: float) -> np.ndarray:
    """Pressure ``P = A rho^gamma`` (paper sect. 3.1) [M L^(2-d) T^-2 in d dims]."""
    return np.asarray(entropy) * np.asarray(rho) ** gamma


def sound_speed(entropy: np.ndarray, rho: np.ndarray, gamma: float) -> np.ndarray:
    """Adiabatic sound speed ``c = sqrt(gamma P / rho) = sqrt(gamma A rho^(gamma-1))`` (eq. 23)."""
    return np.sqrt(gamma * np.asarray(entropy) * np.asarray(rho) ** (gamma - 1.0))


def balsara_switch(
    div_v: np.ndarray, curl_v: np.ndarray, c: np.ndarray, h: np.ndarray, eps: float = BALSARA_EPS
) -> np.ndarray:
    """Balsara (1995) shear limiter ``B = |div v| / (|div v| + |curl v| + eps c / h)``.

    Parameters
    ----------
    div_v, curl_v : ndarray
        Velocity divergence and curl magnitude [T^-1] (from :func:`sph_density`).
    c : ndarray
        Sound speed [L T^-1].
    h : ndarray
        Smoothing length (support radius) [L].
    eps : float
        Small-number term in units of ``c/h``.

    Returns
    -------
    ndarray
        ``B`` in ``[0, 1]``; 1 where the denominator vanishes (no flow and ``c = 0``: full
        viscosity is the safe choice).
    """
    adiv = np.abs(np.asarray(div_v, dtype=np.float64))
    den = adiv + np.abs(np.asarray(curl_v, dtype=np.float64)) + eps * np.asarray(c) / np.asarray(h)
    out = np.ones(np.broadcast(adiv, den).shape)
    np.divide(adiv, den, out=out, where=den > 0.0)
    return out


@njit(cache=True, parallel=True)
def particle_state(rho, entropy, f_gradh, h, gamma, ndim, kid, fp, cs, hinv, gnorm, which):
    """Per-particle quantities for the force loop, for the particles ``which`` (the ones the loop reads: the
    targets' neighbours, :func:`listed_particles`); the other entries are left as they are.

    Outputs: ``fp = f A rho^(gamma-2)`` (= f P / rho^2), ``cs`` sound speed, ``hinv = 1/h``,
    ``gnorm = sigma_d / h^(d+1)`` (so ``dW/dr = gnorm F'(r/h)``).  Particles with ``rho <= 0`` get
    ``fp = cs = 0``.
    """
    norm = kernel_norm(ndim, kid)
    for q in prange(which.shape[0]):
        i = which[q]
        r = rho[i]
        if r > 0.0:
            fp[i] = f_gradh[i] * entropy[i] * r ** (gamma - 2.0)
            cs[i] = math.sqrt(gamma * entropy[i] * r ** (gamma - 1.0))
        else:
            fp[i] = 0.0
            cs[i] = 0.0
        hi = 1.0 / h[i]
        hinv[i] = hi
        g = norm * hi * hi
        if ndim >= 2:
            g *= hi
        if ndim >= 3:
            g *= hi
        gnorm[i] = g


@njit(cache=True)
def _mark(nb_idx, lo, hi, flag):
    for q in range(lo, hi):
        flag[nb_idx[q]] = True


def listed_particles(targets, offsets, nb_idx, npart) -> np.ndarray:
    """Sorted indices of the particles a force loop over these lists reads (targets and their neighbours).

    The per-particle state is computed for these only, so a step with few active particles costs in proportion
    to them rather than to N (the state of the others would be computed and never read)."""
    flag = np.zeros(npart, dtype=np.bool_)
    flag[targets] = True
    if offsets.shape[0] > 1:
        _mark(nb_idx, int(offsets[0]), int(offsets[-1]), flag)
    return np.flatnonzero(flag)


@njit(cache=True, parallel=True)
def force_loop(
    pos, vel, mass, h, rho, balsara, alpha_visc, fp, cs, hinv, gnorm, targets, offsets, nb_idx,
    ndim, box, periodic, kid, gamma, hubble_flow, press, uint, alpha_cond, alpha_max,
    acc_p, acc_v, dadt, dudt_cond, vsig_max,
):
    """Numba force loop (equations in the module docstring), shared by the paper's scheme and
    :mod:`eunha.hydro.entropy_sph_ac`.

    ``fp, cs, hinv, gnorm`` come from :func:`particle_state`; ``alpha_visc`` (N,) holds each particle's viscosity
    coefficient, and a pair uses ``alpha_ij = (alpha_i + alpha_j) / 2`` (all equal: the paper's alpha, bit for
    bit).  With ``alpha_cond > 0`` the loop adds the artificial conduction of :mod:`eunha.hydro.entropy_sph_ac`
    (``press``, ``uint``: pressures and specific energies of all particles; otherwise they are not read and may
    be empty; ``alpha_max`` > 0 enables its limiter ``1 - max(alpha_i, alpha_j) / alpha_max``).  Outputs
    (overwritten, length n): ``acc_p`` (n, 3) pressure acceleration, ``acc_v`` (n, 3) viscous acceleration,
    ``dadt`` entropy rate, ``dudt_cond`` the conductive du/dt (0 without conduction), ``vsig_max`` maximum
    signal velocity.
    """
    n = targets.shape[0]
    conduct = alpha_cond > 0.0
    for t in prange(n):
        i = targets[t]
        xi0 = pos[i, 0]
        xi1 = pos[i, 1]
        xi2 = pos[i, 2]
        vi0 = vel[i, 0]
        vi1 = vel[i, 1]
        vi2 = vel[i, 2]
        hi = h[i]
        hinv_i = hinv[i]
        gn_i = gnorm[i]
        fp_i = fp[i]
        c_i = cs[i]
        rho_i = rho[i]
        b_i = balsara[i]
        al_i = alpha_visc[i]
        p_i = press[i] if conduct else 0.0
        u_i = uint[i] if conduct else 0.0
        ap0 = 0.0
        ap1 = 0.0
        ap2 = 0.0
        av0 = 0.0
        av1 = 0.0
        av2 = 0.0
        da = 0.0
        du = 0.0
        vsig = 2.0 * c_i
        for p in range(offsets[t], offsets[t + 1]):
            j = nb_idx[p]
            if j == i:
                continue
            dx = min_image(xi0 - pos[j, 0], box[0], periodic)
            dy = min_image(xi1 - pos[j, 1], box[1], periodic)
            dz = min_image(xi2 - pos[j, 2], box[2], periodic)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            hj = h[j]
            if r >= hi and r >= hj:
                continue
            cij = c_i + cs[j]
            if r == 0.0:
                # coincident distinct particles: no direction, no force; w taken as 0.
                if cij > vsig:
                    vsig = cij
                continue
            rinv = 1.0 / r
            dwi = gn_i * kernel_shape_dq(r * hinv_i, ndim, kid)
            dwj = gnorm[j] * kernel_shape_dq(r * hinv[j], ndim, kid)
            fbar = 0.5 * (dwi + dwj)
            rho_ij = 0.5 * (rho_i + rho[j])
            mj = mass[j]
            # pressure (grad-h) term; the bracket is symmetric in (i, j)
            sp = mj * (fp_i * dwi + fp[j] * dwj) * rinv
            ap0 -= sp * dx
            ap1 -= sp * dy
            ap2 -= sp * dz
            if conduct and rho_ij > 0.0:  # pairwise antisymmetric in (u_i - u_j)
                lim = 1.0
                if alpha_max > 0.0:
                    lim = 1.0 - max(al_i, alpha_visc[j]) / alpha_max
                if lim > 0.0:
                    vc = math.sqrt(abs(p_i - press[j]) / rho_ij)
                    du += mj * lim * vc * (u_i - uint[j]) / rho_ij * fbar
            dv0 = vi0 - vel[j, 0]
            dv1 = vi1 - vel[j, 1]
            dv2 = vi2 - vel[j, 2]
            w = (dv0 * dx + dv1 * dy + dv2 * dz) * rinv + hubble_flow * r
            if w < 0.0:
                vs = cij - 3.0 * w
                if vs > vsig:
                    vsig = vs
                alpha_ij = 0.5 * (al_i + alpha_visc[j])
                visc = -0.5 * alpha_ij * vs * w / rho_ij * (0.5 * (b_i + balsara[j]))
                sv = mj * visc * fbar
                da += sv * w
                sv *= rinv
                av0 -= sv * dx
                av1 -= sv * dy
                av2 -= sv * dz
            elif cij > vsig:
                vsig = cij
        acc_p[t, 0] = ap0
        acc_p[t, 1] = ap1
        acc_p[t, 2] = ap2
        acc_v[t, 0] = av0
        acc_v[t, 1] = av1
        acc_v[t, 2] = av2
        du *= alpha_cond
        dudt_cond[t] = du
        if rho_i > 0.0:
            rate = 0.5 * (gamma - 1.0) * da
            if conduct:
                rate += (gamma - 1.0) * du
            dadt[t] = rate / rho_i ** (gamma - 1.0)
        else:
            dadt[t] = 0.0
        vsig_max[t] = vsig


def sph_forces(
    pos: np.ndarray,
    vel: np.ndarray,
    mass: np.ndarray,
    h: np.ndarray,
    rho: np.ndarray,
    entropy: np.ndarray,
    f_gradh: np.ndarray,
    balsara: np.ndarray,
    targets: np.ndarray,
    offsets: np.ndarray,
    nb_idx: np.ndarray,
    *,
    ndim: int,
    box: np.ndarray | None,
    periodic: bool,
    gamma: float,
    alpha: float = 1.0,
    hubble_flow: float = 0.0,
    kernel: str | int = "cubic_spline",
    return_viscous: bool = False,
) -> dict[str, np.ndarray]:
    """SPH hydrodynamic accelerations and entropy rates for a set of target particles.

    Pressure force with grad-h terms (paper eq. 18), Monaghan (1997) signal-velocity viscosity
    with an optional Balsara factor (eqs. 20-24) and the viscous entropy rate; the maximum signal
    velocity for the Courant condition (eqs. 27-28).  Full equations in the module docstring.

    Parameters
    ----------
    pos, vel : ndarray (N, 3) float64
        Positions and velocities of all gas particles.
    mass, h, rho, entropy, f_gradh, balsara : ndarray (N,) float64
        Per-particle masses, smoothing lengths (support radii), densities, entropies
        ``A = P / rho^gamma``, grad-h factors (from :func:`sph_density`) and Balsara factors
        (:func:`balsara_switch`, or ones to disable) of ALL gas particles (neighbours read them).
    targets : ndarray (n,) int64
        Original indices of the particles to update.
    offsets : ndarray (n + 1,) int64
        CSR offsets into ``nb_idx`` for each target.
    nb_idx : ndarray int64
        Neighbours of each target: all ``j`` with ``r_ij < max(h_i, h_j)`` (self may be included;
        it is skipped).  Entries at or beyond ``max(h_i, h_j)`` are harmless (skipped).
    ndim : int
        1, 2 or 3.
    box : ndarray (3,) float64 or None
        Periodic box lengths.
    periodic : bool
        Use periodic minimum images.
    gamma : float
        Adiabatic index.
    alpha : float
        Viscosity coefficient (paper: 1); 0 switches viscosity off (then ``dentropy_dt == 0``).
    hubble_flow : float
        ``H`` in ``w_ij = v_ij . x_ij / r + H r_ij`` (same units as vel/pos); 0 for
        non-comoving runs.
    kernel : str or int
        ``"cubic_spline"`` (default) or ``"wendland_c2"``; must match the density call.
    return_viscous : bool
        Also return ``acc_visc`` and ``acc_pressure`` (the two parts of ``acc``).

    Returns
    -------
    dict
        ``acc`` (n, 3) total hydro acceleration, ``dentropy_dt`` (n,), ``vsig_max`` (n,),
        ``h_over_vsig`` (n,) = ``h_i / vsig_i`` (inf where ``vsig = 0``; ``h`` is the support
        radius; the paper's eq. 27 is ``C h / vsig``, GADGET-2 uses ``2 C h / vsig``); with
        ``return_viscous`` also ``acc_visc`` and ``acc_pressure`` (n, 3).
    """
    pos, vel, mass, h, box3, targets = _prepare_common(pos, vel, mass, h, box, periodic, targets)
    npart = pos.shape[0]
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    entropy = np.ascontiguousarray(entropy, dtype=np.float64)
    f_gradh = np.ascontiguousarray(f_gradh, dtype=np.float64)
    balsara = np.ascontiguousarray(balsara, dtype=np.float64)
    per_particle = (("rho", rho), ("entropy", entropy), ("f_gradh", f_gradh), ("balsara", balsara))
    for name, arr in per_particle:
        if arr.shape != (npart,):
            raise ValueError(f"{name} must be (N,) = ({npart},), got {arr.shape}")
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    nb_idx = _index_array(nb_idx)
    n = targets.shape[0]
    if offsets.shape != (n + 1,):
        raise ValueError(f"offsets must be (n_targets + 1,) = ({n + 1},), got {offsets.shape}")
    if n > 0 and (offsets[0] < 0 or offsets[-1] > nb_idx.shape[0]):
        raise ValueError("offsets out of range of nb_idx")
    if ndim not in (1, 2, 3):
        raise ValueError(f"ndim must be 1, 2 or 3, got {ndim}")
    kid = kernel_id(kernel)

    fp = np.empty(npart)
    cs = np.empty(npart)
    hinv = np.empty(npart)
    gnorm = np.empty(npart)
    which = listed_particles(targets, offsets, nb_idx, npart)
    particle_state(rho, entropy, f_gradh, h, float(gamma), int(ndim), kid, fp, cs, hinv, gnorm, which)

    acc_p = np.empty((n, 3))
    acc_v = np.empty((n, 3))
    dadt = np.empty(n)
    dudt = np.empty(n)
    vsig = np.empty(n)
    none = np.zeros(0)
    force_loop(
        pos, vel, mass, h, rho, balsara, np.full(npart, float(alpha)), fp, cs, hinv, gnorm, targets, offsets,
        nb_idx, int(ndim), box3, bool(periodic), kid, float(gamma), float(hubble_flow), none, none, 0.0, 0.0,
        acc_p, acc_v, dadt, dudt, vsig,
    )
    h_over_vsig = np.full(n, np.inf)
    np.divide(h[targets], vsig, out=h_over_vsig, where=vsig > 0.0)
    out = {
        "acc": acc_p + acc_v,
        "dentropy_dt": dadt,
        "vsig_max": vsig,
        "h_over_vsig": h_over_vsig,
    }
    if return_viscous:
        out["acc_visc"] = acc_v
        out["acc_pressure"] = acc_p
    return out
