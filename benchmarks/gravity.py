"""Gravity benchmark: accuracy and speed of the tree (isolated) and TreePM (periodic) forces.

Prints markdown tables (copied into benchmarks/GRAVITY_RESULTS.md) and writes
benchmarks/figures/treepm_pair_test.png.

* isolated: Plummer sphere, Hernquist halo and a uniform cube; error against direct summation
  (on random targets) vs opening angle, time per evaluation and particles/s/core; pytreegrav
  (``pytreegrav.Accel``, benchmark-only dependency) side by side in the same process at equal
  measured accuracy;
* periodic: uniform random box and Plummer clumps; TreePM against Ewald summation;
* the classic pair test and the warm-start time of a fresh process.

Usage::

    python benchmarks/gravity.py            # 1e4 and 1e5 particles, 64^3 TreePM target
    python benchmarks/gravity.py --big      # also 1e6 (slow on 2 cores)
    python benchmarks/gravity.py --quick    # 1e4 only (smoke test)

particles/s/core = N / (wall time * numba threads).  Every timing is the best of ``--repeat``
calls after one warm-up call (compilation excluded; reported separately).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from eunha.gravity import accelerations, default_pm_grid, direct_summation, ewald_summation
from eunha.gravity.ewald import ewald_sum

HERE = Path(__file__).resolve().parent
N_REF_TARGETS = 2000  # direct / Ewald reference on this many random targets


# ----------------------------------------------------------------------------- initial data
def plummer(n, rng, a=1.0):
    r = a / np.sqrt(rng.uniform(0, 1, n) ** (-2 / 3) - 1)
    r = np.minimum(r, 100 * a)
    v = rng.normal(size=(n, 3))
    return r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]


def hernquist(n, rng, a=1.0):
    q = rng.uniform(0, 0.9999, n)
    r = a * np.sqrt(q) / (1 - np.sqrt(q))
    v = rng.normal(size=(n, 3))
    return r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]


def uniform_cube(n, rng):
    return rng.uniform(-1, 1, (n, 3))


def clumps(n, rng, nclump=20, a=0.02, L=1.0):
    k = int(0.7 * n) // nclump
    parts = []
    for c in rng.uniform(0, L, (nclump, 3)):
        r = np.minimum(a / np.sqrt(rng.uniform(0, 1, k) ** (-2 / 3) - 1), 0.2)
        v = rng.normal(size=(k, 3))
        parts.append(c + r[:, None] * v / np.linalg.norm(v, axis=1)[:, None])
    pos = np.concatenate(parts)
    return np.mod(np.vstack([pos, rng.uniform(0, L, (n - len(pos), 3))]), L)


# ----------------------------------------------------------------------------- helpers
def timed(repeat, f, *args, **kw):
    """Best wall time of ``repeat`` calls after a warm-up; ``kw['stats']`` keeps the best call's."""
    f(*args, **kw)  # warm-up (compilation, caches)
    best = np.inf
    out = None
    st = kw.get("stats")
    for _ in range(repeat):
        if st is not None:
            kw["stats"] = {}
        t0 = time.perf_counter()
        out = f(*args, **kw)
        dt = time.perf_counter() - t0
        if dt < best:
            best = dt
            if st is not None:
                st.clear()
                st.update(kw["stats"])
    return best, out


def err_stats(a, ref):
    e = np.linalg.norm(a - ref, axis=1) / np.linalg.norm(ref, axis=1)
    return np.median(e), np.percentile(e, 99), np.sqrt(np.mean(e**2))


