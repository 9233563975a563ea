"""Entropy SPH with artificial conduction and a time-dependent viscosity switch (``Hydro: {scheme: entropy_sph_ac}``).

Everything of the paper's scheme (:mod:`eunha.hydro.entropy_sph.scheme`: the entropic function A = P / rho^gamma
integrated, grad-h pressure force, Monaghan signal-velocity viscosity with the optional Balsara factor, exact
N-nearest-neighbour smoothing lengths, ``Hydro.energy_correction``), plus two terms that let SPH mix at contact
discontinuities (Kelvin-Helmholtz rolls; Agertz et al. 2007) while keeping shocks as sharp:

1. Artificial conduction of the specific internal energy (Price 2008, JCP 227, 10040)::

       du_i/dt|cond = sum_j m_j alpha_c,ij v_c,ij (u_i - u_j) / rho_ij * Fbar_ij
       v_c,ij = sqrt(|P_i - P_j| / rho_ij),   rho_ij = (rho_i + rho_j)/2,
       Fbar_ij = (dW/dr(r_ij, h_i) + dW/dr(r_ij, h_j)) / 2   (<= 0)
       alpha_c,ij = alpha_c max(0, 1 - max(alpha_i, alpha_j) / alpha_max)

   with ``alpha_c = Hydro.conduction_alpha`` (default 1, PHANTOM's choice).  It is zero in pressure equilibrium
   (a contact at rest is not smeared) and smooths the pressure blip at a density jump, which is what blocks
   mixing in standard SPH.  The factor in alpha_c,ij is SPHENIX's diffusion limiter (Borrow et al. 2022): no
   conduction where the viscosity switch is on (shocks, blast waves), so shocked gas keeps its energy (without
   it problem 3's L1(rho) is 0.060 instead of 0.057 and SPHENIX loses supernova energy); particles start at
   alpha_max, so conduction starts once their alpha has decayed (a few tau below).  Pairwise antisymmetric, so
   ``sum m u`` is conserved; added to the entropy rate as ``dA_i/dt += (gamma - 1) / rho_i^(gamma-1)
   du_i/dt|cond``.

2. Per-particle viscosity alpha_i after Cullen & Dehnen (2010) in the simple form of SWIFT's SPHENIX (Borrow et
   al. 2022, MNRAS 511, 2367), updated at each density estimate of an active particle::

       D_i       = (div v_i,new - div v_i,old) / dt_i            (dt_i: physical time since the last estimate)
       S_i       = h_i^2 max(-D_i, 0)  where div v_i,new < 0, else 0
       alpha_loc = alpha_max S_i / (S_i + c_i^2)
       alpha_i   = alpha_loc                                        if alpha_loc > alpha_i
                 = alpha_loc + (alpha_i - alpha_loc) exp(-dt_i / tau_i)   otherwise,   tau_i = h_i / (2 l v_sig,i)
       alpha_i   = clip(alpha_i, alpha_min, alpha_max)

   with ``alpha_max = Hydro.viscosity_alpha_max`` (2, SPHENIX's; ``null``: ``Hydro.alpha_viscosity``),
   ``alpha_min = Hydro.viscosity_alpha_min`` (0.5),
   ``l = Hydro.viscosity_decay_length`` (0.1), ``c_i`` the sound speed, ``v_sig,i`` the signal velocity of the
   particle's last force loop (``vsig``), ``h_i`` the kernel support radius (this code's smoothing length; it is
   SPHENIX's H too).  The convergence condition and ``c_i^2`` (not ``v_sig,i^2``) in alpha_loc are SWIFT's
   (src/hydro/SPHENIX/hydro.h, hydro_prepare_force): with v_sig^2 (>= 4 c^2) and conduction off, problem 1's L1(v)
   was 0.038 and problem 3's L1(rho) 0.17 (0.024 and 0.040 with c^2).  The pair viscosity uses ``alpha_ij = (alpha_i + alpha_j) / 2``
   times the Balsara factor if ``Hydro.viscosity_balsara`` (default, as SPHENIX) or ``Hydro.balsara_switch``.  The
   floor alpha_min with the Balsara factor is what keeps the 1D Riemann problems near the paper scheme (the
   rarefaction and post-shock noise of 7 neighbours needs some viscosity: alpha_min = 0 gave problem 1 L1(v)
   0.026, problem 3 L1(v) 0.026; 0.5 gives 0.021 and 0.011) while the Balsara factor removes it in shear flows (a
   Kelvin-Helmholtz layer mixes as with alpha_min = 0; without the factor alpha_min = 0.5 halves the mode
   amplitude).  New particles start at ``alpha_max`` (the field's NaN
   default is replaced at the first update), i.e. as the paper's scheme; alpha is kept in restart files and
   written to snapshots as ``ViscosityParameters`` (SWIFT's name).  alpha is not updated where dt_i = 0 (the
   first force computation) or v_sig,i = 0.

Units and frames: any consistent internal units; alpha, alpha_c, l dimensionless; D in T^-2, S in L^2 T^-2.  In
cosmological runs all of this is evaluated in the physical frame of the paper's loop: u, P, rho physical, h and
r physical (a x), v_c a physical velocity, dt_i physical time, div v the divergence of the peculiar velocity in
physical coordinates (the Hubble part n_dim H is left out of D: its rate n_dim dH/dt ~ H^2 is negligible against
a converging flow); A and alpha are the same in both frames.

Cost: one square root and a few operations more per pair than the paper's loop (benchmarks/hydro_schemes.py).
"""

