"""Integer power-of-two timeline (paper section 4.2, eq. 29; the GADGET / SWIFT integer timeline).

The run interval [t_begin, t_end] is divided into ``2**max_level`` ticks of length
``dt_base = (t_end - t_begin) / 2**max_level``.  A particle's step is ``2**time_bin`` ticks, i.e.
``dt = Delta t / 2**p`` with ``Delta t = t_end - t_begin`` and ``p = max_level - time_bin`` (eq. 29).
A step of ``2**k`` ticks may only start at a tick divisible by ``2**k``; this is what makes the
synchronisation of all bins exact (integer arithmetic, no floating-point drift): the floating-point time
is always recomputed from the integer tick as ``t_begin + ti * dt_base``, never accumulated.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["Timeline", "bins_for_steps"]


@njit(cache=True)
def bins_for_steps(dt, ti_now, dt_base, max_bin, ti_end):
    """Largest allowed time bin for each requested step.

    Parameters
    ----------
    dt : (n,) float64 requested (maximum acceptable) steps in time units.
    ti_now : int, the current tick; the new step starts here.
    dt_base : float, length of one tick.
    max_bin : int, the largest bin allowed (from the maximum step).
    ti_end : int, the last tick (2**max_level).

    Returns
    -------
    (n,) int8 bins k with 2**k * dt_base <= dt, ti_now % 2**k == 0 and ti_now + 2**k <= ti_end.
    A requested step shorter than one tick gives bin -1 (the caller reports it).
    """
    n = dt.shape[0]
    out = np.empty(n, dtype=np.int8)
    for i in range(n):
        ratio = dt[i] / dt_base
        if not (ratio >= 1.0):  # also catches NaN
            out[i] = -1
            continue
        k = 0
        while k < max_bin and (np.int64(1) << (k + 1)) <= ratio:
            k += 1
        while k > 0 and (ti_now % (np.int64(1) << k) != 0 or ti_now + (np.int64(1) << k) > ti_end):
            k -= 1
        out[i] = k
    return out


class Timeline:
    """The integer timeline of a run.

    Parameters
    ----------
    t_begin, t_end : start and end of the run (internal time units, or ln a in cosmological runs).
    max_level : the timeline has ``2**max_level`` ticks.
    max_step : largest allowed step (time units); sets the largest bin.
    """

    def __init__(self, t_begin: float, t_end: float, max_level: int, max_step: float | None = None):
        if not t_end > t_begin:
            raise ValueError("t_end must be after t_begin")
        self.t_begin = float(t_begin)
        self.t_end = float(t_end)
        self.max_level = int(max_level)
        self.ti_end = np.int64(1) << self.max_level
        self.dt_base = (self.t_end - self.t_begin) / float(self.ti_end)
        if max_step is None:
            max_step = (self.t_end - self.t_begin) / 16.0
        k = int(np.floor(np.log2(max(max_step / self.dt_base, 1.0)) + 1e-12))
        self.max_bin = min(k, self.max_level)
        self.ti_current = np.int64(0)

    def time(self, ti) -> float:
        """Floating-point time of tick ``ti`` (recomputed, never accumulated)."""
        return self.t_begin + float(ti) * self.dt_base

    def step_length(self, time_bin) -> np.ndarray | float:
        """Step length in time units of the bin(s)."""
        return (np.int64(1) << np.asarray(time_bin, dtype=np.int64)) * self.dt_base

    def ticks(self, time_bin) -> np.ndarray:
        return np.int64(1) << np.asarray(time_bin, dtype=np.int64)

    def done(self) -> bool:
        return self.ti_current >= self.ti_end

    def next_sync_point(self, ti_begin: np.ndarray, time_bin: np.ndarray) -> np.int64:
        """The earliest end of a step among the particles: the next tick at which some particle is active."""
        return np.int64(np.min(ti_begin + (np.int64(1) << time_bin.astype(np.int64))))

    def active_at(self, ti: np.int64, ti_begin: np.ndarray, time_bin: np.ndarray) -> np.ndarray:
        """Indices of the particles whose step ends at tick ``ti``."""
        return np.flatnonzero(ti_begin + (np.int64(1) << time_bin.astype(np.int64)) == ti)

    def assign_bins(self, dt: np.ndarray, ti_now: np.int64) -> np.ndarray:
        """Bins for steps that start at ``ti_now`` and may not exceed ``dt`` (raises if dt < 1 tick)."""
        bins = bins_for_steps(np.ascontiguousarray(dt, dtype=np.float64), np.int64(ti_now), self.dt_base,
                              self.max_bin, self.ti_end)
        if bins.size and bins.min() < 0:
            bad = int(np.argmin(bins))
            raise FloatingPointError(
                f"time step {dt[bad]:.3e} at t = {self.time(ti_now):.6g} is below the timeline resolution "
                f"{self.dt_base:.3e} (raise TimeIntegration.max_level, or the step is NaN)"
            )
        return bins
