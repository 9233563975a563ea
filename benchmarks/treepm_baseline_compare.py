#!/usr/bin/env python
"""The 64^3 TreePM dark-matter box to z = 0: this checkout against a baseline commit, one after the other.

    python benchmarks/treepm_baseline_compare.py --baseline /tmp/eunha-base --baseline-python /tmp/base-env/bin/python \
        [--n 64] [--threads 2] [--z-end 0] [-P Section:key=value ...]

(Set up the baseline as in ``benchmarks/baseline_compare.py``.)  Each side runs ``examples/cosmo_dm/cosmo_dm.yml``
(2LPT from CAMB at z = 49, TreePM with the long-range step, individual steps) with its own code in a fresh
process, after a 16^3 warm-up that fills its numba cache, and writes its final snapshot.  Printed: the wall time
of each run (initial conditions included: the same code on both sides), steps, particle updates, the gravity
phase time, and the matter power spectra of the two final snapshots, both measured here with
:func:`eunha.analysis.cosmo_check.snapshot_power` (TSC on a 2N mesh, interlaced): the largest relative
difference for k up to the particle Nyquist wavenumber.  ``-P`` overrides go to this checkout's run only (e.g.
``-P Gravity:criterion=relative`` to compare an option against the baseline's defaults).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from eunha.analysis.cosmo_check import snapshot_power

HERE = Path(__file__).resolve().parents[1]

RUNNER = r"""
import json, sys, time
import numba
from pathlib import Path
from eunha.config import load_parameters
from eunha.simulation import Simulation
yml, out, n, z_end, threads = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
extra = sys.argv[6:]
numba.set_num_threads(threads)
over = [f"InitialConditions:particles_per_side={n}", "Output:redshifts=[]", "Output:check_after_run=false",
        "Output:log_every=1000000", f"TimeIntegration:time_end={1.0 / (1.0 + z_end)}"] + extra
p = load_parameters(yml, over)
t0 = time.perf_counter()
s = Simulation(p, Path(out)).run()
wall = time.perf_counter() - t0
print(json.dumps({"wall": wall, "steps": s.steps, "updates": s.extra["particle_updates"],
                  "gravity": s.extra["phase_time"].get("gravity", float("nan")), "snapshot": str(s.snapshots[-1])}))
"""


def run_side(python: str, root: Path, n: int, z_end: float, threads: int, out: Path, extra=()) -> dict:
    yml = str(root / "examples" / "cosmo_dm" / "cosmo_dm.yml")
    with tempfile.TemporaryDirectory() as warm:
        subprocess.run([python, "-c", RUNNER, yml, warm, "16", "9.0", str(threads), *extra], check=True,
                       cwd=root, capture_output=True)
    res = subprocess.run([python, "-c", RUNNER, yml, str(out), str(n), str(z_end), str(threads), *extra],
                         check=True, cwd=root, capture_output=True, text=True).stdout
    return json.loads(res.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, type=Path)
    ap.add_argument("--baseline-python", default=sys.executable)
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--z-end", type=float, default=0.0)
    ap.add_argument("-P", dest="overrides", action="append", default=[], help="override for this checkout's run")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        b = run_side(args.baseline_python, args.baseline, args.n, args.z_end, args.threads, Path(tmp) / "base")
        t = run_side(sys.executable, HERE, args.n, args.z_end, args.threads, Path(tmp) / "this", args.overrides)
        pb = snapshot_power(b["snapshot"], args.n)
        pt = snapshot_power(t["snapshot"], args.n)
        total = time.perf_counter() - t0
    sel = (pt["k"] <= pt["k_nyquist"]) & (pt["n_modes"] > 0) & (pb["P"] > 0)
    rel = np.abs(pt["P"][sel] / pb["P"][sel] - 1.0)
    print(f"TreePM {args.n}^3 dark matter to z = {args.z_end:g}, {args.threads} threads; baseline {args.baseline}"
          + (f"; this with {' '.join(args.overrides)}" if args.overrides else ""))
    print(f"{'':22s} {'baseline':>12s} {'this':>12s} {'gain':>8s}")
    for label, key, fmt in (("wall time [s]", "wall", "{:12.1f}"), ("gravity phase [s]", "gravity", "{:12.1f}"),
                            ("steps", "steps", "{:12.0f}"), ("particle updates", "updates", "{:12.3e}")):
        print(f"{label:22s} {fmt.format(b[key])} {fmt.format(t[key])} {b[key] / t[key]:8.2f}")
    print(f"{'final a':22s} {pb['a']:12.5f} {pt['a']:12.5f}")
    print(f"P(k), k <= k_Nyquist ({sel.sum()} bins): max |P_this / P_base - 1| = {rel.max():.2e} "
          f"(at k = {pt['k'][sel][np.argmax(rel)]:.3f}), median {np.median(rel):.2e}")
    print(f"speed-up (baseline wall / this wall): {b['wall'] / t['wall']:.2f}x   [{total:.0f} s in all]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
