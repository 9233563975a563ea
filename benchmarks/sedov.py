#!/usr/bin/env python
"""Sedov blast benchmark in the form of the issue's SWIFT figures.

    python benchmarks/sedov.py [--n 64] [--threads 2] [--no-limiter] [--global-step]

Runs examples/sedov/sedov.yml (64^3 lattice, E = 1 in the 8 central particles, rho = 1, gamma = 5/3, to t = 0.1)
in this process and prints wall time, steps, particle updates, updates per second (total and per core), peak
memory (ru_maxrss at the end of the run, before the analysis imports scipy), the density-peak radius error and the peak density, next to the SWIFT reference measured on
this machine kind (Gadget-2 SPH flavour, --limiter: 79 s on 2 threads, 149 s on 1, 777 steps, 16.9 million
updates, 221 MiB, radius -2.4%, peak density 2.98).  The numba compilation of a cold cache is included in the wall
time of a first run; run twice for a warm figure.
"""

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numba

from eunha.config import load_parameters
from eunha.simulation import Simulation

HERE = Path(__file__).resolve().parents[1]
SWIFT = {"wall_2thr": 79.0, "wall_1thr": 149.0, "steps": 777, "updates": 16.9e6, "mem_MiB": 221,
         "radius_err": -0.024, "rho_peak": 2.98}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    ap.add_argument("--no-limiter", action="store_true")
    ap.add_argument("--global-step", action="store_true")
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    over = [f"InitialConditions:particles_per_side={args.n}", "Output:times=[]", "Output:check_after_run=false",
            "Output:log_every=1000000"]
    if args.no_limiter:
        over.append("TimeIntegration:limiter=false")
    if args.global_step:
        over.append("TimeIntegration:individual_steps=false")
    params = load_parameters(HERE / "examples" / "sedov" / "sedov.yml", over)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = Simulation(params, Path(tmp)).run()
        wall = time.perf_counter() - t0
        mem = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # the run's peak, before the analysis
        from eunha.analysis.sedov_check import sedov_metrics  # (imports scipy.integrate: +38 MiB)

        m = sedov_metrics(summary.snapshots[-1], 1.0, 1.0, params.Hydro.gamma)
    up = summary.extra["particle_updates"]
    print(f"eunha Sedov {args.n}^3, {args.threads} threads, limiter {not args.no_limiter}, "
          f"individual steps {not args.global_step}")
    print(f"{'':22s} {'eunha':>12s} {'SWIFT':>12s}")
    print(f"{'wall time [s]':22s} {wall:12.1f} {SWIFT['wall_2thr'] if args.threads == 2 else SWIFT['wall_1thr']:12.1f}")
    print(f"{'steps':22s} {summary.steps:12d} {SWIFT['steps']:12d}")
    print(f"{'particle updates':22s} {up:12.3e} {SWIFT['updates']:12.3e}")
    print(f"{'updates/s':22s} {up / wall:12.3e} {SWIFT['updates'] / SWIFT['wall_2thr']:12.3e}")
    print(f"{'updates/s/core':22s} {up / wall / args.threads:12.3e} {SWIFT['updates'] / SWIFT['wall_2thr'] / 2:12.3e}")
    print(f"{'peak memory [MiB]':22s} {mem:12.0f} {SWIFT['mem_MiB']:12d}")
    print(f"{'density-peak radius':22s} {m['shock_radius_error']:+12.2%} {SWIFT['radius_err']:+12.2%}")
    print(f"{'peak density':22s} {m['rho_peak']:12.3f} {SWIFT['rho_peak']:12.3f}")
    print(f"{'energy error':22s} {summary.energy_relative_error:12.2e}")
    print(f"{'wall / SWIFT':22s} {wall / (SWIFT['wall_2thr'] if args.threads == 2 else SWIFT['wall_1thr']):12.2f}")


if __name__ == "__main__":
    main()
