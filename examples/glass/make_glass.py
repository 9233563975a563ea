"""Make a glass pre-IC and the figure docs/figures/glass_power.png (P(k)/shot noise of the glass and of its
random start).

    python examples/glass/make_glass.py [--n 32] [--seed 42] [--output output/glass_32.hdf5]
                                        [--figure docs/figures/glass_power.png] [--from-file GLASS]

Equivalent to ``eunha glass OUTPUT --particles-per-side N --plot PNG``, plus a printed summary (steps, wall
time, P/P_shot in the lowest bins, nearest-neighbour distances, an isotropy check) used for
examples/glass/README.md.  ``--from-file`` redraws the figure and the numbers from an existing glass file
(steps and wall time then come from its attributes).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import h5py
import numpy as np
from scipy.spatial import cKDTree

from eunha.analysis.power_spectrum import density_contrast_k
from eunha.ics.glass import make_glass, plot_glass_power, poisson_positions, read_glass, write_glass

ROOT = Path(__file__).resolve().parents[2]


def nearest_neighbours(pos: np.ndarray) -> tuple[float, float, float]:
    """Min, mean and std/mean of the nearest-neighbour distance in mean spacings (periodic unit box)."""
    d, _ = cKDTree(pos, boxsize=1.0).query(pos, 2)
    d = d[:, 1] * pos.shape[0] ** (1.0 / 3.0)
    return float(d.min()), float(d.mean()), float(d.std() / d.mean())


def axis_to_diagonal(pos: np.ndarray, n_grid: int, shells) -> list[tuple[int, int, float]]:
    """Isotropy: mean |delta_k|^2 of the modes within 15 deg of a box axis over that of the modes within
    15 deg of a body diagonal, in shells ``lo <= |k|/k_f < hi`` (a lattice or a mesh imprint shows as a
    ratio far from 1; the scatter of a random field is ~1/sqrt(n_modes))."""
    dk = density_contrast_k(pos, 1.0, n_grid)
    p = dk.real**2 + dk.imag**2
    nf = np.fft.fftfreq(n_grid, d=1.0 / n_grid)
    nh = np.arange(n_grid // 2 + 1, dtype=np.float64)
    kv = np.stack(np.broadcast_arrays(nf[:, None, None], nf[None, :, None], nh[None, None, :]), axis=-1)
    km = np.sqrt((kv**2).sum(-1))
    km[0, 0, 0] = 1.0
    cos_axis = np.abs(kv).max(-1) / km
    cos_diag = np.abs(kv).sum(-1) / (np.sqrt(3.0) * km)
    c15 = np.cos(np.radians(15.0))
    out = []
    for lo, hi in shells:
        shell = (km >= lo) & (km < hi)
        ax, dg = shell & (cos_axis > c15), shell & (cos_diag > c15)
        out.append((lo, hi, float(p[ax].mean() / p[dg].mean())))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=32, help="particles per side")
    ap.add_argument("--seed", type=int, default=42)
    ap.add_argument("--max-steps", type=int, default=500)
    ap.add_argument("--output", default=str(ROOT / "output" / "glass_32.hdf5"))
    ap.add_argument("--figure", default=str(ROOT / "docs" / "figures" / "glass_power.png"))
    ap.add_argument("--from-file", default=None, help="use this glass file instead of relaxing a new one")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")

    if args.from_file:
        glass = read_glass(args.from_file)
        with h5py.File(args.from_file, "r") as f:
            seed, steps = int(f.attrs["Seed"]), int(f.attrs["Steps"])
            wall, residual = float(f.attrs.get("WallTime", np.nan)), float(f.attrs.get("FinalResidual", np.nan))
        n = round(glass.shape[0] ** (1.0 / 3.0))
    else:
        seed, n = args.seed, args.n
        t0 = time.perf_counter()
        res = make_glass(n, seed, max_steps=args.max_steps)
        wall = time.perf_counter() - t0
        steps, residual = res["steps"], float(res["residual"][-1])
        Path(args.output).parent.mkdir(parents=True, exist_ok=True)
        write_glass(args.output, res["positions"], {"Seed": seed, "Steps": steps, "WallTime": wall,
                                                    "FinalResidual": residual})
        glass = read_glass(args.output)
    start = poisson_positions(n, seed)
    spectra = plot_glass_power(args.figure, glass, start,
                               title=f"glass of {n}$^3$ particles ({steps} steps) vs its random start")

    print(f"N = {n}^3, seed {seed}: {steps} steps, final rms move {residual:.3e} d, wall time {wall:.1f} s")
    for name in ("poisson", "glass"):
        r = spectra[name]
        ratio = r["P"] / r["shot_noise"]
        kk = r["k"] / r["k_fundamental"]
        print(f"{name:8s} P/P_shot at k/k_f = " + ", ".join(f"{k:.2f}: {v:.2e}" for k, v in zip(kk[:4], ratio[:4])))
        print(f"{name:8s} P/P_shot at the particle Nyquist frequency pi/d: "
              f"{np.interp(np.pi * n, r['k'], ratio):.2e}, at 2 pi/d: {np.interp(2 * np.pi * n, r['k'], ratio):.2f}, "
              f"maximum {ratio.max():.2f} at k = {r['k'][np.argmax(ratio)] / (2 * np.pi * n):.2f} (2 pi/d)")
    for name, pos in (("poisson", start), ("glass", glass)):
        mn, mean, spread = nearest_neighbours(pos)
        print(f"{name:8s} nearest neighbour: min {mn:.3f} d, mean {mean:.3f} d, std/mean {spread:.3f}")
    shells = [(n // 8, n // 4), (n // 4, n // 2), (n // 2, 3 * n // 4), (3 * n // 4, n), (n, 5 * n // 4)]
    for name, pos in (("poisson", start), ("glass", glass)):
        iso = axis_to_diagonal(pos, 4 * n, shells)
        print(f"{name:8s} P(axis)/P(diagonal) in shells |k|/k_f: "
              + ", ".join(f"[{lo},{hi}): {v:.3f}" for lo, hi, v in iso))
    print(f"figure {args.figure}")


if __name__ == "__main__":
    main()
