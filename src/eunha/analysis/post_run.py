"""Problem-specific comparisons run at the end of ``eunha run`` (``Output.check_after_run``).

Each entry of :data:`POST_RUN` takes (parameters, run summary), logs its error measures and writes its
figure into the output directory.  Problems without an analytic comparison have no entry.
"""

from __future__ import annotations

import logging

__all__ = ["POST_RUN", "post_run"]

log = logging.getLogger(__name__)


def _riemann(params, summary) -> dict:
    from .riemann_check import plot_riemann, riemann_errors

    ic = params.InitialConditions
    left = (ic.left.rho, ic.left.P, ic.left.v)
    right = (ic.right.rho, ic.right.P, ic.right.v)
    box = params.Run.box_vector()[0]
    gamma = params.Hydro.gamma
    snaps = []
    results = {}
    for s in summary.snapshots:
        try:
            errs = riemann_errors(s, left, right, gamma, box)
        except ValueError as exc:  # the waves of the two discontinuities have met: no exact solution
            log.info("%s: no exact comparison (%s)", s.name, exc)
            continue
        snaps.append(s)
        results[s.name] = errs
        log.info("%s: t = %g  N_window = %d  L1(rho) = %.4f  L1(v) = %.4f  L1(P) = %.4f", s.name,
                 errs["time"], errs["n_window"], errs["L1_rho"], errs["L1_v"], errs["L1_P"])
    if not snaps:
        return results
    fig = plot_riemann(snaps, left, right, gamma, box, summary.output_dir / "riemann.png", params.Run.name)
    log.info("figure: %s", fig)
    return results


def sedov_energy(params) -> float:
    """The blast energy of a Sedov set-up (given, or from the injection temperature)."""
    ic = params.InitialConditions
    if ic.energy is not None:
        return ic.energy
    from ..ics.problems.sedov import specific_energy_from_temperature
    import numpy as np

    box = np.prod(params.Run.box_vector())
    mass = ic.density * box / ic.particles_per_side**3
    u = specific_energy_from_temperature(ic.blast_temperature_K, ic.mean_molecular_weight, params.Hydro.gamma,
                                         params.Units)
    return ic.inject_particles * mass * u


def _sedov(params, summary) -> dict:
    from .sedov_check import plot_sedov, sedov_metrics

    ic = params.InitialConditions
    E = sedov_energy(params)
    results = {}
    for s in summary.snapshots:
        m = sedov_metrics(s, E, ic.density, params.Hydro.gamma)
        results[s.name] = m
        log.info("%s: t = %g  R_peak = %.4f  R_exact = %.4f  error %+.2f%%  L1(rho, r < 1.2 R) = %.4f  "
                 "rho_peak = %.3f (exact %.3f)", s.name, m["time"], m["R_peak"], m["R_exact"],
                 100 * m["shock_radius_error"], m["L1_rho_inside_1.2R"], m["rho_peak"], m["rho_peak_exact"])
    if summary.snapshots:
        fig = plot_sedov({params.Run.name: summary.snapshots[-1]}, E, ic.density, params.Hydro.gamma,
                         summary.output_dir / "sedov.png")
        log.info("figure: %s", fig)
    log.info("energy conservation: |dE/E| = %.2e", summary.energy_relative_error)
    return results


def _plummer(params, summary) -> dict:
    import numpy as np

    from .nbody_check import LAGRANGIAN_FRACTIONS, lagrangian_radii

    rows = [lagrangian_radii(s) for s in summary.snapshots]
    if not rows:
        return {}
    r0 = rows[0][1]
    worst = 0.0
    for t, r in rows:
        dev = np.abs(r / r0 - 1.0)
        worst = max(worst, float(dev.max()))
        log.info("t = %6.3f  Lagrangian radii %s  max deviation %.3f", t,
                 " ".join(f"{f:.0%}:{x:.4f}" for f, x in zip(LAGRANGIAN_FRACTIONS, r)), dev.max())
    log.info("largest Lagrangian-radius deviation %.2f%%, energy error %.2e", 100 * worst,
             summary.energy_relative_error)
    return {"max_lagrangian_deviation": worst, "energy_error": summary.energy_relative_error}


def _two_body(params, summary) -> dict:
    from ..ics.problems.nbody import gravitational_constant
    from .nbody_check import two_body_errors

    ic = params.InitialConditions
    out = {}
    for s in summary.snapshots:
        e = two_body_errors(s, gravitational_constant(params), ic.mass_1, ic.mass_2, ic.semi_major_axis,
                            ic.eccentricity)
        out[s.name] = e
        log.info("%s: t = %g (%.2f orbits)  |dr|/a = %.2e  dE/E = %.2e  dL/L = %.2e", s.name, e["time"],
                 e["orbits"], e["position_error"], e["energy_error"], e["angular_momentum_error"])
    return out


def _zeldovich(params, summary) -> dict:
    from .zeldovich_check import plot_zeldovich, zeldovich_errors

    out = {}
    for s in summary.snapshots:
        try:
            e = zeldovich_errors(s, params)
        except ValueError as exc:  # past shell crossing
            log.info("%s: %s", s.name, exc)
            continue
        out[s.name] = e
        log.info("%s: a = %.4f  positions max %.2e rms %.2e  velocities max %.2e rms %.2e (of the amplitudes)",
                 s.name, e["a"], e["position_max"], e["position_rms"], e["velocity_max"], e["velocity_rms"])
    if out:
        fig = plot_zeldovich(summary.snapshots, params, summary.output_dir / "zeldovich.png")
        log.info("figure: %s", fig)
    return out


POST_RUN = {"riemann": _riemann, "sedov": _sedov, "plummer": _plummer, "two_body": _two_body,
            "zeldovich": _zeldovich}


def post_run(params, summary) -> dict | None:
    """Run the comparison registered for the run's IC type, if there is one."""
    fn = POST_RUN.get(params.InitialConditions.type)
    if fn is None:
        return None
    return fn(params, summary)
