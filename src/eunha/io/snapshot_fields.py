"""What goes into a snapshot for each particle type: dataset names, values at the snapshot time, units.

Kept apart from the simulation loop so that the snapshot contents (and the metadata the community's readers
need) are defined in one place.

Cosmological runs (GADGET's conventions, which yt and pynbody assume): ``Coordinates``, ``SmoothingLength`` and
``Density`` are comoving (a-scale exponents 1, 1, -3); ``InternalEnergy`` and ``Pressure`` are physical (computed
with the physical density rho / a^3; a-scale exponent 0), ``Entropy`` A = P / rho^gamma is the same in both;
``Velocities`` are passed already in GADGET's convention v_peculiar / sqrt(a) and
:func:`eunha.io.snapshot.write_snapshot` labels them (a-scale exponent 1/2).
"""

from __future__ import annotations

import numpy as np

from ..particles import ParticleSet
from .snapshot import SnapshotDataset

__all__ = ["gas_datasets", "nbody_datasets"]

_L, _V, _M, _RHO = (1, 0, 0, 0), (1, 0, -1, 0), (0, 1, 0, 0), (-3, 1, 0, 0)

#: hydrogen mass fraction assumed for temperatures (primordial gas; the value yt and pynbody also assume)
HYDROGEN_MASS_FRACTION = 0.76
#: n_e / n_H of fully ionised primordial gas: 1 + 2 n_He / n_H = 1 + (1 - X) / (2 X).  eunha has no
#: ionisation network yet; the constant is written as ``ElectronAbundance`` because yt and pynbody need it to
#: turn InternalEnergy into a temperature, T = (gamma - 1) u mu m_p / k_B with mu = 4 / (1 + 3 X + 4 X x_e).
ELECTRON_ABUNDANCE_IONISED = 1.0 + (1.0 - HYDROGEN_MASS_FRACTION) / (2.0 * HYDROGEN_MASS_FRACTION)


def gas_datasets(gas: ParticleSet, pos, vel, entropy, rho, h, gamma: float,
                 scale_factor: float = 1.0) -> dict[str, SnapshotDataset]:
    """Gas datasets from the state at the snapshot time (arrays given explicitly: they may be predicted).

    ``rho`` is the (comoving) SPH density, ``entropy`` the entropic function A, ``scale_factor`` the scale
    factor a of a cosmological snapshot (1 otherwise).  Written: u = A (rho / a^3)^(gamma-1) / (gamma-1) and
    P = A (rho / a^3)^gamma, both physical.
    """
    rho_phys = rho / scale_factor**3 if scale_factor != 1.0 else rho
    pressure = entropy * rho_phys**gamma
    u = entropy * rho_phys ** (gamma - 1.0) / (gamma - 1.0)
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
            u, (2, 0, -2, 0), 0.0,
            "Specific internal energy u = A rho_phys^(gamma-1)/(gamma-1), physical (rho_phys = Density / a^3)"
        ),
        "Pressure": SnapshotDataset(
            pressure, (-1, 1, -2, 0), 0.0, "Pressure P = A rho_phys^gamma, physical (rho_phys = Density / a^3)"
        ),
        "Entropy": SnapshotDataset(
            np.asarray(entropy), (3 * gamma - 1, 1 - gamma, -2, 0), 0.0, "Entropic function A = P / rho^gamma"
        ),
        "ElectronAbundance": SnapshotDataset(
            np.full(len(gas.ids), ELECTRON_ABUNDANCE_IONISED), (0, 0, 0, 0), 0.0,
            "Electron number per hydrogen atom n_e/n_H; constant (fully ionised primordial gas, X = 0.76): "
            "eunha has no ionisation network",
            {"Hydrogen mass fraction": HYDROGEN_MASS_FRACTION},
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
