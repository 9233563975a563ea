#!/usr/bin/env python
"""Plummer sphere in equilibrium: Lagrangian radii stay within 2% of their initial values (issue 3).

    eunha run examples/plummer/plummer.yml && python examples/plummer/check.py examples/plummer/plummer.yml

Prints the 10/25/50/75/90% Lagrangian radii of every snapshot, the largest relative deviation from t = 0 and the
energy error from timesteps.txt; exits 1 above the tolerances.
"""

import sys
from pathlib import Path

import numpy as np

from eunha.analysis.nbody_check import LAGRANGIAN_FRACTIONS, lagrangian_radii, plummer_lagrangian_radius
from eunha.config import load_parameters

#: issue 3: Lagrangian radii within 2% over 10 dynamical times, energy conserved to 1e-3
RADIUS_TOL = 0.02
ENERGY_TOL = 1e-3


def main() -> int:
    params = load_parameters(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("plummer.yml"))
    out = Path(params.Output.directory or f"output/{params.Run.name}")
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    ic = params.InitialConditions
    print("analytic:", " ".join(f"{f:.0%}:{r:.4f}" for f, r in
                               zip(LAGRANGIAN_FRACTIONS, plummer_lagrangian_radius(LAGRANGIAN_FRACTIONS,
                                                                                   ic.scale_radius, ic.max_radius))))
    r0 = None
    worst = 0.0
    for s in snaps:
        t, r = lagrangian_radii(s)
        r0 = r if r0 is None else r0
        dev = np.max(np.abs(r / r0 - 1))
        worst = max(worst, dev)
        print(f"t = {t:6.2f}  " + " ".join(f"{f:.0%}:{x:.4f}" for f, x in zip(LAGRANGIAN_FRACTIONS, r))
              + f"  max dev {dev:.4f}")
    log = np.loadtxt(out / "timesteps.txt")
    etot = log[:, 7]
    ok = np.isfinite(etot)
    de = abs(etot[ok][-1] - etot[ok][0]) / abs(etot[ok][0])
    print(f"largest Lagrangian-radius deviation {worst:.4f} (tolerance {RADIUS_TOL}); "
          f"energy error {de:.2e} (tolerance {ENERGY_TOL})")
    return 0 if worst < RADIUS_TOL and de < ENERGY_TOL else 1


if __name__ == "__main__":
    sys.exit(main())
