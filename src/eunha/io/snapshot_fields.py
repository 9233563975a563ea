"""What goes into a snapshot for each particle type: dataset names, values at the snapshot time, units.

Kept apart from the simulation loop so that the snapshot contents (and the metadata the community's readers
need) are defined in one place.
"""

from __future__ import annotations

import numpy as np

from ..particles import ParticleSet
from .snapshot import SnapshotDataset

__all__ = ["gas_datasets", "nbody_datasets"]

_L, _V, _M, _RHO = (1, 0, 0, 0), (1, 0, -1, 0), (0, 1, 0, 0), (-3, 1, 0, 0)


def gas_datasets(gas: ParticleSet, pos, vel, entropy, rho, h, gamma: float) -> dict[str, SnapshotDataset]:
    """Gas datasets from the state at the snapshot time (arrays given explicitly: they may be predicted)."""
    pressure = entropy * rho**gamma
    u = entropy * rho ** (gamma - 1.0) / (gamma - 1.0)
    return {
        "Coordinates": SnapshotDataset(pos, _L, 1.0, "Co-moving positions of the particles"),
        "Velocities": SnapshotDataset(vel, _V, 0.0, "Velocities of the particles at the snapshot time"),
        "Masses": SnapshotDataset(gas.mass.copy(), _M, 0.0, "Masses of the particles"),
        "ParticleIDs": SnapshotDataset(gas.ids.copy(), (0, 0, 0, 0), 0.0, "Unique IDs of the particles"),
        "SmoothingLength": SnapshotDataset(
            h, _L, 1.0,
            "Kernel support radius: distance to the N_ngb-th nearest gas particle (self included)",
            {"Kernel support": "h", "Kernel": "cubic spline (Monaghan 1992), W(r >= h) = 0"},
        ),
        "Density": SnapshotDataset(rho, _RHO, -3.0, "SPH density at the snapshot time"),
        "InternalEnergy": SnapshotDataset(
            u, (2, 0, -2, 0), -3.0 * (gamma - 1.0), "Specific internal energy u = A rho^(gamma-1)/(gamma-1)"
        ),
        "Pressure": SnapshotDataset(pressure, (-1, 1, -2, 0), -3.0 * gamma, "Pressure P = A rho^gamma"),
        "Entropy": SnapshotDataset(
            np.asarray(entropy), (3 * gamma - 1, 1 - gamma, -2, 0), 0.0, "Entropic function A = P / rho^gamma"
        ),
    }


def nbody_datasets(ps: ParticleSet, pos, vel) -> dict[str, SnapshotDataset]:
    """Datasets of a collisionless type (dark matter, stars) at the snapshot time."""
    out = {
        "Coordinates": SnapshotDataset(pos, _L, 1.0, "Co-moving positions of the particles"),
        "Velocities": SnapshotDataset(vel, _V, 0.0, "Velocities of the particles at the snapshot time"),
        "Masses": SnapshotDataset(ps.mass.copy(), _M, 0.0, "Masses of the particles"),
        "ParticleIDs": SnapshotDataset(ps.ids.copy(), (0, 0, 0, 0), 0.0, "Unique IDs of the particles"),
    }
    if ps.kind == "stars":
        out["BirthTime"] = SnapshotDataset(ps.birth_time.copy(), (0, 0, 1, 0), 0.0, "Time of formation")
    return out
