"""Benchmark of the entropy-SPH density and force loops (eunha.hydro.entropy_sph).

Problem: a 3D periodic lattice of n^3 gas particles (unit box), each particle displaced by a
uniform random jitter of +-0.1 lattice spacings, random velocities of 0.1 c (so about half the
pairs are approaching and the viscosity branch is exercised), uniform entropy.
Neighbour lists are built with scipy's cKDTree (timed separately, not part of the loop figures):
density lists are exact kNN with N_ngb neighbours (self included; h = distance to the N_ngb-th);
force lists hold all j with r_ij < max(h_i, h_j).

For each (n, N_ngb, threads) the density loop and the force loop are timed separately, the first
call (JIT compilation / cache load) excluded; the table gives the best of ``--reps`` calls and the
particle updates per second per core = n^3 / (t * threads).

Usage::

    python benchmarks/sph.py                      # 32^3 and 64^3, N_ngb 32 and 64, 1 and 2 threads
    python benchmarks/sph.py --sizes 32 --reps 3
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

from eunha.hydro.entropy_sph import sph_density, sph_forces

GAMMA = 5.0 / 3.0


def jittered_lattice(n1: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = (np.arange(n1) + 0.5) / n1
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    pos += rng.uniform(-0.1, 0.1, pos.shape) / n1
    return np.mod(pos, 1.0)


def build_lists(pos: np.ndarray, k: int, workers: int, chunk: int = 65536):
    """kNN density lists and CSR force lists (r_ij < max(h_i, h_j)) from cKDTree."""
    tree = cKDTree(pos, boxsize=1.0)
    d, idx = tree.query(pos, k=k, workers=workers)
    h = d[:, -1].copy()
    idx = idx.astype(np.int64)
    hmax = h.max()
    n = len(pos)
    counts = np.empty(n, np.int64)
    pieces = []
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        k2 = int(1.4 * k) + 4
        while True:
            d2, j2 = tree.query(pos[s:e], k=min(k2, n), workers=workers)
            if d2[:, -1].min() >= hmax or k2 >= n:  # every j with r < hmax is in the list
                break
            k2 = int(1.3 * k2) + 1
        keep = d2 < np.maximum(h[s:e, None], h[j2])
        counts[s:e] = keep.sum(axis=1)
        pieces.append(j2[keep].astype(np.int64))
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    return h, idx, offsets, np.concatenate(pieces)


def best_time(fn, reps: int) -> float:
    fn()  # first call: JIT compilation or cache load, excluded
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--ngb", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    threads = [t for t in args.threads if t <= numba.config.NUMBA_NUM_THREADS]
    old_threads = numba.get_num_threads()
    box = np.ones(3)
    rows = []
    for n1 in args.sizes:
        pos = jittered_lattice(n1)
        n = len(pos)
        rng = np.random.default_rng(2)
        mass = np.full(n, 1.0 / n)
        entropy = np.ones(n)
        c0 = np.sqrt(GAMMA)  # sound speed for A = 1, rho = 1
        vel = 0.1 * c0 * rng.normal(size=(n, 3))
        targets = np.arange(n, dtype=np.int64)
        for k in args.ngb:
            t0 = time.perf_counter()
            h, idx, offsets, nb = build_lists(pos, k, workers=max(threads))
            t_lists = time.perf_counter() - t0
            pairs = (offsets[-1] - n) / n
            dens = {}

            def run_density():
                dens.update(sph_density(pos, vel, mass, h, targets, idx, ndim=3, box=box,
                                        periodic=True))

            def run_forces():
                sph_forces(pos, vel, mass, h, dens["rho"], entropy, dens["f_gradh"], np.ones(n),
                           targets, offsets, nb, ndim=3, box=box, periodic=True, gamma=GAMMA)

            for nt in threads:
                numba.set_num_threads(nt)
                t_d = best_time(run_density, args.reps)
                t_f = best_time(run_forces, args.reps)
                rows.append((n1, k, nt, pairs, t_lists, t_d, n / t_d / nt, t_f, n / t_f / nt))
    numba.set_num_threads(old_threads)

    print("entropy-SPH loops, 3D periodic jittered lattice, cubic spline; best of", args.reps)
    print("  (lists = cKDTree kNN + force CSR build, all threads; not in the loop figures)")
    hdr = (f"{'N':>8} {'N_ngb':>5} {'thr':>3} {'pairs/i':>7} {'lists s':>7} "
           f"{'dens s':>8} {'dens upd/s/core':>15} {'force s':>8} {'force upd/s/core':>16}")
    print(hdr)
    print("-" * len(hdr))
    for n1, k, nt, pairs, tl, td, ud, tf, uf in rows:
        print(f"{n1**3:>8d} {k:>5d} {nt:>3d} {pairs:>7.1f} {tl:>7.2f} "
              f"{td:>8.4f} {ud:>15.3e} {tf:>8.4f} {uf:>16.3e}")


if __name__ == "__main__":
    main()
