"""The Simulation object: composes ICs, hydro, timeline and output; ``run()`` reads like the algorithm.

Main loop (GADGET-4's ``sim::run`` is the model; each line is a call into one module)::

    initialise: densities and forces at t_begin, first steps, first half kick
    while not timeline.done():
        t_next = timeline.next_sync_point()
        output.write_between(t_now, t_next)      # snapshots at times strictly inside the step (predicted)
        drift all particles to t_next
        active = timeline.active_at(t_next)
        predict v, A to t_next; tree; densities; hydro forces for the active particles
        second half kick (active)
        output.write_at(t_next); diagnostics (energy at full sync points)
        new steps for the active particles (Courant criterion, eq. 27)
        first half kick (active)

This issue's integrator uses one global step for all particles (every particle is active at every sync point),
but all of the machinery (per-particle bins, ``ti_begin``, prediction of inactive particles, kicks of an
``active`` subset) is already the individual-block-step one, so block steps slot in by changing how
``assign_steps`` picks bins.
"""

from __future__ import annotations

import logging
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .config import Parameters, dump_parameters, flatten_parameters
from .hydro.solver import SCHEMES
from .ics import make_initial_conditions
from .integrator import drift_positions, kick, predict, wrap_periodic
from .io.snapshot import write_snapshot
from .io.snapshot_fields import gas_datasets
from .particles import PART_TYPE, ParticleSet
from .timestep.limiter import MAX_BIN_DIFFERENCE, limit_active_bins, wake_up, wake_up_targets
from .timestep.timeline import Timeline

__all__ = ["Simulation", "RunSummary", "RunError"]

log = logging.getLogger(__name__)


class RunError(Exception):
    """A run cannot start or cannot go on; the message says why, in one line."""


@dataclass
class RunSummary:
    """What a finished run reports."""

    steps: int
    wall_seconds: float
    snapshots: list[Path]
    energy_initial: float
    energy_final: float
    output_dir: Path
    extra: dict = field(default_factory=dict)

    @property
    def energy_relative_error(self) -> float:
        return abs(self.energy_final - self.energy_initial) / abs(self.energy_initial)


_PHASES = ("tree", "density", "force", "kick_drift", "io")


