"""Entropy stays positive through kicks and predictions (eunha.integrator._limit_decrease, HydroScheme.POSITIVE).

A rate computed before cooling lowered the entropy (or a large energy-correction term) can take A through zero
within one step; dense disc gas at 1e4 K that cools within a step did, and the sound speed sqrt(gamma P / rho) of
the negative prediction stopped the run with NaN forces.  The rule (GADGET-2's and SWIFT's): a half kick lowers A
by at most half, with the rate clamped so that predictions and wake-ups of the step use the same one; predictions
are floored at half the half-step value.  Where the rule does not act the kick is unchanged."""

from pathlib import Path

import numpy as np

from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sedov" / "sedov.yml"


def _sim(tmp_path):
    params = load_parameters(EXAMPLE, ["InitialConditions:particles_per_side=8", "TimeIntegration:time_end=0.01",
                                       "Output:times=[]", "Output:initial_snapshot=false",
                                       "Output:check_after_run=false", "Restarts:enabled=false"])
    sim = Simulation(params, tmp_path)
    sim.step()
    return sim


def test_a_half_kick_at_most_halves_the_entropy_and_predictions_stay_positive(tmp_path):
    sim = _sim(tmp_path)
    gas = sim.particles["gas"]
    act = {"gas": np.arange(gas.n)}
    A0 = gas.entropy.copy()
    fast = np.arange(0, gas.n, 7)
    gas.dentropy_dt[fast] = -1.0e8 * A0[fast]  # through zero many times over within any step
    rate0 = gas.dentropy_dt.copy()
    tl = sim.timeline
    mid = tl.t_begin + 0.5 * (gas.ti_begin + gas.ti_end) * tl.dt_base
    end = tl.t_begin + gas.ti_end * tl.dt_base
    dt_half = sim.clock.physical_time(mid, end)
    sim.integrator.kick(sim.particles, act, "second")  # var(t_mid) -> var(t_end)
    np.testing.assert_allclose(gas.entropy[fast], 0.5 * A0[fast], rtol=1e-12)
    np.testing.assert_allclose(gas.dentropy_dt[fast], -0.5 * A0[fast] / dt_half[fast], rtol=1e-12)
    slow = np.setdiff1d(np.arange(gas.n), fast)
    # elsewhere exactly the plain kick
    assert np.array_equal(gas.entropy[slow], A0[slow] + rate0[slow] * dt_half[slow])
    assert np.array_equal(gas.dentropy_dt[slow], rate0[slow])
    assert np.all(gas.entropy > 0)


def test_predictions_are_floored_at_half_the_half_step_value(tmp_path):
    sim = _sim(tmp_path)
    gas = sim.particles["gas"]
    A = gas.entropy.copy()
    gas.dentropy_dt[:] = -1.0e8 * A
    t_end = float(sim.timeline.time(int(gas.ti_end.max())))
    pred = sim.integrator.predict_variables(gas, t_end)["entropy"]
    np.testing.assert_array_equal(pred, 0.5 * A)
    gas.dentropy_dt[:] = 0.0
    assert np.array_equal(sim.integrator.predict_variables(gas, t_end)["entropy"], A)


def test_the_held_energy_shift_keeps_the_half_step_entropy_above_half_the_target(tmp_path):
    """After a mass change (feedback) u is held and A set from it at the next density estimate, with the half-step
    A shifted by (target - predicted): A(t_end) = target + (rate_new - rate_old) dt / 2.  A first half kick from a
    stale rate larger than the target would leave a negative half-step A; it is kept at >= target / 2."""
    sim = _sim(tmp_path)
    gas = sim.particles["gas"]
    g = sim.hydro.gamma
    act = np.arange(gas.n, dtype=np.int64)
    u = sim.hydro.physical_internal_energy(gas, act)
    target = (g - 1.0) * u / gas.rho ** (g - 1.0)
    gas.u_hold[:] = u
    A_half = gas.entropy.copy()
    pred = A_half.copy()
    big = act[::2]
    pred[big] += 10.0 * target[big]   # the first half kick added ten times the target
    pred[1::2] += 0.1 * target[1::2]  # an ordinary step
    sim.hydro._impose_held_energy(gas, act, pred.copy(), 1.0)
    np.testing.assert_array_equal(gas.entropy[big], 0.5 * target[big])
    np.testing.assert_array_equal(gas.entropy[1::2], A_half[1::2] + (target[1::2] - pred[1::2]))
    assert np.all(np.isnan(gas.u_hold))
