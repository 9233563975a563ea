"""Interface of the cooling models (:class:`eunha.subgrid.SubgridModel`, family ``cooling``).

A cooling model changes the physical specific internal energy of the active gas over the step it was just
integrated over, through the hydro scheme's accessors, with the hydro du/dt of that step available
(``hydro.internal_energy_rate``) as GADGET and SWIFT couple them; it reports the energy radiated (negative) or
gained with ``ctx.add_energy``; it may limit the time step (a fraction of the cooling time) and it owns the
gas's ionisation state in snapshots (``ElectronAbundance``, later ``Temperature``).
"""

from __future__ import annotations

import numpy as np

from ..subgrid import SubgridModel

__all__ = ["CoolingModel"]


class CoolingModel(SubgridModel):
    """Base class of the cooling models."""

    family = "cooling"

    def temperature(self, ps, idx, hydro, a: float, redshift: float) -> np.ndarray:
        """Temperature (K) of gas particles ``idx`` of ``ps`` now, T = (gamma - 1) mu m_H u / k_B with the
        model's molecular weight (other models, e.g. star formation's T < 1e4 K criterion, ask for it here)."""
        raise NotImplementedError
