"""The Simulation object: composes initial conditions, hydro scheme, gravity, subgrid models, integrator, step
criteria, outputs and diagnostics; :meth:`Simulation.step` reads like the algorithm (GADGET-4's ``sim::run``)::

    initialise: densities and forces at t_begin, first steps, first half kick
    while not timeline.done():                       # one sync point of the integer timeline per step
        snapshots due strictly inside the step        # from the predicted state
        drift every particle; predict v and the hydro variables of all; find the active ones
        forces: hydro (densities, accelerations) and gravity of the active particles
        second half kick (active)
        subgrid models: cooling, star formation, feedback (the `none` models do nothing)
        particle conversions (gas -> stars) requested by the models
        energies at full sync points; snapshots due now
        new steps (criteria, Saitoh-Makino limiter, models' wake-ups); first half kick (active)

Particle types: ``gas`` (hydro + gravity), ``dm`` and ``stars`` (gravity only); the numbers of each may change.
Modules and what each may touch: docs/architecture.md.
"""

from __future__ import annotations

import logging
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checkpoint import SignalFlag, apply_restart_state, capture, load_latest, restart_state, write_run_restart
from .config import Parameters, dump_parameters
from .diagnostics import Diagnostics, check_finite, progress_bar
from .hydro import make_scheme
from .hydro.base import Frame
from .ics import make_initial_conditions
from .integrator import Integrator
from .io.atomic import ensure_writable_directory
from .memory import tune_allocator
from .output import Outputs
from .particles import ParticleSet, check_particles, fields_nbytes, run_fields
from .subgrid import apply_models, convert_in_step, make_models
from .timestep.clock import make_clock
from .timestep.criteria import TimeStepper
from .timestep.timeline import Timeline

__all__ = ["Simulation", "RunSummary", "RunError", "NonFiniteError"]

log = logging.getLogger(__name__)

#: particle kinds in snapshot / gravity order
KINDS = ("gas", "dm", "stars")
#: default largest step in ln a of cosmological runs (GADGET's MaxSizeTimestep is typically 0.01-0.03)
COSMOLOGY_MAX_STEP = 0.025


class RunError(Exception):
    """A run cannot start or cannot go on; the message says why, in one line."""


class NonFiniteError(RunError):
    """A NaN or inf appeared in a particle field during a step."""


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


