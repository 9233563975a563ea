"""Performance regression guard (issue 16): the particle updates per second of a small Sedov run, as a ratio to
a reference computation measured in the same process, must not fall below the ratio measured when the speed-ups
of issue 16 landed.

Timing tests are fragile on shared machines, so this one compares two timings taken side by side and interleaved
(the machine's speed cancels in the ratio), takes the best of several repeats of each, and fails only below
``FLOOR`` x the measured ratio.  The reference is ``scipy.spatial.cKDTree`` answering the same number of
k = 48 nearest-neighbour queries on a lattice of the same size (independent of eunha's code).  Measured on the
2-core development machine (2 threads, warm numba cache): 0.79, 0.80 and 0.82 in three runs of this test (the
spread of repeated measurements is about +-5% interleaved, +-10% when the two timings were taken one after the
other).  The floor, 0.8 x 0.80 = 0.64, fails a loss of more than 20%.  At this small N most steps have few
active particles, so the per-step costs that do not scale with them weigh most; the speed-ups of issue 16 grow
with N (benchmarks/README.md), and this test would not catch a slow return to the state of bcd3683.
"""

import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
#: measured ratio (eunha Sedov updates/s over cKDTree queries/s) and the fraction of it that must be kept
MEASURED_RATIO = 0.80
FLOOR = 0.8
REPEATS = 3
#: a 32^3 lattice to t = 0.05: most steps have few active particles, so the per-step costs
#: that do not scale with the active particles weigh most (what the speed-ups of issue 16 removed)
SIDE = 32
T_END = 0.05


def _sedov_rate(tmp: Path) -> tuple[float, int]:
    params = load_parameters(EXAMPLES / "sedov" / "sedov.yml",
                             [f"InitialConditions:particles_per_side={SIDE}", f"TimeIntegration:time_end={T_END}",
                              "Output:times=[]", "Output:check_after_run=false", "Output:log_every=1000000",
                              "Output:progress_bar=false"])
    t0 = time.perf_counter()
    summary = Simulation(params, tmp).run(progress=False)
    wall = time.perf_counter() - t0
    return summary.extra["particle_updates"] / wall, summary.extra["particle_updates"]


def _reference_rate(n_queries: int) -> float:
    """cKDTree k = 48 queries per second on a SIDE^3 jittered periodic lattice (2 workers)."""
    rng = np.random.default_rng(1)
    g = (np.arange(SIDE) + 0.5) / SIDE
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pos += 1e-3 / SIDE * rng.standard_normal(pos.shape)
    pos %= 1.0
    tree = cKDTree(pos, boxsize=1.0)
    reps = max(1, n_queries // pos.shape[0])
    t0 = time.perf_counter()
    for _ in range(reps):
        tree.query(pos, k=48, workers=2)
    return reps * pos.shape[0] / (time.perf_counter() - t0)


def test_sedov_updates_per_second_against_reference(capsys):
    with tempfile.TemporaryDirectory() as tmp:
        _, updates = _sedov_rate(Path(tmp) / "warm")  # numba compilation
        rates, refs = [], []
        for i in range(REPEATS):  # interleaved, so that a change of the machine's load hits both alike
            rates.append(_sedov_rate(Path(tmp) / f"r{i}")[0])
            refs.append(_reference_rate(updates))
    eunha_rate = max(rates)
    ref_rate = max(refs)
    ratio = eunha_rate / ref_rate
    with capsys.disabled():
        print(f"\nSedov {SIDE}^3 to t = {T_END}: {eunha_rate:.3e} updates/s; cKDTree: {ref_rate:.3e} queries/s; ratio {ratio:.3f} "
              f"(measured {MEASURED_RATIO}, floor {FLOOR * MEASURED_RATIO:.3f})")
    assert ratio > FLOOR * MEASURED_RATIO, (
        f"eunha's Sedov run makes {ratio:.3f} particle updates per cKDTree query (best of {REPEATS}), below "
        f"{FLOOR} x the {MEASURED_RATIO} measured when the speed-ups landed: a performance regression")
