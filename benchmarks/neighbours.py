"""Benchmark: exact kNN and range searches on the oct-sibling tree (kNN against scipy's cKDTree).

Part 1 prints kNN queries per second per core (all particles as targets, the particle itself counted
as the first neighbour, periodic unit-density box) for

* 32^3 and 64^3 particles in 3D,
* a regular lattice, a glass-like set (lattice with uniform random displacements of up to
  +-0.25 spacing per axis: locally regular like a glass, no ties) and Poisson (uniform) random,
* k = 32 and 64,
* 1 and 2 numba threads (cKDTree with the same number of ``workers``),

with JIT compilation excluded (a warm-up call first), best of ``--repeat`` timings after one
untimed call on the same data (both codes), and the ratio
eunha / cKDTree.  Tree build times are printed separately (not included in the query rate).  Each
row also checks that the k-th distances agree with cKDTree.

Part 2 prints ``neighbours_within`` targets per second per core on the glass-like sets with h from
the kNN (symmetric r < max(h_i, h_j) and gather r < h_i lists, all particles; symmetric lists for
10% of the particles chosen at random and for the 10% inside a sphere).

Part 3 times what the 1D Riemann examples do every step (build_tree + knn + neighbours_within,
N = 3000, 8 neighbours, a line with a density jump of 8), in microseconds per call.

Usage::

    python benchmarks/neighbours.py [--sizes 32 64] [--k 32 64] [--threads 1 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

from eunha.tree import build_tree, knn, neighbours_within


def particle_set(kind: str, side: int, rng: np.random.Generator) -> np.ndarray:
    """Positions (side^3, 3) in a periodic box of side ``side`` (unit mean spacing)."""
    g = np.arange(side) + 0.5
    lat = np.stack([q.ravel() for q in np.meshgrid(g, g, g, indexing="ij")], axis=1)
    if kind == "lattice":
        pos = lat
    elif kind == "glass-like":
        pos = lat + rng.uniform(-0.25, 0.25, lat.shape)
    elif kind == "uniform":
        pos = rng.random(lat.shape) * side
    else:
        raise ValueError(kind)
    return np.mod(pos, side)


def best_time(fn, repeat: int) -> float:
    """Best wall time of ``repeat`` calls after one untimed call (allocator and thread warm-up)."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--k", type=int, nargs="+", default=[32, 64])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--kinds", nargs="+", default=["lattice", "glass-like", "uniform"])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    rng = np.random.default_rng(42)
    old_threads = numba.get_num_threads()
    # warm-up: compile everything outside the timings
    warm = build_tree(rng.random((2000, 3)), box=1.0, periodic=True)
    knn(warm, 8)

    print(
        f"numba {numba.__version__}, max threads {numba.config.NUMBA_NUM_THREADS}; "
        f"rates are queries/s/core (all particles as targets), best of {args.repeat}"
    )
    hdr = (
        f"{'set':>10} {'N':>7} {'k':>3} {'thr':>3} {'eunha q/s/core':>15} "
        f"{'cKDTree q/s/core':>17} {'ratio':>6} {'max|dk|/rk':>10}"
    )
    print(hdr)
    print("-" * len(hdr))
    try:
        for side in args.sizes:
            n = side**3
            for kind in args.kinds:
                pos = particle_set(kind, side, rng)
                box = float(side)
                numba.set_num_threads(min(max(args.threads), numba.config.NUMBA_NUM_THREADS))
                tb = best_time(
                    lambda p=pos, b=box: build_tree(p, box=b, periodic=True), args.repeat
                )
                tree = build_tree(pos, box=box, periodic=True)
                tk0 = time.perf_counter()
                kd = cKDTree(pos, boxsize=box)
                tkd = time.perf_counter() - tk0
                print(
                    f"{kind:>10} {n:>7} build: eunha tree {tb * 1e3:.1f} ms "
                    f"({max(args.threads)} thr), cKDTree {tkd * 1e3:.1f} ms"
                )
                for k in args.k:
                    for nthr in args.threads:
                        if nthr > numba.config.NUMBA_NUM_THREADS:
                            continue
                        numba.set_num_threads(nthr)
                        res = {}
                        te = best_time(
                            lambda r=res, t=tree, kk=k: r.__setitem__("e", knn(t, kk)), args.repeat
                        )
                        tc = best_time(
                            lambda r=res, q=kd, p=pos, kk=k, w=nthr: r.__setitem__(
                                "c", q.query(p, kk, workers=w)
                            ),
                            args.repeat,
                        )
                        de = res["e"][0][:, -1]
                        dc = res["c"][0][:, -1]
                        err = float(np.max(np.abs(de - dc) / dc))
                        re_ = n / te / nthr
                        rc = n / tc / nthr
                        print(
                            f"{kind:>10} {n:>7} {k:>3} {nthr:>3} {re_:>15.4g} {rc:>17.4g} "
                            f"{re_ / rc:>6.2f} {err:>10.1e}"
                        )
        range_search_table(args, rng)
        line_table(args)
    finally:
        numba.set_num_threads(old_threads)


