"""Integer power-of-two timeline: bins, alignment, exact time from ticks."""

import numpy as np
import pytest

from eunha.timestep.timeline import Timeline


def test_bins_are_largest_power_of_two_below_request():
    tl = Timeline(0.0, 1.0, max_level=20, max_step=1.0)
    dt = np.array([1.0, 0.5, 0.3, 1e-3, 2.0**-20 * 1.5])
    bins = tl.assign_bins(dt, 0)
    steps = tl.step_length(bins)
    assert np.all(steps <= dt)
    assert np.all(2 * steps > np.minimum(dt, 1.0))  # largest such power of two
    assert bins[0] == 20 and bins[-1] == 0


def test_alignment_and_end():
    tl = Timeline(0.0, 1.0, max_level=10, max_step=1.0)
    # at tick 3*2**5 only steps dividing it are allowed: at most 2**5 ticks
    bins = tl.assign_bins(np.array([1.0]), np.int64(96))
    assert bins[0] == 5
    bins = tl.assign_bins(np.array([1.0]), np.int64(1024 - 4))
    assert bins[0] == 2  # may not pass the end of the timeline


def test_max_step_and_too_small():
    tl = Timeline(0.0, 2.0, max_level=12, max_step=0.25)
    assert tl.step_length(tl.max_bin) <= 0.25
    with pytest.raises(FloatingPointError, match="below the timeline resolution"):
        tl.assign_bins(np.array([1e-9]), 0)
    with pytest.raises(FloatingPointError):
        tl.assign_bins(np.array([np.nan]), 0)


def test_time_from_ticks_never_drifts():
    """Times are recomputed from integer ticks, so the end time is hit exactly after any number of steps."""
    tl = Timeline(0.1, 0.35, max_level=30)
    step = np.int64(1) << 13
    ticks = np.arange(1, (tl.ti_end // step) + 1, dtype=np.int64) * step
    exact = 0.1 + 0.25 * (ticks.astype(np.float64) / float(tl.ti_end))
    derived = np.array([tl.time(t) for t in ticks[:: max(1, ticks.size // 1000)]])
    np.testing.assert_allclose(derived, exact[:: max(1, ticks.size // 1000)], rtol=0, atol=1e-16)
    assert tl.time(tl.ti_end) == pytest.approx(0.35, rel=0, abs=1e-15)
    assert int(ticks[-1]) == int(tl.ti_end)