def rate(n, t):
    return n / (t * numba.get_num_threads())


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- isolated
def isolated(sizes, repeat, thetas, with_ptg):
    rng = np.random.default_rng(1)
    rows = []
    cmp_rows = []
    try:
        import pytreegrav
    except ImportError:
        pytreegrav = None
        with_ptg = False
    for n in sizes:
        for name, gen in (
            ("plummer", plummer),
            ("hernquist", hernquist),
            ("uniform", uniform_cube),
        ):
            if name == "hernquist" and n > 10**5:
                continue
            pos = gen(n, rng)
            m = np.full(n, 1.0 / n)
            eps = 0.01 if name != "uniform" else 0.5 / n ** (1 / 3)
            tg = rng.choice(n, min(N_REF_TARGETS, n), replace=False)
            ref, _ = direct_summation(pos, m, eps, targets=tg)
            ours = []
            big = n >= 10**6
            rep = 1 if big else repeat
            for th in (0.5, 0.7, 0.9, 1.0) if big else thetas:
                st = {}
                t, a = timed(rep, accelerations, pos, m, eps, theta=th, stats=st)
                med, p99, _ = err_stats(a[tg], ref)
                ours.append((th, t, med, p99))
                rows.append(
                    [
                        name,
                        n,
                        th,
                        f"{med:.1e}",
                        f"{p99:.1e}",
                        f"{t:.3f}",
                        f"{rate(n, t):.2e}",
                        f"{st['interactions_mean']:.0f}",
                        f"{os.getloadavg()[0]:.1f}",
                    ]
                )
                print(rows[-1], flush=True)
            if not with_ptg:
                continue
            h = np.full(n, 2.8 * eps)  # pytreegrav takes the spline support radius
            ptg_cfg = (
                ((False, 0.7), (False, 1.0), (True, 0.7))
                if big
                else [(q, t) for q in (False, True) for t in (0.5, 0.7, 1.0)]
            )
            for quad, th in ptg_cfg:
                t, a = timed(
                    rep,
                    pytreegrav.Accel,
                    pos,
                    m,
                    h,
                    theta=th,
                    parallel=True,
                    quadrupole=quad,
                )
                med, p99, _ = err_stats(a[tg], ref)
                # our fastest setting at least as accurate (median and 99th percentile)
                ok = [o for o in ours if o[2] <= med and o[3] <= p99]
                best = min(ok, key=lambda o: o[1]) if ok else None
                cmp_rows.append(
                    [
                        name,
                        n,
                        f"{'quad' if quad else 'mono'} {th}",
                        f"{med:.1e}",
                        f"{p99:.1e}",
                        f"{t:.3f}",
                        f"{best[0]}" if best else "-",
                        f"{best[2]:.1e}" if best else "-",
                        f"{best[1]:.3f}" if best else "-",
                        f"{t / best[1]:.2f}" if best else "-",
                    ]
                )
                print(cmp_rows[-1], flush=True)
    return rows, cmp_rows


# ----------------------------------------------------------------------------- periodic
def periodic(cases, repeat, thetas):
    rng = np.random.default_rng(2)
    rows = []
    L = 1.0
    for name, n in cases:
        pos = rng.uniform(0, L, (n, 3)) if name == "uniform" else clumps(n, rng)
        m = np.full(n, 1.0 / n)
        eps = 0.02 * L / n ** (1 / 3)
        tg = rng.choice(n, min(N_REF_TARGETS, n), replace=False)
        ref, _ = ewald_summation(pos, m, L, eps, targets=tg)
        for th in thetas:
            st = {}
            t, a = timed(repeat, accelerations, pos, m, eps, box_size=L, theta=th, stats=st)
            med, p99, rms = err_stats(a[tg], ref)
            rows.append(
                [
                    name,
                    n,
                    default_pm_grid(n),
                    th,
                    f"{rms:.1e}",
                    f"{med:.1e}",
                    f"{p99:.1e}",
                    f"{t:.3f}",
                    f"{rate(n, t):.2e}",
                    f"{st['t_walk']:.3f}",
                    f"{st['t_pm']:.3f}",
                    f"{st['t_tree'] + st['t_moments']:.3f}",
                    f"{os.getloadavg()[0]:.1f}",
                ]
            )
            print(rows[-1], flush=True)
    return rows


