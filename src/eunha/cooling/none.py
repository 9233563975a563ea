"""``Cooling: {model: none}``: adiabatic gas.  Nothing changes the gas; snapshots state the ionisation the readers
need for temperatures (fully ionised primordial gas)."""

from __future__ import annotations

import numpy as np

from .base import CoolingModel

__all__ = ["NoCooling", "HYDROGEN_MASS_FRACTION", "ELECTRON_ABUNDANCE_IONISED"]

#: hydrogen mass fraction assumed for temperatures (primordial gas; the value yt and pynbody also assume)
HYDROGEN_MASS_FRACTION = 0.76
#: n_e / n_H of fully ionised primordial gas: 1 + 2 n_He / n_H = 1 + (1 - X) / (2 X).  Written as
#: ``ElectronAbundance`` because yt and pynbody need it to turn InternalEnergy into a temperature,
#: T = (gamma - 1) u mu m_p / k_B with mu = 4 / (1 + 3 X + 4 X x_e).
ELECTRON_ABUNDANCE_IONISED = 1.0 + (1.0 - HYDROGEN_MASS_FRACTION) / (2.0 * HYDROGEN_MASS_FRACTION)


class NoCooling(CoolingModel):
    """No radiative processes."""

    name = "none"

    def temperature(self, ps, idx, hydro, a, redshift):
        """T of fully ionised primordial gas (X = 0.76): mu = 4 / (3 + 5 X) = 0.588."""
        from ..constants import BOLTZMANN_ERG_PER_K, PROTON_MASS_G, unit_triplet

        velocity = unit_triplet(self.params.Units)[2]
        mu = 4.0 / (3.0 + 5.0 * HYDROGEN_MASS_FRACTION)
        u = hydro.physical_internal_energy(ps, idx, a) * velocity**2
        return (self.params.Hydro.gamma - 1.0) * mu * PROTON_MASS_G * u / BOLTZMANN_ERG_PER_K

    def snapshot_outputs(self, ps, state, a):
        if ps.kind != "gas":
            return {}
        from ..io.snapshot import SnapshotDataset

        return {"ElectronAbundance": SnapshotDataset(
            np.full(ps.n, ELECTRON_ABUNDANCE_IONISED), (0, 0, 0, 0), 0.0,
            "Electron number per hydrogen atom n_e/n_H; constant (fully ionised primordial gas, X = 0.76): "
            "no cooling model, no ionisation network",
            {"Hydrogen mass fraction": HYDROGEN_MASS_FRACTION},
        )}
