"""Star formation in a disc run: python examples/disc/check_sf.py OUTPUT_DIR [--figures DIR] [--snapshot PATH]

The Kennicutt-Schmidt relation of the last snapshot (or --snapshot) in 750 pc face-on patches and 0.5 kpc annuli
(`eunha analyse ks`), with Sigma_SFR from the stars younger than 20 Myr and from the gas's instantaneous SFR,
against Kennicutt (1998), Sigma_SFR = 2.5e-4 Sigma_gas^1.4 (Msun yr^-1 kpc^-2, Msun pc^-2) and its 0.3 dex
scatter; the star formation history and the gas consumption from sfr.txt; with --figures, the paper's Figures
5-7 (face-on gas surface density and density-weighted temperature, the n_H-T diagram with the cooling tables'
equilibrium line, Kennicutt-Schmidt) and the star formation rate against time.

Two statistics per measurement, over the points with `--range` LO <= Sigma_gas <= HI (5-50 Msun pc^-2 by default):
* the fraction of points within 0.3 dex of the relation (points with Sigma_SFR = 0 count as outside);
* the mean Sigma_SFR in bins of 0.2 dex in Sigma_gas (zeros included), against the relation at the bin's mean
  Sigma_gas, in dex.  A 750 pc patch holds few young star particles: one star particle of mass m_* formed within
  20 Myr is Sigma_SFR = m_* / (20 Myr x 0.5625 kpc^2), which is above the relation for all Sigma_gas below a
  value the script prints, so single patches scatter between 0 and that floor and only their mean is a measure.
Also the fitted slope with its standard error (least squares in log-log of the points with Sigma_SFR > 0).
Exit status 0 always (a report, not a test); the README states the measured values.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from pathlib import Path

import numpy as np

YEAR_MYR = 1.0e-6


def _report(name, part, lo, hi, floor=None):
    from eunha.analysis.disc_analysis import kennicutt98

    g, s = part["Sigma_gas"], part["Sigma_SFR"]
    sel = (g >= lo) & (g <= hi)
    n = int(sel.sum())
    if n == 0:
        print(f"  {name}: no points with {lo:g} <= Sigma_gas <= {hi:g}")
        return {}
    off = np.where(s[sel] > 0, np.log10(np.maximum(s[sel], 1e-300) / kennicutt98(g[sel])), -np.inf)
    within = float(np.mean(np.abs(off) <= 0.3))
    edges = 10.0 ** np.arange(math.floor(np.log10(lo) * 5) / 5, np.log10(hi) + 0.2, 0.2)
    rows = []
    for a, b in itertools.pairwise(edges):
        m = sel & (g >= a) & (g < b)
        if m.sum() == 0:
            continue
        mean_s = float(np.mean(s[m]))
        mean_g = float(np.mean(g[m]))
        d = math.log10(mean_s / kennicutt98(mean_g)) if mean_s > 0 else -math.inf
        rows.append((a, b, int(m.sum()), mean_g, mean_s, d))
    print(f"  {name}: {n} points with {lo:g} <= Sigma_gas <= {hi:g} Msun/pc^2 (range covered: "
          f"{g[g > 0].min():.3g}-{g.max():.3g}); within 0.3 dex of K98: {100 * within:.0f}%")
    print(f"    {'Sigma_gas bin':>16s} {'N':>4s} {'<Sigma_gas>':>11s} {'<Sigma_SFR>':>11s} {'dex vs K98':>10s}")
    for a, b, k, mg, ms, d in rows:
        print(f"    {a:7.3g}-{b:<8.3g} {k:4d} {mg:11.4g} {ms:11.4g} {d:+10.2f}")
    worst = max(abs(r[5]) for r in rows)
    print(f"    binned means: largest offset {worst:.2f} dex")
    return {"within": within, "worst_binned": worst, "n": n}


def main(argv=None) -> int:
    from eunha.analysis.disc_analysis import kennicutt98
    from eunha.analysis.disc_command import DiscSnapshot, ks_measure
    from eunha.cli import main as eunha_main

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output_dir")
    ap.add_argument("--snapshot", default=None, help="snapshot to measure (default: the last one)")
    ap.add_argument("--figures", default=None, help="directory for the figures")
    ap.add_argument("--range", nargs=2, type=float, default=(5.0, 50.0), metavar=("LO", "HI"))
    ap.add_argument("--patch-kpc", type=float, default=0.75)
    ap.add_argument("--annulus-width", type=float, default=0.5)
    ap.add_argument("--age-Myr", type=float, default=20.0)
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    if args.snapshot is None and not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    snap_path = Path(args.snapshot) if args.snapshot else snaps[-1]
    snap = DiscSnapshot(snap_path)
    t_myr = snap.time * snap.t_s / (1e6 * 3.15576e7)
    print(f"{snap_path} at t = {t_myr:.1f} Myr")

    # star formation history (sfr.txt: cumulative M_formed, the gas's instantaneous SFR)
    log = np.loadtxt(out / "sfr.txt", comments="#", ndmin=2)
    log = log[log[:, 1] <= snap.time * (1 + 1e-12)]  # up to the snapshot measured
    t_log = log[:, 1] * snap.t_s / (1e6 * 3.15576e7)
    m_formed, sfr_inst = log[:, 4], log[:, 3]
    gas_now = float(snap.gas["mass"].sum())
    print(f"stellar mass formed: {m_formed[-1]:.4g} Msun in {t_log[-1]:.1f} Myr "
          f"(mean {m_formed[-1] / (t_log[-1] * 1e6):.3g} Msun/yr); gas now {gas_now:.4g} Msun; "
          f"instantaneous SFR now {sfr_inst[-1]:.3g} Msun/yr, gas consumption time M_gas / SFR = "
          f"{gas_now / max(sfr_inst[-1], 1e-300) / 1e9:.2f} Gyr")
    edges = np.arange(0.0, t_log[-1] + 50.0, 50.0)
    print("star formation rate in 50 Myr bins (Msun/yr): " + ", ".join(
        f"{a:.0f}-{b:.0f}: {(np.interp(b, t_log, m_formed) - np.interp(a, t_log, m_formed)) / ((b - a) * 1e6):.3g}"
        for a, b in itertools.pairwise(edges) if b <= t_log[-1] + 1e-6))

    m_star_new = None
    st = snap.stars
    if st is not None and "birth" in st:
        young = snap.star_ages_yr() < args.age_Myr * 1e6
        if young.any():
            m_star_new = float(np.median(st.get("initial_mass", st["mass"])[young]))
    results = {}
    for source in ("stars", "gas"):
        res = ks_measure(snap, patch_kpc=args.patch_kpc, annulus_width=args.annulus_width, age_Myr=args.age_Myr,
                         sfr_from=source)
        label = f"young stars (< {args.age_Myr:g} Myr)" if source == "stars" else "gas instantaneous SFR"
        print(f"Kennicutt-Schmidt, Sigma_SFR from {label}:")
        for kind in ("patches", "annuli"):
            fit = res[f"fit_{kind}"]
            print(f"  {kind} fit: slope {fit['slope']:.2f} +- {fit['slope_err']:.2f}, log10 A = "
                  f"{fit['log_amplitude']:.2f} (K98: 1.4, {math.log10(2.5e-4):.2f}), scatter {fit['scatter_dex']:.2f}"
                  f" dex, {fit['n_fit']} points with SFR > 0, {fit['n_zero']} without")
            results[(source, kind)] = _report(kind, res[kind], *args.range)
        if source == "stars" and m_star_new:
            one = m_star_new / (args.age_Myr * 1e6) / args.patch_kpc**2
            g_floor = (one / 2.5e-4) ** (1 / 1.4)
            print(f"  one star particle ({m_star_new:.3g} Msun) in a patch within {args.age_Myr:g} Myr: Sigma_SFR = "
                  f"{one:.3g}, the K98 value at Sigma_gas = {g_floor:.0f} Msun/pc^2 ({kennicutt98(5.0):.2g} at 5)")

    if args.figures:
        fig_dir = Path(args.figures)
        fig_dir.mkdir(parents=True, exist_ok=True)
        stem = out.name
        s = str(snap_path)
        eunha_main(["analyse", "map", s, "--projection", "face-on", "--plot", str(fig_dir / f"{stem}_gas_sigma.png")])
        eunha_main(["analyse", "map", s, "--projection", "face-on", "--quantity", "temperature", "--plot",
                    str(fig_dir / f"{stem}_gas_temperature.png")])
        eunha_main(["analyse", "phase", s, "--plot", str(fig_dir / f"{stem}_phase.png"), "--output",
                    str(fig_dir / f"{stem}_phase.txt")])
        eunha_main(["analyse", "ks", s, "--plot", str(fig_dir / f"{stem}_ks_stars.png"), "--output",
                    str(fig_dir / f"{stem}_ks_stars.txt")])
        eunha_main(["analyse", "ks", s, "--sfr-from", "gas", "--plot", str(fig_dir / f"{stem}_ks_gas.png"),
                    "--output", str(fig_dir / f"{stem}_ks_gas.txt")])
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.6))
        ax.plot(t_log, sfr_inst, lw=0.6, color="0.6", label="instantaneous (gas)")
        centres = 0.5 * (edges[1:] + edges[:-1])
        rates = [(np.interp(b, t_log, m_formed) - np.interp(a, t_log, m_formed)) / ((b - a) * 1e6)
                 for a, b in itertools.pairwise(edges)]
        ax.step(centres, rates, where="mid", color="C0", label="stars formed per 50 Myr")
        ax.set_xlabel("t [Myr]")
        ax.set_ylabel("SFR [Msun/yr]")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(fig_dir / f"{stem}_sfr.png", dpi=110)
        print(f"figures in {fig_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
