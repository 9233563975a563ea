#!/usr/bin/env python
"""Compare a finished Riemann-problem run with the exact solution (paper section 6.1, Figure 2).

    python examples/riemann/check.py examples/riemann/problem1.yml [--output-dir DIR]

Reads the run's snapshots, prints the relative L1 errors of density, velocity and pressure over
0.6 < x < 1.4 (see eunha.analysis.riemann_check), draws riemann.png (density, velocity, pressure vs x, dots
over the exact line) in the output directory, and exits with status 1 if an error exceeds its tolerance.
"""

import argparse
import sys
from pathlib import Path

from eunha.analysis.riemann_check import plot_riemann, riemann_errors
from eunha.config import load_parameters

#: tolerances on L1(rho) at the comparison time of each problem, at the default resolution (issue 2);
#: velocity and pressure get the same bound. Measured values are in README.md.
TOLERANCES = {
    "riemann_problem1": {0.2: 0.015, 0.05: 0.015},
    "riemann_problem2": {0.15: 0.05, 0.05: 0.05},
    "riemann_problem3": {0.012: 0.08},
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("params")
    ap.add_argument("--output-dir", default=None)
    args = ap.parse_args()
    params = load_parameters(args.params)
    out = Path(args.output_dir or params.Output.directory or f"output/{params.Run.name}")
    ic = params.InitialConditions
    left = (ic.left.rho, ic.left.P, ic.left.v)
    right = (ic.right.rho, ic.right.P, ic.right.v)
    box = params.Run.box_vector()[0]
    gamma = params.Hydro.gamma
    snaps = sorted(out.glob(f"{params.Output.basename}_*.hdf5"))
    if not snaps:
        print(f"no snapshots in {out}; run `eunha run {args.params}` first", file=sys.stderr)
        return 1
    tols = TOLERANCES.get(params.Run.name, {})
    failed = False
    shown = []
    print(f"{'snapshot':22s} {'t':>8s} {'N_win':>6s} {'L1(rho)':>9s} {'L1(v)':>9s} {'L1(P)':>9s}  tolerance")
    for s in snaps:
        try:
            e = riemann_errors(s, left, right, gamma, box)
        except ValueError as exc:
            print(f"{s.name:22s} no exact solution: {exc}")
            continue
        shown.append(s)
        tol = next((v for t, v in tols.items() if abs(t - e["time"]) < 1e-9), None)
        bad = tol is not None and max(e["L1_rho"], e["L1_v"], e["L1_P"]) > tol
        failed |= bad
        print(f"{s.name:22s} {e['time']:8.4g} {e['n_window']:6d} {e['L1_rho']:9.4f} {e['L1_v']:9.4f} "
              f"{e['L1_P']:9.4f}  {tol if tol is not None else '-'} {'FAIL' if bad else 'ok'}")
    if shown:
        fig = plot_riemann(shown, left, right, gamma, box, out / "riemann.png", params.Run.name)
        print(f"figure: {fig}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
