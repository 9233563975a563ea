"""The Kelvin-Helmholtz problem (eunha.problems.kelvin_helmholtz) and its diagnostics (eunha.analysis.kelvin_helmholtz).

* the initial conditions: equal masses, every row of each lattice at the column mass of its centre, the SPH density
  within 1% of McNally's rho(y) away from the interfaces (measured: 0.73% at n_dense = 64, n_ngb = 20), the SPH
  pressure uniform, the velocity profile and the seed exact, the mode amplitude of the ICs equal to the seed's;
* the paper's set-up: units, pressure equilibrium, eq. 35, the lattices' spacing ratio; 3D extrusion;
* parameter cross-checks; a smoke run of a few steps at n_dense = 32.
"""

import math

import numpy as np
import pytest

from eunha.analysis.kelvin_helmholtz import (
    analytic_initial_amplitude,
    mixing_fraction,
    mode_amplitude,
)
from eunha.config import ConfigError, validate_parameters
from eunha.problems.kelvin_helmholtz import (
    lattice_layout,
    make_kelvin_helmholtz,
    paper_time_scale,
    profile,
    sph_density_of,
)
from eunha.simulation import Simulation

KPC = {"length_in_cm": 3.0856775814913673e21, "mass_in_g": 1.988409870698051e33, "velocity_in_cm_per_s": 1.0e5}

#: SPH density / rho(y) - 1 of McNally's profile at n_dense = 64, n_ngb = 20, cubic spline, for particles farther
#: than 0.05 (2 L) from the interfaces Y = 1/4, 3/4: measured 0.73% (0.35% at n_dense = 128); the claim is 1%
REALISATION_TOL = 0.01
SEAM_DISTANCE = 0.05
#: everywhere, the seams included (the SPH smoothing of the steep part of the profile): measured 1.75% (64)
REALISATION_TOL_SEAM = 0.025
#: paper set-up (a step): farther than 0.02 from the steps, measured 0.98% at n_dense = 64 (0.16% at 128)
PAPER_TOL, PAPER_SEAM = 0.011, 0.02
#: M of the ICs: McNally's seed exactly (every row's sin^2 sums to n_x/2; only V_i varies along the seam rows)
M0_RTOL_MCNALLY = 1.0e-4
#: the paper's eq. 35 peaks at the steps, where V_i = m/rho_SPH carries the SPH smoothing of the step: measured
#: -1.26% at n_dense = 64
M0_RTOL_PAPER = 0.02


def _params(setup="mcnally", n=64, dim=2, **extra):
    d = {"Run": {"dimension": dim, "box_size": 1.0, "periodic": True},
         "InitialConditions": {"type": "kelvin_helmholtz", "setup": setup, "n_dense": n, **extra},
         "Hydro": {"n_ngb": 20 if dim == 2 else 48, "energy_correction": False},
         "TimeIntegration": {"time_end": 2.0}}
    if setup == "paper":
        d["Units"] = dict(KPC)
        d["TimeIntegration"]["time_end"] = 0.1
    return validate_parameters(d)


@pytest.fixture(scope="module")
def mcnally():
    p = _params()
    return p, make_kelvin_helmholtz(p)["gas"]


def test_masses_equal_and_rows_at_their_column_mass(mcnally):
    p, gas = mcnally
    prof = profile(p)
    lay = lattice_layout(p)
    assert gas.n == lay["n"]
    assert np.all(gas.mass == gas.mass[0])
    assert gas.mass.sum() == pytest.approx(float(prof.column_mass(1.0)), rel=1e-12)  # 1.5 - ... per unit area
    # the lattices: spacing ratio (rho2/rho1)^(1/2) in x
    (nxd, _, _), (nxl, _, _) = lay["dense"], lay["light"]
    assert nxd == 64 and nxl == round(64 / math.sqrt(2.0))
    # every row sits at the centre of its mass interval: mass below the row + half the row = mu(y_row)
    Y = gas.pos[:, 1]
    rows = np.unique(Y)
    m = gas.mass[0]
    start = float(prof.column_mass(rows[0])) - 0.5 * m * np.sum(Y == rows[0])
    below = start
    for y in rows:
        k = np.sum(Y == y)
        assert float(prof.column_mass(y)) == pytest.approx(below + 0.5 * k * m, abs=1e-12)
        below += k * m
    assert below - start == pytest.approx(float(prof.column_mass(1.0)), rel=1e-12)
    # the lattices' seams lie within half a light row of Y = 1/4, 3/4
    dense = np.isin(np.arange(gas.n), np.arange(lay["dense"][0] * lay["dense"][1]))
    assert abs(Y[dense].min() - 0.25) < 0.75 / 64 and abs(Y[dense].max() - 0.75) < 0.75 / 64


