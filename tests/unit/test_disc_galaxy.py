"""The isolated disc galaxy's initial conditions (eunha.ics.disc_galaxy, problem ``disc_galaxy``): the rotation
curve against direct summation over the realised particles, the gas's vertical equilibrium against the
self-gravitating isothermal sheet, the realised profiles and dispersions against the model, and the refusals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from eunha.config import ConfigError, load_parameters
from eunha.constants import BOLTZMANN_ERG_PER_K, GRAVITATIONAL_CONSTANT_CGS, KPC_CM, PROTON_MASS_G, SOLAR_MASS_G
from eunha.ics.disc_galaxy import (
    DiscModel,
    _deviates,
    _disc_vc_sq,
    _thin_disc_vc_sq,
    circular_velocity_sq,
    disc_mass_fraction,
    epicyclic,
    gas_vertical_structure,
    realise_disc,
    sample_exponential_radii,
    sech2_vertical_transform,
    stellar_kinematics,
    stellar_vertical_dispersion,
    vertical_grid,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "disc" / "disc_stability.yml"
# kpc, 1e10 Msun, km/s
G = GRAVITATIONAL_CONSTANT_CGS * SOLAR_MASS_G * 1e10 / (KPC_CM * 1e10)
CS2 = BOLTZMANN_ERG_PER_K * 1e4 / (0.59 * PROTON_MASS_G) / 1e10
PAPER_HALOS = [{"type": "hernquist", "mass": 1.375, "scale_length": 0.8},
               {"type": "hernquist", "mass": 22.0, "scale_length": 10.0}]


def paper_model(**kw):
    args = dict(m_star=3.715, m_gas=0.4125, r_d=3.33, z0=0.3, r_max=33.3, q_ref=1.5, r_ref=8.5, cs2=CS2,
                potentials=PAPER_HALOS, G=G)
    args.update(kw)
    return DiscModel(**args)


def test_sech2_vertical_transform_against_quadrature():
    for a in (1e-3, 0.3, 1.0, 5.0, 50.0):
        num = quad(lambda u: np.cosh(u) ** -2 * np.exp(-a * u), 0.0, 60.0, limit=200)[0]
        assert abs(float(sech2_vertical_transform(a)) / num - 1.0) < 1e-10


def test_hankel_integral_reproduces_freeman_for_a_thin_disc():
    """All the mass in the (thin) gas layer: the Hankel integral must give Freeman's closed form."""
    m = paper_model(m_star=0.0, m_gas=4.0, potentials=[])
    r = np.geomspace(0.1 * m.r_d, m.r_max, 40)
    ratio = _disc_vc_sq(r, m) / _thin_disc_vc_sq(r, m.sigma0(4.0), m.r_d, G)
    assert np.max(np.abs(ratio - 1.0)) < 2e-4


def test_rotation_curve_against_direct_summation_over_the_particles():
    """The thick stellar disc's mid-plane v_c^2 against the direct-summation force of 40,000 realised particles,
    averaged over 256 points per ring: within 1% at 2-10 kpc (measured <= 0.2%); the razor-thin formula is
    8.5% high at R_d and would fail."""
    from eunha.gravity import direct_summation

    m = paper_model(m_gas=0.0, potentials=[])
    n = 40000
    u = _deviates(n, 3, 1, "quasi_random")
    r = sample_exponential_radii(u[:, 0], m.r_d, m.r_max)
    phi = 2.0 * math.pi * u[:, 1]
    pos = np.stack([r * np.cos(phi), r * np.sin(phi), m.z0 * np.arctanh(2.0 * u[:, 2] - 1.0)], axis=1)
    rings = np.array([2.0, 3.33, 5.0, 6.66, 10.0])
    ang = 2.0 * math.pi * (np.arange(256) + 0.5) / 256
    rr = np.repeat(rings, ang.size)
    tp = np.stack([rr * np.tile(np.cos(ang), rings.size), rr * np.tile(np.sin(ang), rings.size),
                   np.zeros(rr.size)], axis=1)
    acc = direct_summation(np.concatenate([pos, tp]), np.concatenate([np.full(n, m.m_star / n), np.zeros(rr.size)]),
                           0.05, G=G, targets=np.arange(n, n + rr.size))
    acc = acc[0] if isinstance(acc, tuple) else acc
    vc2_particles = (-(acc[:, 0] * tp[:, 0] + acc[:, 1] * tp[:, 1])).reshape(rings.size, ang.size).mean(axis=1)
    vc2 = circular_velocity_sq(m, rings)
    assert np.max(np.abs(vc2_particles / vc2 - 1.0)) < 1e-2
    thin = _thin_disc_vc_sq(rings, m.sigma0(m.m_star), m.r_d, G)
    assert thin[1] / vc2[1] - 1.0 > 0.05  # the thickness matters at this z_0 / R_d


