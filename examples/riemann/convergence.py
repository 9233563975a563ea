#!/usr/bin/env python
"""Convergence of the Riemann problems: relative L1 errors at three resolutions and the measured order.

    python examples/riemann/convergence.py [problem1 problem2 problem3] [--factors 0.5 1 2]

Runs each problem at particles_left x factor (the default file has ~1000 particles in 0.6 < x < 1.4, so
the factors 0.5, 1, 2 give ~500, ~1000, ~2000), compares the last snapshot with the exact solution and prints
a Markdown table with the order p of L1 ~ N^-p between successive resolutions.
"""

import argparse
import math
import tempfile
import time
from pathlib import Path

from eunha.analysis.riemann_check import riemann_errors
from eunha.config import load_parameters
from eunha.simulation import Simulation

HERE = Path(__file__).resolve().parent
TIMES = {"problem1": 0.2, "problem2": 0.15, "problem3": 0.012}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("problems", nargs="*", default=list(TIMES))
    ap.add_argument("--factors", nargs="+", type=float, default=[0.5, 1.0, 2.0])
    args = ap.parse_args()
    print("| problem | t | N in window | L1(rho) | L1(v) | L1(P) | order (rho) | wall s |")
    print("|---|---|---|---|---|---|---|---|")
    for prob in args.problems:
        base = load_parameters(HERE / f"{prob}.yml")
        prev = None
        for fac in args.factors:
            n_left = int(round(base.InitialConditions.particles_left * fac))
            t = TIMES[prob]
            params = load_parameters(HERE / f"{prob}.yml", [f"InitialConditions:particles_left={n_left}",
                                                            f"TimeIntegration:time_end={t}", f"Output:times=[{t}]"])
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                summary = Simulation(params, Path(tmp)).run()
                wall = time.perf_counter() - t0
                ic = params.InitialConditions
                e = riemann_errors(summary.snapshots[-1], (ic.left.rho, ic.left.P, ic.left.v),
                                   (ic.right.rho, ic.right.P, ic.right.v), params.Hydro.gamma,
                                   params.Run.box_vector()[0])
            order = ""
            if prev is not None:
                order = f"{-math.log(e['L1_rho'] / prev[1]) / math.log(e['n_window'] / prev[0]):.2f}"
            prev = (e["n_window"], e["L1_rho"])
            print(f"| {prob} | {t} | {e['n_window']} | {e['L1_rho']:.4f} | {e['L1_v']:.4f} | {e['L1_P']:.4f} "
                  f"| {order} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
