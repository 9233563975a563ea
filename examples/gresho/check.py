#!/usr/bin/env python
"""L1 error of the azimuthal velocity of Gresho-Chan vortex runs (gresho.yml), per snapshot.

    python examples/gresho/check.py output/gresho [output/gresho_other ...] [--plot PNG]

Prints, per run and snapshot time, L1 = mean over 50 radial bins (r < 0.5) of |<v_phi> - v_phi(r)|
(eunha.analysis.gresho); with --plot draws the profiles at the last snapshot against the exact one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

from eunha.analysis.gresho import azimuthal_profile, gresho_l1
from eunha.problems.gresho import gresho_velocity


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--plot", type=Path)
    args = ap.parse_args(argv)
    last = {}
    for run in args.runs:
        print(run)
        for snap in sorted(run.glob("snapshot_*.hdf5")):
            with h5py.File(snap, "r") as f:
                t = float(f["Header"].attrs["Time"])
                pos, vel = f["PartType0/Coordinates"][:], f["PartType0/Velocities"][:]
            print(f"  t = {t:5.2f}  L1(v_phi) = {gresho_l1(pos, vel):.4e}")
            last[run] = (t, pos, vel)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        r = np.linspace(0, 0.5, 400)
        ax.plot(r, gresho_velocity(r), "k-", label="exact")
        for run, (t, pos, vel) in last.items():
            rm, vm, _ = azimuthal_profile(pos, vel)
            ax.plot(rm, vm, "o", ms=3, label=f"{run.name} t = {t:g}")
        ax.set_xlabel("r")
        ax.set_ylabel(r"$v_\phi$")
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