def test_gas_alone_is_the_self_gravitating_isothermal_sheet():
    """No stars, no external potential: rho_g = Sigma_g / (2 z_g) sech^2(z / z_g), z_g = c_s^2 / (pi G Sigma_g),
    to 1e-3 for z < 3 z_g (measured 4.5e-4: the trapezoidal rule on the grid)."""
    m = paper_model(m_star=0.0, potentials=[])
    r = np.array([1.0, 3.33, 8.0])
    z = vertical_grid(m)
    rho = gas_vertical_structure(m, r, z)
    sig = m.surface_density(r, m.m_gas)
    zg = CS2 / (math.pi * G * sig)
    for k in range(r.size):
        sel = z < 3.0 * zg[k]
        exact = sig[k] / (2.0 * zg[k]) / np.cosh(z[sel] / zg[k]) ** 2
        assert np.max(np.abs(rho[k, sel] / exact - 1.0)) < 1e-3


def test_gas_equilibrium_balances_pressure_and_gravity():
    """With stars and halo: c_s^2 dln rho/dz = -g_z on the grid, g_z from the independent pieces (the stellar
    sheet's 2 pi G Sigma_* tanh(z / z_0), the gas column, the Hernquist potentials' exact field)."""
    from eunha.gravity import external_accelerations

    m = paper_model()
    r = np.array([2.0, 8.5])
    z = vertical_grid(m)
    rho = gas_vertical_structure(m, r, z)
    for k in range(r.size):
        sel = (z > 0.05 * m.z0) & (rho[k] > 1e-6 * rho[k, 0])
        zs = z[sel]
        col = 2.0 * np.concatenate([[0.0], np.cumsum(0.5 * (rho[k, 1:] + rho[k, :-1]) * np.diff(z))])[sel]
        p = np.stack([np.full(zs.size, r[k]), np.zeros(zs.size), zs], axis=1)
        g = (2.0 * math.pi * G * (m.surface_density(r[k], m.m_star) * np.tanh(zs / m.z0) + col)
             - external_accelerations(p, PAPER_HALOS, G=G)[:, 2])
        dlnrho = np.gradient(np.log(rho[k]), z)[sel]
        assert np.max(np.abs(-CS2 * dlnrho / g - 1.0)) < 0.02


def test_stellar_jeans_dispersion_of_the_isolated_sheet_and_with_the_bulge():
    """Stars alone: the vertical Jeans equation gives the isothermal sheet's pi G Sigma_* z_0 at every height
    (to 3e-3 below 2 z_0, 1e-2 below 5 z_0: the trapezoidal rule on the grid); with gas and the paper's bulge and halo the mid-plane value is higher, most of all
    in the inner disc."""
    alone = paper_model(m_gas=0.0, potentials=[])
    r = np.array([1.0, 3.33, 8.5])
    z = vertical_grid(alone)
    s2 = stellar_vertical_dispersion(alone, r, z, np.zeros((r.size, z.size)))
    sheet = math.pi * G * alone.surface_density(r, alone.m_star) * alone.z0
    for top, tol in ((2.0, 3e-3), (5.0, 1e-2)):
        sel = z < top * alone.z0
        assert np.max(np.abs(s2[:, sel] / sheet[:, None] - 1.0)) < tol
    full = paper_model()
    s2 = stellar_vertical_dispersion(full, r, z, gas_vertical_structure(full, r, z))
    boost = s2[:, 0] / sheet
    assert np.all(boost > 1.05) and boost[0] > boost[1] > boost[2]


