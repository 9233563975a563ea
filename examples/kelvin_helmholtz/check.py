#!/usr/bin/env python
"""Mode amplitude M(t), mixing fraction and density maps of Kelvin-Helmholtz runs (paper section 6.2, Figure 3).

    eunha run examples/kelvin_helmholtz/mcnally.yml
    python examples/kelvin_helmholtz/check.py output/kh_mcnally [more run directories ...]

For every run directory (its used_parameters.yml and snapshots): a table of t, M (McNally et al. 2012 eq. 13,
eunha.analysis.kelvin_helmholtz) and the mixed mass fraction (1.1 < rho/rho_1 < 1.9), the wall time of the run
(timesteps.txt), and kh_maps.png with the density at t = 0.5, 1, 1.5, 2 (McNally set-up) or 0.25, 0.75, 1.25 T_s
(the paper's, T_s = 55.52 Myr) where those snapshots exist.  All runs' M(t) go into one figure,
kh_amplitude.png in the first run directory (``--plot PATH`` elsewhere), with the reference points of the issue for
McNally's set-up at 128^2 (SWIFT's SPHENIX).  For McNally's set-up it also prints the growth rate of linear theory
(eunha.analysis.kh_linear: the compressible eigenvalue problem of the smoothed profiles at k = 4 pi), each run's
measured rate (least-squares fit of ln M over ``--fit`` t0 t1, default 0.6 1.2) and, for runs of one scheme at
different n_dense, the largest relative difference of M between consecutive resolutions for 0 < t <= 1.5 (the
issue's convergence measure).  Exits 1 if a directory holds no snapshot.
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
from eunha.analysis.kh_linear import linear_growth_rate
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
    info = {"scheme": params.Hydro.scheme, "n_dense": ic.n_dense, "profile": prof}
    return f"{params.Run.name} {params.Hydro.scheme} n={ic.n_dense}", (t, M), ic.setup, label, info


def growth_rate(t, M, t0, t1):
    """Least-squares slope of ln M over t0 <= t <= t1 (None with fewer than 3 points)."""
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9) & (M > 0)
    return float(np.polyfit(t[sel], np.log(M[sel]), 1)[0]) if sel.sum() >= 3 else None


def convergence(series, infos, t_max=1.5):
    """Largest |M_a / M_b - 1| over common snapshot times 0 < t <= t_max for consecutive n_dense of one scheme."""
    out = []
    for scheme in sorted({i["scheme"] for i in infos.values()}):
        keys = sorted((k for k, i in infos.items() if i["scheme"] == scheme), key=lambda k: infos[k]["n_dense"])
        for a, b in zip(keys, keys[1:]):
            (ta, Ma), (tb, Mb) = series[a], series[b]
            common = [x for x in ta if 0 < x <= t_max + 1e-9 and np.min(np.abs(tb - x)) < 1e-6]
            if not common:
                continue
            ra = np.array([Ma[np.argmin(np.abs(ta - x))] for x in common])
            rb = np.array([Mb[np.argmin(np.abs(tb - x))] for x in common])
            dev = np.abs(ra / rb - 1.0)
            out.append((scheme, infos[a]["n_dense"], infos[b]["n_dense"], float(dev.max()),
                        float(common[int(np.argmax(dev))])))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", default=["output/kh_mcnally"], help="run output directories")
    ap.add_argument("--plot", default=None, help="M(t) figure (default: kh_amplitude.png in the first run)")
    ap.add_argument("--fit", nargs=2, type=float, default=(0.6, 1.2), metavar=("T0", "T1"),
                    help="time window of the growth-rate fit (McNally set-up)")
    args = ap.parse_args()
    series, infos, setups, label = {}, {}, set(), "t"
    for r in args.runs:
        try:
            key, tm, setup, label, info = analyse(Path(r))
        except FileNotFoundError as exc:
            print(exc, file=sys.stderr)
            return 1
        series[key], infos[key] = tm, info
        setups.add(setup)
    ref = None
    if setups == {"mcnally"}:
        ref = {"SWIFT SPHENIX 128^2 (issue)": (list(SPHENIX_128), list(SPHENIX_128.values()))}
        prof = next(iter(infos.values()))["profile"]
        # the solver works in box units (y and x of period 1, so k = 4 pi); rates scale as 1 / L
        mode = linear_growth_rate(lambda y: prof.density(y), lambda y: prof.vx(y), prof.P, prof.gamma,
                                  4.0 * np.pi, n=256)
        rate = mode.growth_rate / prof.box[0]
        print(f"\nlinear theory (eunha.analysis.kh_linear, k = 4 pi / L): growth rate {rate:.3f}")
        print(f"measured growth rate, fit of ln M over {args.fit[0]:g} <= t <= {args.fit[1]:g}:")
        for key, (t, M) in series.items():
            g = growth_rate(t, M, *args.fit)
            print(f"  {key:45s} {'-' if g is None else f'{g:.3f}  ({g / rate:.2f} of linear theory)'}")
        conv = convergence(series, infos)
        if conv:
            print("convergence: max |M_a / M_b - 1| over 0 < t <= 1.5")
            for scheme, na, nb, dev, tw in conv:
                print(f"  {scheme:16s} n_dense {na:4d} vs {nb:4d}: {dev:.3f} (at t = {tw:g})")
    path = Path(args.plot) if args.plot else Path(args.runs[0]) / "kh_amplitude.png"
    print(f"\nM(t) figure: {plot_amplitude(series, path, time_label=label, reference=ref)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
