#!/usr/bin/env python
"""Check a star formation run in a uniform box (uniform_box.yml) against the prediction of eqs. 30-32.

Every gas particle of the box is eligible, so the gas mass obeys eq. 30 with the box's gas density, which falls
as gas turns into stars, rho_g = M_g / V (V the box volume):

    dM_g/dt = -c* M_g / t_dyn = -c* sqrt(G / V) M_g^(3/2)   =>   M_g(t) = M_0 (1 + t / (2 tau_0))^-2,

with tau_0 = t_dyn,0 / c* = 1 / (c* sqrt(G rho_0)); the stellar mass formed is M_*(t) = M_0 - M_g(t).  A
particle turns into a star with the probability of eq. 32, so the number of stars formed by t is binomial
with N_0 trials: the statistical error of M_*(t) / M_0 is sqrt(f (1 - f) / N_0), f = M_g / M_0.

The measured M_*(t) comes from ``sfr.txt`` (the cumulative stellar mass formed) at the snapshot times; printed
per time: measured and predicted M_* / M_0, their relative difference and the relative statistical error.
Passes when every point where the statistical error is below 1% is within 3% of the prediction and every
point is within 3% + 3 sigma; writes ``sf_uniform_box.png`` next to the run.

    python examples/star_formation/check.py output/sf_uniform_box [--tolerance 0.03]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

G_CGS = 6.67430e-8


def prediction(t, rho0, G, c_star):
    """Stellar mass formed per initial gas mass at times t (internal units)."""
    tau0 = 1.0 / (c_star * np.sqrt(G * rho0))
    return 1.0 - (1.0 + t / (2.0 * tau0)) ** -2


def analyse(out: Path):
    import yaml

    params = yaml.safe_load((out / "used_parameters.yml").read_text())
    units = params["Units"]
    L, M, V = units["length_in_cm"], units["mass_in_g"], units["velocity_in_cm_per_s"]
    G = params["Gravity"].get("G") or G_CGS * M / (L * V * V)
    c_star = params["StarFormation"]["efficiency"]
    with h5py.File(out / "snapshot_0000.hdf5", "r") as f:
        m0 = f["PartType0/Masses"][:]
        box = np.atleast_1d(f["Header"].attrs["BoxSize"])
    volume = float(np.prod(box)) if box.size == 3 else float(box[0]) ** 3
    M0, N0 = float(m0.sum()), m0.size
    msun = M / 1.98841e33  # internal mass unit in Msun
    log = np.loadtxt(out / "sfr.txt")
    times = np.array(sorted(params["Output"]["times"]))
    rows = np.searchsorted(log[:, 1], times - 1e-9 * times.max())
    t = log[rows, 1]
    measured = log[rows, 4] / msun / M0
    predicted = prediction(t, M0 / volume, G, c_star)
    fg = 1.0 - predicted
    sigma = np.sqrt(fg * (1.0 - fg) / N0) / predicted
    return t, measured, predicted, sigma, N0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output_dir", type=Path)
    ap.add_argument("--tolerance", type=float, default=0.03)
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    t, meas, pred, sig, n0 = analyse(args.output_dir)
    rel = meas / pred - 1.0
    print(f"{n0} gas particles; t [internal]  M*/M0 measured  predicted  rel. diff  stat. error")
    for row in zip(t, meas, pred, rel, sig):
        print("  %8.4f  %.5f  %.5f  %+7.2f%%  %6.2f%%" % (row[0], row[1], row[2], 100 * row[3], 100 * row[4]))
    good = sig < 0.01
    ok = bool(np.all(np.abs(rel[good]) < args.tolerance) and np.all(np.abs(rel) < args.tolerance + 3 * sig))
    worst = float(np.max(np.abs(rel[good]))) if good.any() else float("nan")
    print(f"largest difference where the statistical error < 1%: {100 * worst:.2f}% "
          f"(tolerance {100 * args.tolerance:.0f}%): {'PASS' if ok else 'FAIL'}")
    if not args.no_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        tt = np.linspace(0, t.max(), 200)
        ax.plot(tt, prediction_curve(args.output_dir, tt), "k-", label="eqs. 30-32")
        ax.errorbar(t, meas, yerr=sig * pred, fmt="o", ms=3, label=f"eunha, N = {n0}")
        ax.set_xlabel("t [internal time units]")
        ax.set_ylabel("M$_*$ / M$_{gas,0}$")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.output_dir / "sf_uniform_box.png", dpi=120)
        print(f"wrote {args.output_dir / 'sf_uniform_box.png'}")
    return 0 if ok else 1


def prediction_curve(out: Path, tt):
    t, meas, pred, sig, n0 = analyse(out)
    # tau_0 from two points of the prediction (same rho_0, G, c*): invert M*/M0 = 1 - (1 + t/(2 tau0))^-2
    tau0 = t[-1] / (2.0 * ((1.0 - pred[-1]) ** -0.5 - 1.0))
    return 1.0 - (1.0 + tt / (2.0 * tau0)) ** -2


if __name__ == "__main__":
    sys.exit(main())