def test_realised_profiles_and_kinematics_follow_the_model():
    m = paper_model()
    parts = realise_disc(m, 30000, 10000, seed=3)
    for kind in ("stars", "gas"):
        pos = parts[kind][0]
        r = np.hypot(pos[:, 0], pos[:, 1])
        for x in (0.5, 1.0, 2.0, 4.0):  # cumulative mass at x R_d: the truncated exponential, to 0.5%
            want = disc_mass_fraction(x) / disc_mass_fraction(m.r_max / m.r_d)
            assert abs(np.mean(r < x * m.r_d) - want) < 5e-3
    pos, vel = parts["stars"]
    assert abs(np.mean(np.abs(pos[:, 2]) < m.z0) - math.tanh(1.0)) < 5e-3  # sech^2 layer
    r = np.hypot(pos[:, 0], pos[:, 1])
    v_r = (pos[:, 0] * vel[:, 0] + pos[:, 1] * vel[:, 1]) / r
    v_phi = (pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]) / r
    ring = (r > 7.5) & (r < 9.5)
    mean_phi, s_r, s_phi = stellar_kinematics(m, np.array([8.5]))
    _, _, kappa2 = epicyclic(m, np.array([8.5]))
    assert abs(np.std(v_r[ring]) / s_r[0] - 1.0) < 0.05
    assert abs(np.mean(v_phi[ring]) / mean_phi[0] - 1.0) < 0.01
    q = np.std(v_r[ring]) * math.sqrt(kappa2[0]) / (3.36 * G * m.surface_density(8.5, m.m_star))
    assert abs(q / 1.5 - 1.0) < 0.05
    # the gas rotates close to v_c (its pressure support is small at 1e4 K), slower than v_c outside
    gpos, gvel = parts["gas"]
    gr = np.hypot(gpos[:, 0], gpos[:, 1])
    g_phi = (gpos[:, 0] * gvel[:, 1] - gpos[:, 1] * gvel[:, 0]) / gr
    vc = np.sqrt(circular_velocity_sq(m, gr))
    sel = (gr > 2.0) & (gr < 15.0)
    assert 0.97 < np.mean(g_phi[sel] / vc[sel]) < 1.0


def test_heavy_disc_and_bad_parameters_are_refused():
    with pytest.raises(ConfigError, match="too heavy for its halo"):
        load_parameters(EXAMPLE, ["InitialConditions:star_mass_msun=3e11",
                                  "Gravity:external=[{type: hernquist, mass: 0.1, scale_length: 10.0}]"])
    with pytest.raises(ConfigError, match="gas_particles"):
        load_parameters(EXAMPLE, ["InitialConditions:gas_particles=50000"])
    with pytest.raises(ConfigError, match="centred at"):
        load_parameters(EXAMPLE, ["Gravity:external=[{type: hernquist, mass: 22.0, scale_length: 10.0, "
                                  "centre: [1.0, 0.0, 0.0]}]"])
    with pytest.raises(ConfigError, match="isolated 3D system"):
        load_parameters(EXAMPLE, ["Run:periodic=true", "Run:box_size=100.0"])


def test_disc_stays_in_equilibrium_for_ten_myr(tmp_path):
    """20,000 particles for 10 Myr with the example's parameters: energy conserved to 1e-3; the stars' median
    radius changes by less than 2% and their median height, inside 2 kpc and at 2-5 kpc, by less than 8%
    (measured +4% and +7%; the plane-parallel vertical field is good to ~z_0 / R_d).  An isolated-sheet
    dispersion, which ignores the bulge, lets the inner layer collapse by 16% in this time and fails."""
    from eunha.io.snapshot import read_snapshot
    from eunha.simulation import Simulation

    p = load_parameters(EXAMPLE, ["InitialConditions:particles=20000", "TimeIntegration:time_end=0.0102",
                                  "Output:times=[0.0102]", "Output:progress_bar=false"])
    s = Simulation(p, tmp_path).run()
    assert abs(s.energy_relative_error) < 1e-3
    first, last = (np.asarray(read_snapshot(f)["PartType4"]["Coordinates"]) for f in (s.snapshots[0], s.snapshots[-1]))

    def sizes(x):
        r = np.hypot(x[:, 0], x[:, 1])
        return [np.median(r)] + [np.median(np.abs(x[(r > lo) & (r < hi), 2])) for lo, hi in ((0, 2), (2, 5))]

    (r0, za0, zb0), (r1, za1, zb1) = sizes(first), sizes(last)
    assert abs(r1 / r0 - 1.0) < 0.02
    assert abs(za1 / za0 - 1.0) < 0.08 and abs(zb1 / zb0 - 1.0) < 0.08
