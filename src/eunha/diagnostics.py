"""Run diagnostics: energies and the conserved quantity, NaN checks, the step logs and the progress line.

Energies (valid at full sync points, when every velocity is a full-step value) are physical: kinetic
sum m |p|^2 / (2 a^2) (peculiar), thermal from the hydro scheme, potential from gravity (comoving potential
energy / a).  The conserved quantity is E_kin + E_int + E_pot, plus in cosmological runs the Layzer-Irvine
integral int H (2 E_kin + E_pot + c E_int) dt (trapezoidal between full sync points; c = 3 (gamma - 1) for an
ideal gas, from the scheme), minus the energy the subgrid models put into the gas (``E_subgrid``), so that a
run with cooling or feedback still closes its energy check.

Logs in the output directory:

* ``timesteps.txt``: one line per step: step, time, dt, active count, E_kin, E_int, E_pot, E_tot (energies NaN
  between full syncs), wall seconds per phase, total momentum, the cumulative stellar mass formed (M_formed),
  feedback energy (E_feedback, part of E_gained) and metal mass released (M_metals), and the cumulative energy put
  into (E_gained) and radiated from (E_lost) the gas by subgrid models (the last two columns), internal units;
* ``timebins.txt``: the occupied time bins and their active counts;
* ``sfr.txt`` (runs with a star formation or feedback model): per step the instantaneous SFR and the cumulative
  stellar mass formed, star count, SN energy, metals and mass returned, in Msun, yr and erg.
"""

from __future__ import annotations

import logging
import time as _time
from pathlib import Path

import numpy as np

from .subgrid import TALLIES

__all__ = ["Diagnostics", "check_finite", "progress_bar", "PHASES"]

log = logging.getLogger("eunha.simulation")

#: cumulative subgrid totals appended to each line of timesteps.txt (internal units): tally -> column name
STEP_LOG_TALLIES = {"stellar_mass_formed": "M_formed", "feedback_energy": "E_feedback",
                    "metals_released": "M_metals"}
#: wall-time phases of a step, in the order of timesteps.txt
PHASES = ("tree", "density", "force", "gravity", "kick_drift", "io", "subgrid")


def check_finite(particles, active, hydro, pm_split: bool, where: str, error: type[Exception]) -> None:
    """Raise ``error`` naming the field, particle ID and ``where`` if a field of an active particle is not finite."""
    for kind, ps in particles.items():
        names = hydro.FINITE if (kind == "gas" and hydro is not None) else ("acc",)
        if pm_split:
            names = names + ("acc_pm",)
        for name in names:
            arr = ps.data[name][active[kind]]
            ok = np.isfinite(arr) if arr.ndim == 1 else np.all(np.isfinite(arr), axis=1)
            if not np.all(ok):
                bad = active[kind][np.flatnonzero(~ok)[0]]
                raise error(f"non-finite {name} for {kind} particle ID {ps.ids[bad]} at {where}")


