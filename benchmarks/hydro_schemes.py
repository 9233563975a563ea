"""Cost of the two hydro schemes per particle update: ``entropy_sph`` (the paper's) and ``entropy_sph_ac``
(conduction + viscosity switch, eunha.hydro.entropy_sph_ac.scheme), on the same run.

Problem: the McNally et al. (2012) Kelvin-Helmholtz shear layers in 2D (``InitialConditions: {type:
kelvin_helmholtz, setup: mcnally}``), ``--n-dense 148`` gives ~16k particles, Hydro.n_ngb = 32, individual
steps, ``--steps 50`` steps of each scheme after one untimed warm-up run of 2 steps (numba compilation / cache).
Rate = particle updates (active particles summed over the steps) / (wall seconds of the steps * threads), the
threads being numba's; the hydro phases (tree, density, force) are printed too.

Usage::

    python benchmarks/hydro_schemes.py              # 148 per dense length, 50 steps
    python benchmarks/hydro_schemes.py --n-dense 96 --steps 20
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numba

from eunha.config.schema import Parameters
from eunha.simulation import Simulation


def params(scheme: str, n_dense: int) -> Parameters:
    return Parameters.model_validate({
        "Run": {"dimension": 2, "box_size": 1.0, "periodic": True},
        "InitialConditions": {"type": "kelvin_helmholtz", "setup": "mcnally", "n_dense": n_dense},
        "Hydro": {"scheme": scheme, "gamma": 5.0 / 3.0, "n_ngb": 32},
        "TimeIntegration": {"time_end": 2.0, "courant": 0.15},
        "Output": {"times": [], "check_after_run": False, "log_every": 1000000},
        "Restarts": {"enabled": False},
    })


def measure(scheme: str, n_dense: int, steps: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        sim = Simulation(params(scheme, n_dense), Path(d))
        n = sim.particles["gas"].n
        t0 = time.perf_counter()
        sim.run(stop_after_steps=steps, progress=False)
        wall = time.perf_counter() - t0
        timers = dict(sim.diagnostics.phase_time)
        return {"n": n, "updates": sim.particle_updates, "wall": wall,
                "hydro": timers.get("tree", 0) + timers.get("density", 0) + timers.get("force", 0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-dense", type=int, default=148)
    ap.add_argument("--steps", type=int, default=50)
    args = ap.parse_args()
    threads = numba.get_num_threads()
    print(f"threads {threads}, load average {os.getloadavg()[0]:.2f}")
    for scheme in ("entropy_sph", "entropy_sph_ac"):
        measure(scheme, 32, 2)  # warm-up: compilation / cache load
    rates = {}
    for scheme in ("entropy_sph", "entropy_sph_ac"):
        m = measure(scheme, args.n_dense, args.steps)
        rates[scheme] = m["updates"] / (m["wall"] * threads)
        print(f"{scheme:15s} N = {m['n']}  updates {m['updates']}  wall {m['wall']:.2f} s  (hydro {m['hydro']:.2f} s)"
              f"  {rates[scheme]:.3g} particle updates / s / core")
    print(f"cost ratio entropy_sph_ac / entropy_sph = {rates['entropy_sph'] / rates['entropy_sph_ac']:.3f}")


if __name__ == "__main__":
    main()
