#!/usr/bin/env python
"""Cost of radiative cooling per particle and step against the hydro step, in one run each (issue 13).

A static uniform box of N^3 gas particles (examples/cooling/cooling_box.yml with more particles) is run for a
few steps with each integrator, shielded (n_H = 0.1 cm^-3, collisional tables) and UV-exposed (n_H = 0.01,
photo-ionisation equilibrium for mu and n_e); printed: the wall time of the hydro phases (tree, density, force)
and of the subgrid phase per particle update, their ratio, and particle updates per second per core.
A first short run compiles everything outside the timings.

    EUNHA_DATA_DIR=../shared/data/cooling python benchmarks/cooling.py [--n 24] [--steps 8]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from eunha.config import load_parameters
from eunha.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "examples" / "cooling" / "cooling_box.yml"


def _run(n, steps, overrides, out):
    params = load_parameters(BOX, [f"InitialConditions:particles_per_side={n}", "Output:times=[]",
                                   "Output:initial_snapshot=false", "Output:check_after_run=false",
                                   "Restarts:enabled=false", "Output:progress_bar=false",
                                   f"TimeIntegration:time_end={steps * 1.5979877578839e-05:.12g}", *overrides])
    summary = Simulation(params, out).run(progress=False)
    return summary


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=24, help="particles per side (default 24)")
    p.add_argument("--steps", type=int, default=8)
    p.add_argument("--integrators", default="table,substeps,exact", help="comma-separated (default: all three)")
    args = p.parse_args(argv)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cases = [("shielded n_H=0.1", ["InitialConditions:hydrogen_density_cm3=0.1"]),
             ("exposed n_H=0.01", ["InitialConditions:hydrogen_density_cm3=0.01"])]
    print(f"uniform box {args.n}^3, {args.steps} steps, {cores} cores; times per particle update")
    print(f"{'case':>18} {'integrator':>10} {'hydro us':>9} {'cooling us':>10} {'ratio':>7} {'upd/s/core':>11}")
    with tempfile.TemporaryDirectory() as d:
        for label, ov in cases:
            for integrator in args.integrators.split(","):
                o = ov + [f"Cooling:integrator={integrator}"]
                _run(6, 1, o, Path(d) / "warm")  # compile
                s = _run(args.n, args.steps, o, Path(d) / f"{label}{integrator}".replace(" ", ""))
                pt = s.extra["phase_time"]
                upd = s.extra["particle_updates"]
                hydro = (pt["tree"] + pt["density"] + pt["force"]) / upd
                cool = pt["subgrid"] / upd
                total = sum(pt.values())
                print(f"{label:>18} {integrator:>10} {1e6 * hydro:>9.2f} {1e6 * cool:>10.2f} {cool / hydro:>7.2f} "
                      f"{upd / total / cores:>11.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