class Simulation:
    """A run described by a validated :class:`~eunha.config.Parameters`.

    Parameters
    ----------
    params : the resolved parameters.
    output_dir : where snapshots and logs go (created if needed; must be writable).
    """

    def __init__(self, params: Parameters, output_dir: str | os.PathLike | None = None):
        self.params = params
        run = params.Run
        if output_dir is None:
            output_dir = params.Output.directory or os.path.join("output", run.name)
        self.output_dir = Path(output_dir)
        self.ndim = run.dimension
        self.box = np.asarray(run.box_vector(), dtype=np.float64)
        self.box[self.ndim:] = 0.0 if not run.periodic else self.box[self.ndim:]
        self.periodic = run.periodic
        ti = params.TimeIntegration
        self.timeline = Timeline(ti.time_begin, ti.time_end, ti.max_level, ti.max_step)
        self.particles: dict[str, ParticleSet] = make_initial_conditions(params)
        self._check_particles()
        self.gas = self.particles.get("gas")
        if any(k != "gas" for k in self.particles):
            raise RunError("only gas particles are supported by this version (no gravity solver in runs yet)")
        if self.gas is None:
            raise RunError("the initial conditions contain no gas particles")
        if params.Gravity.enabled:
            raise RunError("Gravity.enabled: self-gravity in runs is not available in this version yet")
        self.hydro = SCHEMES[params.Hydro.scheme](params.Hydro, self.ndim, self.box, self.periodic)
        self.step_count = 0
        self.snapshot_count = 0
        self.snapshots: list[Path] = []
        self._pending_outputs = sorted(set(params.Output.times) | {ti.time_end})
        self.phase_time = dict.fromkeys(_PHASES, 0.0)
        self.energy_initial = None
        self.woken_total = 0
        self.energy_last = None
        self._step_log = None

    # ------------------------------------------------------------------------------------------------
    def _check_particles(self) -> None:
        for kind, ps in self.particles.items():
            for name in ("pos", "vel", "mass"):
                arr = ps.data[name]
                if not np.all(np.isfinite(arr)):
                    bad = np.flatnonzero(~np.all(np.isfinite(arr.reshape(len(arr), -1)), axis=1))[0]
                    raise RunError(f"initial conditions: {kind} particle ID {ps.ids[bad]} has a non-finite {name}")
            if np.any(ps.mass <= 0):
                bad = np.flatnonzero(ps.mass <= 0)[0]
                raise RunError(f"initial conditions: {kind} particle ID {ps.ids[bad]} has mass {ps.mass[bad]} <= 0")
            if self.periodic:
                wrap_periodic(ps.pos, self.box, self.ndim)
            ps.pos[:, self.ndim:] = 0.0
            ps.vel[:, self.ndim:] = 0.0

    def _prepare_output_dir(self) -> None:
        try:
            self.output_dir.mkdir(parents=True, exist_ok=True)
            probe = self.output_dir / f".write-test-{os.getpid()}"
            probe.write_bytes(b"eunha")
            probe.unlink()
        except OSError as exc:
            raise RunError(f"output directory {self.output_dir}: not writable ({exc.strerror or exc})") from None
        (self.output_dir / "used_parameters.yml").write_text(dump_parameters(self.params))
        self._step_log = open(self.output_dir / "timesteps.txt", "w")
        self._step_log.write("# step time dt n_active E_kin E_int E_tot " + " ".join(f"wall_{p}" for p in _PHASES) + "\n")

    # -- physics pieces -------------------------------------------------------------------------------
    def _t_mid(self, ps: ParticleSet) -> np.ndarray:
        """Middle of each particle's current step (where the half-step velocity is exact)."""
        tl = self.timeline
        return tl.t_begin + 0.5 * (ps.ti_begin + ps.ti_end).astype(np.float64) * tl.dt_base

    def _predicted_sph_state(self, t: float, active: np.ndarray) -> dict[str, np.ndarray]:
        """h and rho of every gas particle at time t: exact for the active ones (recomputed), predicted from
        their last density estimate (at the start of their step) with the velocity divergence for the rest:
        rho(t) = rho exp(-div v dt), h(t) = h exp(div v dt / ndim) (GADGET-2's prediction)."""
        gas = self.gas
        state = {k: gas.data[k] for k in ("f_gradh", "div_v", "curl_v", "balsara")}
        if active.size == gas.n:
            state["h"] = gas.h
            state["rho"] = gas.rho
            return state
        dt = t - self.timeline.time(0) - gas.ti_begin.astype(np.float64) * self.timeline.dt_base
        state["rho"] = gas.rho * np.exp(-gas.div_v * dt)
        state["h"] = gas.h * np.exp(gas.div_v * dt / self.ndim)
        return state

    def _hydro_update(self, t: float, pos, vel_pred, entropy_pred, active) -> None:
        """Tree, densities (active particles) and hydro forces (active particles) at time t."""
        gas = self.gas
        t0 = _time.perf_counter()
        self.hydro.build(pos)
        t1 = _time.perf_counter()
        self.hydro.density(pos, vel_pred, gas.mass, active, gas.data)
        if gas.pending_internal_energy is not None:
            g = self.params.Hydro.gamma
            entropy_pred[:] = (g - 1.0) * gas.pending_internal_energy / gas.rho ** (g - 1.0)
            gas.entropy[:] = entropy_pred
            gas.pending_internal_energy = None
        t2 = _time.perf_counter()
        state = self._predicted_sph_state(t, active)
        state["h"][active] = gas.h[active]
        state["rho"][active] = gas.rho[active]
        res = self.hydro.forces(pos, vel_pred, gas.mass, entropy_pred, state, active)
        t3 = _time.perf_counter()
        gas.acc[active] = res["acc"]
        gas.dentropy_dt[active] = res["dentropy_dt"]
        gas.vsig[active] = res["vsig_max"]
        self.phase_time["tree"] += t1 - t0
        self.phase_time["density"] += t2 - t1
        self.phase_time["force"] += t3 - t2
        self._check_finite(active)

    def _check_finite(self, active) -> None:
        gas = self.gas
        for name in ("acc", "dentropy_dt", "rho", "h"):
            arr = gas.data[name][active]
            ok = np.isfinite(arr) if arr.ndim == 1 else np.all(np.isfinite(arr), axis=1)
            if not np.all(ok):
                bad = active[np.flatnonzero(~ok)[0]]
                raise RunError(
                    f"non-finite {name} for gas particle ID {gas.ids[bad]} at step {self.step_count} "
                    f"(t = {self.timeline.time(self.timeline.ti_current):.6g})"
                )

    def _assign_steps(self, active: np.ndarray, ti_now) -> None:
        """New steps for the active particles (they start at ``ti_now``).

        Criterion: the Courant step (eq. 27) capped by ``max_step``; with ``individual_steps`` each particle
        gets the largest allowed power-of-two bin below its own step (eq. 29), otherwise all get the
        smallest one.  With ``limiter`` the Saitoh & Makino (2009) limiter then caps active bins at their
        neighbours' + 2 and wakes up inactive neighbours whose bins are more than 2 above.
        """
        gas = self.gas
        tl = self.timeline
        ti = self.params.TimeIntegration
        dt = self.hydro.courant_steps(gas.h[active], gas.vsig[active], ti.courant)
        dt = np.minimum(dt, tl.step_length(tl.max_bin))
        if not ti.individual_steps:
            dt = np.full(active.size, np.min(dt) if dt.size else np.inf)
        bins = tl.assign_bins(dt, ti_now).astype(np.int64)
        if ti.individual_steps and ti.limiter and active.size:
            targets, offsets, nb = self.hydro.last_neighbours
            if not np.array_equal(targets, active):
                raise RuntimeError("internal: limiter needs the neighbour lists of the active particles")
            is_active = np.zeros(gas.n, dtype=np.bool_)
            is_active[active] = True
            tb = gas.time_bin.astype(np.int64)
            bins = limit_active_bins(active, offsets, nb, tb, is_active, bins, MAX_BIN_DIFFERENCE)
            # the capped bins must still be aligned with ti_now: only ever lowered, so they are
            allowed = wake_up_targets(active, offsets, nb, bins, is_active, tb, MAX_BIN_DIFFERENCE)
            woken = np.flatnonzero(allowed >= 0)
            if woken.size:
                t_start = tl.t_begin + gas.ti_begin[woken].astype(np.float64) * tl.dt_base
                wake_up(woken, allowed[woken], ti_now, tl.dt_base, gas.pos, gas.vel, gas.acc, gas.entropy,
                        gas.dentropy_dt, gas.ti_begin, gas.ti_end, gas.time_bin, tl.time(ti_now), t_start)
                self.woken_total += woken.size
        gas.time_bin[active] = bins
        gas.ti_begin[active] = ti_now
        gas.ti_end[active] = ti_now + (np.int64(1) << bins)

    def _energy(self) -> tuple[float, float]:
        gas = self.gas
        g = self.params.Hydro.gamma
        ekin = 0.5 * float(np.sum(gas.mass * np.sum(gas.vel**2, axis=1)))
        eint = float(np.sum(gas.mass * gas.entropy * gas.rho ** (g - 1.0))) / (g - 1.0)
        return ekin, eint

    # -- output ---------------------------------------------------------------------------------------
    def _write_snapshot(self, t: float, pos, vel, entropy, rho, h) -> Path:
        t0 = _time.perf_counter()
        name = f"{self.params.Output.basename}_{self.snapshot_count:04d}.hdf5"
        path = self.output_dir / name
        groups = {PART_TYPE["gas"]: gas_datasets(self.gas, pos, vel, entropy, rho, h, self.params.Hydro.gamma)}
        write_snapshot(
            path, groups, time=t, box=self.box if self.periodic else np.asarray(self.params.Run.box_vector()),
            dimension=self.ndim, unit_system=self.params.Units.model_dump(),
            parameters=flatten_parameters(self.params), run_name=self.params.Run.name,
            code_version=__version__, extra_header={"Step": np.int64(self.step_count)},
        )
        self.snapshot_count += 1
        self.snapshots.append(path)
        self.phase_time["io"] += _time.perf_counter() - t0
        log.info("snapshot %s at t = %.6g (step %d)", path, t, self.step_count)
        return path

    def _write_predicted_snapshot(self, t_out: float, t_now: float, exact: np.ndarray | None = None) -> None:
        """A snapshot of the state at ``t_out``: positions drifted from ``t_now``, velocities and entropies
        predicted (except for the particles ``exact``, just kicked to ``t_out``), h and rho recomputed."""
        gas = self.gas
        pos = gas.pos.copy()
        if t_out != t_now:
            drift_positions(pos, gas.vel, t_out - t_now)
            if self.periodic:
                wrap_periodic(pos, self.box, self.ndim)
        t_mid = self._t_mid(gas)
        vel = predict(gas.vel, gas.acc, t_out, t_mid)
        entropy = predict(gas.entropy, gas.dentropy_dt, t_out, t_mid)
        if exact is not None:
            vel[exact] = gas.vel[exact]
            entropy[exact] = gas.entropy[exact]
        state = {k: gas.data[k].copy() for k in ("h", "rho", "f_gradh", "div_v", "curl_v")}
        self.hydro.build(pos)
        self.hydro.density(pos, vel, gas.mass, np.arange(gas.n, dtype=np.int64), state)
        self._write_snapshot(t_out, pos, vel, entropy, state["rho"], state["h"])

    # -- the algorithm ----------------------------------------------------------------------------------
    def initialise(self) -> None:
        """Densities and forces at t_begin, first steps and first half kick."""
        gas = self.gas
        tl = self.timeline
        all_gas = np.arange(gas.n, dtype=np.int64)
        gas.time_bin[:] = 0
        gas.ti_begin[:] = 0
        gas.ti_end[:] = 0
        self._hydro_update(tl.t_begin, gas.pos, gas.vel.copy(), gas.entropy.copy(), all_gas)
        self.energy_initial = sum(self._energy())
        self.energy_last = self.energy_initial
        if self.params.Output.initial_snapshot:
            self._write_snapshot(tl.t_begin, gas.pos.copy(), gas.vel.copy(), gas.entropy.copy(),
                                 gas.rho.copy(), gas.h.copy())
        self._assign_steps(all_gas, tl.ti_current)
        dt = (gas.ti_end - gas.ti_begin).astype(np.float64) * tl.dt_base
        kick(gas.vel, gas.acc, 0.5 * dt)
        kick(gas.entropy, gas.dentropy_dt, 0.5 * dt)

    def step(self) -> None:
        """One sync point of the timeline."""
        gas = self.gas
        tl = self.timeline
        ti_now = tl.ti_current
        t_now = tl.time(ti_now)
        ti_next = np.int64(gas.ti_end.min())
        t_next = tl.time(ti_next)
        tol = 1e-12 * (tl.t_end - tl.t_begin)
        # snapshots strictly inside (t_now, t_next): predicted state
        while self._pending_outputs and self._pending_outputs[0] < t_next - tol:
            t_out = self._pending_outputs.pop(0)
            if t_out >= t_now - tol:
                self._write_predicted_snapshot(t_out, t_now)
        t0 = _time.perf_counter()
        drift_positions(gas.pos, gas.vel, t_next - t_now)
        if self.periodic:
            wrap_periodic(gas.pos, self.box, self.ndim)
        active = np.flatnonzero(gas.ti_end == ti_next)
        t_mid = self._t_mid(gas)
        vel_pred = predict(gas.vel, gas.acc, t_next, t_mid)
        entropy_pred = predict(gas.entropy, gas.dentropy_dt, t_next, t_mid)
        self.phase_time["kick_drift"] += _time.perf_counter() - t0
        self._hydro_update(t_next, gas.pos, vel_pred, entropy_pred, active)
        t0 = _time.perf_counter()
        dt_old = (gas.ti_end[active] - gas.ti_begin[active]).astype(np.float64) * tl.dt_base
        kick(gas.vel, gas.acc, 0.5 * dt_old, active)
        kick(gas.entropy, gas.dentropy_dt, 0.5 * dt_old, active)
        tl.ti_current = ti_next
        self.step_count += 1
        self.phase_time["kick_drift"] += _time.perf_counter() - t0
        full_sync = active.size == gas.n
        ekin = eint = np.nan
        if full_sync:
            ekin, eint = self._energy()
            self.energy_last = ekin + eint
        while self._pending_outputs and self._pending_outputs[0] <= t_next + tol:
            t_out = self._pending_outputs.pop(0)
            if full_sync:
                self._write_snapshot(t_out, gas.pos.copy(), gas.vel.copy(), gas.entropy.copy(),
                                     gas.rho.copy(), gas.h.copy())
            else:
                self._write_predicted_snapshot(t_next, t_next, exact=active)
        if not tl.done():
            self._assign_steps(active, ti_next)
            t0 = _time.perf_counter()
            dt_new = (gas.ti_end[active] - gas.ti_begin[active]).astype(np.float64) * tl.dt_base
            kick(gas.vel, gas.acc, 0.5 * dt_new, active)
            kick(gas.entropy, gas.dentropy_dt, 0.5 * dt_new, active)
            self.phase_time["kick_drift"] += _time.perf_counter() - t0
        self._log_step(t_next, t_next - t_now, active.size, ekin, eint)

    def _log_step(self, t, dt, n_active, ekin, eint) -> None:
        if self._step_log is not None:
            walls = " ".join(f"{self.phase_time[p]:.4f}" for p in _PHASES)
            self._step_log.write(f"{self.step_count} {t:.10g} {dt:.6g} {n_active} {ekin:.10g} {eint:.10g} "
                                 f"{ekin + eint:.10g} {walls}\n")
        every = self.params.Output.log_every
        if self.step_count % every == 0 or self.timeline.done():
            wall = _time.perf_counter() - self._wall_start
            frac = (t - self.timeline.t_begin) / (self.timeline.t_end - self.timeline.t_begin)
            eta = wall * (1 - frac) / frac if frac > 0 else float("nan")
            de = (self.energy_last - self.energy_initial) / abs(self.energy_initial)
            log.info("step %6d  t = %.6g  dt = %.3e  active = %d  dE/E = %+.2e  wall = %.1f s  eta = %.1f s",
                     self.step_count, t, dt, n_active, de, wall, eta)

    def run(self) -> RunSummary:
        """Run to the end time; returns a :class:`RunSummary`."""
        self._wall_start = _time.perf_counter()
        self._prepare_output_dir()
        try:
            log.info("run %s: %d gas particles, %dD, t = %g -> %g, output in %s", self.params.Run.name,
                     self.gas.n, self.ndim, self.timeline.t_begin, self.timeline.t_end, self.output_dir)
            self.initialise()
            max_steps = self.params.TimeIntegration.max_steps
            while not self.timeline.done():
                if self.step_count >= max_steps:
                    raise RunError(f"TimeIntegration.max_steps = {max_steps} reached at "
                                   f"t = {self.timeline.time(self.timeline.ti_current):.6g}")
                self.step()
        finally:
            if self._step_log is not None:
                self._step_log.close()
        wall = _time.perf_counter() - self._wall_start
        summary = RunSummary(self.step_count, wall, list(self.snapshots), self.energy_initial,
                             self.energy_last, self.output_dir)
        log.info("done: %d steps in %.1f s, energy error %.2e, %d snapshots", summary.steps, wall,
                 summary.energy_relative_error, len(summary.snapshots))
        return summary
