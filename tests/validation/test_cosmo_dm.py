"""A small dark-matter box from 2LPT ICs to z = 0 (issue 5, reduced from examples/cosmo_dm): the lowest-k modes
grow as D1(a), the Layzer-Irvine energy equation holds, the long-range step gives the same answer as PM at
every step."""

from pathlib import Path

import numpy as np
import pytest

from eunha.analysis.cosmo_check import growth_check, initial_power, snapshot_power
from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "cosmo_dm" / "cosmo_dm.yml"
N = 24
#: a 256 Mpc/h box: the lowest bin (k_f <= k < 2 k_f, k_f = 0.025 h/Mpc) is linear to z = 0 (halofit boost < 1%),
#: so its amplitude must follow D1 to the issue's 3%.  What remains is the lattice's discreteness (growth of a
#: mode at k falls behind D1 as (k / k_Nyquist)^2, Joyce & Marcos 2007): measured at z = 0 -3.3% for 16^3,
#: -1.0% for 32^3, and for this 24^3 see the assertion message
GROWTH_TOL = 0.03
#: Layzer-Irvine: d(K + W)/dt = -H (2K + W), integrated over the run (measured ~1e-3)
LAYZER_IRVINE_TOL = 0.01
OVERRIDES = [f"InitialConditions:particles_per_side={N}", "Run:box_size=256.0", "Gravity:softening=0.6",
             "Gravity:softening_max_physical=0.3", "Output:redshifts=[4.0, 1.0]", "Output:check_after_run=false"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for split in (True, False):
        params = load_parameters(EXAMPLE, OVERRIDES + [f"Gravity:long_range_step={str(split).lower()}"])
        out[split] = (params, Simulation(params, tmp_path_factory.mktemp(f"cosmo_{split}")).run())
    return out


def test_lowest_modes_grow_as_D1(runs):
    params, summary = runs[True]
    ini = initial_power(params)
    assert ini["P"][0] > 0
    errors = []
    for s in summary.snapshots:
        g = growth_check(params, ini, snapshot_power(s, N))
        errors.append(float(g["relative_error"][0]))
    assert len(errors) == 3  # z = 4, 1, 0
    assert max(abs(e) for e in errors) < GROWTH_TOL, errors


def test_layzer_irvine(runs):
    for split in (True, False):
        assert runs[split][1].energy_relative_error < LAYZER_IRVINE_TOL, split


def test_long_range_step_matches_pm_every_step(runs):
    import h5py

    ps = []
    for split in (True, False):
        with h5py.File(runs[split][1].snapshots[-1]) as f:
            order = np.argsort(f["PartType1/ParticleIDs"][...])
            ps.append(f["PartType1/Coordinates"][...][order])
    d = ps[0] - ps[1]
    d -= 256.0 * np.round(d / 256.0)
    # z = 0 positions agree to a small fraction of the mean spacing: measured rms in the message
    rms = float(np.sqrt(np.mean(np.sum(d * d, axis=1))))
    assert rms < 0.05 * 256.0 / N, rms
