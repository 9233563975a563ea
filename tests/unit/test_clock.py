"""The leapfrog's clock: Newtonian factors are time differences; comoving factors are the cosmology's drift /
kick integrals in ln a, and the vectorised (unique-interval) evaluation equals the scalar one for every shape."""

import numpy as np
import pytest

from eunha.cosmology import Cosmology
from eunha.timestep.clock import Clock, ComovingClock

#: the vectorised path evaluates distinct intervals in one quadrature call whose panel count follows the longest
#: interval of the batch, so it agrees with scalar calls to round-off (measured 3.5e-18 on factors ~0.03), not
#: bitwise; the same batches recur in a restarted run, which stays bitwise identical
VECTOR_ATOL = 1e-15


class _Units:
    length_in_cm = 3.085678e24
    mass_in_g = 1.98841e43
    velocity_in_cm_per_s = 1.0e5


def test_newtonian_factors_are_time_differences():
    c = Clock()
    t0 = np.array([0.0, 0.25, 0.5])
    for name in ("drift", "gravkick", "hydrokick", "physical_time"):
        np.testing.assert_array_equal(getattr(c, name)(t0, 1.0), 1.0 - t0)
        np.testing.assert_array_equal(getattr(c, name)(0.25, t0), t0 - 0.25)
    assert c.timeline_step(0.3, 0.0) == 0.3 and c.a(0.7) == 1.0 and c.hubble(0.7) == 0.0


@pytest.mark.parametrize("name", ["drift", "gravkick", "hydrokick", "physical_time"])
def test_comoving_factors_match_the_cosmology_and_scalar_calls(name):
    cosmo = Cosmology.wmap5()
    clock = ComovingClock(cosmo, _Units, True, 5.0 / 3.0)
    a1, a2 = 0.1, 0.2
    ref = {"drift": cosmo.drift_factor(a1, a2, units=_Units, h_scaled_units=True),
           "gravkick": cosmo.gravkick_factor(a1, a2, units=_Units, h_scaled_units=True),
           "hydrokick": cosmo.hydrokick_factor(a1, a2, gamma=5.0 / 3.0, units=_Units, h_scaled_units=True),
           "physical_time": cosmo.time_between(a1, a2, units=_Units, h_scaled_units=True)}[name]
    f = getattr(clock, name)
    assert f(np.log(a1), np.log(a2)) == pytest.approx(ref, rel=1e-14)
    # a reversed interval is the negative; an empty one is zero
    assert f(np.log(a2), np.log(a1)) == pytest.approx(-ref, rel=1e-14)
    assert f(np.log(a1), np.log(a1)) == 0.0
    # array begin / scalar end, scalar begin / array end, and two arrays with repeated intervals
    tb = np.log(np.array([0.1, 0.12, 0.1, 0.15, 0.12]))
    te = tb + np.array([0.05, 0.02, 0.05, 0.01, 0.02])
    t = np.log(0.2)
    for got, want in ((f(tb, t), [f(x, t) for x in tb]), (f(t, tb), [f(t, x) for x in tb]),
                      (f(tb, te), [f(x, y) for x, y in zip(tb, te)])):
        assert np.max(np.abs(np.asarray(got) - np.asarray(want))) <= VECTOR_ATOL


def test_timeline_step_is_dlna_equal_H_dt():
    cosmo = Cosmology.wmap5()
    clock = ComovingClock(cosmo, _Units, True, 5.0 / 3.0)
    tau = np.log(0.5)
    # H0 = 100 km/s per Mpc/h in these units (to the 1.4e-7 by which Units' Mpc differs from the IAU value)
    assert clock.timeline_step(1e-4, tau) == pytest.approx(1e-4 * 100.0 * cosmo.E(0.5), rel=1e-6)
    assert clock.timeline_step(1e-4, tau) == pytest.approx(1e-4 * clock.hubble(tau), rel=1e-15)
    # a small step: the physical time of [tau, tau + H dt] is dt to first order; the relative difference is
    # -(dlnH/dlna) dtau / 2 (measured 9.3e-5 here, predicted below)
    dt = 1e-6
    dtau = clock.timeline_step(dt, tau)
    rel = clock.physical_time(tau, tau + dtau) / dt - 1.0
    assert rel == pytest.approx(-0.5 * cosmo.dlnH_dlna(0.5) * dtau, rel=1e-3)
