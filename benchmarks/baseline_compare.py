#!/usr/bin/env python
"""Sedov blast: this checkout against a baseline commit, measured one after the other in one run.

    git worktree add /tmp/eunha-base bcd3683          # or: git clone . /tmp/eunha-base && git -C ... checkout
    python -m venv --system-site-packages /tmp/base-env && /tmp/base-env/bin/pip install -e /tmp/eunha-base --no-deps
    python benchmarks/baseline_compare.py --baseline /tmp/eunha-base --baseline-python /tmp/base-env/bin/python \
        [--n 64] [--threads 2] [--repeat 1]

Each side runs its own ``benchmarks/sedov.py`` in a fresh process (so the peak memory, ru_maxrss, is that run's
alone) after a small warm-up run that fills its numba cache; the table gives wall time, particle updates per
second per core, peak memory, and the accuracy figures (density-peak radius error, peak density, energy error)
of both, and the ratios baseline / this.  With ``--repeat R`` the two alternate R times and the best wall time of
each is reported (the machine may be shared).
"""

import argparse
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
FIELDS = {
    "wall": r"wall time \[s\]\s+([\d.]+)",
    "updates": r"particle updates\s+([\d.e+]+)",
    "steps": r"steps\s+(\d+)",
    "mem": r"peak memory \[MiB\]\s+([\d.]+)",
    "radius": r"density-peak radius\s+([+-][\d.]+)%",
    "rho_peak": r"peak density\s+([\d.]+)",
    "energy": r"energy error\s+([-\d.e+]+)",
}


def run_side(python: str, root: Path, n: int, threads: int) -> dict:
    script = root / "benchmarks" / "sedov.py"
    subprocess.run([python, str(script), "--n", "12", "--threads", str(threads)], check=True, cwd=root,
                   capture_output=True)  # warm the numba cache
    out = subprocess.run([python, str(script), "--n", str(n), "--threads", str(threads)], check=True, cwd=root,
                         capture_output=True, text=True).stdout
    res = {}
    for key, pat in FIELDS.items():
        m = re.search(pat, out)
        if m is None:
            raise RuntimeError(f"{script}: no '{key}' in its output:\n{out}")
        res[key] = float(m.group(1))
    return res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, type=Path, help="checkout of the baseline commit")
    ap.add_argument("--baseline-python", default=sys.executable, help="python of the baseline's environment")
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    runs = {"baseline": [], "this": []}
    for _ in range(args.repeat):
        runs["baseline"].append(run_side(args.baseline_python, args.baseline, args.n, args.threads))
        runs["this"].append(run_side(sys.executable, HERE, args.n, args.threads))
    best = {k: min(v, key=lambda r: r["wall"]) for k, v in runs.items()}
    b, t = best["baseline"], best["this"]
    print(f"Sedov {args.n}^3 to t = 0.1, {args.threads} threads; baseline {args.baseline}")
    print(f"{'':26s} {'baseline':>12s} {'this':>12s} {'gain':>8s}  (baseline / this; updates/s: this / baseline)")
    rows = [("wall time [s]", "wall", "{:12.1f}"), ("steps", "steps", "{:12.0f}"),
            ("particle updates", "updates", "{:12.3e}"), ("peak memory [MiB]", "mem", "{:12.0f}")]
    for label, key, fmt in rows:
        print(f"{label:26s} {fmt.format(b[key])} {fmt.format(t[key])} {b[key] / t[key]:8.2f}")
    ub = b["updates"] / b["wall"] / args.threads
    ut = t["updates"] / t["wall"] / args.threads
    print(f"{'updates/s/core':26s} {ub:12.3e} {ut:12.3e} {ut / ub:8.2f}")
    print(f"{'density-peak radius error':26s} {b['radius']:+11.2f}% {t['radius']:+11.2f}%")
    print(f"{'peak density':26s} {b['rho_peak']:12.3f} {t['rho_peak']:12.3f}")
    print(f"{'energy error':26s} {b['energy']:12.2e} {t['energy']:12.2e}")
    print(f"speed-up (baseline wall / this wall): {b['wall'] / t['wall']:.2f}x;  memory: {t['mem']:.0f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