class Simulation:
    """A run described by a validated :class:`~eunha.config.Parameters`.

    Parameters
    ----------
    params : the resolved parameters.
    output_dir : where snapshots and logs go (created if needed; must be writable).
    restart : continue from the newest usable restart file in the restart directory (``Restarts.directory``,
        default ``<output_dir>/restart``) instead of building the initial conditions.
    """

    def __init__(self, params: Parameters, output_dir: str | os.PathLike | None = None, restart: bool = False):
        tune_allocator()  # large temporaries go back to the system when freed (eunha.memory)
        self.params = params
        run, ti = params.Run, params.TimeIntegration
        self.output_dir = Path(output_dir or params.Output.directory or os.path.join("output", run.name))
        self.ndim, self.periodic = run.dimension, run.periodic
        self.box = np.asarray(run.box_vector(), dtype=np.float64)
        self.clock = make_clock(params)
        tau0, tau1 = self.clock.tau_of(ti.time_begin), self.clock.tau_of(ti.time_end)
        max_step = ti.max_step
        if self.clock.comoving and max_step is None:
            max_step = min(COSMOLOGY_MAX_STEP, (tau1 - tau0) / 16.0)
        self.timeline = Timeline(tau0, tau1, ti.max_level, max_step)
        self.restart_dir = Path(params.Restarts.directory or self.output_dir / "restart")
        self.hydro = make_scheme(params, self.ndim, self.box, self.periodic) if params.Hydro.enabled else None
        try:
            self.models = make_models(params)
        except ValueError as exc:
            raise RunError(str(exc)) from None
        self._resume_state = None
        if restart:
            parts, self._resume_state, self.resumed_from = load_latest(self.restart_dir, params, self.fields_of,
                                                                       RunError)
        else:
            parts = make_initial_conditions(params)
        self.particles: dict[str, ParticleSet] = {k: parts[k] for k in KINDS if k in parts and parts[k].n > 0}
        if not self.particles:
            raise RunError("the initial conditions contain no particles")
        self._check_particles()
        if "gas" not in self.particles:
            self.hydro = None
        self.gravity = None
        if params.Gravity.enabled or params.Gravity.external:
            from .gravity.runner import GravitySolver

            self.gravity = GravitySolver(params, self.box if self.periodic else None)
            if params.Gravity.enabled and params.Gravity.softening == 0 and params.Gravity.eta_velocity > 0:
                raise RunError("Gravity.eta_velocity needs Gravity.softening > 0 (dt = eta eps / |v|)")
        if self.hydro is None and self.gravity is None:
            raise RunError("nothing to compute: no gas particles, Gravity.enabled is false and no external potential")
        for model in self.models:
            try:
                model.check(self.particles, self.hydro)
            except (ValueError, OSError) as exc:  # a model's parameters or data (a missing table) refused
                raise RunError(str(exc)) from None
        pm_split = self.gravity is not None and self.gravity.split_long_range
        self.integrator = Integrator(self.clock, self.timeline, self.box, self.ndim, self.periodic, self.hydro,
                                     pm_split)
        self.stepper = TimeStepper(params, self.integrator, self.gravity, self.hydro, self.models)
        self.outputs = Outputs(params, self.output_dir, self.integrator, self.hydro, self.models, self.box, self.ndim)
        self.diagnostics = Diagnostics(params, self.clock, self.timeline, self.hydro,
                                       star_log=any(m.family != "cooling" and m.name != "none" for m in self.models))
        self.step_count = 0
        self.particle_updates = 0
        self.restart_files: list[Path] = []
        self.stopped_by: str | None = None  # why run() returned before the end ("SIGTERM", "stop_after_steps")
        self._last_good = None
        if self._resume_state is not None:
            apply_restart_state(self, self._resume_state, RunError)

    # -- set-up -------------------------------------------------------------------------------------------
    def fields_of(self, kind: str):
        """Every field particles of ``kind`` carry in this run: base, hydro scheme's and subgrid models'."""
        return run_fields(kind, self.hydro, self.models)

    def _check_particles(self) -> None:
        for kind, ps in self.particles.items():
            ps.add_fields(self.fields_of(kind))
        try:
            check_particles(self.particles, self.box, self.ndim, self.periodic)
        except ValueError as exc:
            raise RunError(f"initial conditions: {exc}") from None

    def _prepare_output_dir(self) -> None:
        """The output (and restart) directory exists, is writable and has room for one more output; checked
        before any work (eunha.io.atomic.ensure_writable_directory); the logs are opened."""
        for restart, directory, what in ((False, self.output_dir, "output"), (True, self.restart_dir, "restart")):
            if restart and not self.params.Restarts.enabled:
                continue
            need = sum(fields_nbytes(ps.fields, restart) * ps.n for ps in self.particles.values())
            ensure_writable_directory(directory, needed_bytes=int(need * 1.05) + 65536, error=RunError, what=what)
        (self.output_dir / "used_parameters.yml").write_text(dump_parameters(self.params))
        self.diagnostics.open_logs(self.output_dir, self.step_count if self._resume_state is not None else None)

    # -- the phases of a step ---------------------------------------------------------------------------------
    def _all_active(self) -> dict[str, np.ndarray]:
        return {k: np.arange(ps.n, dtype=np.int64) for k, ps in self.particles.items()}

    def _full_sync(self, active) -> bool:
        """All particles active with full-step velocities (with a long-range step: only at its ends)."""
        return all(active[k].size == ps.n for k, ps in self.particles.items()) and (
            not self.integrator.pm_split or self.integrator.is_pm_sync())

    def _frame(self, t: float) -> Frame:
        return Frame(self.clock.a(t), self.clock.hubble(t)) if self.clock.comoving else Frame()

    def _forces(self, t: float, active: dict[str, np.ndarray], vel: dict, variables: dict) -> float:
        """All accelerations of the active particles at time t (acc is overwritten); returns E_pot at full sync."""
        old_acc = None
        if self.gravity is not None and self.gravity.criterion == "relative":
            # GADGET's relative opening criterion needs each particle's last acceleration (with a long-range step,
            # the total: short + long range); none yet at the first evaluation (the solver then makes a first
            # geometric pass)
            old_acc = {k: ps.acc[active[k]] + (ps.acc_pm[active[k]] if self.integrator.pm_split else 0.0)
                       for k, ps in self.particles.items()}
            if not any(np.any(a) for a in old_acc.values()):
                old_acc = None
        for ps in self.particles.values():
            ps.acc[active[ps.kind]] = 0.0
        gas = self.particles.get("gas")
        if self.hydro is not None and active["gas"].size:
            try:
                self.hydro.update(gas, vel["gas"], variables, active["gas"], self._frame(t),
                                  lambda: self.integrator.elapsed_since_begin(gas, t), self.diagnostics.phase_time)
            except ValueError as exc:  # the scheme refuses a state it cannot compute (n_ngb, h > L/2)
                raise RunError(str(exc)) from None
        epot = np.nan
        if self.gravity is not None:
            t0 = _time.perf_counter()
            epot = self.gravity.update(self.particles, active, self.clock.a(t), self._full_sync(active),
                                       self.integrator.pm_split and self.integrator.is_pm_sync(), old_acc)
            self.diagnostics.phase_time["gravity"] += _time.perf_counter() - t0
        check_finite(self.particles, active, self.hydro, self.integrator.pm_split,
                     f"step {self.step_count} ({self.clock.describe(self.timeline.time(self.timeline.ti_current))})",
                     NonFiniteError)
        return epot

    # -- the algorithm ------------------------------------------------------------------------------------------
    def initialise(self) -> None:
        """Densities and forces at t_begin, first steps and first half kick."""
        tl = self.timeline
        for ps in self.particles.values():
            ps.time_bin[:] = 0
            ps.ti_begin[:] = 0
            ps.ti_end[:] = 0
        active = self._all_active()
        vel = {k: ps.vel.copy() for k, ps in self.particles.items()}
        gas = self.particles.get("gas")
        variables = ({v: gas.data[v].copy() for v, _ in self.hydro.INTEGRATED} if self.hydro is not None else {})
        epot = self._forces(tl.t_begin, active, vel, variables)
        energies = self.diagnostics.energies(self.particles, epot)
        self.diagnostics.record(tl.t_begin, energies, initial=True)
        self.diagnostics.log_step(self.step_count, tl.t_begin, 0.0, sum(a.size for a in active.values()), energies,
                                  self.particles)
        if self.params.Output.initial_snapshot:
            self.outputs.write_due([tl.t_begin], self.particles, lambda t: self.outputs.current_state(self.particles),
                                   self.step_count, self.diagnostics.phase_time)
        self.stepper.assign(self.particles, active, tl.ti_current)
        self.integrator.kick(self.particles, active, "first")
        if self.integrator.pm_split:
            self.integrator.pm_kick(self.particles, "first")

    def step(self) -> None:
        """One sync point of the timeline."""
        tl, it, out, timers = self.timeline, self.integrator, self.outputs, self.diagnostics.phase_time
        ti_now = tl.ti_current
        t_now = tl.time(ti_now)
        ti_next = np.int64(min(ps.ti_end.min() for ps in self.particles.values() if ps.n))
        t_next = tl.time(ti_next)
        out.write_due(out.due_before(t_next, t_now), self.particles,
                      lambda t: out.predicted_state(self.particles, t, t_now), self.step_count, timers)
        t0 = _time.perf_counter()
        active, vel = {}, {}
        for kind, ps in self.particles.items():
            it.drift(ps, t_now, t_next)
            active[kind] = np.flatnonzero(ps.ti_end == ti_next)
            vel[kind] = it.predict_velocity(ps, t_next)
        variables = it.predict_variables(self.particles["gas"], t_next) if self.hydro is not None else {}
        tl.ti_current = ti_next
        timers["kick_drift"] += _time.perf_counter() - t0
        epot = self._forces(t_next, active, vel, variables)
        t0 = _time.perf_counter()
        it.kick(self.particles, active, "second")
        pm_sync = it.pm_split and it.is_pm_sync()
        if pm_sync:
            it.pm_kick(self.particles, "second")
        self.step_count += 1
        n_active = sum(a.size for a in active.values())
        self.particle_updates += n_active
        timers["kick_drift"] += _time.perf_counter() - t0
        t0 = _time.perf_counter()
        ctx = apply_models(self.models, self.particles, active, self.integrator, t_next, self.step_count,
                           self.hydro)
        self.particles, active = convert_in_step(self.particles, ctx, active, self.hydro, self.fields_of, KINDS)
        timers["subgrid"] += _time.perf_counter() - t0
        self.diagnostics.add_subgrid(ctx.energy_gained, ctx.energy_lost, ctx.tallies)
        full_sync = self._synchronised = self._full_sync(active)
        energies = (np.nan, np.nan, np.nan)
        if full_sync:
            energies = self.diagnostics.energies(self.particles, epot)
            self.diagnostics.record(t_next, energies)
        state_now = ((lambda t: out.current_state(self.particles)) if full_sync else
                     (lambda t: out.predicted_state(self.particles, t_next, t_next, exact=active)))
        out.write_due(out.due_at(t_next), self.particles, state_now, self.step_count, timers)
        if not tl.done():
            self.stepper.assign(self.particles, active, ti_next, ctx.wake)
            t0 = _time.perf_counter()
            it.kick(self.particles, active, "first")
            if pm_sync:
                it.pm_kick(self.particles, "first")
            timers["kick_drift"] += _time.perf_counter() - t0
        bins = np.concatenate([ps.time_bin[active[k]] for k, ps in self.particles.items()]).astype(np.int64)
        self.diagnostics.log_step(self.step_count, t_next, t_next - t_now, n_active, energies, self.particles,
                                  np.bincount(bins) if bins.size else None)

    # -- restarts -------------------------------------------------------------------------------------------
    def restart_state(self) -> dict:
        """Everything besides the particle arrays that the next step needs (JSON-friendly)."""
        return restart_state(self)

    def write_restart(self, particles: dict | None = None, state: dict | None = None) -> Path:
        """Write a restart file of the current state (or of a captured one) and return its path."""
        t0 = _time.perf_counter()
        path = write_run_restart(self, particles, state, RunError)
        if self.hydro is not None:
            self.hydro.invalidate_tree()  # a run resumed from this file starts with a fresh tree: so does this one
        self.restart_files.append(path)
        self.diagnostics.phase_time["io"] += _time.perf_counter() - t0
        return path

    # -- running ---------------------------------------------------------------------------------------------
    def _start(self) -> None:
        counts = ", ".join(f"{ps.n} {k}" for k, ps in self.particles.items())
        log.info("run %s: %s particles, %dD, %s -> %s, output in %s", self.params.Run.name, counts, self.ndim,
                 self.clock.describe(self.timeline.t_begin), self.clock.describe(self.timeline.t_end),
                 self.output_dir)
        self._synchronised = self._resume_state is None
        if self._resume_state is None:
            self.initialise()
        else:
            log.info("continuing from %s at step %d (%s)", self.resumed_from, self.step_count,
                     self.clock.describe(self.timeline.time(self.timeline.ti_current)))

    def _guarded_step(self, bar) -> None:
        """One step; on a NaN, a restart file of the last good state before the error propagates."""
        rs = self.params.Restarts
        max_steps = self.params.TimeIntegration.max_steps
        if self.step_count >= max_steps:
            raise RunError(f"TimeIntegration.max_steps = {max_steps} reached at "
                           f"{self.clock.describe(self.timeline.time(self.timeline.ti_current))}")
        if rs.enabled and rs.last_good_copy and (self._last_good is None or self._synchronised):
            self._last_good = capture(self)  # a copy of every restart field (memory: Restarts.last_good_copy)
        try:
            self.step()
        except NonFiniteError as exc:
            if self._last_good is None:
                raise
            path = self.write_restart(*self._last_good)
            raise NonFiniteError(f"{exc}; restart file of the last good state (step "
                                 f"{self._last_good[1]['step_count']}) written: {path}") from None
        if bar is not None:
            bar.update(int(self.timeline.ti_current) - bar.n)
            bar.set_postfix_str(f"{self.clock.describe(self.timeline.time(self.timeline.ti_current))}"
                                f"  step {self.step_count}", refresh=False)

    def run(self, stop_after_steps: int | None = None, progress: bool | None = None) -> RunSummary:
        """Run to the end time (or until a signal / ``stop_after_steps``, after writing a restart file).

        Restart files are written every ``Restarts.interval_wall_minutes`` of wall time, when SIGTERM or SIGINT
        arrives (``Restarts.on_signal``), and, with ``Restarts.last_good_copy``, if a NaN or inf appears, for the
        last good state (the last step at which all particles were synchronised) before the run stops with
        :class:`NonFiniteError`.
        """
        rs = self.params.Restarts
        self.diagnostics.start_clock()
        self._prepare_output_dir()
        bar = progress_bar(self.params, self.timeline, progress)
        redirect = None
        if bar is not None:
            from tqdm.contrib.logging import logging_redirect_tqdm

            redirect = logging_redirect_tqdm()
            redirect.__enter__()
        try:
            with SignalFlag(rs.enabled and rs.on_signal) as sig:
                self._start()
                last_restart = _time.perf_counter()
                while not self.timeline.done():
                    self._guarded_step(bar)
                    if sig.name or (stop_after_steps is not None and self.step_count >= stop_after_steps):
                        self.stopped_by = sig.name or "stop_after_steps"
                        if rs.enabled and not self.timeline.done():
                            self.write_restart()
                        break
                    if rs.enabled and _time.perf_counter() - last_restart > 60.0 * rs.interval_wall_minutes:
                        self.write_restart()
                        last_restart = _time.perf_counter()
        finally:
            if bar is not None:
                bar.close()
                redirect.__exit__(None, None, None)
            self.diagnostics.close()
        return self._summary()

    def _summary(self) -> RunSummary:
        d = self.diagnostics
        summary = RunSummary(self.step_count, d.wall, list(self.outputs.written), d.energy_initial, d.energy_last,
                             self.output_dir,
                             extra={"particle_updates": self.particle_updates, "woken": self.stepper.woken_total,
                                    "phase_time": dict(d.phase_time), "stopped_by": self.stopped_by,
                                    "restart_files": list(self.restart_files), "subgrid_energy": d.subgrid_energy})
        if self.stopped_by:
            log.warning("stopped (%s) at step %d, %s%s", self.stopped_by, self.step_count,
                        self.clock.describe(self.timeline.time(self.timeline.ti_current)),
                        f"; restart file {self.restart_files[-1]}" if self.restart_files else "")
        else:
            log.info("done: %d steps, %d particle updates in %.1f s, energy error %.2e, %d snapshots",
                     summary.steps, self.particle_updates, summary.wall_seconds, summary.energy_relative_error,
                     len(summary.snapshots))
        return summary
