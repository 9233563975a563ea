"""Built-in 1D Riemann (shock-tube) initial conditions (paper section 6.1).

Periodic box 0 <= x < Lx with the left state on [0, Lx/2) and the right state on [Lx/2, Lx): two
discontinuities, at Lx/2 (left | right) and at 0 == Lx (right | left).  Particles have equal masses and are
spaced by the density, ``dx = m / rho``, on a regular lattice in each half (cell-centred, so the two halves
meet half a spacing from each side of the discontinuity).  The entropic function is A = P / rho**gamma.
"""

from __future__ import annotations

import numpy as np

from ...config.schema import Parameters, RiemannICs
from ...particles import ParticleSet

__all__ = ["make_riemann"]


def make_riemann(params: Parameters) -> dict[str, ParticleSet]:
    """Gas particles of the shock tube described by ``params.InitialConditions`` (a :class:`RiemannICs`)."""
    ic: RiemannICs = params.InitialConditions
    gamma = params.Hydro.gamma
    length = params.Run.box_vector()[0]
    half = 0.5 * length
    n_left = int(ic.particles_left)
    mass = ic.left.rho * half / n_left
    n_right = int(round(ic.right.rho * half / mass))
    if n_right < 1:
        raise ValueError("InitialConditions.right.rho is too small for a single particle at this resolution")
    dx_left = half / n_left
    dx_right = half / n_right
    x = np.concatenate([(np.arange(n_left) + 0.5) * dx_left, half + (np.arange(n_right) + 0.5) * dx_right])
    n = n_left + n_right
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    vel = np.zeros((n, 3))
    vel[:n_left, 0] = ic.left.v
    vel[n_left:, 0] = ic.right.v
    # exact per-side density so that the right-hand mass matches rho_R after rounding n_right
    rho = np.where(np.arange(n) < n_left, ic.left.rho, ic.right.rho)
    pres = np.where(np.arange(n) < n_left, ic.left.P, ic.right.P)
    gas = ParticleSet.from_arrays(
        "gas",
        pos=pos,
        vel=vel,
        mass=np.full(n, mass),
        ids=np.arange(1, n + 1, dtype=np.int64),
        rho=rho,
        entropy=pres / rho**gamma,
    )
    return {"gas": gas}
