"""Zel'dovich pancake: one plane wave of dark matter in an expanding periodic box (Zel'dovich 1970).

Particles start on a cell-centred lattice ``q`` (``nx x ny x nz`` in the cubic box of side L) and are displaced
along x by the growing mode of a single sine wave of wavenumber k = 2 pi / L:

    x(q, a) = q - (D1(a) / D1(a_c)) sin(k (q_x - L/2)) / k,
    p(q, a) = a^2 dx/dt = -a^2 H(a) f1(a) (D1(a) / D1(a_c)) sin(k (q_x - L/2)) / k,

with D1, f1 = dln D1 / dln a of the run's cosmology (:class:`eunha.cosmology.Cosmology`, from its ODE) and H in
internal units.  The sheets at q_x = L/2 (the box centre) cross first, at a = a_c.  In one dimension the
Zel'dovich solution is exact until shell crossing (the force on a sheet depends only on the mass on either
side, which does not change before crossing), so positions and velocities at any a < a_c are known exactly:
:func:`zeldovich_exact` gives them and :mod:`eunha.analysis.zeldovich_check` compares a run's snapshot with it.

Masses: the box holds the mean matter density Omega_m rho_crit, rho_crit = 3 H0^2 / (8 pi G) (internal units).
"""

from __future__ import annotations

import math

import numpy as np

from ...config.schema import Parameters
from ...particles import ParticleSet
from .nbody import gravitational_constant

__all__ = ["make_zeldovich", "zeldovich_exact", "lattice_counts"]


def lattice_counts(particles_per_side) -> tuple[int, int, int]:
    """(nx, ny, nz) from the ``particles_per_side`` parameter (a number or three numbers)."""
    if isinstance(particles_per_side, (list, tuple)):
        return tuple(int(n) for n in particles_per_side)
    n = int(particles_per_side)
    return n, n, n


def _lattice(counts, box: float) -> np.ndarray:
    nx, ny, nz = counts
    axes = [(np.arange(n, dtype=np.float64) + 0.5) * (box / n) for n in (nx, ny, nz)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)


def zeldovich_exact(q: np.ndarray, a: float, a_crossing: float, box: float, cosmology, hubble: float):
    """Exact comoving positions and canonical momenta p = a^2 dx/dt at scale factor ``a`` (< a_crossing).

    Parameters
    ----------
    q : (N, 3) Lagrangian (lattice) positions.
    a, a_crossing : scale factors.
    box : box side L (internal length units).
    cosmology : :class:`eunha.cosmology.Cosmology`.
    hubble : H(a) in inverse internal time units.

    Returns
    -------
    (x, p, amplitude): positions wrapped into [0, L), momenta, and the displacement amplitude
    (D1(a)/D1(a_c)) / k against which errors are measured.
    """
    k = 2.0 * math.pi / box
    growth = float(cosmology.D1(a) / cosmology.D1(a_crossing))
    f1 = float(cosmology.f1(a))
    s = np.sin(k * (q[:, 0] - 0.5 * box)) / k
    x = q.copy()
    x[:, 0] = np.mod(q[:, 0] - growth * s, box)
    p = np.zeros_like(q)
    p[:, 0] = -a * a * hubble * f1 * growth * s
    return x, p, growth / k


def make_zeldovich(params: Parameters) -> dict[str, ParticleSet]:
    """Dark-matter particles of the Zel'dovich pancake at ``TimeIntegration.time_begin`` (see module doc)."""
    ic = params.InitialConditions
    cosmo = params.Cosmology.model()
    a0 = params.TimeIntegration.time_begin
    if not a0 < ic.a_crossing:
        raise ValueError(f"a_crossing ({ic.a_crossing}) must be after the start a = {a0}")
    box = float(params.Run.box_vector()[0])
    counts = lattice_counts(ic.particles_per_side)
    q = _lattice(counts, box)
    h_scaled = params.Cosmology.h_scaled_units
    hubble = cosmo.hubble_internal(a0, params.Units, h_scaled)
    x, p, _ = zeldovich_exact(q, a0, ic.a_crossing, box, cosmo, hubble)
    H0 = cosmo.H0_internal(params.Units, h_scaled)
    G = gravitational_constant(params)
    rho_mean = cosmo.Omega_m * 3.0 * H0 * H0 / (8.0 * math.pi * G)
    n = q.shape[0]
    mass = np.full(n, rho_mean * box**3 / n)
    ids = np.arange(1, n + 1, dtype=np.int64)
    return {"dm": ParticleSet.from_arrays("dm", pos=x, vel=p, mass=mass, ids=ids)}
