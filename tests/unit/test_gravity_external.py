"""Unit tests of the external (analytic) potentials."""

import numpy as np
import pytest

from eunha.gravity import (
    EXTERNAL_POTENTIALS,
    Hernquist,
    external_accelerations,
    external_potential,
    make_external,
)

# Central differences with step 1e-6 on O(1) scales: truncation + round-off ~1e-9.
FD_TOL = 1e-7


def test_hernquist_values_and_gradient():
    hq = Hernquist(mass=2.0, scale_length=0.5, center=(0.1, -0.2, 0.3))
    rng = np.random.default_rng(4)
    x = rng.normal(size=(50, 3)) + np.array(hq.center)
    G = 1.7
    acc = hq.accelerations(x, G)
    pot = hq.potential(x, G)
    r = np.linalg.norm(x - np.array(hq.center), axis=1)
    assert pot == pytest.approx(-G * 2.0 / (r + 0.5), rel=1e-14)
    # |a| r^2 / G = M(<r) (Newton's shell theorem for a spherical mass)
    assert np.linalg.norm(acc, axis=1) * r**2 / G == pytest.approx(hq.enclosed_mass(r), rel=1e-12)
    # a = -grad phi
    d = 1e-6
    for ax in range(3):
        e = np.zeros(3)
        e[ax] = d
        fd = -(hq.potential(x + e, G) - hq.potential(x - e, G)) / (2 * d)
        assert acc[:, ax] == pytest.approx(fd, rel=FD_TOL, abs=FD_TOL)
    # centre: no NaN
    assert np.all(hq.accelerations(np.array([hq.center]), G) == 0.0)


def test_registry_and_sum():
    assert EXTERNAL_POTENTIALS["hernquist"] is Hernquist
    specs = [
        {"type": "hernquist", "mass": 1.0, "scale_length": 0.2},
        {"type": "hernquist", "mass": 3.0, "scale_length": 1.0, "center": [1, 0, 0]},
    ]
    pots = make_external(specs)
    assert pots[1] == Hernquist(3.0, 1.0, (1.0, 0.0, 0.0))
    x = np.array([[0.5, 0.5, 0.0], [2.0, 0.0, 1.0]])
    a = external_accelerations(x, specs, G=2.0)
    assert a == pytest.approx(pots[0].accelerations(x, 2.0) + pots[1].accelerations(x, 2.0))
    p = external_potential(x, pots, G=2.0)
    assert p == pytest.approx(pots[0].potential(x, 2.0) + pots[1].potential(x, 2.0))
    with pytest.raises(ValueError, match="unknown external potential"):
        make_external([{"type": "nfw", "mass": 1.0}])
    with pytest.raises(ValueError):
        Hernquist(1.0, 0.0)
