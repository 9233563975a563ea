"""Periodic TreePM against Ewald summation: clustered box, pair test, momentum, threads."""

import numba
import numpy as np
import pytest

from eunha.gravity import (
    accelerations,
    accelerations_and_potential,
    default_pm_grid,
    ewald_summation,
)
from eunha.gravity.ewald import ewald_sum

N1 = 16
L = 1.0
# Issue 3 acceptance for a clustered periodic box: rms relative force error <= 5e-3
# (measured here 6.3e-4 with the defaults; median 3.3e-4, 99th percentile 2.0e-3).
RMS_TOL = 5e-3
# Two-particle force within 1% of Ewald at every separation from 0.1 cell to L/2 (issue 3);
# measured <= 3.6e-3 (the PM part; the short-range pair is exact).
PAIR_TOL = 1e-2
# Potential: the spread of (phi - phi_Ewald) relative to the spread of phi_Ewald (measured
# 2.4e-4); the constant offset (r_cut truncation, PM self energy) measured 2.9e-4 of the spread.
POT_SPREAD_TOL = 3e-3
POT_OFFSET_TOL = 3e-3
# PM forces are not exactly antisymmetric; |sum m a| / sum m |a| measured 1.8e-6.
MOMENTUM_TOL = 1e-4
TABLE = 32  # Ewald correction table (validated in test_gravity_ewald.py)


def clumps(n, rng, nclump=12, a=0.02):
    """Plummer clumps (70% of the particles) plus a uniform background, wrapped into the box."""
    k = int(0.7 * n) // nclump
    parts = []
    for c in rng.uniform(0, L, (nclump, 3)):
        r = a / np.sqrt(rng.uniform(0, 1, k) ** (-2 / 3) - 1)
        r = np.minimum(r, 0.2)
        v = rng.normal(size=(k, 3))
        parts.append(c + r[:, None] * v / np.linalg.norm(v, axis=1)[:, None])
    pos = np.concatenate(parts)
    pos = np.vstack([pos, rng.uniform(0, L, (n - len(pos), 3))])
    return np.mod(pos, L)


@pytest.fixture(scope="module")
def box():
    rng = np.random.default_rng(7)
    n = N1**3
    pos = clumps(n, rng)
    m = np.full(n, 1.0 / n)
    eps = 0.02 * L / N1
    a_ref, p_ref = ewald_summation(pos, m, L, eps, table_size=TABLE)
    return pos, m, eps, a_ref, p_ref


def test_default_grid():
    assert default_pm_grid(16**3) == 32
    assert default_pm_grid(64**3) == 128
    assert default_pm_grid(2) == 16
    assert default_pm_grid(100**3) == 200
    assert default_pm_grid(10**5) == 96


def test_clustered_box_vs_ewald(box):
    pos, m, eps, a_ref, p_ref = box
    a, p = accelerations_and_potential(pos, m, eps, box_size=L)
    e = np.linalg.norm(a - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1)
    assert np.sqrt(np.mean(e**2)) <= RMS_TOL
    dp = p - p_ref
    assert np.std(dp) <= POT_SPREAD_TOL * np.std(p_ref)
    assert abs(np.mean(dp)) <= POT_OFFSET_TOL * np.std(p_ref)
    # the same positions shifted by whole boxes give the same forces (periodic wrapping)
    a2 = accelerations(pos + np.array([1.0, -2.0, 3.0]), m, eps, box_size=L)
    assert np.allclose(a2, a, rtol=1e-9, atol=1e-12 * np.abs(a).max())
    # momentum residual
    res = np.abs((m[:, None] * a).sum(axis=0)).max() / (m[:, None] * np.abs(a)).sum()
    assert res < MOMENTUM_TOL


def test_threads_and_active(box):
    pos, m, eps, _, _ = box
    n0 = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a1, p1 = accelerations_and_potential(pos, m, eps, box_size=L)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        a2, p2 = accelerations_and_potential(pos, m, eps, box_size=L)
    finally:
        numba.set_num_threads(n0)
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)
    idx = np.arange(0, len(pos), 37)[::-1]
    assert np.array_equal(accelerations(pos, m, eps, box_size=L, active=idx), a1[idx])


@pytest.mark.parametrize("pm_grid", [None, 32])
def test_pair_force_vs_ewald(pm_grid):
    """Classic pair test: 0.1 cell to L/2, six random directions, random positions."""
    rng = np.random.default_rng(11)
    ng = pm_grid or default_pm_grid(2)
    seps = np.geomspace(0.1 * L / ng, 0.5 * L, 25)
    worst = 0.0
    for _ in range(6):
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        x0 = rng.uniform(0, L, 3)
        for s in seps:
            d = s * v
            pos = np.array([x0, x0 + d])
            a = accelerations(pos, np.array([1.0, 1.0]), 0.0, box_size=L, pm_grid=pm_grid)
            _, g = ewald_sum(-d[None, :], L)  # acceleration of particle 0 by particle 1
            worst = max(worst, np.linalg.norm(a[0] - g[0]) / np.linalg.norm(g[0]))
            assert np.allclose(a[1], -a[0], rtol=0.02, atol=1e-3 * np.linalg.norm(g[0]))
    assert worst <= PAIR_TOL
