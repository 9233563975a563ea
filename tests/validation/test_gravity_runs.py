"""Runs with gravity: the Kepler two-body orbit against the exact solution, the Plummer sphere in equilibrium."""

from pathlib import Path

import numpy as np
import pytest

from eunha.analysis.nbody_check import lagrangian_radii, two_body_errors
from eunha.config import load_parameters
from eunha.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: separation-vector error after ~1.1 orbits, in units of a (leapfrog with eta = 0.2, eps = 1e-3: measured 3e-5)
KEPLER_POSITION_TOL = 2e-4
#: relative energy / angular-momentum errors of the orbit (measured 5e-6 mid-orbit / 4e-15)
KEPLER_ENERGY_TOL = 2e-5
KEPLER_ANGMOM_TOL = 1e-10
#: Plummer sphere of 2000 particles over 3 dynamical times: Lagrangian radii 25-75% stay within 4%
#: (Poisson noise of 500-1500 enclosed particles is ~1-2%), energy to 1e-3
PLUMMER_RADIUS_TOL = 0.04
PLUMMER_ENERGY_TOL = 1e-3


def test_two_body_kepler(tmp_path):
    params = load_parameters(EXAMPLES / "two_body" / "two_body.yml",
                             ["TimeIntegration:time_end=7.0", "Output:times=[3.5]"])
    summary = Simulation(params, tmp_path).run()
    ic = params.InitialConditions
    for snap in summary.snapshots:
        e = two_body_errors(snap, 1.0, ic.mass_1, ic.mass_2, ic.semi_major_axis, ic.eccentricity)
        print(e)
        assert e["position_error"] < KEPLER_POSITION_TOL, e
        assert e["energy_error"] < KEPLER_ENERGY_TOL, e
        assert e["angular_momentum_error"] < KEPLER_ANGMOM_TOL, e


def test_plummer_equilibrium(tmp_path):
    params = load_parameters(EXAMPLES / "plummer" / "plummer.yml",
                             ["InitialConditions:particles=2000", "TimeIntegration:time_end=3.0",
                              "Output:times=[1.0, 2.0]", "Gravity:softening=0.05"])
    summary = Simulation(params, tmp_path).run()
    rows = [lagrangian_radii(s, (0.25, 0.5, 0.75)) for s in summary.snapshots]
    r0 = rows[0][1]
    for t, r in rows[1:]:
        dev = np.abs(r / r0 - 1)
        print(t, r, dev)
        assert dev.max() < PLUMMER_RADIUS_TOL, (t, r, r0)
    assert summary.energy_relative_error < PLUMMER_ENERGY_TOL, summary.energy_relative_error
    assert rows[0][0] == pytest.approx(0.0)


#: a test-particle ring on circular orbits in an external Hernquist potential keeps its radius to this
#: relative accuracy over one orbit (KDK with >= 2000 steps per orbit: measured 1.8e-6)
RING_RADIUS_TOL = 1e-5


def test_external_hernquist_circular_orbits(tmp_path):
    """Gravity.external alone (no self-gravity): circular orbits v_c^2 = G M r / (r + a)^2 stay circular."""
    import h5py
    import yaml

    G, M, a, r = 1.0, 1.0, 1.0, 2.0
    vc = np.sqrt(G * M * r) / (r + a)
    period = 2 * np.pi * r / vc
    phi = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    pos = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(8)], axis=1)
    vel = np.stack([-vc * np.sin(phi), vc * np.cos(phi), np.zeros(8)], axis=1)
    ic = tmp_path / "ring.hdf5"
    with h5py.File(ic, "w") as f:
        g = f.create_group("PartType1")
        g["Coordinates"] = pos
        g["Velocities"] = vel
        g["Masses"] = np.full(8, 1e-10)
        g["ParticleIDs"] = np.arange(1, 9)
    params = {
        "Run": {"dimension": 3, "periodic": False},
        "InitialConditions": {"type": "file", "path": str(ic)},
        "Hydro": {"enabled": False},
        "Gravity": {"enabled": False, "G": G,
                    "external": [{"type": "hernquist", "mass": M, "scale_length": a}]},
        "TimeIntegration": {"time_end": float(period), "max_step": float(period) / 2000},
    }
    path = tmp_path / "ring.yml"
    path.write_text(yaml.safe_dump(params))
    summary = Simulation(load_parameters(path), tmp_path / "out").run()
    from eunha.io.snapshot import read_snapshot

    x = read_snapshot(summary.snapshots[-1])["PartType1"]["Coordinates"]
    radius = np.sqrt(np.sum(x**2, axis=1))
    print("ring radius deviation", np.max(np.abs(radius / r - 1)))
    assert np.max(np.abs(radius / r - 1)) < RING_RADIUS_TOL, radius
    # and after one period they are back where they started
    np.testing.assert_allclose(x, pos[np.argsort(np.arange(8))], atol=1e-3 * r)
