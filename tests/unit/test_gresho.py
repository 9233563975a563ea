"""The Gresho-Chan vortex problem (eunha.problems.gresho): initial conditions and the L1 measure.

The profile is continuous (v_phi and P at r = 0.2 and 0.4), in equilibrium (dP/dr = rho v_phi^2 / r, checked by
finite differences), and the initial particles carry it exactly (L1 = 0 to round-off).  A short run of the paper's
scheme at 32^2 shows the measure responding (the shear decays: L1 grows from 0)."""

from pathlib import Path

import numpy as np
import pytest

from eunha.analysis.gresho import gresho_l1
from eunha.config import load_parameters
from eunha.problems.gresho import gresho_pressure, gresho_velocity
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gresho" / "gresho.yml"


def test_profile_is_continuous_and_in_equilibrium():
    for r0 in (0.2, 0.4):
        assert gresho_velocity(r0 - 1e-12) == pytest.approx(gresho_velocity(r0 + 1e-12), abs=1e-10)
        assert gresho_pressure(r0 - 1e-12) == pytest.approx(gresho_pressure(r0 + 1e-12), abs=1e-10)
    r = np.linspace(0.01, 0.49, 500)
    r = r[(np.abs(r - 0.2) > 2e-3) & (np.abs(r - 0.4) > 2e-3)]
    e = 1e-6
    dpdr = (gresho_pressure(r + e) - gresho_pressure(r - e)) / (2 * e)
    np.testing.assert_allclose(dpdr, gresho_velocity(r) ** 2 / r, rtol=1e-6, atol=1e-8)


def test_initial_conditions_carry_the_profile(tmp_path):
    params = load_parameters(EXAMPLE, ["InitialConditions:particles_per_side=32", "TimeIntegration:time_end=0.05",
                                       "Output:times=[]", "Restarts:enabled=false", "Output:check_after_run=false"])
    sim = Simulation(params, tmp_path)
    gas = sim.particles["gas"]
    assert gas.n == 32 * 32
    assert gresho_l1(gas.pos, gas.vel) < 1e-14
    assert np.allclose(gas.mass, 1.0 / gas.n)
    summary = sim.run()
    gas = sim.particles["gas"]
    l1 = gresho_l1(gas.pos, gas.vel)
    assert 0.0 < l1 < 0.1, l1  # the shear has started to decay, the vortex is still there
    assert summary.energy_relative_error < 1e-3


def test_refuses_a_3d_run(tmp_path):
    from eunha.config import ConfigError

    with pytest.raises(ConfigError, match="gresho is a 2D problem"):
        load_parameters(EXAMPLE, ["Run:dimension=3"])
