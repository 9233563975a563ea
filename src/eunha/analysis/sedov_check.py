"""Comparison of Sedov-blast snapshots with the Sedov-Taylor solution (paper section 6.3, Figure 4).

Radial profiles about the blast centre (the box centre) in ``n_bins`` equal-width bins out to ``r_max``:
mean density, specific internal energy and pressure of the particles in each bin.  Measures:

* shock radius = the centre of the bin with the largest mean density (the "density peak of the binned profile"),
  compared with R = xi0 (E t^2 / rho0)^(1/5);
* L1 error of the binned density inside 1.2 R: sum_bins |rho_bin - rho_exact,bin| / sum_bins rho_exact,bin, with
  the exact profile averaged over each bin with volume weighting (r^2 dr);
* the peak binned density against the analytic post-shock density rho0 (gamma+1)/(gamma-1).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.snapshot import read_snapshot
from .sedov import sedov_profile, sedov_shock_radius

__all__ = ["radial_profiles", "sedov_metrics", "plot_sedov"]


def radial_profiles(snapshot, n_bins: int = 64, r_max: float | None = None, centre=None):
    """Binned radial profiles of one snapshot: dict(r, rho, u, P, count, t, box, gamma-less raw arrays)."""
    snap = read_snapshot(snapshot)
    gas = snap["PartType0"]
    box = np.atleast_1d(snap["header"]["BoxSizeVector"] if "BoxSizeVector" in snap["header"]
                        else snap["header"]["BoxSize"]).astype(float)
    if box.size == 1:
        box = np.repeat(box, 3)
    c = 0.5 * box if centre is None else np.asarray(centre)
    d = gas["Coordinates"] - c
    d -= box * np.round(d / box)
    r = np.sqrt(np.sum(d * d, axis=1))
    if r_max is None:
        r_max = 0.5 * float(box.min())
    edges = np.linspace(0.0, r_max, n_bins + 1)
    which = np.digitize(r, edges) - 1
    ok = (which >= 0) & (which < n_bins)
    count = np.bincount(which[ok], minlength=n_bins).astype(float)

    def mean(q):
        s = np.bincount(which[ok], weights=q[ok], minlength=n_bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, s / count, np.nan)

    return {
        "t": float(snap["header"]["Time"]),
        "edges": edges,
        "r": 0.5 * (edges[1:] + edges[:-1]),
        "rho": mean(gas["Density"]),
        "u": mean(gas["InternalEnergy"]),
        "P": mean(gas["Pressure"]),
        "count": count,
        "particles": (r, gas["Density"], gas["InternalEnergy"], gas["Pressure"]),
    }


def _exact_binned(edges, t, E, rho0, gamma, samples: int = 64):
    """Volume-weighted bin averages of the exact (rho, u, P)."""
    out = np.zeros((3, len(edges) - 1))
    for b in range(len(edges) - 1):
        r = np.linspace(edges[b], edges[b + 1], samples + 1)[1:] - 0.5 * (edges[b + 1] - edges[b]) / samples
        w = r**2
        rho, v, p = sedov_profile(r, t, E, rho0, gamma, 3)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(rho > 0, p / ((gamma - 1.0) * np.maximum(rho, 1e-300)), 0.0)
        out[0, b] = np.sum(rho * w) / np.sum(w)
        out[1, b] = np.sum(rho * u * w) / max(np.sum(rho * w), 1e-300)  # mass-weighted u
        out[2, b] = np.sum(p * w) / np.sum(w)
    return out


def sedov_metrics(snapshot, E: float, rho0: float, gamma: float, n_bins: int = 64) -> dict:
    """Shock radius error, binned-density L1 inside 1.2 R, and peak density of one snapshot."""
    prof = radial_profiles(snapshot, n_bins)
    t = prof["t"]
    R = sedov_shock_radius(t, E, rho0, gamma, 3)
    i_peak = int(np.nanargmax(prof["rho"]))
    r_peak = float(prof["r"][i_peak])
    exact = _exact_binned(prof["edges"], t, E, rho0, gamma)
    inside = (prof["r"] < 1.2 * R) & np.isfinite(prof["rho"])
    l1 = float(np.sum(np.abs(prof["rho"][inside] - exact[0][inside])) / np.sum(exact[0][inside]))
    return {
        "time": t,
        "R_exact": R,
        "R_peak": r_peak,
        "shock_radius_error": (r_peak - R) / R,
        "L1_rho_inside_1.2R": l1,
        "rho_peak": float(prof["rho"][i_peak]),
        "rho_peak_exact": rho0 * (gamma + 1.0) / (gamma - 1.0),
        "bin_width": float(prof["edges"][1]),
    }


def plot_sedov(snapshots: dict, E: float, rho0: float, gamma: float, path, n_bins: int = 64) -> Path:
    """Figure 4 of the paper: density, internal energy (temperature) and pressure vs r, particles as dots,
    binned profiles as lines with markers, the exact solution as a black line.  ``snapshots`` maps a label to a
    snapshot path (several runs may be overlaid, e.g. with and without the limiter)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(6.5, 9), sharex=True)
    colors = ["tab:red", "tab:blue", "tab:green", "tab:purple"]
    t = None
    for (label, snap), col in zip(snapshots.items(), colors):
        prof = radial_profiles(snap, n_bins)
        t = prof["t"]
        r, rho, u, p = prof["particles"]
        sub = slice(None, None, max(1, len(r) // 20000))
        m = sedov_metrics(snap, E, rho0, gamma, n_bins)
        for ax, q, qb in zip(axes, (rho, u, p), (prof["rho"], prof["u"], prof["P"])):
            ax.plot(r[sub], q[sub], ".", ms=0.6, color=col, alpha=0.25)
            ax.plot(prof["r"], qb, "o-", ms=2.5, lw=1, color=col,
                    label=f"{label}: R_peak err {m['shock_radius_error']:+.1%}, L1 {m['L1_rho_inside_1.2R']:.3f}")
    rr = np.linspace(1e-4, 0.5, 2000)
    rho_e, v_e, p_e = sedov_profile(rr, t, E, rho0, gamma, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        u_e = p_e / ((gamma - 1.0) * rho_e)
    for ax, q, name in zip(axes, (rho_e, u_e, p_e), ("density", "internal energy", "pressure")):
        ax.plot(rr, q, "k-", lw=1.2, label="Sedov-Taylor" if name == "density" else None)
        ax.set_ylabel(name)
    axes[1].set_yscale("log")
    # outliers (e.g. a run without the limiter) must not squash the comparison with the exact curve
    axes[0].set_ylim(0.0, 1.4 * np.nanmax(rho_e))
    axes[2].set_ylim(0.0, 2.0 * np.nanmax(p_e))
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"Sedov blast, t = {t:g}")
    axes[-1].set_xlabel("r")
    axes[-1].set_xlim(0, 0.5)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
