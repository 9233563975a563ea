"""Unit tests of the particle-mesh long-range force."""

import numpy as np
import pytest

from eunha.gravity.ewald import ewald_sum
from eunha.gravity.pm import assign_mass, pm_long_range
from eunha.gravity.softening import short_range_d1

# Mass assignment only adds weights that sum to one: exact up to round-off.
MASS_TOL = 1e-12
# Pair test of the PM part alone, relative to the total (Ewald) pair force, 2 cells to L/2:
# TSC + deconvolution + ik differentiation measured <= 4e-3 at 32^3; the issue asks for 1%.
TSC_PAIR_TOL = 1e-2
# CIC (p = 2) is measured at <= 1.8e-2 in the same test.
CIC_PAIR_TOL = 3e-2
# A perfect lattice on the mesh nodes has zero force by symmetry (round-off of the FFTs).
LATTICE_TOL = 1e-10

NG = 32
L = 1.0
RS = 1.25 * L / NG


@pytest.mark.parametrize("scheme", ["ngp", "cic", "tsc"])
def test_mass_conservation(scheme):
    rng = np.random.default_rng(0)
    pos = rng.uniform(-0.2, 1.2, (1000, 3))  # wrapped periodically
    pos[:5] = [
        [0, 0, 0],
        [1 - 1e-17, 0.5, 0.5],
        [0.999999, 0.999999, 0.0],
        [-1e-17, 0, 0],
        [1, 1, 1],
    ]
    m = rng.uniform(0.5, 1.5, 1000)
    grid = assign_mass(pos, m, 16, 1.0, scheme)
    assert grid.sum() == pytest.approx(m.sum(), rel=MASS_TOL)
    assert grid.min() >= 0.0


def _pair_errors(scheme, differentiation="spectral"):
    rng = np.random.default_rng(1)
    src = np.array([[0.3141, 0.2718, 0.5772]])
    n = 300
    r = np.exp(rng.uniform(np.log(2 * L / NG), np.log(0.5 * L), n))
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    d = r[:, None] * v
    acc, _ = pm_long_range(
        src, np.ones(1), L, NG, RS, targets=src + d, scheme=scheme, differentiation=differentiation
    )
    _, g = ewald_sum(d, L)
    short = np.array([short_range_d1(x, 0.0, 0.5 / RS) for x in r])[:, None] * d
    return np.linalg.norm(acc + short - g, axis=1) / np.linalg.norm(g, axis=1)


def test_pm_pair_force_tsc_vs_cic():
    e_tsc = _pair_errors("tsc")
    e_cic = _pair_errors("cic")
    assert e_tsc.max() < TSC_PAIR_TOL
    assert e_cic.max() < CIC_PAIR_TOL
    assert e_tsc.max() < 0.5 * e_cic.max()  # the higher-order window must be better
    assert _pair_errors("tsc", "fd4").max() < TSC_PAIR_TOL


def test_pm_attraction_sign_and_lattice():
    src = np.array([[0.5, 0.5, 0.5]])
    tgt = np.array([[0.6, 0.5, 0.5], [0.5, 0.35, 0.5]])
    acc, pot = pm_long_range(src, np.ones(1), L, NG, RS, targets=tgt, want_pot=True)
    assert acc[0, 0] < 0 and acc[1, 1] > 0  # towards the source
    assert pot[0] < pot[1]  # erf(r / 2 r_s) / r decreases with r: deeper at the closer target
    # simple cubic lattice on the mesh nodes: zero force everywhere on the lattice
    g = (np.arange(8) + 0.0) / 8
    lat = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    a, _ = pm_long_range(lat, np.full(len(lat), 1.0 / len(lat)), L, 16, 1.25 / 16)
    assert np.abs(a).max() < LATTICE_TOL
