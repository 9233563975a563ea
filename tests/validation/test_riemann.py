"""The paper's three Riemann problems (section 6.1) at reduced resolution against the exact solution.

Reduced resolution: a quarter of the examples' particle numbers (270 particles in 0.6 < x < 1.4 for
problem 1, 256 for problems 2 and 3), so the whole file runs in well under a minute on 2 cores.
The tolerances are the measured errors at this resolution with ~25% head room.  Measured effect of real
errors at this resolution: alpha = 0 gives L1(v) = 0.10 on problem 1 and L1(rho) = 0.71 on problem 3;
dropping the grad-h factor (f_i = 1) gives L1(rho) = 0.054 and L1(P) = 0.059 on problem 3 (twice the bound).
"""

from pathlib import Path

import numpy as np
import pytest

from eunha.analysis.riemann_check import riemann_errors
from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "riemann"

#: (problem, particles_left, comparison time, max L1 of (rho, v, P)); measured values in comments
CASES = [
    ("problem1", 600, 0.2, (0.0125, 0.020, 0.0175)),  # measured 0.0099, 0.0157, 0.0138
    ("problem2", 320, 0.15, (0.014, 0.006, 0.0175)),  # measured 0.0109, 0.0046, 0.0137 (block steps)
    ("problem3", 320, 0.012, (0.034, 0.013, 0.028)),  # measured 0.0264, 0.0101, 0.0224 (block steps)
]

#: total energy (kinetic + thermal) must be conserved to this relative accuracy over problem 1 (issue 2)
ENERGY_TOL = 1e-3


def _run(problem, tmp_path, overrides=()):
    params = load_parameters(EXAMPLES / f"{problem}.yml", list(overrides))
    sim = Simulation(params, tmp_path / problem)
    return params, sim.run()


def _states(params):
    ic = params.InitialConditions
    return (ic.left.rho, ic.left.P, ic.left.v), (ic.right.rho, ic.right.P, ic.right.v)


@pytest.mark.parametrize("problem, n_left, t_cmp, tols", CASES)
def test_riemann_against_exact(problem, n_left, t_cmp, tols, tmp_path):
    params, summary = _run(problem, tmp_path, [f"InitialConditions:particles_left={n_left}",
                                               f"Output:times=[{t_cmp}]", f"TimeIntegration:time_end={t_cmp}"])
    left, right = _states(params)
    errs = riemann_errors(summary.snapshots[-1], left, right, params.Hydro.gamma, 2.0)
    assert errs["time"] == pytest.approx(t_cmp)
    print(problem, errs)
    assert errs["L1_rho"] < tols[0], errs
    assert errs["L1_v"] < tols[1], errs
    assert errs["L1_P"] < tols[2], errs


def test_problem1_default_resolution_energy_and_accuracy(tmp_path):
    """The example as shipped: total energy to better than 1e-3 over problem 1 (measured 7.2e-4) and the
    issue's L1(rho) <= 0.015 at t = 0.2 (measured 0.0050)."""
    params, summary = _run("problem1", tmp_path, ["Output:times=[0.2]"])
    left, right = _states(params)
    errs = riemann_errors(summary.snapshots[-1], left, right, params.Hydro.gamma, 2.0)
    assert errs["n_window"] >= 1000
    assert errs["L1_rho"] < 0.015, errs
    assert summary.energy_relative_error < ENERGY_TOL, summary.energy_relative_error


def test_snapshot_between_sync_points_is_predicted(tmp_path):
    """A snapshot time inside a step gives the state at that time (positions drifted, h and rho redone)."""
    params, summary = _run("problem1", tmp_path, ["InitialConditions:particles_left=300",
                                                  "Output:times=[0.0123]", "TimeIntegration:time_end=0.02"])
    from eunha.io.snapshot import read_snapshot

    snap = read_snapshot(summary.snapshots[0])
    assert snap["header"]["Time"] == pytest.approx(0.0123, abs=1e-15)
    gas = snap["PartType0"]
    # far from the waves the lattice is undisturbed: h is the 7th-neighbour distance (3 spacings, self
    # counted) and rho the kernel sum over the lattice (0.4% above 1 for h = 3 dx: kernel bias, not error)
    from eunha.hydro.kernels import kernel_w

    x = gas["Coordinates"][:, 0]
    far = (x > 0.3) & (x < 0.7)
    dx = 1.0 / 300
    np.testing.assert_allclose(gas["SmoothingLength"][far], 3 * dx, rtol=1e-9)
    rho_lattice = dx * sum(kernel_w(abs(j) * dx, 3 * dx, 1) for j in range(-3, 4))
    np.testing.assert_allclose(gas["Density"][far], rho_lattice, rtol=1e-9)
    # positions were drifted to the snapshot time: the plateau particles have not moved
    np.testing.assert_allclose(np.diff(np.sort(x[far])), dx, rtol=1e-6)


def test_limiter_needed_for_strong_shock(tmp_path):
    """Saitoh & Makino's point: individual steps without the limiter fail on problem 3 (measured L1(rho) 0.61
    without, 0.026 with it at this resolution)."""
    params, summary = _run("problem3", tmp_path, ["InitialConditions:particles_left=320", "Output:times=[0.012]",
                                                  "TimeIntegration:time_end=0.012", "TimeIntegration:limiter=false"])
    left, right = _states(params)
    errs = riemann_errors(summary.snapshots[-1], left, right, params.Hydro.gamma, 2.0)
    assert errs["L1_rho"] > 0.3, errs


#: with Hydro.energy_correction the total energy over problem 1 is conserved to the time-integration error
#: (measured 1.1e-6 at this resolution, against 9.0e-4 without)
ENERGY_CORRECTED_TOL = 1e-5


def test_energy_correction_conserves_energy(tmp_path):
    params, summary = _run("problem1", tmp_path, ["InitialConditions:particles_left=600", "Output:times=[0.2]",
                                                  "Hydro:energy_correction=true"])
    left, right = _states(params)
    errs = riemann_errors(summary.snapshots[-1], left, right, params.Hydro.gamma, 2.0)
    assert summary.energy_relative_error < ENERGY_CORRECTED_TOL, summary.energy_relative_error
    assert errs["L1_rho"] < CASES[0][3][0], errs  # and the solution is as good as without it
