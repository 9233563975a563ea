"""New time steps of the active particles: the step criteria, the power-of-two bins and the limiter.

Criteria (physical quantities; in cosmological runs eps a, |g/a^2 + g_h(physical)|, |p|/a, h a), each giving a
physical dt, turned into the timeline variable by the clock (d ln a = H dt):

- Courant, paper eq. 27: dt = C h / v_sig (gas, from the hydro scheme);
- acceleration: dt = eta_a sqrt(eps / |a|) (with gravity and a softening);
- velocity, paper eq. 26: dt = eta_v eps / |v| (optional);
- each subgrid model's own limit (cooling time, SN timing, ...);
- ``TimeIntegration.max_step`` for all.

With ``individual_steps`` each particle gets the largest power-of-two bin below its own criterion (eq. 29),
otherwise all get the smallest one.  With ``limiter`` the Saitoh & Makino (2009) limiter caps active gas bins at
their neighbours' + 2 and wakes up inactive gas neighbours more than 2 bins above (:mod:`eunha.timestep.limiter`).
"""

from __future__ import annotations

import numpy as np

from .limiter import MAX_BIN_DIFFERENCE, limit_and_wake, restart_step_now, wake_up

__all__ = ["TimeStepper"]


class TimeStepper:
    """Assigns new steps (see the module docstring).

    Parameters
    ----------
    params : the run's parameters.
    integrator : :class:`eunha.integrator.Integrator` (clock, timeline, the wake-up's kick correction).
    gravity : the gravity solver or None (its current softening).
    hydro : the hydro scheme or None.
    models : the subgrid models (their ``timestep`` limits).
    """

    def __init__(self, params, integrator, gravity, hydro, models=()):
        self.params = params
        self.integrator = integrator
        self.clock = integrator.clock
        self.timeline = integrator.timeline
        self.gravity = gravity
        self.hydro = hydro
        self.models = tuple(models)
        self.woken_total = 0
        self._slot = self._allowed = None  # the limiter's scratch arrays (limit_and_wake)

    def criterion_steps(self, ps, idx: np.ndarray) -> np.ndarray:
        """Largest acceptable step (timeline units) of each particle ``idx`` of the set ``ps``."""
        tl = self.timeline
        tau = tl.time(tl.ti_current)
        a = self.clock.a(tau)
        hydro = self.hydro if ps.kind == "gas" else None
        dt = np.full(idx.size, np.inf)
        if hydro is not None:
            dt = np.minimum(dt, hydro.courant_steps(ps.h[idx] * a, ps.vsig[idx],
                                                    self.params.TimeIntegration.courant))
        g = self.params.Gravity
        if (g.enabled or g.external) and g.softening > 0:
            eps = (self.gravity.softening if self.gravity is not None else g.softening) * a
            acc = (ps.acc[idx] + ps.acc_pm[idx]) / a**2
            if hydro is not None:
                acc = acc + hydro.physical_acceleration(ps.acc_hydro[idx], a)
            amag = np.sqrt(np.sum(acc**2, axis=1))
            with np.errstate(divide="ignore"):
                dt = np.minimum(dt, np.where(amag > 0, g.eta_acceleration * np.sqrt(eps / amag), np.inf))
                if g.eta_velocity > 0:
                    vmag = np.sqrt(np.sum(ps.vel[idx] ** 2, axis=1)) / a
                    dt = np.minimum(dt, np.where(vmag > 0, g.eta_velocity * eps / vmag, np.inf))
        for model in self.models:
            limit = model.timestep(ps, idx, a)
            if limit is not None:
                dt = np.minimum(dt, limit)
        return np.minimum(self.clock.timeline_step(dt, tau), tl.step_length(tl.max_bin))

    def assign(self, particles: dict, active: dict[str, np.ndarray], ti_now, wake: dict | None = None) -> None:
        """New steps for the active particles (they start at ``ti_now``); ``wake``: kind -> list of (indices, bin
        or None) whose steps must end within a step of that bin (None: the shortest new step of this sync point),
        requested by subgrid models (:meth:`eunha.subgrid.StepContext.wake_up`): gas steps are also capped by the
        Courant step of the particles' present state; an inactive particle's step ends now and a new one starts
        (:func:`eunha.timestep.limiter.restart_step_now`)."""
        tl = self.timeline
        ti = self.params.TimeIntegration
        dts = {k: self.criterion_steps(ps, active[k]) for k, ps in particles.items()}
        if not ti.individual_steps:
            dt_min = min((np.min(d) for d in dts.values() if d.size), default=np.inf)
            dts = {k: np.full(d.size, dt_min) for k, d in dts.items()}
        for kind, ps in particles.items():
            act = active[kind]
            if act.size == 0:
                continue
            bins = tl.assign_bins(dts[kind], ti_now).astype(np.int64)
            if kind == "gas" and self.hydro is not None and ti.individual_steps and ti.limiter:
                bins = self._limit(ps, act, bins, ti_now)
            ps.time_bin[act] = bins
            ps.ti_begin[act] = ti_now
            ps.ti_end[act] = ti_now + (np.int64(1) << bins)
        if wake:
            self._wake(particles, active, ti_now, wake)

    def _wake(self, particles, active, ti_now, wake) -> None:
        """Carry out the models' wake-up requests after the new steps are set (see :meth:`assign`)."""
        tl = self.timeline
        now_bins = [ps.time_bin[active[k]] for k, ps in particles.items() if active[k].size]
        shortest = int(min(b.min() for b in now_bins)) if now_bins else 0
        for kind, requests in wake.items():
            ps = particles[kind]
            is_active = np.zeros(ps.n, dtype=np.bool_)
            is_active[active[kind]] = True
            gas = kind == "gas" and self.hydro is not None
            given = None  # shortest bin given by the earlier requests
            for idx, b in requests:
                idx = np.unique(idx)
                if b == "neighbours":
                    b = shortest if given is None else given + MAX_BIN_DIFFERENCE
                allowed = np.full(idx.size, shortest if b is None else b, dtype=np.int64)
                if gas:  # the Courant step of the particle's new state: its sound speed may have jumped
                    allowed = np.minimum(allowed, self._courant_bins_now(ps, idx, ti_now))
                act = is_active[idx]
                given = int(allowed.min()) if given is None else min(given, int(allowed.min()))
                cut = act & (ps.time_bin[idx] > allowed)
                ps.time_bin[idx[cut]] = allowed[cut]
                ps.ti_end[idx[cut]] = ti_now + (np.int64(1) << allowed[cut])
                sleep = ~act
                if sleep.any():  # their steps end now and new ones start (SWIFT's timestep_sync)
                    pairs = [(ps.data[v], ps.data[r]) for v, r in self.hydro.INTEGRATED] if gas else []
                    new_bin = np.minimum(allowed[sleep], ps.time_bin[idx[sleep]].astype(np.int64))
                    restart_step_now(idx[sleep], new_bin, ti_now, tl.t_begin, tl.dt_base, self.clock, ps.pos,
                                     ps.vel, ps.acc, ps.acc_hydro if gas else None, pairs, ps.ti_begin, ps.ti_end,
                                     ps.time_bin)
                    self.woken_total += int(sleep.sum())
        if not self.params.TimeIntegration.individual_steps:  # one step for all: the smallest one now
            b = min(int(ps.time_bin[active[k]].min()) for k, ps in particles.items() if active[k].size)
            for kind, ps in particles.items():
                act = active[kind]
                ps.time_bin[act] = b
                ps.ti_end[act] = ti_now + (np.int64(1) << np.int64(b))

    def _courant_bins_now(self, gas, idx, ti_now) -> np.ndarray:
        """Bins of the Courant step of gas ``idx`` with its present sound speed: v_sig >= 2 c (a particle just
        heated next to cold gas, whose last v_sig is that of its old state)."""
        tl = self.timeline
        tau = tl.time(ti_now)
        a = self.clock.a(tau)
        vsig = np.maximum(gas.vsig[idx], 2.0 * self.hydro.sound_speed(gas, idx, a))
        dt = self.hydro.courant_steps(gas.h[idx] * a, vsig, self.params.TimeIntegration.courant)
        return tl.assign_bins(np.minimum(self.clock.timeline_step(dt, tau), tl.step_length(tl.max_bin)),
                              ti_now).astype(np.int64)

    def _limit(self, gas, act: np.ndarray, bins: np.ndarray, ti_now) -> np.ndarray:
        """Saitoh & Makino limiter on the gas, over the force neighbour lists of this step."""
        tl = self.timeline
        targets, offsets, nb = self.hydro.last_neighbours
        rows = np.argsort(targets, kind="stable")  # the lists' rows in ascending particle order (act's order)
        if targets.shape != act.shape or not np.array_equal(targets[rows], act):
            raise RuntimeError("internal: the limiter needs the neighbour lists of the active particles")
        if self._slot is None or self._slot.shape[0] != gas.n:
            self._slot = np.full(gas.n, -1, dtype=np.int32 if gas.n < 2**31 else np.int64)
            self._allowed = np.full(gas.n, 127, dtype=np.int8)  # bins are < 64
        bins, woken, allowed = limit_and_wake(act, rows, offsets, nb, gas.time_bin, bins, MAX_BIN_DIFFERENCE,
                                              self._slot, self._allowed)
        if woken.size:
            pairs = [(gas.data[v], gas.data[r]) for v, r in self.hydro.INTEGRATED]
            wake_up(woken, allowed, ti_now, tl.t_begin, tl.dt_base, self.clock, gas.pos, gas.vel, gas.acc,
                    gas.acc_hydro, pairs, gas.ti_begin, gas.ti_end, gas.time_bin)
            self.woken_total += woken.size
        return bins
