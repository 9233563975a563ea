"""Kelvin-Helmholtz diagnostics (paper section 6.2; McNally, Lyra & Passy 2012, ApJS 201, 18, section 3).

Mode amplitude (McNally et al. 2012, eqs. 10-13), with box coordinates X = x / L_x, Y = y / L_y and the particle
volume V_i = m_i / rho_i (SPH density) in place of their cell area dx dy:

    e_i = exp(-4 pi |Y_i - 1/4|)          for Y_i <  1/2,
          exp(-4 pi |(1 - Y_i) - 1/4|)    for Y_i >= 1/2,
    s_i = v_y,i V_i sin(4 pi X_i) e_i,   c_i = v_y,i V_i cos(4 pi X_i) e_i,   d_i = V_i e_i,
    M   = 2 sqrt[ (sum s_i / sum d_i)^2 + (sum c_i / sum d_i)^2 ],

the amplitude of the y-velocity's wavelength-1/2 mode near the two interfaces (velocity units; for the seed
v_y = A sin(4 pi x) of McNally's set-up M = A exactly; for the paper's eq. 35, :func:`analytic_initial_amplitude`).
McNally's reference (Pencil code, 4096^2) reaches M ~ 0.2 only in their non-linear phase; the quantity compared
in the literature is M(t) up to t = 1.5-2.

Mixing: the mass fraction of gas whose SPH density lies strictly between 1.1 and 1.9 times the light gas's
density (McNally's set-up: 1.1 < rho < 1.9; the paper's: 1.1 < rho / rho_c < 1.9).  McNally's smooth initial
profile already holds some such gas (the initial fraction is printed with the rest).

Density maps: the particles coloured by SPH density (a scatter plot with one marker per mean spacing; in 3D the
particles of the slab |z - L_z/2| < 1.5 mean spacings).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.snapshot import read_snapshot

__all__ = [
    "analytic_initial_amplitude",
    "kh_metrics",
    "load",
    "mixing_fraction",
    "mode_amplitude",
    "plot_amplitude",
    "plot_maps",
]

#: the mixed gas: densities strictly between these multiples of the light gas's density
MIXING_RANGE = (1.1, 1.9)


def load(snapshot) -> dict:
    """Time, box, positions, velocities, masses and SPH densities of a snapshot's gas."""
    snap = read_snapshot(snapshot)
    gas = snap["PartType0"]
    hdr = snap["header"]
    box = np.broadcast_to(np.asarray(hdr.get("BoxSizeVector", hdr["BoxSize"]), dtype=np.float64), (3,)).copy()
    return {"time": float(hdr["Time"]), "box": box, "dimension": int(hdr.get("Dimension", 3)),
            "pos": np.asarray(gas["Coordinates"]), "vel": np.asarray(gas["Velocities"]),
            "mass": np.asarray(gas["Masses"]), "rho": np.asarray(gas["Density"])}


def mode_amplitude(pos, vel, mass, rho, box) -> float:
    """McNally et al.'s M (module docstring), in the units of ``vel``."""
    X = np.mod(pos[:, 0] / box[0], 1.0)
    Y = np.mod(pos[:, 1] / box[1], 1.0)
    V = mass / rho
    Yf = np.where(Y < 0.5, Y, 1.0 - Y)
    d = V * np.exp(-4.0 * np.pi * np.abs(Yf - 0.25))
    s = np.sum(vel[:, 1] * np.sin(4.0 * np.pi * X) * d)
    c = np.sum(vel[:, 1] * np.cos(4.0 * np.pi * X) * d)
    D = np.sum(d)
    return float(2.0 * math.hypot(s / D, c / D))


def mixing_fraction(mass, rho, rho_light: float, lo: float = MIXING_RANGE[0], hi: float = MIXING_RANGE[1]) -> float:
    """Mass fraction with lo < rho / rho_light < hi."""
    r = rho / rho_light
    sel = (r > lo) & (r < hi)
    return float(np.sum(mass[sel]) / np.sum(mass))