def test_sph_density_realises_the_profile(mcnally):
    p, gas = mcnally
    prof = profile(p)
    Y = gas.pos[:, 1]
    err = gas.rho / prof.density(Y) - 1.0
    far = np.minimum(np.abs(Y - 0.25), np.abs(Y - 0.75)) > SEAM_DISTANCE
    assert np.max(np.abs(err[far])) < REALISATION_TOL
    assert np.max(np.abs(err)) < REALISATION_TOL_SEAM
    # gas.rho of the ICs is the project's SPH density (pressure_from: sph)
    np.testing.assert_allclose(gas.rho, sph_density_of(p, gas.pos, gas.mass), rtol=1e-14)


def test_velocity_profile_and_seed_are_exact(mcnally):
    p, gas = mcnally
    X, Y = gas.pos[:, 0], gas.pos[:, 1]
    L = 0.025
    vx = np.select([Y < 0.25, Y < 0.5, Y < 0.75],
                   [0.5 - 0.5 * np.exp((Y - 0.25) / L), -0.5 + 0.5 * np.exp((0.25 - Y) / L),
                    -0.5 + 0.5 * np.exp((Y - 0.75) / L)], 0.5 - 0.5 * np.exp((0.75 - Y) / L))
    np.testing.assert_allclose(gas.vel[:, 0], vx, rtol=0, atol=1e-15)
    np.testing.assert_allclose(gas.vel[:, 1], 0.01 * np.sin(4 * np.pi * X), rtol=0, atol=1e-15)
    assert np.all(gas.vel[:, 2] == 0)
    # McNally's convention: the dense band moves at U2 = -0.5, the light gas at U1 = +0.5
    assert gas.vel[np.argmin(np.abs(Y - 0.5)), 0] == pytest.approx(-0.5, abs=1e-4)
    assert gas.vel[np.argmin(np.abs(Y - 0.0)), 0] == pytest.approx(0.5, abs=1e-4)
    rho = profile(p).density(np.array([0.0, 0.25, 0.5, 0.75]))
    np.testing.assert_allclose(rho, [1.0 + 0.5 * math.exp(-10), 1.5, 2.0 - 0.5 * math.exp(-10), 1.5], rtol=1e-14)


def test_pressure_uniform_after_the_first_density_estimate(tmp_path):
    # at rest (no viscous heating in the first half kick): the scheme's entropy gives P = 2.5 to round-off
    p = _params(n=32, U1=0.0, U2=0.0, seed_amplitude=0.0)
    sim = Simulation(p, tmp_path)
    sim.initialise()
    gas = sim.particles["gas"]
    np.testing.assert_allclose(gas.entropy * gas.rho ** p.Hydro.gamma, 2.5, rtol=1e-12)
    assert np.ptp(gas.entropy) > 0.5 * np.max(gas.entropy)  # the entropy follows the density profile
    # analytic: u from rho(y), the SPH pressure then carries the density error
    q = _params(n=32, pressure_from="analytic")
    g = make_kelvin_helmholtz(q)["gas"]
    np.testing.assert_allclose(g.rho, profile(q).density(g.pos[:, 1]), rtol=1e-15)


def test_mode_amplitude_of_the_ics_is_the_seed(mcnally):
    p, gas = mcnally
    M = mode_amplitude(gas.pos, gas.vel, gas.mass, gas.rho, p.Run.box_vector())
    assert analytic_initial_amplitude("mcnally", 0.01) == 0.01
    assert M == pytest.approx(0.01, rel=M0_RTOL_MCNALLY)
    # a quarter-wavelength shift of x moves the mode into the cosine term: same M
    shifted = gas.pos.copy()
    shifted[:, 0] = np.mod(shifted[:, 0] + 0.125, 1.0)
    assert mode_amplitude(shifted, gas.vel, gas.mass, gas.rho, p.Run.box_vector()) == pytest.approx(M, rel=1e-12)
    # McNally's smooth profile: 17% of the mass already between 1.1 and 1.9
    assert 0.1 < mixing_fraction(gas.mass, gas.rho, 1.0) < 0.25


