"""The Gresho-Chan vortex check: azimuthal velocity profile of a snapshot against the stationary solution.

L1 error (Springel 2010, Hopkins 2015's convention): the particles' azimuthal velocities about (1/2, 1/2) are
averaged in ``n_bins`` radial bins over 0 <= r < 0.5 and compared with v_phi at the bin's mean radius,

    L1 = (1 / n_bins) sum_b | <v_phi>_b - v_phi(<r>_b) |,

so it measures the profile's loss (the shear dissipated by viscosity) and not the particle noise alone.
"""

from __future__ import annotations

import numpy as np

from ..problems.gresho import gresho_velocity

__all__ = ["azimuthal_profile", "gresho_l1"]


def azimuthal_profile(pos, vel, n_bins: int = 50, r_max: float = 0.5):
    """(mean r, mean v_phi, count) per radial bin about (1/2, 1/2)."""
    d = np.asarray(pos)[:, :2] - 0.5
    r = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        vphi = np.where(r > 0, (d[:, 0] * vel[:, 1] - d[:, 1] * vel[:, 0]) / r, 0.0)
    edges = np.linspace(0.0, r_max, n_bins + 1)
    which = np.digitize(r, edges) - 1
    ok = (which >= 0) & (which < n_bins)
    count = np.bincount(which[ok], minlength=n_bins).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rm = np.bincount(which[ok], weights=r[ok], minlength=n_bins) / count
        vm = np.bincount(which[ok], weights=vphi[ok], minlength=n_bins) / count
    return rm, vm, count


def gresho_l1(pos, vel, n_bins: int = 50) -> float:
    """L1 error of the binned azimuthal velocity (module docstring)."""
    rm, vm, count = azimuthal_profile(pos, vel, n_bins)
    good = count > 0
    return float(np.mean(np.abs(vm[good] - gresho_velocity(rm[good]))))
