#!/usr/bin/env python
"""Cosmological dark-matter box: the TreePM long-range step against PM at every step, measured in one process.

    python benchmarks/cosmo_dm.py [--n 32] [--box 64] [--threads 2] [--z-end 0]

Runs examples/cosmo_dm/cosmo_dm.yml (2LPT ICs from CAMB at z = 49, TreePM, block steps) at N^3 particles twice,
with ``Gravity.long_range_step`` true (PM on the largest step, GADGET-2) and false (PM for the active particles
at every step, the baseline), and prints wall time, steps, particle updates, updates per second per core, the
time per phase, and the rms difference of the final positions (in mean spacings).  The first run includes the
numba compilation of a cold cache: run the script twice for warm figures.
"""

import argparse
import tempfile
import time
from pathlib import Path

import h5py
import numba
import numpy as np

from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "cosmo_dm" / "cosmo_dm.yml"


def run(args, split: bool, out: Path):
    spacing = args.box / args.n
    over = [f"InitialConditions:particles_per_side={args.n}", f"Run:box_size={args.box}",
            f"Gravity:softening={spacing / 25}", f"Gravity:softening_max_physical={spacing / 50}",
            f"TimeIntegration:time_end={1 / (1 + args.z_end)}", "Output:redshifts=[]",
            "Output:check_after_run=false", "Output:log_every=1000000", f"Gravity:long_range_step={str(split).lower()}",
            "Restarts:enabled=false"]
    params = load_parameters(EXAMPLE, over)
    sim = Simulation(params, out)
    t0 = time.perf_counter()
    summary = sim.run(progress=False)
    wall = time.perf_counter() - t0
    with h5py.File(summary.snapshots[-1]) as f:
        order = np.argsort(f["PartType1/ParticleIDs"][...])
        pos = f["PartType1/Coordinates"][...][order]
    return wall, summary, pos


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--box", type=float, default=64.0)
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    ap.add_argument("--z-end", type=float, default=0.0)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for split in (True, False):
            res[split] = run(args, split, Path(tmp) / f"split_{split}")
    print(f"cosmo_dm benchmark: {args.n}^3 DM in {args.box} Mpc/h, z = 49 -> {args.z_end}, {args.threads} threads")
    print(f"{'PM step':<22} {'wall [s]':>9} {'steps':>6} {'updates':>10} {'updates/s/core':>15} "
          f"{'gravity [s]':>12} {'kick_drift [s]':>15}")
    for split, name in ((True, "long-range step"), (False, "every step (baseline)")):
        wall, s, _ = res[split]
        upd = s.extra["particle_updates"]
        pt = s.extra["phase_time"]
        print(f"{name:<22} {wall:9.1f} {s.steps:6d} {upd:10.3g} {upd / wall / args.threads:15.3g} "
              f"{pt['gravity']:12.1f} {pt['kick_drift']:15.1f}")
    d = res[True][2] - res[False][2]
    d -= args.box * np.round(d / args.box)
    rms = np.sqrt(np.mean(np.sum(d * d, axis=1))) / (args.box / args.n)
    print(f"speed-up {res[False][0] / res[True][0]:.2f}x; final positions differ by {rms:.3g} mean spacings (rms)")


if __name__ == "__main__":
    main()
