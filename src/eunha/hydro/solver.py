"""The hydrodynamics step of a run: tree, exact neighbour search, density and forces for the gas.

This module only orchestrates; the numba kernels live in :mod:`eunha.tree` (oct-sibling tree, exact
N-nearest-neighbour search) and :mod:`eunha.hydro.entropy_sph` (density with grad-h factor, entropy-
conserving forces with Monaghan signal-velocity viscosity).

Smoothing length convention: ``h_i`` is the kernel *support radius* and equals the distance to the
``n_ngb``-th nearest gas particle counting particle i itself (paper section 3.3; GADGET's convention of a
kernel that vanishes at one smoothing length).  It is found directly on the tree, with no iteration.

Energy consistency (``Hydro.energy_correction``).  The grad-h factor of eq. 19 is derived for an h that follows
rho h^ndim = const, i.e. dh_i/dt = (h_i / ndim) div v_i (with the f-weighted div v of the density loop, which is
-(1/rho) drho/dt under that assumption).  The nearest-neighbour h instead moves with its N-th neighbour n(i):
dh_i/dt = rhat_{i n} . (v_i - v_n).  The actual density then changes by drho/dh (dh/dt_kNN - dh/dt_assumed) more
than the force assumes, and the thermal energy A rho^(gamma-1)/(gamma-1) picks up work that no force did.  At a
point explosion this is 5% of the blast energy (measured: the kNN h of the hot particles grows twice as fast as
assumed).  With the correction the entropy equation gets

    dA_i/dt += -(gamma - 1) A_i / rho_i * (drho_i/dh_i) * (dh_i/dt_kNN - h_i div v_i / ndim),

which cancels that work exactly (measured energy errors: Riemann problem 1 9.0e-4 -> 1.1e-6, Sedov 32^3
5.5% -> 0.67%, same shock positions), at the price that A is no longer constant in adiabatic flow where the
two definitions of h disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.schema import HydroSection
from ..parallel import threads_for
from ..tree import build_tree, knn, neighbours_within
from .entropy_sph import balsara_switch, sph_density, sph_forces

__all__ = ["HydroSolver", "SCHEMES"]


@dataclass
class HydroSolver:
    """Entropy-conserving SPH (Springel & Hernquist 2002) on the oct-sibling tree.

    Parameters
    ----------
    params : the ``Hydro`` section.
    ndim : number of dimensions.
    box : (3,) box lengths.
    periodic : minimum-image distances.
    """

    params: HydroSection
    ndim: int
    box: np.ndarray
    periodic: bool
    leaf_size: int = 8

    def __post_init__(self):
        self.box = np.asarray(self.box, dtype=np.float64)
        self._tree = None
        self.scale = 1.0
        self.hubble_flow = 0.0

    def set_frame(self, scale: float, hubble: float) -> None:
        """Evaluate in the physical frame of a cosmological run: positions given to the methods are physical
        (a x), the periodic box is ``scale`` times the comoving one, and the viscosity sees the Hubble flow
        ``hubble * r_ij`` (paper eq. 22).  ``(1, 0)``: a Newtonian run."""
        self.scale = float(scale)
        self.hubble_flow = float(hubble)

    @property
    def frame_box(self) -> np.ndarray:
        """The periodic box in the current frame."""
        return self.box * self.scale

    # -- neighbour search -------------------------------------------------------------------------------
    def build(self, pos: np.ndarray) -> None:
        """Build the tree over the (drifted) gas positions."""
        with threads_for(len(pos)):
            self._tree = build_tree(pos, ndim=self.ndim, box=self.frame_box, periodic=self.periodic,
                                    leaf_size=self.leaf_size)

    def density(self, pos, vel, mass, targets, out: dict[str, np.ndarray]) -> None:
        """Smoothing lengths, densities, grad-h factors and velocity derivatives of ``targets``.

        Writes into the arrays of ``out`` (``h``, ``rho``, ``f_gradh``, ``div_v``, ``curl_v``) at the target
        indices.  ``h`` is the distance to the ``n_ngb``-th nearest gas particle, self included.
        """
        k = self.params.n_ngb
        if k > len(mass):
            raise ValueError(f"Hydro.n_ngb = {k} exceeds the number of gas particles ({len(mass)})")
        with threads_for(len(targets) * k):
            dist, idx = knn(self._tree, k, targets)
            h_t = dist[:, k - 1].copy()
            h = out["h"]
            h[targets] = h_t
            res = sph_density(pos, vel, mass, h, targets, idx, ndim=self.ndim, box=self.frame_box,
                              periodic=self.periodic)
        if self.params.energy_correction:
            n_th = idx[:, k - 1]
            d = pos[targets] - pos[n_th]
            if self.periodic:
                with np.errstate(invalid="ignore", divide="ignore"):
                    box = self.frame_box
                    d -= np.where(box > 0, box * np.round(d / box), 0.0)
            r = np.sqrt(np.sum(d * d, axis=1))
            safe = np.where(r > 0, r, 1.0)
            hdot_knn = np.where(r > 0, np.sum(d * (vel[targets] - vel[n_th]), axis=1) / safe, 0.0)
            hdot_assumed = h_t / self.ndim * res["div_v"]
            self._energy_terms = (np.asarray(targets, dtype=np.int64), res["drho_dh"], hdot_knn - hdot_assumed)
        rho = res["rho"]
        if self.params.min_density > 0:
            rho = np.maximum(rho, self.params.min_density)
        out["rho"][targets] = rho
        out["f_gradh"][targets] = res["f_gradh"]
        out["div_v"][targets] = res["div_v"]
        out["curl_v"][targets] = res["curl_v"]

    def forces(self, pos, vel, mass, entropy, state: dict[str, np.ndarray], targets) -> dict[str, np.ndarray]:
        """Hydrodynamic accelerations, entropy rates and signal velocities of ``targets``.

        ``vel`` and ``entropy`` are the values predicted to the current time; ``state`` holds ``h``, ``rho``,
        ``f_gradh``, ``div_v``, ``curl_v`` of *all* gas particles (neighbours need them).
        """
        gamma = self.params.gamma
        h = state["h"]
        rho = state["rho"]
        if self.params.balsara_switch:
            c = np.sqrt(gamma * entropy * rho ** (gamma - 1.0))
            balsara = balsara_switch(state["div_v"], state["curl_v"], c, h)
        else:
            balsara = np.ones_like(rho)
        state["balsara"][:] = balsara
        with threads_for(len(targets) * self.params.n_ngb):
            offsets, nb = neighbours_within(self._tree, h, targets, symmetric=True)
            #: the force neighbour lists of the last call (the time-step limiter uses them)
            self.last_neighbours = (np.asarray(targets, dtype=np.int64), offsets, nb)
            res = sph_forces(pos, vel, mass, h, rho, entropy, state["f_gradh"], balsara, targets, offsets,
                             nb, ndim=self.ndim, box=self.frame_box, periodic=self.periodic, gamma=gamma,
                             alpha=self.params.alpha_viscosity, hubble_flow=self.hubble_flow)
        if self.params.energy_correction:
            t, drho_dh, dhdot = self._energy_terms
            if not np.array_equal(t, np.asarray(targets, dtype=np.int64)):
                raise RuntimeError("internal: energy correction needs density and forces of the same targets")
            corr = (gamma - 1.0) * entropy[targets] * drho_dh * dhdot / rho[targets]
            res["dentropy_dt"] = res["dentropy_dt"] - corr
        return res

    def courant_steps(self, h: np.ndarray, vsig: np.ndarray, courant: float) -> np.ndarray:
        """Paper eq. 27: dt_i = C h_i / v_sig,i (h = support radius, v_sig from eq. 28)."""
        with np.errstate(divide="ignore"):
            return np.where(vsig > 0, courant * h / vsig, np.inf)


#: Registry of hydro schemes (``Hydro: {scheme: ...}``).
SCHEMES = {"entropy_sph": HydroSolver}