def range_search_table(args, rng: np.random.Generator) -> None:
    """neighbours_within rates (targets/s/core) on the glass-like sets, h from the kNN."""
    print(
        f"\nneighbours_within, glass-like sets, h = k-th neighbour distance; targets/s/core, best of "
        f"{args.repeat}"
    )
    hdr = (
        f"{'N':>7} {'k':>3} {'thr':>3} {'pairs/i':>7} {'symmetric':>10} {'gather':>10} "
        f"{'10% random':>10} {'10% sphere':>10}"
    )
    print(hdr)
    print("-" * len(hdr))
    for side in args.sizes:
        n = side**3
        pos = particle_set("glass-like", side, rng)
        box = float(side)
        tree = build_tree(pos, box=box, periodic=True)
        rand = np.sort(rng.permutation(n)[: n // 10])
        r = np.linalg.norm(pos - 0.5 * box, axis=1)
        ball = np.flatnonzero(r < np.quantile(r, 0.1))
        for k in args.k:
            h = knn(tree, k)[0][:, -1].copy()
            for nthr in args.threads:
                if nthr > numba.config.NUMBA_NUM_THREADS:
                    continue
                numba.set_num_threads(nthr)
                res = {}
                rates = []
                for sym, tg in ((True, None), (False, None), (True, rand), (True, ball)):
                    t = best_time(
                        lambda s=sym, q=tg, r=res, tr=tree, hh=h: r.__setitem__(
                            "o", neighbours_within(tr, hh, targets=q, symmetric=s)
                        ),
                        args.repeat,
                    )
                    rates.append((n if tg is None else len(tg)) / t / nthr)
                    if sym and tg is None:
                        pairs = (res["o"][0][-1] - n) / n
                print(
                    f"{n:>7} {k:>3} {nthr:>3} {pairs:>7.1f} "
                    + " ".join(f"{x:>10.3g}" for x in rates)
                )


def line_table(args) -> None:
    """build_tree + knn + neighbours_within on a 1D line of N = 3000 (the Riemann examples)."""
    n, k = 3000, 8
    # Sod-like line: 8x denser on the left, particles stored in x order like the example ICs
    nl = n * 8 // 9
    x = np.concatenate(
        [np.linspace(0.0, 0.5, nl, endpoint=False), np.linspace(0.5, 1.0, n - nl, endpoint=False)]
    )
    pos = np.zeros((n, 3))
    pos[:, 0] = x
    print(f"\n1D line, N = {n}, k = {k}: microseconds per call (best of {max(args.repeat, 20)})")
    hdr = f"{'periodic':>8} {'thr':>3} {'build':>7} {'knn':>7} {'nbrs':>7} {'step':>7}"
    print(hdr)
    print("-" * len(hdr))
    for periodic in (False, True):
        for nthr in args.threads:
            if nthr > numba.config.NUMBA_NUM_THREADS:
                continue
            numba.set_num_threads(nthr)
            st: dict = {}

            def build(p=periodic, st=st):
                st["t"] = build_tree(pos, ndim=1, box=1.0, periodic=p)

            def kn(st=st):
                st["h"] = knn(st["t"], k)[0][:, -1].copy()

            def nb(st=st):
                neighbours_within(st["t"], st["h"])

            reps = max(args.repeat, 20)
            tb, tk, tn = (best_time(f, reps) for f in (build, kn, nb))
            print(
                f"{periodic!s:>8} {nthr:>3} {1e6 * tb:>7.0f} {1e6 * tk:>7.0f} {1e6 * tn:>7.0f} "
                f"{1e6 * (tb + tk + tn):>7.0f}"
            )


if __name__ == "__main__":
    main()
