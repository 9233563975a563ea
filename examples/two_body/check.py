#!/usr/bin/env python
"""Kepler two-body orbit against the exact solution.

    eunha run examples/two_body/two_body.yml && python examples/two_body/check.py examples/two_body/two_body.yml

Prints the separation-vector error (in units of a), the energy and angular-momentum errors of every snapshot;
exits 1 above the tolerances.
"""

import sys
from pathlib import Path

from eunha.analysis.nbody_check import two_body_errors
from eunha.config import load_parameters

#: leapfrog with eta = 0.2, eps = 1e-3 over ~3 orbits: measured 4e-5 / 8e-7 / 3e-15
POSITION_TOL = 2e-4
ENERGY_TOL = 1e-5
ANGMOM_TOL = 1e-10


def main() -> int:
    params = load_parameters(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("two_body.yml"))
    out = Path(params.Output.directory or f"output/{params.Run.name}")
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    ic = params.InitialConditions
    G = params.Gravity.G or 1.0
    bad = False
    for s in snaps:
        e = two_body_errors(s, G, ic.mass_1, ic.mass_2, ic.semi_major_axis, ic.eccentricity)
        fail = (e["position_error"] > POSITION_TOL or e["energy_error"] > ENERGY_TOL
                or e["angular_momentum_error"] > ANGMOM_TOL)
        bad |= fail
        print(f"{s.name}: t = {e['time']:.3f} ({e['orbits']:.2f} orbits)  |dr|/a = {e['position_error']:.2e}  "
              f"dE/E = {e['energy_error']:.2e}  dL/L = {e['angular_momentum_error']:.2e}  {'FAIL' if fail else 'ok'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
