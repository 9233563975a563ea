"""Whole runs: the same answer for 1 and 2 numba threads, and momentum conserved to round-off."""

from pathlib import Path

import numba
import numpy as np

from eunha.config import load_parameters
from eunha.io.snapshot import read_snapshot
from eunha.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "riemann"
# one global step: with individual steps a pair force reaches the inactive partner only at its own kick, so
# momentum is conserved only to the time-integration error (5e-6 here), not to round-off
OVERRIDES = ["InitialConditions:particles_left=300", "TimeIntegration:time_end=0.03", "Output:times=[]",
             "TimeIntegration:individual_steps=false"]

#: total momentum relative to sum m|v|: the pair forces are antisymmetric, so only round-off remains
MOMENTUM_TOL = 1e-12


def _final(tmp_path, threads, problem="problem1"):
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        params = load_parameters(EXAMPLES / f"{problem}.yml", OVERRIDES)
        summary = Simulation(params, tmp_path / f"{problem}_{threads}").run()
    finally:
        numba.set_num_threads(old)
    return read_snapshot(summary.snapshots[-1])["PartType0"]


def test_one_and_two_threads_bitwise(tmp_path, monkeypatch):
    if numba.config.NUMBA_NUM_THREADS < 2:
        import pytest

        pytest.skip("numba has a single thread on this machine")
    import eunha.parallel

    # small kernels would otherwise run on one thread anyway (eunha.parallel): force the parallel path
    monkeypatch.setattr(eunha.parallel, "SERIAL_BELOW", 0)
    a = _final(tmp_path, 1)
    b = _final(tmp_path, 2)
    for key in ("Coordinates", "Velocities", "Density", "Entropy", "SmoothingLength"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_momentum_conserved_in_run(tmp_path):
    # problem 2 has large, opposite initial momenta whose sum is zero
    gas = _final(tmp_path, numba.get_num_threads(), "problem2")
    p = np.sum(gas["Masses"][:, None] * gas["Velocities"], axis=0)
    scale = np.sum(gas["Masses"] * np.abs(gas["Velocities"][:, 0]))
    assert abs(p[0]) / scale < MOMENTUM_TOL, p
