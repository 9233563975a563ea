"""The hydrodynamics step of a run: tree, exact neighbour search, density and forces for the gas.

This module only orchestrates; the numba kernels live in :mod:`eunha.tree` (oct-sibling tree, exact
N-nearest-neighbour search) and :mod:`eunha.hydro.entropy_sph` (density with grad-h factor, entropy-
conserving forces with Monaghan signal-velocity viscosity).

Smoothing length convention: ``h_i`` is the kernel *support radius* and equals the distance to the
``n_ngb``-th nearest gas particle counting particle i itself (paper section 3.3; GADGET's convention of a
kernel that vanishes at one smoothing length).  It is found directly on the tree, with no iteration.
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

    # -- neighbour search -------------------------------------------------------------------------------
    def build(self, pos: np.ndarray) -> None:
        """Build the tree over the (drifted) gas positions."""
        with threads_for(len(pos)):
            self._tree = build_tree(pos, ndim=self.ndim, box=self.box, periodic=self.periodic,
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
            res = sph_density(pos, vel, mass, h, targets, idx, ndim=self.ndim, box=self.box,
                              periodic=self.periodic)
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
            return sph_forces(pos, vel, mass, h, rho, entropy, state["f_gradh"], balsara, targets, offsets,
                              nb, ndim=self.ndim, box=self.box, periodic=self.periodic, gamma=gamma,
                              alpha=self.params.alpha_viscosity)

    def courant_steps(self, h: np.ndarray, vsig: np.ndarray, courant: float) -> np.ndarray:
        """Paper eq. 27: dt_i = C h_i / v_sig,i (h = support radius, v_sig from eq. 28)."""
        with np.errstate(divide="ignore"):
            return np.where(vsig > 0, courant * h / vsig, np.inf)


#: Registry of hydro schemes (``Hydro: {scheme: ...}``).
SCHEMES = {"entropy_sph": HydroSolver}
