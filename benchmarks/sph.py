"""Benchmark of one SPH hydro step: tree, neighbour search, density and force loops.

Problem: a 3D periodic lattice of n^3 gas particles (unit box), each particle displaced by a
uniform random jitter of +-0.1 lattice spacings, random velocities of 0.1 c (so about half the
pairs are approaching and the viscosity branch is exercised), uniform entropy.

The neighbour lists come from :mod:`eunha.tree`, as in a run (``eunha.hydro.solver``):
``build_tree`` (periodic), ``knn`` with N_ngb neighbours (self included; h = distance to the
N_ngb-th) for the density loop, and ``neighbours_within(symmetric=True)`` (all j with
r_ij < max(h_i, h_j)) for the force loop.  The same lists built with scipy's cKDTree (kNN query plus
an over-sized second query filtered to r_ij < max(h_i, h_j), ``workers`` = threads) are the baseline
column; every row checks that both give the same h and the same number of pairs.

For each (n, N_ngb, threads) every phase is timed separately: best of ``--reps`` calls after a
first, untimed call (JIT compilation / cache load).  Rates are particle updates per second per
core, n^3 / (t * threads); the "step" column is the sum of the five phases.  The cKDTree lists are
timed once (no JIT involved) and compared with build + kNN + neighbours_within ("ratio" = cKDTree
time / eunha time).  The machine's load average is printed: on a shared machine the numbers are
noisy, the 2-thread ones most of all.

Usage::

    python benchmarks/sph.py                      # 32^3 and 64^3, N_ngb 32 and 64, 1 and 2 threads
    python benchmarks/sph.py --sizes 32 --reps 3
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

from eunha.hydro.entropy_sph import sph_density, sph_forces
from eunha.tree import build_tree, knn, neighbours_within

GAMMA = 5.0 / 3.0
PHASES = ("build", "knn", "nbrs", "dens", "force")


def jittered_lattice(n1: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    g = (np.arange(n1) + 0.5) / n1
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    pos += rng.uniform(-0.1, 0.1, pos.shape) / n1
    return np.mod(pos, 1.0)


def ckdtree_lists(pos: np.ndarray, k: int, workers: int, chunk: int = 65536):
    """Baseline: kNN h and CSR force lists (r_ij < max(h_i, h_j)) from cKDTree."""
    tree = cKDTree(pos, boxsize=1.0)
    d, idx = tree.query(pos, k=k, workers=workers)
    h = d[:, -1].copy()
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
    return h, idx.astype(np.int64), offsets, np.concatenate(pieces)


def best_time(fn, reps: int) -> float:
    fn()  # first call: JIT compilation or cache load, excluded
    best = np.inf
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_case(pos, vel, mass, entropy, k: int, nthreads: int, reps: int) -> dict:
    """Time every phase of one hydro step (all particles active) with ``nthreads`` threads."""
    n = len(pos)
    box = np.ones(3)
    targets = np.arange(n, dtype=np.int64)
    numba.set_num_threads(nthreads)
    st: dict = {}

    def do_build():
        st["tree"] = build_tree(pos, box=1.0, periodic=True)

    def do_knn():
        st["dist"], st["idx"] = knn(st["tree"], k)
        st["h"] = st["dist"][:, -1].copy()

    def do_nbrs():
        st["off"], st["nb"] = neighbours_within(st["tree"], st["h"], symmetric=True)

    def do_dens():
        st["dens"] = sph_density(
            pos, vel, mass, st["h"], targets, st["idx"], ndim=3, box=box, periodic=True
        )

    def do_force():
        d = st["dens"]
        sph_forces(
            pos,
            vel,
            mass,
            st["h"],
            d["rho"],
            entropy,
            d["f_gradh"],
            np.ones(n),
            targets,
            st["off"],
            st["nb"],
            ndim=3,
            box=box,
            periodic=True,
            gamma=GAMMA,
        )

    t = {
        name: best_time(fn, reps)
        for name, fn in zip(PHASES, (do_build, do_knn, do_nbrs, do_dens, do_force))
    }
    t0 = time.perf_counter()
    h_c, _, off_c, _ = ckdtree_lists(pos, k, workers=nthreads)
    t["ckd"] = time.perf_counter() - t0
    t["dh"] = float(np.max(np.abs(st["h"] - h_c) / h_c))
    t["same_pairs"] = bool(
        off_c[-1] == st["off"][-1] and np.array_equal(np.diff(off_c), np.diff(st["off"]))
    )
    t["pairs"] = (st["off"][-1] - n) / n
    return t


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--ngb", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    threads = [t for t in args.threads if t <= numba.config.NUMBA_NUM_THREADS]
    old_threads = numba.get_num_threads()
    load0 = os.getloadavg()
    t_start = time.perf_counter()
    rows = []
    try:
        for n1 in args.sizes:
            pos = jittered_lattice(n1)
            n = len(pos)
            rng = np.random.default_rng(2)
            mass = np.full(n, 1.0 / n)
            entropy = np.ones(n)
            vel = 0.1 * np.sqrt(GAMMA) * rng.normal(size=(n, 3))  # c = sqrt(gamma) for A=rho=1
            for k in args.ngb:
                for nt in threads:
                    rows.append((n, k, nt, run_case(pos, vel, mass, entropy, k, nt, args.reps)))
    finally:
        numba.set_num_threads(old_threads)
    load1 = os.getloadavg()

    print(
        f"SPH hydro step (all particles active), 3D periodic jittered lattice, cubic spline; "
        f"best of {args.reps} after a JIT call; numba {numba.__version__}, "
        f"threading layer {numba.threading_layer()}"
    )
    print(
        f"load average (1, 5, 15 min) at start {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
        f"at end {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} on "
        f"{os.cpu_count()} cores; total {time.perf_counter() - t_start:.0f} s"
    )
    print("\ntimes [ms]; lists = build + knn + nbrs; ratio = cKDTree lists / eunha lists")
    hdr = (
        f"{'N':>7} {'N_ngb':>5} {'thr':>3} {'pairs/i':>7} "
        + " ".join(f"{p:>7}" for p in PHASES)
        + f" {'step':>8} {'cKDTree':>8} {'ratio':>6} {'max|dh|/h':>9} {'pairs=':>6}"
    )
    print(hdr)
    print("-" * len(hdr))
    for n, k, nt, t in rows:
        step = sum(t[p] for p in PHASES)
        lists = t["build"] + t["knn"] + t["nbrs"]
        print(
            f"{n:>7d} {k:>5d} {nt:>3d} {t['pairs']:>7.1f} "
            + " ".join(f"{1e3 * t[p]:>7.1f}" for p in PHASES)
            + f" {1e3 * step:>8.1f} {1e3 * t['ckd']:>8.1f} {t['ckd'] / lists:>6.1f}"
            f" {t['dh']:>9.1e} {'yes' if t['same_pairs'] else 'NO':>6}"
        )
    print("\nparticle updates per second per core, N / (t * threads)")
    hdr2 = (
        f"{'N':>7} {'N_ngb':>5} {'thr':>3} "
        + " ".join(f"{p:>9}" for p in PHASES)
        + f" {'step':>9} {'cKD lists':>9}"
    )
    print(hdr2)
    print("-" * len(hdr2))
    for n, k, nt, t in rows:
        step = sum(t[p] for p in PHASES)
        print(
            f"{n:>7d} {k:>5d} {nt:>3d} "
            + " ".join(f"{n / t[p] / nt:>9.3g}" for p in PHASES)
            + f" {n / step / nt:>9.3g} {n / t['ckd'] / nt:>9.3g}"
        )


if __name__ == "__main__":
    main()
