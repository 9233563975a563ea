"""Built-in Sedov-Taylor blast initial conditions (paper section 6.3).

A cubic lattice (cell-centred, ``n**3`` particles) of uniform density fills the periodic box; every particle has
the ambient entropy, except the ``inject_particles`` particles nearest to the box centre, which share the blast
energy E as internal energy: u = E / (n_inject m).  With an even ``n`` the centre is a lattice corner and the
8 nearest particles are equidistant (SWIFT's set-up: E in the 8 central particles).  A glass pre-IC replaces
the lattice once the glass generator exists (issue 5); the lattice is what this version uses.
"""

from __future__ import annotations

import numpy as np

from ...config.schema import Parameters, SedovICs
from ...constants import BOLTZMANN_ERG_PER_K, PROTON_MASS_G
from ...particles import ParticleSet

__all__ = ["make_sedov", "specific_energy_from_temperature"]


def specific_energy_from_temperature(temperature_K: float, mu: float, gamma: float, units) -> float:
    """u = k T / ((gamma - 1) mu m_p) in internal units (velocity unit squared)."""
    u_cgs = BOLTZMANN_ERG_PER_K * temperature_K / ((gamma - 1.0) * mu * PROTON_MASS_G)
    return u_cgs / units.velocity_in_cm_per_s**2


def make_sedov(params: Parameters) -> dict[str, ParticleSet]:
    ic: SedovICs = params.InitialConditions
    gamma = params.Hydro.gamma
    box = np.asarray(params.Run.box_vector())
    n = int(ic.particles_per_side)
    grid = (np.arange(n) + 0.5) / n
    gx, gy, gz = np.meshgrid(grid, grid, grid, indexing="ij")
    pos = np.stack([gx.ravel() * box[0], gy.ravel() * box[1], gz.ravel() * box[2]], axis=1)
    npart = pos.shape[0]
    mass = ic.density * float(np.prod(box)) / npart
    if ic.pressure is not None:
        u_ambient = ic.pressure / ((gamma - 1.0) * ic.density)
    else:
        u_ambient = specific_energy_from_temperature(ic.temperature_K, ic.mean_molecular_weight, gamma, params.Units)
    u = np.full(npart, u_ambient)
    r2 = np.sum((pos - 0.5 * box) ** 2, axis=1)
    centre = np.argsort(r2, kind="stable")[: ic.inject_particles]
    if ic.energy is not None:
        u[centre] = ic.energy / (ic.inject_particles * mass)
    else:
        u[centre] = specific_energy_from_temperature(ic.blast_temperature_K, ic.mean_molecular_weight, gamma,
                                                     params.Units)
    gas = ParticleSet.from_arrays(
        "gas",
        pos=pos,
        vel=np.zeros_like(pos),
        mass=np.full(npart, mass),
        ids=np.arange(1, npart + 1, dtype=np.int64),
        rho=np.full(npart, ic.density),
    )
    # u -> entropy with the SPH density of the first density estimate, so the thermal energy is exactly E
    gas.pending_internal_energy = u
    return {"gas": gas}
