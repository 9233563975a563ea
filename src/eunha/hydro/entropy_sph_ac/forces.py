"""Forces of entropy SPH with artificial conduction and per-particle viscosity (``entropy_sph_ac``).

The loop is the paper scheme's :func:`eunha.hydro.entropy_sph.forces.force_loop` (pressure force with grad-h
terms, paper eq. 18; Monaghan 1997 signal-velocity viscosity, eqs. 20-24) with its two options on; the equations of that module's docstring
hold unless stated here.  ``x_ij = x_i - x_j`` (minimum image), ``r = |x_ij|``, ``F_i = dW/dr(r, h_i)`` (<= 0),
``Fbar_ij = (F_i + F_j) / 2``, ``rho_ij = (rho_i + rho_j) / 2``.

1. Per-particle viscosity coefficient (Cullen & Dehnen 2010 switch, computed by the caller)::

       Pi_ij = - alpha_ij / 2  v_sig w_ij / rho_ij * (B_i + B_j) / 2,    alpha_ij = (alpha_i + alpha_j) / 2

   (``B`` the Balsara factors, ones if off); with every ``alpha_i = alpha`` this is the paper's viscosity.

2. Artificial conduction of the specific internal energy (Price 2008, JCP 227, 10040, eq. 28 with the
   pressure-jump signal velocity of his eq. 32)::

       du_i/dt|cond = sum_j m_j alpha_c v_c,ij (u_i - u_j) / rho_ij * Fbar_ij,
       v_c,ij       = sqrt(|P_i - P_j| / rho_ij)

   ``v_c`` vanishes in pressure equilibrium, so a contact discontinuity at rest does not conduct, while the
   spurious pressure blip SPH makes at a density jump is smoothed (the "surface tension" that stops
   Kelvin-Helmholtz rolls mixing, Agertz et al. 2007).  The entropy rate gains
   ``dA_i/dt|cond = (gamma - 1) / rho_i^(gamma-1) du_i/dt|cond``.

Conservation.  Everything pairwise is computed from commutative operations (``r``, ``w_ij``, ``Fbar_ij``,
``rho_ij``, ``alpha_ij``, ``|P_i - P_j|`` are bitwise the same for (i, j) and (j, i)) and ``u_i - u_j`` is exactly
odd, so the conductive heat of a pair is ``m_i m_j alpha_c v_c Fbar (u_i - u_j) / rho_ij`` on i and exactly minus
that on j: total thermal energy ``sum m u`` is unchanged by conduction (to rounding of the mass products); momentum
is conserved to round-off as in the paper's loop.  ``dentropy_dt`` is converted with each particle's own density,
so ``m_i rho_i^(gamma-1)/(gamma-1) dA_i/dt`` is exactly its ``m_i du_i/dt``.

Units: any consistent set (unit-blind), ``u`` specific energy [L^2 T^-2], ``P`` [M L^(2-d) T^-2], rates per
unit time.  The caller passes physical quantities in cosmological runs (the kernel frame of the scheme).
"""

from __future__ import annotations

import numpy as np

from eunha.hydro.entropy_sph.density import _index_array, _prepare_common
from eunha.hydro.entropy_sph.forces import force_loop, listed_particles, particle_state
from eunha.hydro.kernels import kernel_id

__all__ = ["sph_forces_ac"]


def sph_forces_ac(
    pos: np.ndarray,
    vel: np.ndarray,
    mass: np.ndarray,
    h: np.ndarray,
    rho: np.ndarray,
    entropy: np.ndarray,
    f_gradh: np.ndarray,
    balsara: np.ndarray,
    alpha_visc: np.ndarray,
    targets: np.ndarray,
    offsets: np.ndarray,
    nb_idx: np.ndarray,
    *,
    ndim: int,
    box: np.ndarray | None,
    periodic: bool,
    gamma: float,
    alpha_cond: float = 1.0,
    alpha_max: float = 0.0,
    hubble_flow: float = 0.0,
    kernel: str | int = "cubic_spline",
    return_viscous: bool = False,
) -> dict[str, np.ndarray]:
    """Hydro accelerations, entropy rates and signal velocities of ``targets`` with per-particle viscosity
    coefficients ``alpha_visc`` and artificial conduction of strength ``alpha_cond`` (module docstring).

    Arguments as :func:`eunha.hydro.entropy_sph.forces.sph_forces`, plus ``alpha_visc`` (N,) (the viscosity
    alpha of every particle; neighbours read theirs) and ``alpha_cond`` (0 switches conduction off).  Returns
    ``acc``, ``dentropy_dt`` (viscous + conductive), ``dudt_cond`` (the conductive du/dt alone), ``vsig_max``,
    ``h_over_vsig``; with ``return_viscous`` also ``acc_visc`` and ``acc_pressure``.
    """
    pos, vel, mass, h, box3, targets = _prepare_common(pos, vel, mass, h, box, periodic, targets)
    npart = pos.shape[0]
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    entropy = np.ascontiguousarray(entropy, dtype=np.float64)
    f_gradh = np.ascontiguousarray(f_gradh, dtype=np.float64)
    balsara = np.ascontiguousarray(balsara, dtype=np.float64)
    alpha_visc = np.ascontiguousarray(alpha_visc, dtype=np.float64)
    for name, arr in (("rho", rho), ("entropy", entropy), ("f_gradh", f_gradh), ("balsara", balsara),
                      ("alpha_visc", alpha_visc)):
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
    g = float(gamma)

    fp = np.empty(npart)
    cs = np.empty(npart)
    hinv = np.empty(npart)
    gnorm = np.empty(npart)
    which = listed_particles(targets, offsets, nb_idx, npart)
    particle_state(rho, entropy, f_gradh, h, g, int(ndim), kid, fp, cs, hinv, gnorm, which)
    # u and P of the listed particles only (the loop reads no other)
    uint = np.empty(npart)
    press = np.empty(npart)
    r_w = rho[which]
    rpow = np.where(r_w > 0.0, r_w, 0.0) ** (g - 1.0)
    uint[which] = entropy[which] * rpow / (g - 1.0)
    press[which] = entropy[which] * rpow * r_w

    acc_p = np.empty((n, 3))
    acc_v = np.empty((n, 3))
    dadt = np.empty(n)
    dudt = np.empty(n)
    vsig = np.empty(n)
    force_loop(
        pos, vel, mass, h, rho, balsara, alpha_visc, fp, cs, hinv, gnorm, targets, offsets, nb_idx,
        int(ndim), box3, bool(periodic), kid, g, float(hubble_flow), press, uint, float(alpha_cond),
        float(alpha_max), acc_p, acc_v, dadt, dudt, vsig,
    )
    h_over_vsig = np.full(n, np.inf)
    np.divide(h[targets], vsig, out=h_over_vsig, where=vsig > 0.0)
    out = {"acc": acc_p + acc_v, "dentropy_dt": dadt, "dudt_cond": dudt, "vsig_max": vsig,
           "h_over_vsig": h_over_vsig}
    if return_viscous:
        out["acc_visc"] = acc_v
        out["acc_pressure"] = acc_p
    return out