def analytic_initial_amplitude(setup: str, seed: float, sigma: float | None = None) -> float:
    """M of the continuous initial velocity field: ``seed`` for McNally's v_y = seed sin(4 pi x); for the paper's
    eq. 35, v_y = seed sin(4 pi X) [G(Y - 1/4) + G(Y - 3/4)], M = seed int g e / int e over 0 <= Y < 1/2 (the
    y-weights e of the module docstring; quadrature converged to 1e-10)."""
    if setup == "mcnally":
        return float(seed)
    Y = (np.arange(200_000) + 0.5) / 400_000.0
    e = np.exp(-4.0 * np.pi * np.abs(Y - 0.25))
    g = np.exp(-((Y - 0.25) ** 2) / (2 * sigma**2)) + np.exp(-((Y - 0.75) ** 2) / (2 * sigma**2))
    return float(seed * np.sum(g * e) / np.sum(e))


def kh_metrics(snapshot, rho_light: float) -> dict:
    """``{"time", "M", "mixing", "n"}`` of one snapshot."""
    s = load(snapshot)
    return {"time": s["time"], "M": mode_amplitude(s["pos"], s["vel"], s["mass"], s["rho"], s["box"]),
            "mixing": mixing_fraction(s["mass"], s["rho"], rho_light), "n": len(s["mass"])}


def _slab(s: dict):
    pos, rho, box = s["pos"], s["rho"], s["box"]
    n = len(rho)
    if s["dimension"] == 3 and np.ptp(pos[:, 2]) > 0:
        spacing = (box[0] * box[1] * box[2] / n) ** (1.0 / 3.0)
        sel = np.abs(pos[:, 2] - 0.5 * box[2]) < 1.5 * spacing
        pos, rho = pos[sel], rho[sel]
        n2 = max(1, sel.sum())
    else:
        n2 = n
    spacing2 = math.sqrt(box[0] * box[1] / n2)
    return pos, rho, spacing2


def plot_maps(snapshots, path, rho_light: float, title: str = "", time_unit: float = 1.0,
              time_label: str = "t", vmin: float = 0.9, vmax: float = 2.1) -> Path:
    """Density maps of ``snapshots`` side by side (density / rho_light), written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    snaps = [load(p) for p in snapshots]
    fig, axes = plt.subplots(1, len(snaps), figsize=(2.9 * len(snaps) + 1.0, 3.3), squeeze=False,
                             layout="constrained")
    im = None
    for ax, s in zip(axes[0], snaps):
        pos, rho, spacing = _slab(s)
        # one marker per mean spacing (in points: the axes are ~2.9 inches for L_x)
        size = (spacing / s["box"][0] * 2.9 * 72) ** 2 * 2.0
        im = ax.scatter(pos[:, 0] / s["box"][0], pos[:, 1] / s["box"][1], c=rho / rho_light, s=size,
                        marker="s", linewidths=0, cmap="viridis", vmin=vmin, vmax=vmax, rasterized=True)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_title(f"{time_label} = {s['time'] / time_unit:.3g}", fontsize=10)
        ax.set_xticks([0, 0.5, 1])
        ax.set_yticks([0, 0.5, 1])
    fig.colorbar(im, ax=axes[0].tolist(), label=r"$\rho/\rho_1$", shrink=0.85)
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_amplitude(series: dict, path, time_unit: float = 1.0, time_label: str = "t",
                   reference: dict | None = None) -> Path:
    """M(t) of several runs (``{label: (times, M)}``) on a log axis; ``reference``: ``{label: (t, M)}`` points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for label, (t, m) in series.items():
        ax.semilogy(np.asarray(t) / time_unit, m, "-o", ms=3, label=label)
    for label, (t, m) in (reference or {}).items():
        ax.semilogy(np.asarray(t) / time_unit, m, "k^", ms=5, mfc="none", label=label)
    ax.set_xlabel(time_label)
    ax.set_ylabel("mode amplitude M")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
