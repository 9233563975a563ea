"""Validation of the Ewald-summation reference (Hernquist, Bouchet & Suto 1991)."""

import numpy as np
import pytest

from eunha.gravity import EWALD_MADELUNG, ewald_summation
from eunha.gravity.ewald import ewald_correction, ewald_self_constant, ewald_sum

# The default sums (|n_i| <= 3, |h|^2 <= 10, alpha = 2/L) converge to ~6e-12 (measured against
# |n_i| <= 5, |h|^2 <= 40); 1e-10 leaves margin.
CONVERGED_TOL = 1e-10
# Madelung constant of the simple cubic lattice with neutralising background: 2.8372975 (the
# literature value to the digits quoted).
MADELUNG_TOL = 1e-7
# Trilinear correction table with 32 cells per octant side: force error <= 2e-3 of a single
# pair force at worst (near the faces), median 9e-5; measured.
TABLE_TOL_MEDIAN = 3e-4
TABLE_TOL_MAX = 5e-3
# At r = 1e-3 L the periodic correction to 1/r^2 is ~(4 pi / 3) r^3 / L^3 ~ 4e-9 relative.
NEWTON_TOL = 1e-7
# Sums of antisymmetric pair forces cancel to round-off.
MOMENTUM_TOL = 1e-12
# Perfect lattice: zero force by symmetry, up to table round-off.
LATTICE_TOL = 1e-10
TABLE = 32


def test_sums_converged_and_alpha_independent():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.5, 0.5, (6, 3))
    p1, g1 = ewald_sum(d, 1.0)
    p2, g2 = ewald_sum(d, 1.0, nreal=5, hmax2=40)
    p3, g3 = ewald_sum(d, 1.0, alpha=3.0, nreal=4, hmax2=40)
    for p, g in ((p2, g2), (p3, g3)):
        assert np.abs(g1 - g).max() < CONVERGED_TOL
        assert np.abs(p1 - p).max() < CONVERGED_TOL
    # periodicity and the box-size scaling psi ~ 1/L, grad ~ 1/L^2
    _, g4 = ewald_sum(d + np.array([1.0, -2.0, 3.0]), 1.0)
    assert np.abs(g4 - g1).max() < CONVERGED_TOL
    p5, g5 = ewald_sum(2.5 * d, 2.5)
    assert p5 == pytest.approx(p1 / 2.5, rel=1e-9)
    assert g5 == pytest.approx(g1 / 2.5**2, rel=1e-9)


def test_madelung_constant():
    assert ewald_self_constant(1.0) == pytest.approx(-2.8372975, abs=MADELUNG_TOL)
    assert ewald_self_constant(2.0) * 2.0 == pytest.approx(-EWALD_MADELUNG, rel=1e-12)


def test_symmetry_points_have_zero_force_and_small_r_is_newtonian():
    _, g = ewald_sum(np.array([[0.5, 0, 0], [0.5, 0.5, 0], [0.5, 0.5, 0.5]]), 1.0)
    assert np.abs(g).max() < CONVERGED_TOL
    d = np.array([[1e-3, 0, 0], [0, -1e-3, 0], [6e-4, 6e-4, 5e-4]])
    _, g = ewald_sum(d, 1.0)
    r = np.linalg.norm(d, axis=1)
    newton = -d / r[:, None] ** 3
    assert np.abs(g - newton).max() / np.abs(newton).max() < NEWTON_TOL


def test_correction_table_against_direct_sums():
    rng = np.random.default_rng(1)
    d = rng.uniform(-0.5, 0.5, (400, 3))
    pc, gc = ewald_correction(d, 1.0, table_size=TABLE)
    pe, ge = ewald_sum(d, 1.0, correction=True)
    r = np.linalg.norm(d, axis=1)
    pair = np.linalg.norm(ge - d / r[:, None] ** 3, axis=1)  # |total pair force|
    err = np.linalg.norm(gc - ge, axis=1) / pair
    assert np.median(err) < TABLE_TOL_MEDIAN
    assert err.max() < TABLE_TOL_MAX
    assert np.abs(pc - pe).max() < TABLE_TOL_MAX


def test_nbody_reference():
    """Lattice: zero force; random set: forces sum to zero and agree with the direct sums."""
    g = (np.arange(4) + 0.5) / 4
    lat = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    a, p = ewald_summation(lat, np.full(64, 1 / 64), 1.0, table_size=TABLE)
    assert np.abs(a).max() < LATTICE_TOL
    assert np.ptp(p) < LATTICE_TOL
    # energy of a lattice of 64 equal masses = that of a single particle in a box of L/4
    assert p[0] == pytest.approx(EWALD_MADELUNG * 4 / 64 * 1.0, rel=1e-3)

    rng = np.random.default_rng(2)
    n = 200
    pos = rng.uniform(0, 1, (n, 3))
    m = rng.uniform(0.5, 1.5, n)
    a, p = ewald_summation(pos, m, 1.0, softening=0.002, table_size=TABLE)
    total = (m[:, None] * a).sum(axis=0)
    assert np.abs(total).max() < MOMENTUM_TOL * (m[:, None] * np.abs(a)).sum()
    # a few targets against the untabulated sums (unsoftened pairs are beyond h here)
    for i in (0, 7, 42):
        d = pos[i] - np.delete(pos, i, axis=0)
        d -= np.round(d)
        _, gr = ewald_sum(d, 1.0)
        ai = (np.delete(m, i)[:, None] * gr).sum(axis=0)
        r = np.linalg.norm(d, axis=1)
        if r.min() > 2.8 * 0.002:
            assert np.linalg.norm(a[i] - ai) / np.linalg.norm(ai) < 1e-4
