"""Sedov blast at reduced resolution (24^3) against the Sedov-Taylor solution, with block steps and the limiter.

Measured at 24^3, t = 0.1: density-peak radius -2.0% (bins of 0.0078), energy error 0.94% with
Hydro.energy_correction (the example's setting), peak density 2.07 (analytic 4; the lattice at 24^3 smooths the
shell over ~2 spacings).  Without the limiter the run gains ~600% energy (tests/validation/test_riemann.py shows
the same failure in 1D).
"""

from pathlib import Path

from eunha.analysis.sedov_check import sedov_metrics
from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sedov" / "sedov.yml"

#: shock radius from the binned density peak: issue 4 asks 3% at 64^3; at 24^3 the same bound holds (measured 2.0%)
RADIUS_TOL = 0.03
#: energy with the correction at 24^3 (measured 0.94%; 0.39% at 64^3)
ENERGY_TOL = 0.015
#: peak binned density must show a real shell (measured 2.07; a diffusive or broken scheme stays near 1)
PEAK_MIN = 1.8


def test_sedov_24(tmp_path):
    params = load_parameters(EXAMPLE, ["InitialConditions:particles_per_side=24", "Output:times=[]",
                                       "Output:check_after_run=false"])
    summary = Simulation(params, tmp_path).run()
    m = sedov_metrics(summary.snapshots[-1], 1.0, 1.0, params.Hydro.gamma)
    print(m, summary.energy_relative_error)
    assert abs(m["shock_radius_error"]) < RADIUS_TOL, m
    assert m["rho_peak"] > PEAK_MIN, m
    assert summary.energy_relative_error < ENERGY_TOL, summary.energy_relative_error
