"""Kick-drift-kick leapfrog on the integer timeline (paper section 4; GADGET-2/4, SWIFT).

State between a particle's kicks: ``vel`` and the hydro scheme's integrated variables (``HydroScheme.INTEGRATED``,
its thermodynamic variable and any other) hold the *half-step* values ``v(t_mid) = v(t_begin) + a(t_begin) dt / 2``
(first half kick at the start of the step), where ``t_mid = t_begin + dt / 2``.  Positions are drifted with that
velocity, which is exact for a particle between its kicks, so any particle can be drifted to any time.  Forces
at a sync point need velocities and thermodynamic variables at that time: they are *predicted* as
``v(t) = v_half + a (t - t_mid)`` (for an active particle at the end of its step this is ``v_half + a dt / 2``,
the usual KDK predictor).  The second half kick then uses the *new* acceleration:
``v(t_end) = v_half + a_new dt / 2``.

The factors come from the clock (:mod:`eunha.timestep.clock`): time differences in a Newtonian run, GADGET's
drift/kick integrals in ln a in a cosmological one.  In the formulas above ``a dt`` becomes
``acc * gravkick + acc_hydro * hydrokick``, ``v dt`` becomes ``vel * drift`` and a scheme variable moves by
``rate * physical_time``.  A variable the scheme lists in ``POSITIVE`` (the entropy) is lowered by at most half in
one half kick (its rate clamped: :func:`_limit_decrease`) and in a prediction, as in GADGET-2 and SWIFT.

TreePM with a long-range step (``Gravity.long_range_step``): the PM acceleration ``acc_pm`` is computed and
kicked only at the ends of the largest step (every ``2**max_bin`` ticks, all particles synchronised), the
short-range one on each particle's own step (GADGET-2's long-range step).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .parallel import threads_for
from .particles import ParticleSet

__all__ = ["Integrator", "wrap_periodic"]

# The per-step O(N) work (drift of every particle, velocity prediction, kicks of the active ones) runs in fused
# numba loops: no (N, 3) temporaries, one pass over memory, threads for large sets.  Each element is computed by
# the same floating-point operations as the numpy expressions they replace (x + v dt; v + a f_g + a_h f_h), so
# results are bitwise those of the numpy code and independent of the thread count.


@njit(cache=True, inline="always")
def _wrapped(x, length):
    """x wrapped into [0, L): Python's (and np.mod's) float modulo, which can return exactly L for tiny negative
    inputs, mapped to 0."""
    y = x % length
    return 0.0 if y >= length else y


@njit(cache=True, parallel=True)
def _wrap_kernel(pos, box, ndim):
    for i in prange(pos.shape[0]):
        for d in range(ndim):
            pos[i, d] = _wrapped(pos[i, d], box[d])


@njit(cache=True, parallel=True)
def _drift_kernel(pos, vel, dt, box, ndim, periodic):
    """x += v dt for every particle, wrapped on the first ``ndim`` axes if ``periodic``."""
    for i in prange(pos.shape[0]):
        for d in range(3):
            pos[i, d] = pos[i, d] + vel[i, d] * dt
        if periodic:
            for d in range(ndim):
                pos[i, d] = _wrapped(pos[i, d], box[d])


@njit(cache=True, parallel=True)
def _predict_kernel(vel, acc, fg, acc_h, fh, out):
    """out = vel + acc fg[:, None] (+ acc_h fh[:, None] if acc_h has rows)."""
    hyd = acc_h.shape[0] > 0
    for i in prange(vel.shape[0]):
        for d in range(3):
            v = vel[i, d] + acc[i, d] * fg[i]
            if hyd:
                v += acc_h[i, d] * fh[i]
            out[i, d] = v


@njit(cache=True, parallel=True)
def _kick_kernel(vel, acc, fg, acc_h, fh, act):
    """vel[act] += acc[act] fg, then += acc_h[act] fh (two roundings, as the two numpy updates)."""
    hyd = acc_h.shape[0] > 0
    for t in prange(act.shape[0]):
        i = act[t]
        for d in range(3):
            vel[i, d] += acc[i, d] * fg[t]
        if hyd:
            for d in range(3):
                vel[i, d] += acc_h[i, d] * fh[t]


_NO_ROWS = np.zeros((0, 3))


def wrap_periodic(pos: np.ndarray, box: np.ndarray, ndim: int) -> None:
    """Wrap positions into [0, L) along the first ``ndim`` axes, in place."""
    with threads_for(pos.shape[0]):
        _wrap_kernel(pos, np.asarray(box, dtype=np.float64), int(ndim))


def _per_particle(f, n: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(f, dtype=np.float64), (n,)))


def _limit_decrease(var, rate, act, dt) -> None:
    """Clamp ``rate`` of the active particles so that a half kick of ``dt`` lowers ``var`` by at most half:
    rate >= -var / (2 dt) (GADGET-2's and SWIFT's rule against an overshoot of the entropy or energy).

    It acts where a rate computed before cooling lowered ``var`` (or one from the energy correction of
    entropy SPH at a sudden change of the N-th neighbour) would take ``var`` through zero within the step: dense
    gas at 1e4 K cooling within one step, as in the disc galaxy.  The clamped rate is stored, so the kick, the
    predictions and wake-ups of the step use the same one.  Where it does not act nothing changes (bitwise)."""
    dt = np.broadcast_to(np.asarray(dt, dtype=np.float64), act.shape)
    r, v = rate[act], var[act]
    low = (dt > 0) & (r * dt < -0.5 * v)
    if low.any():
        rows = act[low]
        rate[rows] = -0.5 * v[low] / dt[low]


class Integrator:
    """Drifts, kicks and predictions of every particle of a run.

    Parameters
    ----------
    clock : maps timeline intervals to leapfrog factors.
    timeline : the integer timeline.
    box, ndim, periodic : the domain (positions are wrapped after drifts when periodic).
    hydro : the hydro scheme (or None): its INTEGRATED variables are kicked with the gas.
    pm_split : TreePM with a long-range step.
    """

    def __init__(self, clock, timeline, box, ndim: int, periodic: bool, hydro=None, pm_split: bool = False):
        self.clock = clock
        self.timeline = timeline
        self.box = box
        self.ndim = ndim
        self.periodic = periodic
        self.hydro = hydro
        self.pm_split = pm_split
        self.pm_ticks = np.int64(1) << np.int64(timeline.max_bin)
        self.pm_begin = np.int64(0)

    # -- the timeline variable -------------------------------------------------------------------------
    def tau(self, ti) -> np.ndarray:
        """Timeline variable of tick(s) ``ti`` (t, or ln a in cosmological runs)."""
        tl = self.timeline
        return tl.t_begin + np.asarray(ti, dtype=np.float64) * tl.dt_base

    def t_mid(self, ps: ParticleSet) -> np.ndarray:
        """Middle of each particle's current step (where the half-step velocity is exact)."""
        tl = self.timeline
        return tl.t_begin + 0.5 * (ps.ti_begin + ps.ti_end).astype(np.float64) * tl.dt_base

    def _hydro_pairs(self, ps: ParticleSet):
        return self.hydro.INTEGRATED if (self.hydro is not None and ps.kind == "gas") else ()

    # -- drift and predictions ---------------------------------------------------------------------------
    def drift(self, ps: ParticleSet, t0: float, t1: float, pos: np.ndarray | None = None) -> np.ndarray:
        """Positions drifted from t0 to t1 (in place on ``ps.pos`` unless ``pos`` is given), wrapped."""
        pos = ps.pos if pos is None else pos
        if t1 != t0 or pos is ps.pos:
            box = np.asarray(self.box, dtype=np.float64) if self.periodic else np.zeros(3)
            with threads_for(pos.shape[0]):
                _drift_kernel(pos, ps.vel, float(self.clock.drift(t0, t1)), box, int(self.ndim), bool(self.periodic))
        return pos

    def predict_velocity(self, ps: ParticleSet, t: float) -> np.ndarray:
        """vel at ``t`` from the half-step value: + acc gravkick(t_mid, t) + acc_hydro hydrokick(t_mid, t)
        (+ acc_pm gravkick(t_mid_PM, t) with a long-range step)."""
        t_mid = self.t_mid(ps)
        n = ps.n
        fg = _per_particle(self.clock.gravkick(t_mid, t), n)
        if self._hydro_pairs(ps):
            acc_h, fh = ps.acc_hydro, _per_particle(self.clock.hydrokick(t_mid, t), n)
        else:
            acc_h, fh = _NO_ROWS, fg
        out = np.empty_like(ps.vel)
        with threads_for(n):
            _predict_kernel(ps.vel, ps.acc, fg, acc_h, fh, out)
        if self.pm_split:
            out += self.pm_prediction(ps, t)
        return out

    def predict_variables(self, ps: ParticleSet, t: float) -> dict[str, np.ndarray]:
        """The hydro scheme's integrated variables at ``t``: value + rate * physical_time(t_mid, t)."""
        pairs = self._hydro_pairs(ps)
        if not pairs:
            return {}
        dt = self.clock.physical_time(self.t_mid(ps), t)
        out = {var: ps.data[var] + ps.data[rate] * dt for var, rate in pairs}
        for var in self.hydro.POSITIVE:  # at most halved by a prediction (see kick)
            np.maximum(out[var], 0.5 * ps.data[var], out=out[var])
        return out

    def elapsed_since_begin(self, ps: ParticleSet, t: float) -> np.ndarray:
        """Physical time from the start of each particle's step (its last force computation) to ``t``."""
        return self.clock.physical_time(self.tau(ps.ti_begin), t)

    # -- kicks -------------------------------------------------------------------------------------------
    def kick(self, particles: dict[str, ParticleSet], active: dict[str, np.ndarray], which: str) -> None:
        """Half kick of the active particles: ``first`` over [t_begin, t_mid] of the new step, ``second`` over
        [t_mid, t_end] of the step that just ended; factors from the clock (gravkick for acc, hydrokick for
        acc_hydro, physical time for the scheme's variables)."""
        tl = self.timeline
        for kind, ps in particles.items():
            act = active.get(kind)
            if act is None or act.size == 0:
                continue
            tb = ps.ti_begin[act].astype(np.float64)
            te = ps.ti_end[act].astype(np.float64)
            mid = tl.t_begin + 0.5 * (tb + te) * tl.dt_base
            ends = tl.t_begin + (tb if which == "first" else te) * tl.dt_base
            t0, t1 = (ends, mid) if which == "first" else (mid, ends)
            fg = _per_particle(self.clock.gravkick(t0, t1), act.size)
            pairs = self._hydro_pairs(ps)
            if pairs:
                acc_h, fh = ps.acc_hydro, _per_particle(self.clock.hydrokick(t0, t1), act.size)
            else:
                acc_h, fh = _NO_ROWS, fg
            with threads_for(act.size):
                _kick_kernel(ps.vel, ps.acc, fg, acc_h, fh, np.ascontiguousarray(act, dtype=np.int64))
            if pairs:
                dt_phys = self.clock.physical_time(t0, t1)
                for var, rate in pairs:
                    if var in self.hydro.POSITIVE:
                        _limit_decrease(ps.data[var], ps.data[rate], act, dt_phys)
                    ps.data[var][act] += ps.data[rate][act] * dt_phys

    # -- the long-range step of TreePM ---------------------------------------------------------------------
    def pm_mid(self) -> float:
        """Middle of the current long-range step."""
        return float(self.tau(self.pm_begin + self.pm_ticks // 2))

    def pm_prediction(self, ps: ParticleSet, t: float) -> np.ndarray:
        return ps.acc_pm * self.clock.gravkick(self.pm_mid(), t)

    def is_pm_sync(self) -> bool:
        return bool(self.timeline.ti_current % self.pm_ticks == 0)

    def pm_kick(self, particles: dict[str, ParticleSet], which: str) -> None:
        """Half kick of every particle with the long-range acceleration: ``second`` closes the long-range step
        that ends now, ``first`` opens the one that starts now (GADGET-2's long-range step)."""
        t = self.timeline.time(self.timeline.ti_current)
        if which == "first":
            self.pm_begin = np.int64(self.timeline.ti_current)
            f = self.clock.gravkick(t, self.pm_mid())
        else:
            f = self.clock.gravkick(self.pm_mid(), t)
        for ps in particles.values():
            ps.vel += ps.acc_pm * f

    def resume(self) -> None:
        """After a restart: the long-range step that contains the current tick."""
        ti = self.timeline.ti_current
        self.pm_begin = (ti // self.pm_ticks) * self.pm_ticks