from __future__ import annotations

import numpy as np

from ...particles import FieldSpec
from ..entropy_sph.scheme import EntropySPH
from .forces import sph_forces_ac

__all__ = ["EntropySPHAC"]

_NONE = (0.0, 0.0, 0.0, 0.0)


class EntropySPHAC(EntropySPH):
    """Entropy SPH with artificial conduction (Price 2008) and the Cullen & Dehnen (2010) viscosity switch.

    Parameters as :class:`~eunha.hydro.entropy_sph.scheme.EntropySPH`; uses ``Hydro.conduction_alpha``,
    ``Hydro.viscosity_alpha_max`` (or ``Hydro.alpha_viscosity``), ``Hydro.viscosity_alpha_min``,
    ``Hydro.viscosity_balsara`` and ``Hydro.viscosity_decay_length``.
    """

    FIELDS = EntropySPH.FIELDS + (
        FieldSpec("alpha_visc", np.float64, 1, "ViscosityParameters", _NONE, 0.0,
                  "Per-particle artificial viscosity coefficient alpha_i (Cullen & Dehnen 2010 switch)",
                  restart=True, default=np.nan),
    )
    FINITE = EntropySPH.FINITE + ("alpha_visc",)

    def __init__(self, params, ndim, box, periodic, leaf_size: int = 8):
        super().__init__(params, ndim, box, periodic, leaf_size)
        amax = params.viscosity_alpha_max
        self.alpha_max = float(params.alpha_viscosity if amax is None else amax)
        self.alpha_min = min(float(params.viscosity_alpha_min), self.alpha_max)
        self.decay_length = float(params.viscosity_decay_length)
        self.alpha_cond = float(params.conduction_alpha)
        self._div_old = None

    # -- the step ------------------------------------------------------------------------------------------
    def update(self, gas, vel, predicted, active, frame, elapsed, timers) -> None:
        unset = np.isnan(gas.alpha_visc)
        if unset.any():
            gas.alpha_visc[unset] = self.alpha_max
        super().update(gas, vel, predicted, active, frame, elapsed, timers)

    def _before_density(self, gas, active) -> None:
        self._div_old = gas.div_v[active].copy()  # the density loop overwrites div_v

    def _after_density(self, gas, active, a, elapsed) -> None:
        """The viscosity switch of the active particles (module docstring, item 2), from the new div v."""
        if self._div_old is None or self._div_old.shape != active.shape:
            return
        dt = np.broadcast_to(np.asarray(elapsed(), dtype=np.float64), (gas.n,))[active]
        c = self.sound_speed(gas, active, a)
        gas.alpha_visc[active] = self.switch(gas.alpha_visc[active], gas.div_v[active], self._div_old, dt,
                                             gas.h[active] * a, gas.vsig[active], c)
        self._div_old = None

    def switch(self, alpha, div_new, div_old, dt, h, vsig, c) -> np.ndarray:
        """New alpha_i from the old, the velocity divergence now and at the last estimate, the elapsed
        physical time ``dt``, the physical support radius ``h`` and the last signal velocity ``vsig``."""
        alpha = np.asarray(alpha, dtype=np.float64).copy()
        ok = (dt > 0.0) & (vsig > 0.0)
        if not ok.any():
            return alpha
        a, dtk, hk, vk, ck = alpha[ok], dt[ok], h[ok], vsig[ok], c[ok]
        rate = (div_new[ok] - div_old[ok]) / dtk
        s = np.where(div_new[ok] < 0.0, hk * hk * np.maximum(-rate, 0.0), 0.0)
        a_loc = self.alpha_max * s / (s + ck * ck)
        if self.decay_length > 0.0:
            decay = np.exp(-dtk * 2.0 * self.decay_length * vk / hk)
        else:
            decay = np.ones_like(dtk)
        new = np.where(a_loc > a, a_loc, a_loc + (a - a_loc) * decay)
        alpha[ok] = np.clip(new, self.alpha_min, self.alpha_max)
        return alpha

    def _predicted_state(self, gas, active, elapsed) -> dict[str, np.ndarray]:
        state = super()._predicted_state(gas, active, elapsed)
        state["alpha_visc"] = gas.alpha_visc
        return state

    def _uses_balsara(self) -> bool:
        return bool(self.params.balsara_switch or self.params.viscosity_balsara)

    def _pair_forces(self, pos, vel, mass, entropy, state, balsara, targets, offsets, nb) -> dict:
        """The shared force loop with per-particle alpha (``state["alpha_visc"]``) and conduction."""
        return sph_forces_ac(pos, vel, mass, state["h"], state["rho"], entropy, state["f_gradh"], balsara,
                             state["alpha_visc"], targets, offsets, nb, ndim=self.ndim, box=self.frame_box,
                             periodic=self.periodic, gamma=self.gamma, alpha_cond=self.alpha_cond,
                             alpha_max=self.alpha_max, hubble_flow=self.hubble_flow, kernel=self.params.kernel)
