"""Gas and dark matter from CAMB/2LPT initial conditions in comoving coordinates (issue 5): before structures
form the gas cools adiabatically, T ∝ a^-2 for gamma = 5/3 (its entropy stays what the ICs gave it), and the
gas and dark-matter fields grow together."""

from pathlib import Path

import h5py
import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "cosmo_dm" / "cosmo_dm.yml"
#: mass-weighted mean temperature against the adiabatic T_init (a_init / a)^2 at z = 9; density fluctuations
#: shift the mean of rho^(2/3) by O(sigma^2) (measured +1.5%)
ADIABATIC_TOL = 0.03
#: entropy: shock heating may only start in the densest places by z = 9 (fraction of gas with A changed > 1%;
#: measured 0: no viscosity acts anywhere, the Hubble flow keeps w_ij > 0)
HEATED_FRACTION_TOL = 0.05


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    params = load_parameters(EXAMPLE, ["InitialConditions:particles_per_side=12", "InitialConditions:gas=true",
                                       "Hydro:enabled=true", "Run:box_size=48.0", "Gravity:softening=0.16",
                                       "Gravity:softening_max_physical=0.08", "TimeIntegration:time_end=0.1",
                                       "Output:redshifts=[]", "Output:initial_snapshot=true",
                                       "Output:check_after_run=false"])
    return params, Simulation(params, tmp_path_factory.mktemp("cosmo_gas")).run()


def _gas(path):
    with h5py.File(path) as f:
        g = f["PartType0"]
        return (float(f["Header"].attrs["Time"]), g["InternalEnergy"][...], g["Masses"][...], g["Entropy"][...],
                g["ParticleIDs"][...])


def test_gas_cools_adiabatically(run):
    params, summary = run
    a0, u0, m0, A0, id0 = _gas(summary.snapshots[0])
    a1, u1, m1, A1, id1 = _gas(summary.snapshots[-1])
    assert a0 == pytest.approx(0.02) and a1 == pytest.approx(0.1)
    # InternalEnergy is physical: u ∝ T; adiabatic expansion of the mean: u ∝ a^(-3 (gamma - 1)) = a^-2
    ratio = (np.sum(m1 * u1) / np.sum(m1)) / (np.sum(m0 * u0) / np.sum(m0)) / (a0 / a1) ** 2
    assert abs(ratio - 1.0) < ADIABATIC_TOL, ratio
    order0, order1 = np.argsort(id0), np.argsort(id1)
    changed = np.abs(A1[order1] / A0[order0] - 1.0) > 0.01
    assert changed.mean() < HEATED_FRACTION_TOL, changed.mean()
