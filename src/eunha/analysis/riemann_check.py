"""Comparison of 1D shock-tube snapshots with the exact Riemann solution (paper section 6.1, Figure 2).

Error measure (the one the project's issue states): over the particles in the window
``0.3 L < x < 0.7 L`` (0.6 < x < 1.4 for the L = 2 box), the relative L1 errors

    L1(rho) = mean|rho - rho_exact| / mean|rho_exact|,      likewise for P,
    L1(v)   = mean|v - v_exact| / max|v_exact|              (velocity may vanish).

The exact solution is the periodic double Riemann problem of :mod:`eunha.analysis.riemann_exact`
(discontinuities at x = L/2 and x = 0 == L).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.snapshot import read_snapshot
from .riemann_exact import periodic_double_riemann

__all__ = ["riemann_errors", "plot_riemann", "WINDOW"]

#: comparison window as fractions of the box length (0.6 < x < 1.4 for L = 2)
WINDOW = (0.3, 0.7)


def _load(snapshot: str | Path):
    snap = read_snapshot(snapshot)
    gas = snap["PartType0"]
    x = gas["Coordinates"][:, 0]
    order = np.argsort(x)
    return (snap["header"]["Time"], x[order], gas["Density"][order], gas["Velocities"][order, 0],
            gas["Pressure"][order])


def riemann_errors(snapshot, left, right, gamma: float, box: float) -> dict[str, float]:
    """Relative L1 errors of density, velocity and pressure of one snapshot (see module docstring).

    ``left``/``right`` are (rho, P, v) tuples.
    """
    t, x, rho, v, p = _load(snapshot)
    lo, hi = WINDOW[0] * box, WINDOW[1] * box
    sel = (x > lo) & (x < hi)
    rho_e, v_e, p_e = periodic_double_riemann(x[sel], t, left, right, gamma, x_disc=(0.0, 0.5 * box), box=box)
    vmax = np.max(np.abs(v_e))
    return {
        "time": float(t),
        "n_window": int(sel.sum()),
        "L1_rho": float(np.mean(np.abs(rho[sel] - rho_e)) / np.mean(np.abs(rho_e))),
        "L1_v": float(np.mean(np.abs(v[sel] - v_e)) / vmax) if vmax > 0 else float(np.mean(np.abs(v[sel]))),
        "L1_P": float(np.mean(np.abs(p[sel] - p_e)) / np.mean(np.abs(p_e))),
    }


def plot_riemann(snapshots, left, right, gamma: float, box: float, path, title: str = "") -> Path:
    """The paper's Figure 2 for one problem: density, velocity, pressure vs x (dots) over the exact line.

    One column per snapshot in ``snapshots``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    snapshots = list(snapshots)
    fig, axes = plt.subplots(3, len(snapshots), figsize=(4.2 * len(snapshots), 8), squeeze=False, sharex=True)
    lo, hi = WINDOW[0] * box, WINDOW[1] * box
    xe = np.linspace(lo, hi, 4001)
    for col, snap in enumerate(snapshots):
        t, x, rho, v, p = _load(snap)
        sel = (x > lo) & (x < hi)
        exact = periodic_double_riemann(xe, t, left, right, gamma, x_disc=(0.0, 0.5 * box), box=box)
        errs = riemann_errors(snap, left, right, gamma, box)
        for row, (q, qe, name) in enumerate(zip((rho, v, p), exact, ("density", "velocity", "pressure"))):
            ax = axes[row, col]
            ax.plot(x[sel], q[sel], ".", ms=2.5, color="tab:blue", label="eunha SPH")
            ax.plot(xe, qe, "-", lw=1.0, color="tab:red", label="exact")
            ax.set_ylabel(name)
            if row == 0:
                ax.set_title(f"{title} t = {t:g}\nL1: rho {errs['L1_rho']:.4f}, v {errs['L1_v']:.4f}, "
                             f"P {errs['L1_P']:.4f}", fontsize=9)
                ax.legend(fontsize=8, loc="best")
        axes[-1, col].set_xlabel("x")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
