"""Structure of a disc run against its initial state: python examples/disc/check.py OUTPUT_DIR [--plot PNG]

For every snapshot: the stars' median radius, the median height |z| of stars and gas in the rings 2-5 kpc and
5-10 kpc, the stars' radial dispersion and Toomre Q at 7.5-9.5 kpc (kappa from the model's rotation curve,
eunha.ics.disc_galaxy), and the gas's mean rotation at 5-10 kpc over the model's circular velocity.  Lengths in
kpc and velocities in km/s for the example's units (kpc, 1e10 Msun, km/s).  With --plot: these against time.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

RINGS = ((2.0, 5.0), (5.0, 10.0))
Q_RING = (7.5, 9.5)


def main(argv=None) -> int:
    from eunha.config import load_parameters
    from eunha.constants import gravitational_constant
    from eunha.ics.disc_galaxy import circular_velocity_sq, epicyclic
    from eunha.io.snapshot import read_snapshot
    from eunha.problems.disc_galaxy import disc_model

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("output_dir")
    ap.add_argument("--plot", default=None)
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    params = load_parameters(out / "used_parameters.yml")
    model = disc_model(params)
    G = gravitational_constant(params)
    rows = []
    for snap in sorted(out.glob("snapshot_*.hdf5")):
        s = read_snapshot(snap)
        t = float(s["header"]["Time"])
        st, gs = s["PartType4"], s["PartType0"]
        x, v = np.asarray(st["Coordinates"]), np.asarray(st["Velocities"])
        r = np.hypot(x[:, 0], x[:, 1])
        xg, vg = np.asarray(gs["Coordinates"]), np.asarray(gs["Velocities"])
        rg = np.hypot(xg[:, 0], xg[:, 1])
        row = {"t": t, "R_half": float(np.median(r))}
        for lo, hi in RINGS:
            row[f"z_star_{lo:g}-{hi:g}"] = float(np.median(np.abs(x[(r > lo) & (r < hi), 2])))
            row[f"z_gas_{lo:g}-{hi:g}"] = float(np.median(np.abs(xg[(rg > lo) & (rg < hi), 2])))
        ring = (r > Q_RING[0]) & (r < Q_RING[1])
        v_r = (x[ring, 0] * v[ring, 0] + x[ring, 1] * v[ring, 1]) / r[ring]
        area = math.pi * (Q_RING[1] ** 2 - Q_RING[0] ** 2)
        sigma_star = float(np.sum(np.asarray(st["Masses"])[ring])) / area
        kappa = math.sqrt(float(epicyclic(model, np.array([np.mean(Q_RING)]))[2][0]))
        row["sigma_R"] = float(np.std(v_r))
        row["Q"] = row["sigma_R"] * kappa / (3.36 * G * sigma_star)
        sel = (rg > 5.0) & (rg < 10.0)
        v_phi = (xg[sel, 0] * vg[sel, 1] - xg[sel, 1] * vg[sel, 0]) / rg[sel]
        row["vphi_gas/vc"] = float(np.mean(v_phi / np.sqrt(circular_velocity_sq(model, rg[sel]))))
        rows.append(row)
    if not rows:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    keys = list(rows[0])
    print(" ".join(f"{k:>13s}" for k in keys))
    for row in rows:
        print(" ".join(f"{row[k]:13.4f}" for k in keys))
    first, last = rows[0], rows[-1]
    print("change from the first to the last snapshot: " + ", ".join(
        f"{k} {100 * (last[k] / first[k] - 1):+.1f}%" for k in keys[1:]))
    if args.plot:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
        t = [row["t"] * 977.8 for row in rows]  # Myr for the example's time unit
        for k in keys[2:6]:
            axes[0].plot(t, [row[k] for row in rows], "o-", label=k)
        axes[0].set_ylabel("median |z| [kpc]")
        axes[1].plot(t, [row["Q"] for row in rows], "o-", label="Q (7.5-9.5 kpc)")
        axes[1].plot(t, [row["R_half"] / first["R_half"] for row in rows], "s-", label="R_half / R_half(0)")
        axes[2].plot(t, [row["vphi_gas/vc"] for row in rows], "o-", label="gas <v_phi> / v_c (5-10 kpc)")
        for ax in axes:
            ax.set_xlabel("t [Myr]")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=110)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