class Diagnostics:
    """Energies, the step logs and the progress line of a run.

    Parameters
    ----------
    params : the run's parameters.
    clock, timeline : the run's clock and timeline.
    hydro : the hydro scheme or None (thermal energy, its Layzer-Irvine coefficient).
    """

    def __init__(self, params, clock, timeline, hydro, star_log: bool = False):
        self.params = params
        self.clock = clock
        self.timeline = timeline
        self.hydro = hydro
        self.energy_initial = None
        self.energy_last = None
        self.subgrid_gained = 0.0  # cumulative energy put into the gas by subgrid models
        self.subgrid_lost = 0.0  # cumulative energy taken out (radiated)
        self.tallies = dict.fromkeys(TALLIES, 0.0)  # cumulative totals of the subgrid models (internal units)
        self.star_log = bool(star_log)
        self._sfr_log = None
        self._li_integral = 0.0
        self._li_last = None
        self.phase_time = dict.fromkeys(PHASES, 0.0)
        self._step_log = None
        self._bin_log = None
        self._wall_start = _time.perf_counter()
        self._rate_origin = None  # (wall, fraction) after the first step: the ETA excludes compilation

    @property
    def subgrid_energy(self) -> float:
        """Net energy put into the gas by subgrid models so far."""
        return self.subgrid_gained - self.subgrid_lost

    def add_subgrid(self, gained: float, lost: float, tallies: dict | None = None) -> None:
        self.subgrid_gained += gained
        self.subgrid_lost += lost
        for name, value in (tallies or {}).items():
            self.tallies[name] += value

    # -- energies -----------------------------------------------------------------------------------------
    def energies(self, particles, epot: float) -> tuple[float, float, float]:
        """Kinetic, thermal and potential energy (physical, peculiar)."""
        a = self.clock.a(self.timeline.time(self.timeline.ti_current))
        ekin = sum(0.5 * float(np.sum(ps.mass * np.sum(ps.vel**2, axis=1))) for ps in particles.values())
        ekin /= a * a
        eint = 0.0
        gas = particles.get("gas")
        if gas is not None and self.hydro is not None:
            eint = self.hydro.thermal_energy(gas, a)
        return ekin, eint, (0.0 if not np.isfinite(epot) else float(epot))

    def conserved(self, t: float, energies) -> float:
        """The conserved energy at timeline time ``t`` (see the module docstring)."""
        total = float(sum(energies))
        if self.clock.comoving:
            ek, ei, ep = energies
            c = self.hydro.expansion_work_coefficient() if self.hydro is not None else 0.0
            rate = self.clock.hubble(t) * (2.0 * ek + ep + c * ei)
            if self._li_last is not None:
                t_last, rate_last = self._li_last
                self._li_integral += 0.5 * (rate + rate_last) * self.clock.physical_time(t_last, t)
            self._li_last = (t, rate)
            total = total + self._li_integral
        return total - self.subgrid_energy

    def record(self, t: float, energies, initial: bool = False) -> None:
        """Update the conserved energy at a full sync point (the first call sets the initial value)."""
        value = self.conserved(t, energies)
        if initial:
            self.energy_initial = value
        self.energy_last = value

    # -- logs -----------------------------------------------------------------------------------------------
    def open_logs(self, output_dir: Path, resume_step: int | None) -> None:
        """Start the logs, or continue them after a restart at ``resume_step`` (lines after it are dropped)."""
        output_dir = Path(output_dir)
        if resume_step is not None:
            self._step_log = _truncated_log(output_dir / "timesteps.txt", resume_step)
            self._bin_log = _truncated_log(output_dir / "timebins.txt", resume_step)
            if self.star_log:
                self._sfr_log = _truncated_log(output_dir / "sfr.txt", resume_step)
            return
        if self.star_log:
            self._sfr_log = open(output_dir / "sfr.txt", "w")
            self._sfr_log.write(
                "# star formation and feedback log, one line per step; cumulative totals since the start of the run; "
                "physical units (h taken out of h-scaled units)\n"
                "# time: simulation time (scale factor in cosmological runs); SFR: instantaneous star formation rate "
                "of the eligible gas, sum of StarFormationRate (Msun/yr); M_formed: stellar mass formed (Msun); "
                "N_formed: star particles formed; N_stars: star particles now; M_stars: their mass (Msun); E_SN: SN "
                "energy injected (erg); M_metals: metal mass released (Msun); M_returned: ejecta mass returned to "
                "the gas (Msun); N_SN: SN II exploded\n"
                "# step time redshift SFR M_formed N_formed N_stars M_stars E_SN M_metals M_returned N_SN\n")
        self._step_log = open(output_dir / "timesteps.txt", "w")
        self._bin_log = open(output_dir / "timebins.txt", "w")
        self._bin_log.write("# step time  then bin:active_count for each occupied time bin (step = 2**bin ticks)\n")
        self._step_log.write("# time: simulation time (scale factor a in cosmological runs); dt: step on the "
                             "timeline (d ln a in cosmological runs); energies physical; E_tot without the "
                             "Layzer-Irvine term; E_gained, E_lost: energy put into / radiated from the gas by subgrid models so "
                             "far\n")
        self._step_log.write("# step time dt n_active E_kin E_int E_pot E_tot "
                             + " ".join(f"wall_{p}" for p in PHASES) + " P_x P_y P_z "
                             + " ".join(STEP_LOG_TALLIES.values()) + " E_gained E_lost\n")

    def close(self) -> None:
        for fh in (self._step_log, self._bin_log, self._sfr_log):
            if fh is not None:
                fh.close()

    def log_step(self, step: int, t: float, dt: float, n_active: int, energies, particles, bin_counts=None) -> None:
        """One line in each log, and a progress line every ``Output.log_every`` steps."""
        per_bin = ""
        if bin_counts is not None:
            per_bin = " ".join(f"{b}:{c}" for b, c in enumerate(bin_counts) if c)
            if self._bin_log is not None:
                self._bin_log.write(f"{step} {self.clock.time_of(t):.10g} {per_bin}\n")
        if self._step_log is not None:
            walls = " ".join(f"{self.phase_time[p]:.4f}" for p in PHASES)
            ek, ei, ep = energies
            # total momentum at full sync points (all velocities full-step), NaN elsewhere
            mom = (sum(np.sum(ps.mass[:, None] * ps.vel, axis=0) for ps in particles.values())
                   if np.isfinite(ek) else np.full(3, np.nan))
            self._step_log.write(f"{step} {self.clock.time_of(t):.10g} {dt:.6g} {n_active} {ek:.10g} {ei:.10g} "
                                 f"{ep:.10g} {ek + ei + ep:.10g} {walls} {mom[0]:.10g} {mom[1]:.10g} "
                                 f"{mom[2]:.10g} " + " ".join(f"{self.tallies[k]:.10g}" for k in STEP_LOG_TALLIES)
                                 + f" {self.subgrid_gained:.10g} {self.subgrid_lost:.10g}\n")
        if self._sfr_log is not None:
            self._write_sfr_line(step, t, particles)
        tl = self.timeline
        frac = (t - tl.t_begin) / (tl.t_end - tl.t_begin)
        wall = _time.perf_counter() - self._wall_start
        if self._rate_origin is None and step >= 1:
            self._rate_origin = (wall, frac)
            eta = float("nan")
        else:
            eta = self.eta(wall, frac)
        if step % self.params.Output.log_every == 0 or tl.done():
            de = (self.energy_last - self.energy_initial) / abs(self.energy_initial)
            log.info("step %6d  %s  dt = %.3e  active = %d [bin:n %s]  dE/E = %+.2e  wall = %.1f s  "
                     "eta = %.1f s", step, self.clock.describe(t), dt, n_active, per_bin, de, wall, eta)

    def _write_sfr_line(self, step: int, t: float, particles) -> None:
        from .constants import SOLAR_MASS_G, YEAR_S, physical_unit_triplet

        length, mass, velocity = physical_unit_triplet(self.params)
        msun = mass / SOLAR_MASS_G
        erg = mass * velocity**2
        gas, stars = particles.get("gas"), particles.get("stars")
        sfr = float(np.sum(gas.data["sfr"])) if gas is not None and "sfr" in gas.data else 0.0
        sfr *= msun * YEAR_S * velocity / length  # internal mass / internal time -> Msun / yr
        a = self.clock.a(t)
        z = 1.0 / a - 1.0 if self.clock.comoving else 0.0
        tl = self.tallies
        n_stars = stars.n if stars is not None else 0
        m_stars = float(np.sum(stars.mass)) * msun if stars is not None else 0.0
        self._sfr_log.write(
            f"{step} {self.clock.time_of(t):.10g} {z:.8g} {sfr:.8g} {tl['stellar_mass_formed'] * msun:.10g} "
            f"{int(tl['stars_formed'])} {n_stars} {m_stars:.10g} {tl['feedback_energy'] * erg:.10g} "
            f"{tl['metals_released'] * msun:.10g} {tl['mass_returned'] * msun:.10g} {tl['supernovae']:.10g}\n")

    def eta(self, wall: float, frac: float) -> float:
        """Wall seconds to the end at the rate measured since the first step (numba compilation, which
        happens in the initial force computation and the first step, is not extrapolated)."""
        if self._rate_origin is None:
            return float("nan")
        w0, f0 = self._rate_origin
        if frac <= f0:
            return float("nan")
        return (wall - w0) * (1.0 - frac) / (frac - f0)

    def start_clock(self) -> None:
        self._wall_start = _time.perf_counter()

    @property
    def wall(self) -> float:
        return _time.perf_counter() - self._wall_start

    # -- restarts ---------------------------------------------------------------------------------------------
    def state(self) -> dict:
        return {"energy_initial": float(self.energy_initial), "energy_last": float(self.energy_last),
                "li_integral": float(self._li_integral),
                "li_last": None if self._li_last is None else [float(x) for x in self._li_last],
                "subgrid_gained": float(self.subgrid_gained), "subgrid_lost": float(self.subgrid_lost),
                "tallies": {k: float(v) for k, v in self.tallies.items()},
                "phase_time": {k: float(v) for k, v in self.phase_time.items()}}

    def restore(self, st: dict) -> None:
        self.energy_initial = st["energy_initial"]
        self.energy_last = st["energy_last"]
        self._li_integral = st["li_integral"]
        self._li_last = None if st["li_last"] is None else tuple(st["li_last"])
        self.subgrid_gained = float(st.get("subgrid_gained", 0.0))
        self.subgrid_lost = float(st.get("subgrid_lost", 0.0))
        self.tallies.update(st.get("tallies", {}))
        self.phase_time.update(st["phase_time"])


def progress_bar(params, timeline, progress: bool | None):
    """A tqdm bar over the timeline (simulation time or redshift, step, wall time, time to the end); by default
    only when the log goes to a terminal, ``Output.progress_bar`` and INFO logging."""
    import sys

    if progress is None:
        progress = params.Output.progress_bar and sys.stderr.isatty() and log.isEnabledFor(logging.INFO)
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=int(timeline.ti_end), initial=int(timeline.ti_current), file=sys.stderr,
                bar_format="{percentage:5.1f}%|{bar}| {postfix} [{elapsed}<{remaining}]", dynamic_ncols=True,
                mininterval=0.5, leave=True)


def _truncated_log(path: Path, step: int):
    """Open a log for appending after dropping its lines of steps after ``step``."""
    keep = []
    if path.exists():
        for line in path.read_text().splitlines(keepends=True):
            if line.startswith("#"):
                keep.append(line)
                continue
            try:
                if int(line.split()[0]) <= step:
                    keep.append(line)
            except (ValueError, IndexError):
                continue
    path.write_text("".join(keep))
    return open(path, "a")
