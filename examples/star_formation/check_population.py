#!/usr/bin/env python
"""Check a single-population feedback run (single_population.yml): budget and blast.

With cooling on (single_population_cooling.yml) the blast radiates: the check then asks that the energy radiated is
recorded (E_lost of timesteps.txt) and that the run's energy check E_tot - (E_gained - E_lost) stays within 1% of
E_SN, and makes no Sedov-Taylor comparison.  Without cooling both checks below apply, and the energy check too.

1. Budget: the energy, metal mass and ejecta mass delivered to the gas (``sfr.txt``: E_SN, M_metals, M_returned)
   against the population's integrals, computed here from the same data files with
   :class:`eunha.feedback.population.SNIIPopulation` (Kroupa IMF x WW95 yields; N_SN = M_* int_8^100 phi dm):
   equal to round-off (relative 1e-9).
2. Blast: the star releases its energy E at once at the end of the step it explodes in (t_exp, the first line
   of sfr.txt with E_SN > 0); with cooling off the remnant is a Sedov-Taylor blast in gas of density rho_0,
   R(t) = xi_0 (E (t - t_exp)^2 / rho_0)^(1/5), xi_0 = 1.1517 for gamma = 5/3.  Measured: the radius of the
   peak of the binned radial density profile about the star (bins of half the lattice spacing; the vertex of
   the parabola through the largest bin and its neighbours).  Compared at
   the snapshots where the blast is a Sedov-Taylor blast: the swept-up mass exceeds 20 times the ejecta (the
   ejecta-dominated phase is over), the shock is at least 9 lattice spacings out (the energy is deposited within ~2 spacings and the shock front is ~2 kernel supports wide; closer in, the radius lags by up to 11% at 32^3), and its Mach number in the
   ambient gas is above 3 (the Sedov solution assumes zero ambient pressure), and the shock is inside 0.4 of
   the box.  Passes when every compared radius is within 5%.

    python examples/star_formation/check_population.py output/single_population [--tolerance 0.05]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _peak_radius(r, rho) -> float:
    """Radius of the density peak of a binned profile: the vertex of the parabola through the largest bin and
    its two neighbours (sub-bin precision; the bin centre if the peak is at an edge)."""
    i = int(np.nanargmax(rho))
    if i == 0 or i == len(r) - 1 or not np.all(np.isfinite(rho[i - 1:i + 2])):
        return float(r[i])
    y0, y1, y2 = rho[i - 1], rho[i], rho[i + 1]
    denom = y0 - 2.0 * y1 + y2
    shift = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
    return float(r[i] + shift * (r[1] - r[0]))


def main(argv=None) -> int:
    import h5py

    from eunha.analysis.sedov import sedov_shock_radius
    from eunha.analysis.sedov_check import radial_profiles
    from eunha.config import load_parameters
    from eunha.constants import SOLAR_MASS_G, YEAR_S, physical_unit_triplet
    from eunha.feedback.okamoto08 import _LIFETIME_COLUMNS
    from eunha.feedback.population import (LIFETIMES_FILE, LIFETIMES_SUBDIR, YIELDS_FILE, YIELDS_SUBDIR,
                                           SNIIPopulation)
    from eunha.data_files import find_data_file

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output_dir", type=Path)
    ap.add_argument("--tolerance", type=float, default=0.05)
    args = ap.parse_args(argv)
    out = args.output_dir
    params = load_parameters(out / "used_parameters.yml")
    fb, ic = params.Feedback, params.InitialConditions
    length, mass, velocity = physical_unit_triplet(params)
    pop = SNIIPopulation.from_files(
        find_data_file(YIELDS_FILE, YIELDS_SUBDIR, fb.data_dir), find_data_file(LIFETIMES_FILE, LIFETIMES_SUBDIR,
                                                                                 fb.data_dir),
        m_min=fb.imf_min_mass, m_max=fb.imf_max_mass, m_lo=fb.sn_min_mass, m_hi=fb.sn_max_mass,
        lifetime_column=_LIFETIME_COLUMNS[fb.lifetimes], energy_per_sn_erg=fb.energy_per_sn_erg)
    n_sn = pop.n_sn_total * ic.star_mass
    ejecta, metals = (float(x) * ic.star_mass for x in pop.ejecta_remaining(0.0, ic.star_metallicity))
    log = np.loadtxt(out / "sfr.txt")
    last = log[-1]
    e_sn, m_z, m_ret, n_done = last[8], last[9], last[10], last[11]
    want = {"E_SN [erg]": (e_sn, n_sn * fb.energy_per_sn_erg), "M_metals [Msun]": (m_z, metals),
            "M_returned [Msun]": (m_ret, ejecta if fb.return_mass else 0.0), "N_SN": (n_done, n_sn)}
    ok = True
    print(f"population of {ic.star_mass:.3g} Msun, Z = {ic.star_metallicity}: {pop.n_sn_total:.6f} SN II per Msun")
    for name, (got, exp) in want.items():
        rel = abs(got - exp) / max(abs(exp), 1e-300)
        tol = 1e-9
        ok &= rel < tol
        print(f"  {name:18s} delivered {got:.10g}  budget {exp:.10g}  rel. diff {rel:.1e}")
    # the run's energy check: E_tot - (E_gained - E_lost) at the full sync points (timesteps.txt), against E_SN
    steps = np.loadtxt(out / "timesteps.txt")
    full = np.isfinite(steps[:, 7])
    conserved = steps[full, 7] - (steps[full, -2] - steps[full, -1])
    e_sn_int = e_sn / (mass * velocity**2)
    drift = float(np.max(np.abs(conserved - conserved[0]))) / e_sn_int
    radiated = float(steps[-1, -1]) / e_sn_int
    print(f"energy check: E_tot - (E_gained - E_lost) varies by {100 * drift:.2f}% of E_SN; radiated (E_lost) "
          f"{100 * radiated:.1f}% of E_SN")
    ok &= drift < 0.01
    if params.Cooling.model != "none":
        ok &= radiated > 0.0
        print(f"cooling on: no Sedov-Taylor comparison; {'PASS' if ok else 'FAIL'}")
        return 0 if ok else 1
    hit = np.flatnonzero(log[:, 8] > 0)
    if hit.size == 0:
        print("the star never exploded: FAIL")
        return 1
    t_exp = log[hit[0], 1]
    myr = 1.0e6 * YEAR_S * velocity / length
    print(f"explosion at t = {t_exp / myr:.3f} Myr")
    E = e_sn / (mass * velocity**2)
    gamma = params.Hydro.gamma
    box = float(params.Run.box_size)
    spacing = box / ic.particles_per_side
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    with h5py.File(snaps[0], "r") as f:
        rho0 = float(f["PartType0/Masses"][:].sum()) / box**3
        u0 = float(np.mean(f["PartType0/InternalEnergy"][:]))
    c0 = np.sqrt(gamma * (gamma - 1.0) * u0)
    m_ej = ejecta * SOLAR_MASS_G / mass
    rows = []
    for snap in snaps:
        with h5py.File(snap, "r") as f:
            t = float(f["Header"].attrs["Time"])
            centre = f["PartType4/Coordinates"][0]
        dt = t - t_exp
        if dt <= 0:
            continue
        R = sedov_shock_radius(dt, E, rho0, gamma, 3)
        mach = 0.4 * R / dt / c0
        swept = 4.0 / 3.0 * np.pi * R**3 * rho0
        if swept < 20.0 * m_ej or R < 9.0 * spacing or mach < 3.0 or R > 0.4 * box:
            continue
        prof = radial_profiles(snap, n_bins=int(round(0.5 * box / (0.5 * spacing))), centre=centre)
        r_peak = _peak_radius(prof["r"], prof["rho"])
        rows.append((dt / myr, R, r_peak, r_peak / R - 1.0, mach))
    if not rows:
        print("no snapshot in the Sedov-Taylor regime: FAIL")
        return 1
    print("  t - t_exp [Myr]  R_Sedov [kpc]  R_peak [kpc]  rel. diff  Mach")
    for r in rows:
        print("  %10.2f  %10.4f  %10.4f  %+7.2f%%  %5.1f" % (r[0], r[1], r[2], 100 * r[3], r[4]))
    worst = max(abs(r[3]) for r in rows)
    ok &= worst < args.tolerance
    print(f"largest blast-radius difference {100 * worst:.2f}% (tolerance {100 * args.tolerance:.0f}%); "
          f"{'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
