"""Structure of a disc run against its initial state: python examples/disc/check.py OUTPUT_DIR [--plot PNG]

For every snapshot: the stars' median radius, the median height |z| of stars and gas in the rings 2-5 kpc and
5-10 kpc, the stars' radial dispersion and Toomre Q at 7.5-9.5 kpc (kappa from the model's rotation curve,
eunha.ics.disc_galaxy), and the gas's mean rotation at 5-10 kpc over the model's circular velocity.  Lengths in
kpc and velocities in km/s for the example's units (kpc, 1e10 Msun, km/s).  With --plot: these against time.
Also the total angular momentum L_z of the disc (the external potentials are axisymmetric about z, so it is
conserved) and, for the first and last snapshots, the profiles Q(R) and the mean rotation v_phi(R) of stars and
gas in 1 kpc rings against the model's circular velocity (--profiles PNG draws them).
"""

from __future__ import annotations

import argparse
import itertools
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
    ap.add_argument("--profiles", default=None, help="figure of Q(R) and v_phi(R), first and last snapshot")
    args = ap.parse_args(argv)
    out = Path(args.output_dir)
    params = load_parameters(out / "used_parameters.yml")
    model = disc_model(params)
    G = gravitational_constant(params)
    rows, profiles = [], []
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
        m_st, m_gs = np.asarray(st["Masses"]), np.asarray(gs["Masses"])
        row["L_z"] = float(np.sum(m_st * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]))
                           + np.sum(m_gs * (xg[:, 0] * vg[:, 1] - xg[:, 1] * vg[:, 0])))
        rows.append(row)
        profiles.append((t, _profiles(model, G, x, v, m_st, xg, vg)))
    if not rows:
        print(f"no snapshots in {out}", file=sys.stderr)
        return 1
    keys = list(rows[0])
    print(" ".join(f"{k:>13s}" for k in keys))
    for row in rows:
        print(" ".join(f"{row[k]:13.4f}" for k in keys))
    first, last = rows[0], rows[-1]
    print("change from the first to the last snapshot: " + ", ".join(
        f"{k} {100 * (last[k] / first[k] - 1):+.1f}%" for k in keys[1:] if k != "L_z")
        + f", L_z {last['L_z'] / first['L_z'] - 1:+.2e}")
    (t0, p0), (t1, p1) = profiles[0], profiles[-1]
    print(f"profiles at t = {t0:.4g} and {t1:.4g} (R: ring centre, kpc; v in km/s):")
    print(f"{'R':>5s} {'Q_0':>6s} {'Q_1':>6s} {'vphi*_0/vc':>11s} {'vphi*_1/vc':>11s} {'vphig_0/vc':>11s} "
          f"{'vphig_1/vc':>11s}")
    for k, R in enumerate(p0["R"]):
        print(f"{R:5.1f} {p0['Q'][k]:6.2f} {p1['Q'][k]:6.2f} {p0['vphi_star'][k] / p0['vc'][k]:11.3f} "
              f"{p1['vphi_star'][k] / p1['vc'][k]:11.3f} {p0['vphi_gas'][k] / p0['vc'][k]:11.3f} "
              f"{p1['vphi_gas'][k] / p1['vc'][k]:11.3f}")
    if args.profiles:
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for (tt, p), ls in (((t0, p0), "-"), ((t1, p1), "--")):
            axes[0].plot(p["R"], p["Q"], ls, color="C0", label=f"t = {tt * 977.8:.0f} Myr")
            axes[1].plot(p["R"], p["vphi_star"], ls, color="C0", label=f"stars, {tt * 977.8:.0f} Myr")
            axes[1].plot(p["R"], p["vphi_gas"], ls, color="C3", label=f"gas, {tt * 977.8:.0f} Myr")
        axes[1].plot(p0["R"], p0["vc"], "k:", label="model v_c")
        axes[0].set_ylabel("stellar Toomre Q")
        axes[1].set_ylabel("<v_phi> [km/s]")
        for ax in axes:
            ax.set_xlabel("R [kpc]")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.profiles, dpi=110)
        print(f"wrote {args.profiles}")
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


PROFILE_EDGES = np.arange(1.0, 16.0, 1.0)  # kpc


def _profiles(model, G, x, v, m, xg, vg, edges=PROFILE_EDGES):
    """Stellar Q(R) = sigma_R kappa / (3.36 G Sigma) and mean v_phi(R) of stars and gas in rings; model v_c."""
    from eunha.ics.disc_galaxy import circular_velocity_sq, epicyclic

    R = np.hypot(x[:, 0], x[:, 1])
    Rg = np.hypot(xg[:, 0], xg[:, 1])
    vr = (x[:, 0] * v[:, 0] + x[:, 1] * v[:, 1]) / R
    vp = (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) / R
    vpg = (xg[:, 0] * vg[:, 1] - xg[:, 1] * vg[:, 0]) / Rg
    mid = 0.5 * (edges[1:] + edges[:-1])
    kappa = np.sqrt(epicyclic(model, mid)[2])
    out = {"R": mid, "Q": [], "vphi_star": [], "vphi_gas": [], "vc": np.sqrt(circular_velocity_sq(model, mid))}
    for k, (lo, hi) in enumerate(itertools.pairwise(edges)):
        s, g = (R >= lo) & (R < hi), (Rg >= lo) & (Rg < hi)
        sigma = float(np.sum(m[s])) / (math.pi * (hi * hi - lo * lo))
        out["Q"].append(float(np.std(vr[s])) * kappa[k] / (3.36 * G * sigma) if s.any() else math.nan)
        out["vphi_star"].append(float(np.mean(vp[s])) if s.any() else math.nan)
        out["vphi_gas"].append(float(np.mean(vpg[g])) if g.any() else math.nan)
    return {k: np.asarray(val) for k, val in out.items()}


if __name__ == "__main__":
    sys.exit(main())
