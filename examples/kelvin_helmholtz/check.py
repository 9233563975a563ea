#!/usr/bin/env python
"""Mode amplitude M(t), mixing fraction and density maps of Kelvin-Helmholtz runs (paper section 6.2, Figure 3).

    eunha run examples/kelvin_helmholtz/mcnally.yml
    python examples/kelvin_helmholtz/check.py output/kh_mcnally [more run directories ...]

For every run directory (its used_parameters.yml and snapshots): a table of t, M (McNally et al. 2012 eq. 13,
eunha.analysis.kelvin_helmholtz) and the mixed mass fraction (1.1 < rho/rho_1 < 1.9), the wall time of the run
(timesteps.txt), and kh_maps.png with the density at t = 0.5, 1, 1.5, 2 (McNally set-up) or 0.25, 0.75, 1.25 T_s
(the paper's, T_s = 55.52 Myr) where those snapshots exist.  All runs' M(t) go into one figure,
kh_amplitude.png in the first run directory (``--plot PATH`` elsewhere), with the reference points of the issue for
McNally's set-up at 128^2 (SWIFT's SPHENIX).  Exits 1 if a directory holds no snapshot.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from eunha.analysis.kelvin_helmholtz import (
    analytic_initial_amplitude,
    kh_metrics,
    plot_amplitude,
    plot_maps,
)
from eunha.config import load_parameters
from eunha.problems.kelvin_helmholtz import paper_time_scale, profile

#: McNally set-up, 128^2: SWIFT's SPHENIX (the issue's reference)
SPHENIX_128 = {1.0: 0.0207, 1.3: 0.0214, 1.5: 0.0209}
MAP_TIMES = {"mcnally": (0.5, 1.0, 1.5, 2.0), "paper": (0.25, 0.75, 1.25)}
TABLE_TIMES = {"mcnally": (0.0, 0.5, 1.0, 1.3, 1.5, 2.0), "paper": (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)}


def wall_time(run: Path) -> float:
    log = np.loadtxt(run / "timesteps.txt", ndmin=2)
    return float(np.sum(log[-1, 8:15]))


def analyse(run: Path):
    params = load_parameters(run / "used_parameters.yml")
    ic = params.InitialConditions
    prof = profile(params)
    snaps = sorted(run.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        raise FileNotFoundError(f"no snapshots in {run}")
    unit, label = (1.0, "t") if ic.setup == "mcnally" else (paper_time_scale(params), "t / T_s")
    rows = [kh_metrics(s, prof.rho_light) for s in snaps]
    t = np.array([r["time"] for r in rows]) / unit
    M = np.array([r["M"] for r in rows]) / (1.0 if ic.setup == "mcnally" else prof.V_s)
    mix = np.array([r["mixing"] for r in rows])
    M0 = analytic_initial_amplitude(ic.setup, prof.seed, getattr(prof, "sigma", None)) / (
        1.0 if ic.setup == "mcnally" else prof.V_s)
    name = (f"{params.Run.name} [{params.Hydro.scheme}, {params.Run.dimension}D, n_dense {ic.n_dense}, "
            f"{rows[0]['n']} particles]")
    print(f"\n{run}: {name}")
    print(f"  analytic M(0) = {M0:.5g}{'' if ic.setup == 'mcnally' else ' V_s'};  wall time {wall_time(run):.0f} s")
    print(f"  {label:>8s} {'M' if ic.setup == 'mcnally' else 'M / V_s':>10s} {'mixed':>8s}")
    for ti, mi, xi in zip(t, M, mix):
        mark = " *" if np.any(np.isclose(ti, TABLE_TIMES[ic.setup], atol=1e-4)) else ""
        print(f"  {ti:8.3f} {mi:10.5f} {xi:8.4f}{mark}")
    chosen = [snaps[int(np.argmin(np.abs(t - tm)))] for tm in MAP_TIMES[ic.setup] if np.min(np.abs(t - tm)) < 1e-3]
    if chosen:
        fig = plot_maps(chosen, run / "kh_maps.png", prof.rho_light, title=name, time_unit=unit, time_label=label,
                        vmin=0.9, vmax=2.1)
        print(f"  density maps: {fig}")
    return f"{params.Run.name} {params.Hydro.scheme} n={ic.n_dense}", (t, M), ic.setup, label


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", default=["output/kh_mcnally"], help="run output directories")
    ap.add_argument("--plot", default=None, help="M(t) figure (default: kh_amplitude.png in the first run)")
    args = ap.parse_args()
    series, setups, label = {}, set(), "t"
    for r in args.runs:
        try:
            key, tm, setup, label = analyse(Path(r))
        except FileNotFoundError as exc:
            print(exc, file=sys.stderr)
            return 1
        series[key] = tm
        setups.add(setup)
    ref = None
    if setups == {"mcnally"}:
        ref = {"SWIFT SPHENIX 128^2 (issue)": (list(SPHENIX_128), list(SPHENIX_128.values()))}
    path = Path(args.plot) if args.plot else Path(args.runs[0]) / "kh_amplitude.png"
    print(f"\nM(t) figure: {plot_amplitude(series, path, time_label=label, reference=ref)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
