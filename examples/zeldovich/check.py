#!/usr/bin/env python
"""Zel'dovich pancake: positions and velocities within 1% of the exact solution at a = 0.9 a_crossing (issue 5).

    eunha run examples/zeldovich/zeldovich.yml && python examples/zeldovich/check.py [PARAMS]

Prints the largest and rms errors of every snapshot before shell crossing, relative to the displacement
amplitude (positions) and the velocity amplitude; exits 1 if the last snapshot exceeds the tolerance.
"""

import sys
from pathlib import Path

from eunha.analysis.zeldovich_check import zeldovich_errors
from eunha.config import load_parameters

#: issue 5: within 1% of the displacement (velocity) amplitude at a = 0.9 a_crossing
TOLERANCE = 0.01


def main() -> int:
    params = load_parameters(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("zeldovich.yml"))
    out = Path(params.Output.directory or f"output/{params.Run.name}")
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    last = None
    for s in snaps:
        e = zeldovich_errors(s, params)
        last = e
        print(f"{s.name}: a = {e['a']:.4f} ({e['a'] / params.InitialConditions.a_crossing:.2f} a_c)  positions "
              f"max {e['position_max']:.2e} rms {e['position_rms']:.2e}  velocities max {e['velocity_max']:.2e} "
              f"rms {e['velocity_rms']:.2e}")
    ok = last["position_max"] < TOLERANCE and last["velocity_max"] < TOLERANCE
    print("PASS" if ok else "FAIL", f"(tolerance {TOLERANCE:.0%} of the amplitudes)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