# ----------------------------------------------------------------------------- pair test
def pair_test(ng=32, ndir=8, nsep=60, fig=True):
    rng = np.random.default_rng(3)
    L = 1.0
    seps = np.geomspace(0.1 * L / ng, 0.5 * L, nsep)
    rad = np.empty((ndir, nsep))
    tan = np.empty((ndir, nsep))
    mag = np.empty((ndir, nsep))
    mag_ref = np.empty((ndir, nsep))
    for i in range(ndir):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        x0 = rng.uniform(0, L, 3)
        for j, s in enumerate(seps):
            d = s * v
            a = accelerations(np.array([x0, x0 + d]), np.ones(2), 0.0, box_size=L, pm_grid=ng)
            _, g = ewald_sum(-d[None, :], L)
            g = g[0]
            gn = np.linalg.norm(g)
            diff = a[0] - g
            rad[i, j] = abs(diff @ v) / gn
            tan[i, j] = np.linalg.norm(diff - (diff @ v) * v) / gn
            mag[i, j] = np.linalg.norm(a[0]) * s**2  # |F| / F_Newton
            mag_ref[i, j] = gn * s**2
    worst = np.sqrt(rad**2 + tan**2).max()
    if fig:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = HERE / "figures"
        out.mkdir(exist_ok=True)
        fig_, axs = plt.subplots(2, 1, figsize=(6, 7), sharex=True)
        x = seps * ng / L
        for i in range(ndir):
            axs[0].plot(x, mag_ref[i], "-", lw=0.8, color="k", alpha=0.5)
            axs[0].plot(x, mag[i], ".", ms=3, color="C0", alpha=0.7)
            axs[1].semilogy(x, rad[i] + 1e-12, ".", ms=3, color="C1", alpha=0.6)
            axs[1].semilogy(x, tan[i] + 1e-12, "x", ms=3, color="C2", alpha=0.6)
        axs[0].plot([], [], "k-", lw=0.8, label="Ewald (each direction)")
        axs[0].plot([], [], ".", color="C0", label="TreePM")
        axs[0].set_ylabel(r"$|F| / (G m^2 / r^2)$")
        axs[0].legend()
        axs[1].axhline(1e-2, color="k", ls="--", lw=1, label="1%")
        rs = 1.25
        for ax in axs:
            ax.axvline(rs, color="0.6", lw=0.8)
            ax.axvline(4.5 * rs, color="0.6", lw=0.8, ls=":")
        axs[1].plot([], [], ".", color="C1", label="radial error")
        axs[1].plot([], [], "x", color="C2", label="tangential error")
        axs[1].set_ylabel("|F - F_Ewald| / |F_Ewald|")
        axs[1].set_xlabel("separation [mesh cells]")
        axs[1].set_xscale("log")
        axs[1].legend(fontsize=8)
        axs[0].set_title(f"TreePM pair test, {ng}^3 mesh, r_s = 1.25 cells, {ndir} directions")
        fig_.tight_layout()
        fig_.savefig(out / "treepm_pair_test.png", dpi=110)
    return worst, seps, rad, tan


def target(repeat):
    """Issue-3 target: full TreePM on 64^3 periodic particles, 1 and 2 threads, min/median."""
    rng = np.random.default_rng(4)
    n = 64**3
    L = 1.0
    rows = []
    for name in ("uniform", "clumps"):
        pos = rng.uniform(0, L, (n, 3)) if name == "uniform" else clumps(n, rng)
        m = np.full(n, 1.0 / n)
        eps = 0.02 * L / 64
        tg = rng.choice(n, N_REF_TARGETS, replace=False)
        ref, _ = ewald_summation(pos, m, L, eps, targets=tg)
        for th in (0.5, 0.7):
            for nthr in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
                numba.set_num_threads(nthr)
                accelerations(pos, m, eps, box_size=L, theta=th)
                ts = []
                for _ in range(repeat):
                    st = {}
                    t0 = time.perf_counter()
                    a = accelerations(pos, m, eps, box_size=L, theta=th, stats=st)
                    ts.append(time.perf_counter() - t0)
                _, _, rms = err_stats(a[tg], ref)
                tmin, tmed = min(ts), float(np.median(ts))
                rows.append(
                    [
                        name,
                        th,
                        nthr,
                        f"{rms:.1e}",
                        f"{tmin:.3f}",
                        f"{tmed:.3f}",
                        f"{n / (tmin * nthr):.2e}",
                        f"{n / (tmed * nthr):.2e}",
                        f"{os.getloadavg()[0]:.1f}",
                    ]
                )
                print(rows[-1], flush=True)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    print("\n### Target: TreePM, 64^3 particles, 128^3 mesh\n")
    print(
        table(
            [
                "distribution",
                "theta",
                "threads",
                "rms err",
                "min time [s]",
                "median time [s]",
                "particles/s/core (min)",
                "particles/s/core (median)",
                "load avg",
            ],
            rows,
        )
    )


