"""Isolated tree gravity against direct summation; momentum, threads, active subsets, NaN."""

import numba
import numpy as np
import pytest

from eunha.gravity import (
    accelerations,
    accelerations_and_potential,
    direct_summation,
    potential,
)

N = 10_000
# Issue 3 acceptance: median relative force error <= 1e-3 and 99th percentile <= 1e-2 at the
# default opening criterion (measured here: Plummer 1.9e-4 / 1.2e-3, Hernquist 1.5e-4 / 7e-4).
MEDIAN_TOL = 1e-3
P99_TOL = 1e-2
# Potential: quadrupole-accurate to ~1e-5 median at theta = 0.5 (measured 1.5e-5).
POT_MEDIAN_TOL = 1e-4
# Momentum residual |sum m a| / sum m |a| of the tree (pair forces of multipoles are not
# exactly antisymmetric): measured 1.2e-5 at theta = 0.5.
MOMENTUM_TOL = 1e-4
# Direct summation is exactly antisymmetric pairwise: round-off only (measured 2e-17).
DIRECT_MOMENTUM_TOL = 1e-13


def plummer(n, a, rng):
    r = a / np.sqrt(rng.uniform(0, 1, n) ** (-2 / 3) - 1)
    r = np.minimum(r, 30 * a)
    v = rng.normal(size=(n, 3))
    return r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]


def hernquist(n, a, rng):
    q = rng.uniform(0, 0.999, n)
    r = a * np.sqrt(q) / (1 - np.sqrt(q))
    v = rng.normal(size=(n, 3))
    return r[:, None] * v / np.linalg.norm(v, axis=1)[:, None]


def errors(a, ref):
    return np.linalg.norm(a - ref, axis=1) / np.linalg.norm(ref, axis=1)


@pytest.fixture(scope="module")
def systems():
    rng = np.random.default_rng(42)
    out = {}
    for name, f in (("plummer", plummer), ("hernquist", hernquist)):
        pos = f(N, 1.0, rng)
        m = np.full(N, 1.0 / N)
        eps = 0.01
        a_ref, p_ref = direct_summation(pos, m, eps)
        out[name] = (pos, m, eps, a_ref, p_ref)
    return out


@pytest.mark.parametrize("name", ["plummer", "hernquist"])
def test_tree_vs_direct(systems, name):
    pos, m, eps, a_ref, p_ref = systems[name]
    a, p = accelerations_and_potential(pos, m, eps)
    e = errors(a, a_ref)
    assert np.median(e) <= MEDIAN_TOL
    assert np.percentile(e, 99) <= P99_TOL
    assert np.median(np.abs(p / p_ref - 1)) <= POT_MEDIAN_TOL
    # monopole only is clearly worse: catches a broken quadrupole term
    e_mono = errors(accelerations(pos, m, eps, quadrupole=False), a_ref)
    assert np.median(e_mono) > 2 * np.median(e)
    # smaller theta is more accurate; the relative criterion works too
    e_small = errors(accelerations(pos, m, eps, theta=0.3), a_ref)
    assert np.median(e_small) < np.median(e)
    e_rel = errors(accelerations(pos, m, eps, criterion="relative", alpha=0.002), a_ref)
    assert np.median(e_rel) <= MEDIAN_TOL and np.percentile(e_rel, 99) <= P99_TOL


def test_G_scaling_and_momentum(systems):
    pos, m, eps, a_ref, _ = systems["plummer"]
    a1 = accelerations(pos, m, eps)
    a2 = accelerations(pos, m, eps, G=4.3)
    assert np.array_equal(a2, 4.3 * a1) or np.allclose(a2, 4.3 * a1, rtol=1e-14, atol=0)
    res = np.abs((m[:, None] * a1).sum(axis=0)).max() / (m[:, None] * np.abs(a1)).sum()
    assert res < MOMENTUM_TOL
    res_d = np.abs((m[:, None] * a_ref).sum(axis=0)).max() / (m[:, None] * np.abs(a_ref)).sum()
    assert res_d < DIRECT_MOMENTUM_TOL


def test_threads_and_active(systems):
    pos, m, eps, _, _ = systems["hernquist"]
    n0 = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a1, p1 = accelerations_and_potential(pos, m, eps)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        a2, p2 = accelerations_and_potential(pos, m, eps)
    finally:
        numba.set_num_threads(n0)
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)
    # active subset: the same rows, in the order given; a mask gives increasing order
    rng = np.random.default_rng(3)
    idx = rng.choice(N, 300, replace=False)
    a_act = accelerations(pos, m, eps, active=idx)
    assert a_act.shape == (300, 3)
    assert np.array_equal(a_act, a1[idx])  # group geometry is independent of the active set
    mask = np.zeros(N, bool)
    mask[idx] = True
    assert np.array_equal(potential(pos, m, eps, active=mask), p1[mask])


def test_coincident_particles_and_per_particle_softening():
    rng = np.random.default_rng(5)
    pos = rng.normal(size=(500, 3))
    pos[100:140] = pos[7]  # 41 particles at one point
    m = rng.uniform(0.5, 1.5, 500)
    for eps in (0.0, 0.05):
        a, p = accelerations_and_potential(pos, m, eps)
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(p))
        ad, _ = direct_summation(pos, m, eps)
        assert np.median(errors(a, ad)) < MEDIAN_TOL
    eps_i = rng.uniform(0.01, 0.2, 500)
    a = accelerations(pos, m, eps_i)
    ad, _ = direct_summation(pos, m, eps_i)
    assert np.median(errors(a, ad)) < MEDIAN_TOL
    # a single particle feels nothing
    assert np.array_equal(accelerations(pos[:1], m[:1], 0.1), np.zeros((1, 3)))


def test_two_body_newton():
    """Two unsoftened particles: exactly Newton (they sit in one leaf)."""
    pos = np.array([[0.0, 0, 0], [0.3, 0.4, 0.0]])
    a = accelerations(pos, np.array([2.0, 3.0]), 0.0, G=1.5)
    assert a[0] == pytest.approx(1.5 * 3.0 * np.array([0.3, 0.4, 0]) / 0.5**3, rel=1e-14)
    assert a[1] == pytest.approx(-1.5 * 2.0 * np.array([0.3, 0.4, 0]) / 0.5**3, rel=1e-14)
