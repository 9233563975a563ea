"""The Simulation object: composes ICs, hydro, gravity, timeline and output; ``run()`` reads like the algorithm.

Main loop (GADGET-4's ``sim::run`` is the model; each line is a call into one module)::

    initialise: densities and forces at t_begin, first steps, first half kick
    while not timeline.done():
        t_next = earliest end of a step               # integer timeline, power-of-two bins
        snapshots at times strictly inside (t_now, t_next): predicted state
        drift every particle to t_next
        active = particles whose step ends at t_next
        predict v, A of all particles to t_next
        gas: tree, densities (active), hydro forces (active)
        gravity: tree / TreePM accelerations of the active particles, plus external terms
        second half kick (active)
        snapshots at t_next; energy diagnostics at full sync points
        new steps (Courant, gravity criteria; global or individual; Saitoh-Makino limiter with wake-ups)
        first half kick (active)

Particle types: ``gas`` (hydro + gravity), ``dm`` and ``stars`` (gravity only).  All types share the timeline.
With ``TimeIntegration.individual_steps: false`` every particle gets the smallest step of all, so every particle
is active at every sync point; the same code does individual block steps.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .config import Parameters, dump_parameters, flatten_parameters
from .hydro.solver import SCHEMES
from .ics import make_initial_conditions
from .integrator import drift_positions, wrap_periodic
from .io.restart import (
    RestartError, latest_restart, particle_arrays_for_restart, particles_from_restart, write_restart,
)
from .io.atomic import ensure_writable_directory
from .io.snapshot import write_snapshot
from .io.snapshot_fields import gas_datasets, nbody_datasets
from .particles import PART_TYPE, ParticleSet
from .timestep.clock import make_clock
from .timestep.limiter import MAX_BIN_DIFFERENCE, limit_active_bins, wake_up, wake_up_targets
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


#: parameters that define the particles and the timeline: a restart must be continued with the same values
RESTART_FIXED_KEYS = ("Run", "Units", "InitialConditions", "Cosmology", "TimeIntegration.time_begin",
                      "TimeIntegration.time_end", "TimeIntegration.max_level", "TimeIntegration.max_step")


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


_PHASES = ("tree", "density", "force", "gravity", "kick_drift", "io")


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
        self.params = params
        run = params.Run
        if output_dir is None:
            output_dir = params.Output.directory or os.path.join("output", run.name)
        self.output_dir = Path(output_dir)
        self.ndim = run.dimension
        self.box = np.asarray(run.box_vector(), dtype=np.float64)
        self.periodic = run.periodic
        ti = params.TimeIntegration
        #: maps timeline intervals to leapfrog factors; the timeline runs in ln a in cosmological runs
        self.clock = make_clock(params)
        self.comoving = self.clock.comoving
        tau0, tau1 = self.clock.tau_of(ti.time_begin), self.clock.tau_of(ti.time_end)
        max_step = ti.max_step
        if self.comoving and max_step is None:
            max_step = min(COSMOLOGY_MAX_STEP, (tau1 - tau0) / 16.0)
        self.timeline = Timeline(tau0, tau1, ti.max_level, max_step)
        rs = params.Restarts
        self.restart_dir = Path(rs.directory) if rs.directory else self.output_dir / "restart"
        self._resume_state = None
        if restart:
            parts = self._load_restart()
        else:
            parts = make_initial_conditions(params)
        self.particles: dict[str, ParticleSet] = {k: parts[k] for k in KINDS if k in parts and parts[k].n > 0}
        if not self.particles:
            raise RunError("the initial conditions contain no particles")
        self._check_particles()
        self.gas = self.particles.get("gas")
        self.hydro = None
        if self.gas is not None and params.Hydro.enabled:
            self.hydro = SCHEMES[params.Hydro.scheme](params.Hydro, self.ndim, self.box, self.periodic)
        self.gravity = None
        if params.Gravity.enabled or params.Gravity.external:
            from .gravity.runner import GravitySolver

            self.gravity = GravitySolver(params, self.box if self.periodic else None)
            if params.Gravity.enabled and params.Gravity.softening == 0 and params.Gravity.eta_velocity > 0:
                raise RunError("Gravity.eta_velocity needs Gravity.softening > 0 (dt = eta eps / |v|)")
        #: TreePM with a long-range step: PM force and kicks only every 2**max_bin ticks (all synchronised)
        self._pm_split = self.gravity is not None and self.gravity.split_long_range
        self._pm_ticks = np.int64(1) << np.int64(self.timeline.max_bin)
        self._pm_begin = np.int64(0)
        if self.gas is None and self.gravity is None:
            raise RunError("nothing to compute: no gas particles, Gravity.enabled is false and no external potential")
        self.step_count = 0
        self.snapshot_count = 0
        self.snapshots: list[Path] = []
        # output times on the timeline (ln a in cosmological runs)
        self._pending_outputs = sorted({self.clock.tau_of(t) for t in params.output_times()})
        self._pending_outputs[-1] = tau1
        self.phase_time = dict.fromkeys(_PHASES, 0.0)
        self.energy_initial = None
        self.energy_last = None
        self.woken_total = 0
        self._li_integral = 0.0  # Layzer-Irvine integral (cosmological runs), see _conserved
        self._li_last = None
        self.restart_files: list[Path] = []
        self.stopped_by: str | None = None  # why run() returned before the end ("SIGTERM", "stop_after_steps")
        self._signal = None
        self._last_good = None
        if self._resume_state is not None:
            self._apply_restart_state(self._resume_state)
        self.particle_updates = 0
        self._step_log = None
        self._bin_log = None
        self._wall_start = _time.perf_counter()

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

    def _bytes_per_output(self, restart: bool) -> int:
        """Size of one snapshot (restart: one restart file) of this run, from the field registry."""
        total = 0
        for ps in self.particles.values():
            per = sum(np.dtype(f.dtype).itemsize * f.ncomp for f in ps.fields
                      if (f.restart if restart else f.snapshot_name is not None))
            total += per * ps.n
        return int(total * 1.05) + 65536

    def _prepare_output_dir(self) -> None:
        """The output (and restart) directory exists, is writable and has room for one more output; the
        check happens before any work (eunha.io.atomic.ensure_writable_directory)."""
        ensure_writable_directory(self.output_dir, needed_bytes=self._bytes_per_output(False), error=RunError,
                                  what="output")
        if self.params.Restarts.enabled:
            ensure_writable_directory(self.restart_dir, needed_bytes=self._bytes_per_output(True), error=RunError,
                                      what="restart")
        (self.output_dir / "used_parameters.yml").write_text(dump_parameters(self.params))
        if self._resume_state is not None:
            # continue the logs: drop what was written after the restart point (it will be written again)
            self._step_log = self._truncated_log("timesteps.txt")
            self._bin_log = self._truncated_log("timebins.txt")
            return
        self._step_log = open(self.output_dir / "timesteps.txt", "w")
        self._bin_log = open(self.output_dir / "timebins.txt", "w")
        self._bin_log.write("# step time  then bin:active_count for each occupied time bin (step = 2**bin ticks)\n")
        self._step_log.write("# time: simulation time (scale factor a in cosmological runs); dt: step on the "
                             "timeline (d ln a in cosmological runs); energies physical; E_tot without the "
                             "Layzer-Irvine term\n")
        self._step_log.write("# step time dt n_active E_kin E_int E_pot E_tot "
                             + " ".join(f"wall_{p}" for p in _PHASES) + " P_x P_y P_z\n")

    # -- physics pieces -------------------------------------------------------------------------------
    def _tau(self, ti) -> np.ndarray:
        """Timeline variable of tick(s) ``ti`` (t, or ln a in cosmological runs)."""
        tl = self.timeline
        return tl.t_begin + np.asarray(ti, dtype=np.float64) * tl.dt_base

    def _t_mid(self, ps: ParticleSet) -> np.ndarray:
        """Middle of each particle's current step (where the half-step velocity is exact)."""
        tl = self.timeline
        return tl.t_begin + 0.5 * (ps.ti_begin + ps.ti_end).astype(np.float64) * tl.dt_base

    def _has_hydro(self, kind: str) -> bool:
        return kind == "gas" and self.hydro is not None

    def _predict_velocity(self, ps: ParticleSet, t: float) -> np.ndarray:
        """vel at ``t`` from the half-step value: + acc gravkick(t_mid, t) + acc_hydro hydrokick(t_mid, t)
        (+ acc_pm gravkick(t_mid_PM, t) with a long-range step)."""
        t_mid = self._t_mid(ps)
        out = ps.vel + ps.acc * np.asarray(self.clock.gravkick(t_mid, t))[:, None]
        if self._has_hydro(ps.kind):
            out += ps.acc_hydro * np.asarray(self.clock.hydrokick(t_mid, t))[:, None]
        if self._pm_split:
            out += self._pm_prediction(ps, t)
        return out

    def _pm_mid(self) -> float:
        """Middle of the current long-range step."""
        return float(self._tau(self._pm_begin + self._pm_ticks // 2))

    def _pm_prediction(self, ps: ParticleSet, t: float) -> np.ndarray:
        return ps.acc_pm * self.clock.gravkick(self._pm_mid(), t)

    def _is_pm_sync(self) -> bool:
        return bool(self.timeline.ti_current % self._pm_ticks == 0)

    def _pm_kick(self, which: str) -> None:
        """Half kick of every particle with the long-range acceleration: ``second`` closes the long-range step
        that ends now, ``first`` opens the one that starts now (GADGET-2's long-range step)."""
        t = self.timeline.time(self.timeline.ti_current)
        if which == "first":
            self._pm_begin = np.int64(self.timeline.ti_current)
            f = self.clock.gravkick(t, self._pm_mid())
        else:
            f = self.clock.gravkick(self._pm_mid(), t)
        for ps in self.particles.values():
            ps.vel += ps.acc_pm * f

    def _full_sync(self, active) -> bool:
        """All particles active with full-step velocities (with a long-range step: only at its ends)."""
        return all(active[k].size == ps.n for k, ps in self.particles.items()) and (
            not self._pm_split or self._is_pm_sync())

    def _predict_entropy(self, t: float) -> np.ndarray:
        gas = self.gas
        return gas.entropy + gas.dentropy_dt * self.clock.physical_time(self._t_mid(gas), t)

    def _predicted_sph_state(self, t: float, active: np.ndarray) -> dict[str, np.ndarray]:
        """Comoving h and rho of every gas particle at time t: from the last density estimate (at the start of
        the particle's step) predicted with the velocity divergence over the physical time elapsed,
        rho(t) = rho exp(-div v dt), h(t) = h exp(div v dt / ndim) (GADGET-2's prediction; div v is the peculiar
        divergence, which is what changes the comoving density); the caller overwrites the active ones."""
        gas = self.gas
        state = {k: gas.data[k] for k in ("f_gradh", "div_v", "curl_v", "balsara")}
        if active.size == gas.n:
            state["h"] = gas.h
            state["rho"] = gas.rho
            return state
        dt = self.clock.physical_time(self._tau(gas.ti_begin), t)
        state["rho"] = gas.rho * np.exp(-gas.div_v * dt)
        state["h"] = gas.h * np.exp(gas.div_v * dt / self.ndim)
        return state

    def _gas_frame(self, t: float, pos: np.ndarray, vel: np.ndarray):
        """Positions and velocities in the frame the SPH kernels work in: the physical frame in cosmological
        runs (r = a x, peculiar velocity p / a, box a L, Hubble flow H r_ij in the viscosity); unchanged
        otherwise.  Returns (pos, vel, a)."""
        if not self.comoving:
            return pos, vel, 1.0
        a = self.clock.a(t)
        self.hydro.set_frame(a, self.clock.hubble(t))
        return pos * a, vel / a, a

    def _gas_density(self, t: float, pos, vel, targets, out: dict[str, np.ndarray]) -> None:
        """Tree over ``pos`` and densities of ``targets`` into ``out`` (comoving h and rho)."""
        gas = self.gas
        fpos, fvel, a = self._gas_frame(t, pos, vel)
        self.hydro.build(fpos)
        self.hydro.density(fpos, fvel, gas.mass, targets, out)
        if a != 1.0:
            out["h"][targets] /= a
            out["rho"][targets] *= a**3

    def _hydro_update(self, t: float, vel_pred, entropy_pred, active) -> None:
        """Tree, densities (active gas) and hydro accelerations (active gas) at time t, into gas.acc_hydro."""
        gas = self.gas
        g = self.params.Hydro.gamma
        t0 = _time.perf_counter()
        fpos, fvel, a = self._gas_frame(t, gas.pos, vel_pred)
        self.hydro.build(fpos)
        t1 = _time.perf_counter()
        self.hydro.density(fpos, fvel, gas.mass, active, gas.data)
        if a != 1.0:
            gas.h[active] /= a
            gas.rho[active] *= a**3
        if gas.pending_internal_energy is not None:
            # u is physical; A = (gamma - 1) u / rho_phys^(gamma - 1)
            entropy_pred[:] = (g - 1.0) * gas.pending_internal_energy / (gas.rho / a**3) ** (g - 1.0)
            gas.entropy[:] = entropy_pred
            gas.pending_internal_energy = None
        t2 = _time.perf_counter()
        state = self._predicted_sph_state(t, active)
        state["h"][active] = gas.h[active]
        state["rho"][active] = gas.rho[active]
        if a != 1.0:
            state["h"] = state["h"] * a
            state["rho"] = state["rho"] / a**3
        res = self.hydro.forces(fpos, fvel, gas.mass, entropy_pred, state, active)
        t3 = _time.perf_counter()
        # physical dv_pec/dt -> comoving g_h = a^(3 gamma - 2) dv/dt, kicked with hydrokick (timestep/clock.py)
        gas.acc_hydro[active] = res["acc"] * a ** (3.0 * g - 2.0) if a != 1.0 else res["acc"]
        gas.dentropy_dt[active] = res["dentropy_dt"]
        gas.vsig[active] = res["vsig_max"]
        self.phase_time["tree"] += t1 - t0
        self.phase_time["density"] += t2 - t1
        self.phase_time["force"] += t3 - t2

    def _gravity_update(self, t: float, active: dict[str, np.ndarray], want_potential: bool) -> float:
        """Add gravitational accelerations of the active particles of every type; returns E_pot if asked
        (physical: the comoving potential energy / a)."""
        t0 = _time.perf_counter()
        a = self.clock.a(t)
        eps_max = self.params.Gravity.softening_max_physical
        if self.comoving and eps_max is not None:
            self.gravity.softening = min(self.params.Gravity.softening, eps_max / a)
        if self._pm_split:
            epot = self.gravity.accelerate(self.particles, active, want_potential, components="short")
            if self._is_pm_sync():
                for ps in self.particles.values():
                    ps.acc_pm[:] = 0.0
                epot += self.gravity.accelerate(self.particles, self._all_active(), want_potential,
                                                components="long", field="acc_pm")
        else:
            epot = self.gravity.accelerate(self.particles, active, want_potential)
        self.phase_time["gravity"] += _time.perf_counter() - t0
        return epot / a

    def _forces(self, t: float, active: dict[str, np.ndarray], vel_pred: dict, entropy_pred) -> float:
        """All accelerations of the active particles at time t (acc is overwritten); returns E_pot at full sync."""
        for ps in self.particles.values():
            ps.acc[active[ps.kind]] = 0.0
        if self.hydro is not None and active["gas"].size:
            self._hydro_update(t, vel_pred["gas"], entropy_pred, active["gas"])
        epot = np.nan
        if self.gravity is not None:
            epot = self._gravity_update(t, active, want_potential=self._full_sync(active))
        self._check_finite(active)
        return epot

    def _check_finite(self, active) -> None:
        for kind, ps in self.particles.items():
            names = ("acc", "acc_hydro", "dentropy_dt", "rho", "h") if self._has_hydro(kind) else ("acc",)
            if self._pm_split:
                names = names + ("acc_pm",)
            for name in names:
                arr = ps.data[name][active[kind]]
                ok = np.isfinite(arr) if arr.ndim == 1 else np.all(np.isfinite(arr), axis=1)
                if not np.all(ok):
                    bad = active[kind][np.flatnonzero(~ok)[0]]
                    raise NonFiniteError(f"non-finite {name} for {kind} particle ID {ps.ids[bad]} at step "
                                   f"{self.step_count} ({self.clock.describe(self.timeline.time(self.timeline.ti_current))})")

    def _criterion_steps(self, kind: str, idx: np.ndarray) -> np.ndarray:
        """Largest acceptable step (timeline units) of each particle ``idx`` of ``kind``: Courant (eq. 27) for
        gas, the acceleration criterion eta_a sqrt(eps/|a|) and eq. 26 eta_v eps/|v| with gravity, max_step for
        all.  The criteria use physical quantities (in cosmological runs: eps a, |g/a^2 + g_h a^(2-3 gamma)|,
        |p|/a, h a) and give a physical dt, turned into d ln a = H dt by the clock."""
        ps = self.particles[kind]
        tl = self.timeline
        tau = tl.time(tl.ti_current)
        a = self.clock.a(tau)
        dt = np.full(idx.size, np.inf)
        if self._has_hydro(kind):
            dt = np.minimum(dt, self.hydro.courant_steps(ps.h[idx] * a, ps.vsig[idx],
                                                         self.params.TimeIntegration.courant))
        g = self.params.Gravity
        if (g.enabled or g.external) and g.softening > 0:
            eps = (self.gravity.softening if self.gravity is not None else g.softening) * a
            acc = (ps.acc[idx] + ps.acc_pm[idx]) / a**2
            if self._has_hydro(kind):
                acc = acc + ps.acc_hydro[idx] * a ** (2.0 - 3.0 * self.params.Hydro.gamma)
            amag = np.sqrt(np.sum(acc**2, axis=1))
            with np.errstate(divide="ignore"):
                dt = np.minimum(dt, np.where(amag > 0, g.eta_acceleration * np.sqrt(eps / amag), np.inf))
                if g.eta_velocity > 0:
                    vmag = np.sqrt(np.sum(ps.vel[idx] ** 2, axis=1)) / a
                    dt = np.minimum(dt, np.where(vmag > 0, g.eta_velocity * eps / vmag, np.inf))
        return np.minimum(self.clock.timeline_step(dt, tau), tl.step_length(tl.max_bin))

    def _assign_steps(self, active: dict[str, np.ndarray], ti_now) -> None:
        """New steps for the active particles (they start at ``ti_now``).

        With ``individual_steps`` each particle gets the largest power-of-two bin below its own criterion
        (eq. 29), otherwise all get the smallest one.  With ``limiter`` the Saitoh & Makino (2009) limiter caps
        active gas bins at their neighbours' + 2 and wakes up inactive gas neighbours more than 2 bins above.
        """
        tl = self.timeline
        ti = self.params.TimeIntegration
        dts = {k: self._criterion_steps(k, active[k]) for k in self.particles}
        if not ti.individual_steps:
            dt_min = min((np.min(d) for d in dts.values() if d.size), default=np.inf)
            dts = {k: np.full(d.size, dt_min) for k, d in dts.items()}
        for kind, ps in self.particles.items():
            act = active[kind]
            if act.size == 0:
                continue
            bins = tl.assign_bins(dts[kind], ti_now).astype(np.int64)
            if self._has_hydro(kind) and ti.individual_steps and ti.limiter:
                bins = self._limit(act, bins, ti_now)
            ps.time_bin[act] = bins
            ps.ti_begin[act] = ti_now
            ps.ti_end[act] = ti_now + (np.int64(1) << bins)

    def _limit(self, act: np.ndarray, bins: np.ndarray, ti_now) -> np.ndarray:
        """Saitoh & Makino limiter on the gas (see :mod:`eunha.timestep.limiter`)."""
        gas = self.gas
        tl = self.timeline
        targets, offsets, nb = self.hydro.last_neighbours
        if not np.array_equal(targets, act):
            raise RuntimeError("internal: the limiter needs the neighbour lists of the active particles")
        is_active = np.zeros(gas.n, dtype=np.bool_)
        is_active[act] = True
        tb = gas.time_bin.astype(np.int64)
        bins = limit_active_bins(act, offsets, nb, tb, is_active, bins, MAX_BIN_DIFFERENCE)
        allowed = wake_up_targets(act, offsets, nb, bins, is_active, tb, MAX_BIN_DIFFERENCE)
        woken = np.flatnonzero(allowed >= 0)
        if woken.size:
            wake_up(woken, allowed[woken], ti_now, tl.t_begin, tl.dt_base, self.clock, gas.pos, gas.vel, gas.acc,
                    gas.acc_hydro, gas.entropy, gas.dentropy_dt, gas.ti_begin, gas.ti_end, gas.time_bin)
            self.woken_total += woken.size
        return bins

    def _kick(self, active: dict[str, np.ndarray], which: str) -> None:
        """Half kick of the active particles: ``first`` over [t_begin, t_mid] of the new step, ``second`` over
        [t_mid, t_end] of the step that just ended; factors from the clock (gravkick for acc, hydrokick for
        acc_hydro, physical time for the entropy)."""
        tl = self.timeline
        for kind, ps in self.particles.items():
            act = active[kind]
            if act.size == 0:
                continue
            tb = ps.ti_begin[act].astype(np.float64)
            te = ps.ti_end[act].astype(np.float64)
            mid = tl.t_begin + 0.5 * (tb + te) * tl.dt_base
            ends = tl.t_begin + (tb if which == "first" else te) * tl.dt_base
            t0, t1 = (ends, mid) if which == "first" else (mid, ends)
            ps.vel[act] += ps.acc[act] * np.asarray(self.clock.gravkick(t0, t1))[:, None]
            if self._has_hydro(kind):
                ps.vel[act] += ps.acc_hydro[act] * np.asarray(self.clock.hydrokick(t0, t1))[:, None]
                ps.entropy[act] += ps.dentropy_dt[act] * self.clock.physical_time(t0, t1)

    def _energy(self, epot: float) -> tuple[float, float, float]:
        """Kinetic, thermal and potential energy (valid at full sync points, all velocities full-step); physical
        (peculiar) values in cosmological runs."""
        a = self.clock.a(self.timeline.time(self.timeline.ti_current))
        ekin = sum(0.5 * float(np.sum(ps.mass * np.sum(ps.vel**2, axis=1))) for ps in self.particles.values())
        ekin /= a * a
        eint = 0.0
        if self.gas is not None and self.hydro is not None:
            g = self.params.Hydro.gamma
            rho = self.gas.rho / a**3
            eint = float(np.sum(self.gas.mass * self.gas.entropy * rho ** (g - 1.0))) / (g - 1.0)
        return ekin, eint, (0.0 if not np.isfinite(epot) else float(epot))

    def _conserved(self, t: float, energies) -> float:
        """The conserved energy: E_kin + E_int + E_pot; in cosmological runs plus the Layzer-Irvine integral
        int H (2 E_kin + E_pot + 3 (gamma - 1) E_int) dt (trapezoidal between full sync points), for which
        d/dt (E_kin + E_pot + E_int) = -H (2 E_kin + E_pot + 3 (gamma - 1) E_int) without dissipation."""
        total = float(sum(energies))
        if not self.comoving:
            return total
        ek, ei, ep = energies
        rate = self.clock.hubble(t) * (2.0 * ek + ep + 3.0 * (self.params.Hydro.gamma - 1.0) * ei)
        if self._li_last is not None:
            t_last, rate_last = self._li_last
            self._li_integral += 0.5 * (rate + rate_last) * self.clock.physical_time(t_last, t)
        self._li_last = (t, rate)
        return total + self._li_integral

    # -- output ---------------------------------------------------------------------------------------
    def _write_snapshot(self, t: float, state: dict[str, dict[str, np.ndarray]]) -> Path:
        t0 = _time.perf_counter()
        name = f"{self.params.Output.basename}_{self.snapshot_count:04d}.hdf5"
        path = self.output_dir / name
        groups = {}
        a = self.clock.a(t)
        cosmo = None
        if self.comoving:
            c = self.params.Cosmology
            cosmo = {"Omega_m": c.Omega_m, "Omega_lambda": c.Omega_lambda, "Omega_b": c.Omega_b, "h": c.h,
                     "cosmological": True, "h_scaled_units": c.h_scaled_units}
        for kind, ps in self.particles.items():
            st = state[kind]
            # GADGET's snapshot velocity in cosmological runs: v_pec / sqrt(a) = p / a^1.5
            vel = st["vel"] / a**1.5 if self.comoving else st["vel"]
            if self._has_hydro(kind):
                groups[PART_TYPE[kind]] = gas_datasets(ps, st["pos"], vel, st["entropy"], st["rho"],
                                                       st["h"], self.params.Hydro.gamma, scale_factor=a)
            else:
                groups[PART_TYPE[kind]] = nbody_datasets(ps, st["pos"], vel)
        write_snapshot(
            path, groups, time=self.clock.time_of(t), box=self.box, dimension=self.ndim,
            unit_system=self.params.Units.model_dump(), parameters=flatten_parameters(self.params),
            redshift=(1.0 / a - 1.0) if self.comoving else 0.0, cosmology=cosmo, run_name=self.params.Run.name,
            code_version=__version__, extra_header={"Step": np.int64(self.step_count)},
            files_per_snapshot=self.params.Output.files_per_snapshot,
            h_scaled_units=self.comoving and self.params.Cosmology.h_scaled_units,
        )
        if self.params.Output.swiftsimio_view:
            from .io.swift_view import write_swift_view

            write_swift_view(path)
        self.snapshot_count += 1
        self.snapshots.append(path)
        self.phase_time["io"] += _time.perf_counter() - t0
        log.info("snapshot %s at %s (step %d)", path, self.clock.describe(t), self.step_count)
        return path

    def _snapshot_state(self, t_out: float, t_now: float, exact: dict[str, np.ndarray] | None = None) -> dict:
        """The state at ``t_out``: positions drifted from ``t_now``, velocities and entropies predicted (except
        for the particles ``exact``, just kicked to ``t_out``), gas h and rho recomputed there."""
        out = {}
        for kind, ps in self.particles.items():
            pos = ps.pos.copy()
            if t_out != t_now:
                drift_positions(pos, ps.vel, self.clock.drift(t_now, t_out))
                if self.periodic:
                    wrap_periodic(pos, self.box, self.ndim)
            vel = self._predict_velocity(ps, t_out)
            if exact is not None:
                ex = exact[kind]
                vel[ex] = ps.vel[ex] + (self._pm_prediction(ps, t_out)[ex] if self._pm_split else 0.0)
            st = {"pos": pos, "vel": vel}
            if self._has_hydro(kind):
                entropy = self._predict_entropy(t_out)
                if exact is not None:
                    entropy[exact[kind]] = ps.entropy[exact[kind]]
                dens = {k: ps.data[k].copy() for k in ("h", "rho", "f_gradh", "div_v", "curl_v")}
                self._gas_density(t_out, pos, vel, np.arange(ps.n, dtype=np.int64), dens)
                st.update(entropy=entropy, rho=dens["rho"], h=dens["h"])
            out[kind] = st
        return out

    def _current_state(self) -> dict:
        out = {}
        for kind, ps in self.particles.items():
            st = {"pos": ps.pos.copy(), "vel": ps.vel.copy()}
            if self._has_hydro(kind):
                st.update(entropy=ps.entropy.copy(), rho=ps.rho.copy(), h=ps.h.copy())
            out[kind] = st
        return out

    # -- the algorithm ----------------------------------------------------------------------------------
    def _all_active(self) -> dict[str, np.ndarray]:
        return {k: np.arange(ps.n, dtype=np.int64) for k, ps in self.particles.items()}

    def initialise(self) -> None:
        """Densities and forces at t_begin, first steps and first half kick."""
        tl = self.timeline
        for ps in self.particles.values():
            ps.time_bin[:] = 0
            ps.ti_begin[:] = 0
            ps.ti_end[:] = 0
        active = self._all_active()
        vel = {k: ps.vel.copy() for k, ps in self.particles.items()}
        entropy = self.gas.entropy.copy() if self.gas is not None else None
        epot = self._forces(tl.t_begin, active, vel, entropy)
        energies = self._energy(epot)
        self.energy_initial = self._conserved(tl.t_begin, energies)
        self.energy_last = self.energy_initial
        self._log_step(tl.t_begin, 0.0, sum(a.size for a in active.values()), energies)
        if self.params.Output.initial_snapshot:
            self._write_snapshot(tl.t_begin, self._current_state())
        self._assign_steps(active, tl.ti_current)
        self._kick(active, "first")
        if self._pm_split:
            self._pm_kick("first")

    def step(self) -> None:
        """One sync point of the timeline."""
        tl = self.timeline
        ti_now = tl.ti_current
        t_now = tl.time(ti_now)
        ti_next = np.int64(min(ps.ti_end.min() for ps in self.particles.values()))
        t_next = tl.time(ti_next)
        tol = 1e-12 * (tl.t_end - tl.t_begin)
        while self._pending_outputs and self._pending_outputs[0] < t_next - tol:
            t_out = self._pending_outputs.pop(0)
            if t_out >= t_now - tol:
                self._write_snapshot(t_out, self._snapshot_state(t_out, t_now))
        t0 = _time.perf_counter()
        active, vel_pred = {}, {}
        drift = self.clock.drift(t_now, t_next)
        for kind, ps in self.particles.items():
            drift_positions(ps.pos, ps.vel, drift)
            if self.periodic:
                wrap_periodic(ps.pos, self.box, self.ndim)
            active[kind] = np.flatnonzero(ps.ti_end == ti_next)
            vel_pred[kind] = self._predict_velocity(ps, t_next)
        entropy_pred = None
        if self.gas is not None and self.hydro is not None:
            entropy_pred = self._predict_entropy(t_next)
        tl.ti_current = ti_next
        self.phase_time["kick_drift"] += _time.perf_counter() - t0
        epot = self._forces(t_next, active, vel_pred, entropy_pred)
        t0 = _time.perf_counter()
        self._kick(active, "second")
        pm_sync = self._pm_split and self._is_pm_sync()
        if pm_sync:
            self._pm_kick("second")
        self.step_count += 1
        n_active = sum(a.size for a in active.values())
        self.particle_updates += n_active
        self.phase_time["kick_drift"] += _time.perf_counter() - t0
        full_sync = self._full_sync(active)
        self._synchronised = full_sync
        energies = (np.nan, np.nan, np.nan)
        if full_sync:
            energies = self._energy(epot)
            self.energy_last = self._conserved(t_next, energies)
        while self._pending_outputs and self._pending_outputs[0] <= t_next + tol:
            t_out = self._pending_outputs.pop(0)
            state = self._current_state() if full_sync else self._snapshot_state(t_next, t_next, exact=active)
            self._write_snapshot(t_out, state)
        if not tl.done():
            self._assign_steps(active, ti_next)
            t0 = _time.perf_counter()
            self._kick(active, "first")
            if pm_sync:
                self._pm_kick("first")
            self.phase_time["kick_drift"] += _time.perf_counter() - t0
        bins = np.concatenate([ps.time_bin[active[k]] for k, ps in self.particles.items()]).astype(np.int64)
        self._log_step(t_next, t_next - t_now, n_active, energies, np.bincount(bins) if bins.size else None)

    def _log_step(self, t, dt, n_active, energies, bin_counts=None) -> None:
        per_bin = ""
        if bin_counts is not None:
            per_bin = " ".join(f"{b}:{c}" for b, c in enumerate(bin_counts) if c)
            if getattr(self, "_bin_log", None) is not None:
                self._bin_log.write(f"{self.step_count} {self.clock.time_of(t):.10g} {per_bin}\n")
        if self._step_log is not None:
            walls = " ".join(f"{self.phase_time[p]:.4f}" for p in _PHASES)
            ek, ei, ep = energies
            # total momentum at full sync points (all velocities full-step), NaN elsewhere
            mom = (sum(np.sum(ps.mass[:, None] * ps.vel, axis=0) for ps in self.particles.values())
                   if np.isfinite(ek) else np.full(3, np.nan))
            self._step_log.write(f"{self.step_count} {self.clock.time_of(t):.10g} {dt:.6g} {n_active} {ek:.10g} {ei:.10g} {ep:.10g} "
                                 f"{ek + ei + ep:.10g} {walls} {mom[0]:.10g} {mom[1]:.10g} {mom[2]:.10g}\n")
        every = self.params.Output.log_every
        if self.step_count % every == 0 or self.timeline.done():
            wall = _time.perf_counter() - self._wall_start
            frac = (t - self.timeline.t_begin) / (self.timeline.t_end - self.timeline.t_begin)
            eta = wall * (1 - frac) / frac if frac > 0 else float("nan")
            de = (self.energy_last - self.energy_initial) / abs(self.energy_initial)
            log.info("step %6d  %s  dt = %.3e  active = %d [bin:n %s]  dE/E = %+.2e  wall = %.1f s  "
                     "eta = %.1f s", self.step_count, self.clock.describe(t), dt, n_active, per_bin, de, wall, eta)

    # -- restarts -------------------------------------------------------------------------------------
    def _restart_state(self) -> dict:
        """Everything besides the particle arrays that the next step needs (JSON-friendly)."""
        tl = self.timeline
        return {
            "ti_current": int(tl.ti_current),
            "timeline": [tl.t_begin, tl.t_end, int(tl.max_level), int(tl.max_bin)],
            "step_count": int(self.step_count),
            "snapshot_count": int(self.snapshot_count),
            "snapshots": [str(p) for p in self.snapshots],
            "pending_outputs": [float(t) for t in self._pending_outputs],
            "energy_initial": float(self.energy_initial),
            "energy_last": float(self.energy_last),
            "woken_total": int(self.woken_total),
            "particle_updates": int(self.particle_updates),
            "li_integral": float(self._li_integral),
            "li_last": None if self._li_last is None else [float(x) for x in self._li_last],
            "phase_time": {k: float(v) for k, v in self.phase_time.items()},
            "kinds": list(self.particles),
            # no random streams in the integration yet; star formation / feedback will store theirs here
            "rng": None,
        }

    def _capture(self) -> tuple[dict, dict]:
        """A copy of the restart data of the current state (kept as the last good state)."""
        parts = {k: {n: a.copy() for n, a in particle_arrays_for_restart(ps).items()}
                 for k, ps in self.particles.items()}
        return parts, self._restart_state()

    def write_restart(self, particles: dict | None = None, state: dict | None = None) -> Path:
        """Write a restart file of the current state (or of a captured one) and return its path."""
        t0 = _time.perf_counter()
        if particles is None:
            particles = {k: particle_arrays_for_restart(ps) for k, ps in self.particles.items()}
            state = self._restart_state()
        try:
            path = write_restart(self.restart_dir, state["step_count"], particles, state,
                                 dump_parameters(self.params), __version__, self.params.Restarts.keep)
        except RestartError as exc:
            raise RunError(str(exc)) from None
        self.restart_files.append(path)
        self.phase_time["io"] += _time.perf_counter() - t0
        log.info("restart file %s (step %d)", path, state["step_count"])
        return path

    def _load_restart(self) -> dict[str, ParticleSet]:
        try:
            path, (parts, state, yaml_text, version) = latest_restart(self.restart_dir)
        except RestartError as exc:
            raise RunError(str(exc)) from None
        self._check_restart_parameters(yaml_text, path)
        if version != __version__:
            log.warning("restart file %s was written by eunha %s, this is %s", path, version, __version__)
        self._resume_state = state
        self.resumed_from = path
        try:
            return {k: particles_from_restart(k, arrays) for k, arrays in parts.items()}
        except RestartError as exc:
            raise RunError(str(exc)) from None

    def _check_restart_parameters(self, yaml_text: str, path: Path) -> None:
        """Refuse a restart whose particles or timeline were made with other parameters; log other changes."""
        import yaml

        old = yaml.safe_load(yaml_text) or {}
        new = self.params.model_dump(mode="json")

        def get(d, key):
            for part in key.split("."):
                d = d.get(part, {}) if isinstance(d, dict) else None
            return d

        for key in RESTART_FIXED_KEYS:
            a, b = get(old, key), get(new, key)
            if key == "InitialConditions" and isinstance(a, dict) and isinstance(b, dict):
                a = {k: v for k, v in a.items() if not k.endswith(("path", "file"))}
                b = {k: v for k, v in b.items() if not k.endswith(("path", "file"))}
            if a != b:
                raise RunError(f"restart file {path} was written with {key} = {a}, the parameter file has {b}: "
                               f"a run continues only with the same particles and timeline")
        changed = [sec for sec in new if old.get(sec) != new[sec] and sec not in ("Run", "Units", "Cosmology",
                                                                                  "InitialConditions")]
        if changed:
            log.warning("restart: parameters changed since the restart file in sections %s (results will differ "
                        "from an uninterrupted run)", ", ".join(changed))

    def _apply_restart_state(self, st: dict) -> None:
        tl = self.timeline
        if [tl.t_begin, tl.t_end, int(tl.max_level), int(tl.max_bin)] != list(st["timeline"]):
            raise RunError(f"restart: the timeline {st['timeline']} differs from this run's")
        if list(self.particles) != list(st["kinds"]):
            raise RunError(f"restart: particle types {st['kinds']} differ from the restart file's")
        tl.ti_current = np.int64(st["ti_current"])
        self._pm_begin = (tl.ti_current // self._pm_ticks) * self._pm_ticks
        self.step_count = int(st["step_count"])
        self.snapshot_count = int(st["snapshot_count"])
        self.snapshots = [Path(p) for p in st["snapshots"]]
        t_now = tl.time(tl.ti_current)
        tol = 1e-12 * (tl.t_end - tl.t_begin)
        # output times from the (possibly edited) parameter file, those still ahead
        self._pending_outputs = [t for t in self._pending_outputs if t > t_now + tol]
        self.energy_initial = st["energy_initial"]
        self.energy_last = st["energy_last"]
        self.woken_total = int(st["woken_total"])
        self.particle_updates = int(st["particle_updates"])
        self._li_integral = st["li_integral"]
        self._li_last = None if st["li_last"] is None else tuple(st["li_last"])
        self.phase_time.update(st["phase_time"])

    def _truncated_log(self, name: str):
        """Open a log for appending after dropping its lines of steps after the restart point."""
        path = self.output_dir / name
        keep = []
        if path.exists():
            for line in path.read_text().splitlines(keepends=True):
                if line.startswith("#"):
                    keep.append(line)
                    continue
                try:
                    if int(line.split()[0]) <= self.step_count:
                        keep.append(line)
                except (ValueError, IndexError):
                    continue
        path.write_text("".join(keep))
        return open(path, "a")

    def _install_signal_handlers(self) -> dict:
        """SIGTERM / SIGINT: finish the current step, write a restart file, stop (Restarts.on_signal)."""
        rs = self.params.Restarts
        if not (rs.enabled and rs.on_signal) or threading.current_thread() is not threading.main_thread():
            return {}
        old = {}

        def handler(signum, frame):
            name = signal.Signals(signum).name
            self._signal = name
            for sig, h in old.items():  # a second signal acts as usual
                signal.signal(sig, h)
            log.warning("%s received: finishing the step, then writing a restart file", name)

        for sig in (signal.SIGTERM, signal.SIGINT):
            old[sig] = signal.signal(sig, handler)
        return old

    def _progress_bar(self, progress: bool | None):
        """A tqdm bar over the timeline (simulation time or redshift, step, active particles, wall time, time to
        the end); by default only when the log goes to a terminal, ``Output.progress_bar`` and INFO logging."""
        import sys

        if progress is None:
            progress = (self.params.Output.progress_bar and sys.stderr.isatty() and log.isEnabledFor(logging.INFO))
        if not progress:
            return None
        from tqdm import tqdm

        return tqdm(total=int(self.timeline.ti_end), initial=int(self.timeline.ti_current), file=sys.stderr,
                    bar_format="{percentage:5.1f}%|{bar}| {postfix} [{elapsed}<{remaining}]", dynamic_ncols=True,
                    mininterval=0.5, leave=True)

    def run(self, stop_after_steps: int | None = None, progress: bool | None = None) -> RunSummary:
        """Run to the end time (or until a signal / ``stop_after_steps``, after writing a restart file).

        Restart files are written every ``Restarts.interval_wall_minutes`` of wall time, when SIGTERM or SIGINT
        arrives (``Restarts.on_signal``), and, if a NaN or inf appears, for the last good state (the last step
        at which all particles were synchronised) before the run stops with :class:`NonFiniteError`.
        """
        rs = self.params.Restarts
        self._wall_start = _time.perf_counter()
        self._prepare_output_dir()
        handlers = self._install_signal_handlers()
        bar = self._progress_bar(progress)
        redirect = None
        if bar is not None:
            from tqdm.contrib.logging import logging_redirect_tqdm

            redirect = logging_redirect_tqdm()
            redirect.__enter__()
        try:
            counts = ", ".join(f"{ps.n} {k}" for k, ps in self.particles.items())
            log.info("run %s: %s particles, %dD, %s -> %s, output in %s", self.params.Run.name, counts,
                     self.ndim, self.clock.describe(self.timeline.t_begin), self.clock.describe(self.timeline.t_end),
                     self.output_dir)
            if self._resume_state is None:
                self.initialise()
                self._synchronised = True
            else:
                self._synchronised = False
                log.info("continuing from %s at step %d (%s)", self.resumed_from, self.step_count,
                         self.clock.describe(self.timeline.time(self.timeline.ti_current)))
            last_restart = _time.perf_counter()
            max_steps = self.params.TimeIntegration.max_steps
            while not self.timeline.done():
                if self.step_count >= max_steps:
                    raise RunError(f"TimeIntegration.max_steps = {max_steps} reached at "
                                   f"{self.clock.describe(self.timeline.time(self.timeline.ti_current))}")
                if rs.enabled and (self._last_good is None or self._synchronised):
                    self._last_good = self._capture()
                try:
                    self.step()
                    if bar is not None:
                        bar.update(int(self.timeline.ti_current) - bar.n)
                        bar.set_postfix_str(f"{self.clock.describe(self.timeline.time(self.timeline.ti_current))}"
                                            f"  step {self.step_count}", refresh=False)
                except NonFiniteError as exc:
                    if self._last_good is None:
                        raise
                    path = self.write_restart(*self._last_good)
                    raise NonFiniteError(f"{exc}; restart file of the last good state (step "
                                         f"{self._last_good[1]['step_count']}) written: {path}") from None
                if self._signal or (stop_after_steps is not None and self.step_count >= stop_after_steps):
                    self.stopped_by = self._signal or "stop_after_steps"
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
            for sig, h in handlers.items():
                signal.signal(sig, h)
            if self._step_log is not None:
                self._step_log.close()
                self._bin_log.close()
        wall = _time.perf_counter() - self._wall_start
        summary = RunSummary(self.step_count, wall, list(self.snapshots), self.energy_initial,
                             self.energy_last, self.output_dir,
                             extra={"particle_updates": self.particle_updates, "woken": self.woken_total,
                                    "phase_time": dict(self.phase_time), "stopped_by": self.stopped_by,
                                    "restart_files": list(self.restart_files)})
        if self.stopped_by:
            log.warning("stopped (%s) at step %d, %s%s", self.stopped_by, self.step_count,
                        self.clock.describe(self.timeline.time(self.timeline.ti_current)),
                        f"; restart file {self.restart_files[-1]}" if self.restart_files else "")
            return summary
        log.info("done: %d steps, %d particle updates in %.1f s, energy error %.2e, %d snapshots", summary.steps,
                 self.particle_updates, wall, summary.energy_relative_error, len(summary.snapshots))
        return summary
