"""Benchmark: exact kNN on the oct-sibling tree against scipy's cKDTree, in the same run.

Prints kNN queries per second per core (all particles as targets, the particle itself counted as the
first neighbour, periodic unit-density box) for

* 32^3 and 64^3 particles in 3D,
* a regular lattice, a glass-like set (lattice with uniform random displacements of up to
  +-0.25 spacing per axis: locally regular like a glass, no ties) and Poisson (uniform) random,
* k = 32 and 64,
* 1 and 2 numba threads (cKDTree with the same number of ``workers``),

with JIT compilation excluded (a warm-up call first), best of ``--repeat`` timings after one
untimed call on the same data (both codes), and the ratio
eunha / cKDTree.  Tree build times are printed separately (not included in the query rate).  Each
row also checks that the k-th distances agree with cKDTree.

Usage::

    python benchmarks/neighbours.py [--sizes 32 64] [--k 32 64] [--threads 1 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from scipy.spatial import cKDTree

from eunha.tree import build_tree, knn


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
    finally:
        numba.set_num_threads(old_threads)


if __name__ == "__main__":
    main()