def warm_start():
    code = (
        "import time; t=time.perf_counter(); import numpy as np; "
        "from eunha.gravity import accelerations; r=np.random.default_rng(0); "
        "p=r.uniform(0,1,(4096,3)); m=np.full(4096,1/4096); accelerations(p,m,0.001); "
        "accelerations(p,m,0.001,box_size=1.0); print(time.perf_counter()-t)"
    )
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env=os.environ.copy(),
            check=True,
        )
        times.append((time.perf_counter() - t0, float(out.stdout.strip())))
    return times


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="include 1e6 particles (slow)")
    ap.add_argument("--quick", action="store_true", help="1e4 particles only")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-pytreegrav", action="store_true")
    ap.add_argument("--target", action="store_true", help="only the 64^3 TreePM target")
    ap.add_argument("--pair", action="store_true", help="only the pair test and its figure")
    ap.add_argument("--periodic", action="store_true", help="only the periodic part and target")
    args = ap.parse_args()
    if args.pair:
        worst, *_ = pair_test()
        print(f"pair test (32^3 mesh, 0.1 cell - L/2, 8 directions): worst {worst:.2e}")
        return
    if args.periodic:
        cases = [
            ("uniform", 10**4),
            ("clumps", 10**4),
            ("uniform", 10**5),
            ("clumps", 10**5),
            ("uniform", 64**3),
            ("clumps", 64**3),
        ] + ([("uniform", 10**6)] if args.big else [])
        prow = periodic(cases, args.repeat, [0.4, 0.5, 0.7])
        print("\n### Periodic: TreePM vs Ewald (errors on random targets)\n")
        print(
            table(
                [
                    "distribution",
                    "N",
                    "PM grid",
                    "theta",
                    "rms err",
                    "median err",
                    "99% err",
                    "time [s]",
                    "particles/s/core",
                    "walk [s]",
                    "PM [s]",
                    "tree+moments [s]",
                    "load avg",
                ],
                prow,
            )
        )
        target(max(args.repeat, 3))
        return
    if args.target:
        target(max(args.repeat, 3))
        return

    print(f"numba threads: {numba.get_num_threads()}, layer after first call shown below")
    sizes = [10**4] if args.quick else [10**4, 10**5] + ([10**6] if args.big else [])
    ws = warm_start()
    print(
        f"fresh process (import + first isolated and periodic calls on 4096 particles): "
        f"first {ws[0][0]:.1f} s wall, second (numba cache warm) {ws[1][0]:.1f} s wall "
        f"({ws[1][1]:.2f} s inside Python)"
    )

    t0 = time.perf_counter()
    worst, *_ = pair_test()
    print(
        f"pair test (32^3 mesh, 0.1 cell - L/2, 8 directions): worst {worst:.2e} "
        f"({time.perf_counter() - t0:.1f} s)"
    )

    thetas = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0]
    rows, cmp_rows = isolated(sizes, args.repeat, thetas, not args.no_pytreegrav)
    print("\n### Isolated: tree vs direct summation (errors on random targets)\n")
    print(
        table(
            [
                "system",
                "N",
                "theta",
                "median err",
                "99% err",
                "time [s]",
                "particles/s/core",
                "interactions/particle",
                "load avg",
            ],
            rows,
        )
    )
    if cmp_rows:
        print("\n### pytreegrav at equal measured accuracy (same process, same threads)\n")
        print(
            table(
                [
                    "system",
                    "N",
                    "pytreegrav",
                    "median",
                    "99%",
                    "time [s]",
                    "eunha theta",
                    "eunha median",
                    "eunha time [s]",
                    "speed-up",
                ],
                cmp_rows,
            )
        )

    cases = [("uniform", 10**4), ("clumps", 10**4)]
    if not args.quick:
        cases += [("uniform", 10**5), ("clumps", 10**5), ("uniform", 64**3), ("clumps", 64**3)]
    if args.big:
        cases += [("uniform", 10**6)]
    prow = periodic(cases, args.repeat, [0.5] if args.quick else [0.4, 0.5, 0.7])
    print("\n### Periodic: TreePM vs Ewald (errors on random targets)\n")
    print(
        table(
            [
                "distribution",
                "N",
                "PM grid",
                "theta",
                "rms err",
                "median err",
                "99% err",
                "time [s]",
                "particles/s/core",
                "walk [s]",
                "PM [s]",
                "tree+moments [s]",
                "load avg",
            ],
            prow,
        )
    )
    print(f"\nthreading layer: {numba.threading_layer()}")


if __name__ == "__main__":
    main()
