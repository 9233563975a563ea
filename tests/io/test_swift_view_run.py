"""Output.swiftsimio_view: a run writes a SWIFT-metadata view next to each snapshot, and swiftsimio reads it."""

from pathlib import Path

import h5py
import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.simulation import Simulation

SEDOV = Path(__file__).resolve().parents[2] / "examples" / "sedov" / "sedov.yml"


def test_run_writes_views_that_swiftsimio_loads(tmp_path):
    swiftsimio = pytest.importorskip("swiftsimio")
    params = load_parameters(SEDOV, ["InitialConditions:particles_per_side=8", "TimeIntegration:time_end=0.002",
                                     "Output:swiftsimio_view=true", "Output:check_after_run=false",
                                     "Output:times=[]"])
    summary = Simulation(params, tmp_path).run()
    snap = summary.snapshots[-1]
    view = snap.with_name(snap.name.replace(".hdf5", ".swift.hdf5"))
    assert view.exists()
    data = swiftsimio.load(str(view))
    with h5py.File(snap) as f:
        rho = f["PartType0/Density"][...]
    np.testing.assert_array_equal(data.gas.density.value, rho)