def test_paper_setup():
    p = _params("paper", n=64)
    gas = make_kelvin_helmholtz(p)["gas"]
    prof = profile(p)
    # units kpc, Msun, km/s: rho_c = 7.22e7, V_s = 8.8, T_s = 55.52 Myr = 0.05678 time units
    assert prof.rho_light == pytest.approx(7.22e7, rel=1e-12) and prof.rho_dense == pytest.approx(1.444e8, rel=1e-12)
    assert prof.V_s == pytest.approx(8.8, rel=1e-12)
    assert paper_time_scale(p) == pytest.approx(0.0567810, rel=1e-5)
    X, Y = gas.pos[:, 0], gas.pos[:, 1]
    dense = (Y > 0.25) & (Y < 0.75)
    np.testing.assert_array_equal(gas.vel[:, 0], np.where(dense, 4.4, -4.4))
    s2 = 2 * (0.05 / math.sqrt(2)) ** 2
    vy = 0.88 * np.sin(4 * np.pi * X) * (np.exp(-(Y - 0.25) ** 2 / s2) + np.exp(-(Y - 0.75) ** 2 / s2))
    np.testing.assert_allclose(gas.vel[:, 1], vy, rtol=0, atol=1e-13)
    # pressure equilibrium at T = 5e4 K (dense) and 1e5 K: P = rho k T / (mu m_p), mu = 0.59
    kT_over_m = 1.380649e-16 * 5e4 / (0.59 * 1.67262192369e-24) / 1e10  # (km/s)^2
    assert prof.P == pytest.approx(1.444e8 * kT_over_m, rel=1e-12)
    u = gas.pending_internal_energy
    np.testing.assert_allclose((2.0 / 3.0) * u * gas.rho, prof.P, rtol=1e-12)
    err = gas.rho / prof.density(Y) - 1.0
    far = np.minimum(np.abs(Y - 0.25), np.abs(Y - 0.75)) > PAPER_SEAM
    assert np.max(np.abs(err[far])) < PAPER_TOL
    M = mode_amplitude(gas.pos, gas.vel, gas.mass, gas.rho, p.Run.box_vector())
    assert M == pytest.approx(analytic_initial_amplitude("paper", 0.88, 0.05 / math.sqrt(2)), rel=M0_RTOL_PAPER)


def test_3d_extrusion_and_counts():
    p = _params(n=12, dim=3)
    gas = make_kelvin_helmholtz(p)["gas"]
    lay = lattice_layout(p)
    (nxd, rd, nzd), (nxl, rl, nzl) = lay["dense"], lay["light"]
    assert (nxd, nzd) == (12, 12) and nxl == nzl == round(12 / 2 ** (1 / 3))
    assert gas.n == nxd * rd * nzd + nxl * rl * nzl == lay["n"]
    assert np.all(gas.mass == gas.mass[0])
    assert gas.mass.sum() == pytest.approx(float(profile(p).column_mass(1.0)), rel=1e-12)
    # every z-plane of a lattice holds the same 2D set-up (the dense lattice's particles come first)
    for lo, hi, nz in ((0, nxd * rd * nzd, nzd), (nxd * rd * nzd, gas.n, nzl)):
        pos, vel = gas.pos[lo:hi], gas.vel[lo:hi]
        planes = np.unique(pos[:, 2])
        assert len(planes) == nz
        ref = None
        for z in planes:
            sel = pos[:, 2] == z
            key = np.lexsort((pos[sel, 1], pos[sel, 0]))
            here = np.concatenate([pos[sel][key, :2], vel[sel][key]], axis=1)
            ref = here if ref is None else ref
            np.testing.assert_array_equal(here, ref)
    assert np.all(gas.vel[:, 2] == 0)


@pytest.mark.parametrize("change, match", [
    ({"Run": {"dimension": 2, "box_size": 1.0, "periodic": False}}, "periodic"),
    ({"Run": {"dimension": 2, "box_size": 2.0, "periodic": True}}, "unit box"),
    ({"Run": {"dimension": 1, "box_size": 1.0, "periodic": True}}, "dimension"),
])
def test_parameter_checks(change, match):
    d = {"Run": {}, "InitialConditions": {"type": "kelvin_helmholtz"}, "TimeIntegration": {"time_end": 1.0}}
    d.update(change)
    with pytest.raises((ConfigError, ValueError), match=match):
        validate_parameters(d)


def test_smoke_run(tmp_path):
    d = {"Run": {"dimension": 2, "box_size": 1.0, "periodic": True},
         "InitialConditions": {"type": "kelvin_helmholtz", "setup": "mcnally", "n_dense": 32},
         "Hydro": {"n_ngb": 20, "energy_correction": False},
         "TimeIntegration": {"time_end": 2.0, "courant": 0.15}, "Output": {"times": [2.0]}}
    p = validate_parameters(d)
    sim = Simulation(p, tmp_path)
    summary = sim.run(stop_after_steps=6)
    gas = sim.particles["gas"]
    assert summary.steps >= 6 and np.all(np.isfinite(gas.pos)) and np.all(np.isfinite(gas.vel))
    assert abs(summary.energy_relative_error) < 1e-3
    M = mode_amplitude(gas.pos, gas.vel, gas.mass, gas.rho, p.Run.box_vector())
    assert 0.005 < M < 0.02
