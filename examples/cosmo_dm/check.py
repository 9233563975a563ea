#!/usr/bin/env python
"""Dark-matter box checks (issue 5): linear growth of the lowest-k modes within 3% of D1(a) to z = 0, and the
z = 0 power spectrum against CAMB's halofit within 10% for k < k_Nyquist / 4.

    eunha run examples/cosmo_dm/cosmo_dm.yml && python examples/cosmo_dm/check.py [PARAMS] [--figures DIR]

Prints the tables, writes cosmo_dm_growth.png and cosmo_dm_power.png (into the output directory, or DIR),
exits 1 if a tolerance is exceeded.  Method: eunha.analysis.cosmo_check.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from eunha.analysis.cosmo_check import growth_check, halofit_check, initial_power, plot_growth, plot_power, snapshot_power
from eunha.config import load_parameters

#: issue 5 tolerances
GROWTH_TOL = 0.03
HALOFIT_TOL = 0.10


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("params", nargs="?", default=str(Path(__file__).with_name("cosmo_dm.yml")))
    ap.add_argument("--output-dir", default=None)
    ap.add_argument("--figures", default=None)
    args = ap.parse_args()
    params = load_parameters(args.params)
    out = Path(args.output_dir or params.Output.directory or f"output/{params.Run.name}")
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    n = params.InitialConditions.particles_per_side
    ini = initial_power(params)
    spectra = [snapshot_power(s, n) for s in snaps]
    worst_growth = 0.0
    print("growth of the lowest-k modes: sqrt(P(k,a)/P(k,a_init)) / (D1(a)/D1(a_init)) - 1")
    for sp in spectra:
        g = growth_check(params, ini, sp)
        worst_growth = max(worst_growth, float(np.max(np.abs(g["relative_error"]))))
        print(f"  z = {1 / sp['a'] - 1:6.3f}: " + "  ".join(f"k={k:.3f}: {e:+.4f}" for k, e in
                                                          zip(g["k"], g["relative_error"])))
    hf = halofit_check(params, ini, spectra[-1])
    print(f"z = {1 / hf['a'] - 1:.3f}, k < k_Ny/4 = {0.25 * spectra[-1]['k_nyquist']:.3f}:")
    print("       k      P_sim   P_halofit  boost_sim  boost_hf  boost err  P_sim/P_hf-1  n_modes")
    for row in zip(hf["k"], hf["P_sim"], hf["P_halofit"], hf["boost_sim"], hf["boost_halofit"],
                   hf["relative_error"], hf["direct_ratio"] - 1, hf["n_modes"]):
        print("  {:7.4f} {:10.2f} {:10.2f} {:9.4f} {:9.4f} {:+9.4f} {:+12.4f} {:8d}".format(*row[:7], int(row[7])))
    worst_hf = float(np.max(np.abs(hf["relative_error"])))
    figs = Path(args.figures) if args.figures else out
    figs.mkdir(parents=True, exist_ok=True)
    print("figures:", plot_growth(params, ini, spectra, figs / "cosmo_dm_growth.png"),
          plot_power(params, ini, spectra, hf, figs / "cosmo_dm_power.png"))
    ok = worst_growth < GROWTH_TOL and worst_hf < HALOFIT_TOL
    print(f"largest growth error {worst_growth:.4f} (tol {GROWTH_TOL}), largest halofit boost error {worst_hf:.4f} "
          f"(tol {HALOFIT_TOL}):", "PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
