"""Validation of the cosmological initial conditions (eunha.ics.cosmological, paper section 6.5).

Measured P(k) of dark matter and gas against the CAMB input at a_init (Gaussian and fixed-amplitude
fields), the baryon/CDM transfer ratio, masses, the 2LPT term (recomputed independently from the 1LPT
displacements; sign), velocities as canonical momenta (finite differences in time), unit systems,
determinism, Recfast temperature and entropy, the IC file round trip, glass pre-ICs and the command.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import h5py
import numba
import numpy as np
import pytest
import yaml

from eunha.config.loader import validate_parameters
from eunha.constants import (
    BOLTZMANN_ERG_PER_K,
    PROTON_MASS_G,
    critical_density_cgs,
)
from eunha.ics import GENERATORS, lpt
from eunha.ics.cosmological import (
    VELOCITY_CONVENTION,
    VELOCITY_CONVENTION_GADGET,
    add_ics_arguments,
    gas_entropy,
    ics_command,
    linear_power,
    make_cosmological,
    measure_power,
    write_initial_conditions,
)
from eunha.ics.from_file import read_initial_conditions
from eunha.ics.linear_power import T_CMB_K, recombination_state

#: Gaussian field: per-bin deviation allowed, in units of sigma = P sqrt(2 / n_modes) (7 bins: 4 sigma
#: has a false-alarm probability ~ 4e-4 per build).
GAUSS_SIGMA = 4.0
#: Gaussian field: chi^2 per bin bound (expectation 1; P(chi^2_7 / 7 > 3) ~ 4e-3).
GAUSS_CHI2_PER_BIN = 3.0
#: Fixed amplitudes: measured / input - 1 for k < k_Ny / 2 (measured up to 0.9 % with TSC on 2N, from
#: estimator aliasing and second-order terms; a sqrt(2) amplitude error would be 100 %).
FIXED_RTOL = 0.02
#: Gas / DM power ratio against the input ratio (same phases: estimator errors mostly cancel; 0.2 % seen).
RATIO_RTOL = 0.01
#: Total mass against Omega_m rho_crit L^3 (round-off of N^3 additions).
MASS_RTOL = 1e-12
#: 2LPT displacement recomputed in the test vs the generator's (round-off of the FFTs, relative to max).
LPT2_RTOL = 1e-8
#: Finite-difference velocity check: central difference in a with da/a = 1e-4 (error ~1e-8) and
#: position round-off (~1e-15 L over displacement differences ~1e-5 L) -> 1e-6 margin.
FD_RTOL = 1e-6
#: Same for the 2LPT part alone (differences ~1e-8 L: round-off ~1e-7 relative).
FD2_RTOL = 1e-4
#: Unit systems: the same ICs in Mpc/h, kpc/h and Mpc (round-off of the unit conversions).
UNITS_RTOL = 1e-10
#: Recfast T_b at z = 150 for WMAP-5 (measured 311.9 K; the CMB has 411.5 K): a window of +-6 %.
TB150_RANGE = (293.0, 331.0)
#: Tight coupling at z = 1000: T_b = T_CMB (1 + z) to 1e-4 (measured 4e-5).
TB1000_RTOL = 1e-3
#: Glass pre-ICs: interpolated displacements (cubic B-spline from the 2N mesh) vs the exact Fourier series
#: at the glass positions, rms relative error (measured 1.0e-3 on a 12^3 jittered lattice; trilinear from
#: the N mesh would give ~10 %).
GLASS_RTOL = 3e-3

MPC_H = {"length_in_cm": 3.085678e24, "mass_in_g": 1.98841e43, "velocity_in_cm_per_s": 1e5}


def _params(N=32, L=64.0, a=0.01, gas=True, fixed=False, order=2, seed=7, units=None, cosmo=None, **ic):
    d = {
        "Run": {"box_size": L, "seed": seed},
        "Units": units or MPC_H,
        "Cosmology": {"enabled": True, **(cosmo or {})},
        "Gravity": {"enabled": True},
        "TimeIntegration": {"time_begin": a, "time_end": 1.0},
        "InitialConditions": {"type": "cosmological", "particles_per_side": N, "gas": gas,
                              "fixed_amplitude": fixed, "lpt_order": order, **ic},
    }
    return validate_parameters(d)


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> str:
    """An analytic (BBKS, n_s = 0.96) spectrum table with a distinct baryon shape, for CAMB-free tests."""
    k = np.geomspace(1e-4, 50.0, 300)
    q = k / (0.26 * 0.72)
    t = np.log(1 + 2.34 * q) / (2.34 * q) * (1 + 3.89 * q + (16.1 * q) ** 2 + (5.46 * q) ** 3 + (6.71 * q) ** 4) ** -0.25
    pc = k**0.96 * t**2
    pb = pc * (1.0 - 0.3 * k**2 / (1 + k**2)) ** 2
    path = tmp_path_factory.mktemp("pk") / "pk.txt"
    np.savetxt(path, np.column_stack([k, pc, pb]), header="k [h/Mpc]  P_cdm  P_b")
    return str(path)


def _file(table, **kw):
    return _params(power_spectrum="file", power_spectrum_file=table, **kw)


def _disp(pos, q, box):
    return (pos - q + box / 2) % box - box / 2


# ---------------------------------------------------------------------- P(k)
def test_registered():
    assert GENERATORS["cosmological"] is make_cosmological


def test_power_spectrum_gaussian_matches_input():
    p = _params(fixed=False)
    parts = make_cosmological(p)
    m = measure_power(p, parts)
    for kind in ("dm", "gas"):
        r = m[kind]
        sel = r["k"] < r["k_nyquist"] / 2
        assert sel.sum() >= 6
        sigma = r["P_input"][sel] * np.sqrt(2.0 / r["n_modes"][sel])
        dev = (r["P"][sel] - r["P_input"][sel]) / sigma
        assert np.all(np.abs(dev) < GAUSS_SIGMA), (kind, dev)
        assert np.mean(dev**2) < GAUSS_CHI2_PER_BIN, (kind, dev)


def test_power_spectrum_fixed_amplitude_and_transfer_ratio():
    p = _params(fixed=True)
    parts = make_cosmological(p)
    m = measure_power(p, parts)
    for kind in ("dm", "gas"):
        r = m[kind]
        sel = r["k"] < r["k_nyquist"] / 2
        np.testing.assert_allclose(r["P"][sel], r["P_input"][sel], rtol=FIXED_RTOL)
    dm, gas = m["dm"], m["gas"]
    sel = dm["k"] < dm["k_nyquist"] / 2
    np.testing.assert_allclose(gas["P"][sel] / dm["P"][sel], gas["P_input"][sel] / dm["P_input"][sel],
                               rtol=RATIO_RTOL)
    # the input ratio is CAMB's at z_init (99), not z = 0: baryons still lag at k = 1 h/Mpc
    lp = linear_power(p)
    rb, rc = lp.ratio("baryon", 1.0), lp.ratio("cdm", 1.0)
    assert 0.5 < rb / rc < 0.85
    assert lp.ratio("baryon", 1e-3) / lp.ratio("cdm", 1e-3) == pytest.approx(1.0, abs=0.01)
    om, ob = p.Cosmology.Omega_m, p.Cosmology.Omega_b
    np.testing.assert_allclose(((om - ob) * lp.ratio_cdm + ob * lp.ratio_baryon) / om, 1.0, rtol=1e-6)
    assert lp.sigma8() == pytest.approx(p.Cosmology.sigma8, rel=2e-3)
    # and the measured gas/DM ratio at k ~ 1 is indeed ~ (T_b / T_cdm)^2 < 1
    assert np.all(gas["P"][sel][-3:] / dm["P"][sel][-3:] < 0.8)


# ---------------------------------------------------------------------- masses
@pytest.mark.parametrize("gas", [False, True])
def test_total_mass(table, gas):
    p = _file(table, N=8, gas=gas)
    parts = make_cosmological(p)
    h = p.Cosmology.h
    # rho_crit in internal (h-scaled) units from the cgs value: unit mass mass_in_g / h, length length_in_cm / h
    rho_c = critical_density_cgs(h) * (MPC_H["length_in_cm"] / h) ** 3 / (MPC_H["mass_in_g"] / h)
    L = 64.0
    total = sum(float(np.sum(ps.mass)) for ps in parts.values())
    assert total == pytest.approx(p.Cosmology.Omega_m * rho_c * L**3, rel=MASS_RTOL)
    if gas:
        assert float(np.sum(parts["gas"].mass)) == pytest.approx(p.Cosmology.Omega_b * rho_c * L**3, rel=MASS_RTOL)
        assert parts["gas"].n == parts["dm"].n == 8**3


# ---------------------------------------------------------------------- 2LPT and velocities
def _independent_2lpt(psi1_disp, D1, box):
    """grad phi2 from the Zel'dovich displacement D1 psi1 on the lattice, written independently here."""
    n = psi1_disp.shape[0]
    k = 2 * np.pi * np.fft.fftfreq(n, d=box / n)
    kv = np.meshgrid(k, k, k, indexing="ij")
    F = [np.fft.fftn(psi1_disp[..., i]) for i in range(3)]
    # phi1_ij = -d_j psi1_i / D1
    phi = [[np.real(np.fft.ifftn(-1j * kv[j] * F[i])) / D1 for j in range(3)] for i in range(3)]
    mu2 = (phi[0][0] * phi[1][1] + phi[0][0] * phi[2][2] + phi[1][1] * phi[2][2]
           - phi[0][1] ** 2 - phi[0][2] ** 2 - phi[1][2] ** 2)
    k2 = kv[0] ** 2 + kv[1] ** 2 + kv[2] ** 2
    k2[0, 0, 0] = 1.0
    phi2 = -np.fft.fftn(mu2) / k2
    phi2[0, 0, 0] = 0.0
    # the generator's convention: no power on the Nyquist planes (where i k has no real counterpart)
    h = n // 2
    phi2[h], phi2[:, h], phi2[:, :, h] = 0.0, 0.0, 0.0
    return np.stack([np.real(np.fft.ifftn(1j * kv[i] * phi2)) for i in range(3)], axis=-1)


def test_2lpt_term_sign_and_value(table):
    """x(2LPT) - x(1LPT) = D2 grad phi2 with D2 < 0 (Cosmology.D2), phi2 recomputed from the 1LPT field."""
    n, L, a = 16, 64.0, 0.05
    p1 = _file(table, N=n, a=a, gas=False, order=1)
    p2 = _file(table, N=n, a=a, gas=False, order=2)
    d1 = make_cosmological(p1)["dm"]
    d2 = make_cosmological(p2)["dm"]
    q = lpt.lattice_positions(n, L)
    g = p1.Cosmology.model().growth(a)
    assert g.D2 < 0
    zel = _disp(d1.pos, q, L).reshape(n, n, n, 3)
    expected = g.D2 * _independent_2lpt(zel, g.D1, L).reshape(-1, 3)
    got = _disp(d2.pos, d1.pos, L)
    scale = np.max(np.abs(expected))
    assert scale > 1e-4 * np.max(np.abs(zel))  # the term is not negligible here
    np.testing.assert_allclose(got, expected, atol=LPT2_RTOL * scale)
    # the opposite sign would be off by 2 * scale
    assert np.max(np.abs(got + expected)) > scale


def test_velocities_are_canonical_momenta(table):
    """p = a^2 dx/dt: central difference of positions built at a (1 -+ 1e-4) with the same seed."""
    n, L, a, eps = 16, 64.0, 0.05, 1e-4
    p = _file(table, N=n, a=a, gas=False)
    cosmo = p.Cosmology.model()
    dm = make_cosmological(p)["dm"]
    lo = make_cosmological(_file(table, N=n, a=a * (1 - eps), gas=False))["dm"]
    hi = make_cosmological(_file(table, N=n, a=a * (1 + eps), gas=False))["dm"]
    t_lo = cosmo.cosmic_time(a * (1 - eps), p.Units, True)
    t_hi = cosmo.cosmic_time(a * (1 + eps), p.Units, True)
    xdot = _disp(hi.pos, lo.pos, L) / (t_hi - t_lo)
    np.testing.assert_allclose(dm.vel / a**2, xdot, atol=FD_RTOL * np.max(np.abs(xdot)))
    # the 2LPT part alone: (order 2 - order 1) positions and momenta
    lo1 = make_cosmological(_file(table, N=n, a=a * (1 - eps), gas=False, order=1))["dm"]
    hi1 = make_cosmological(_file(table, N=n, a=a * (1 + eps), gas=False, order=1))["dm"]
    dm1 = make_cosmological(_file(table, N=n, a=a, gas=False, order=1))["dm"]
    xdot2 = (_disp(hi.pos, hi1.pos, L) - _disp(lo.pos, lo1.pos, L)) / (t_hi - t_lo)
    np.testing.assert_allclose((dm.vel - dm1.vel) / a**2, xdot2, atol=FD2_RTOL * np.max(np.abs(xdot2)))


# ---------------------------------------------------------------------- units and determinism
def test_unit_systems(table):
    base = make_cosmological(_file(table, N=8))
    kpc = {**MPC_H, "length_in_cm": 3.085678e21}
    other = make_cosmological(_file(table, N=8, L=64000.0, units=kpc))
    h = 0.72
    mpc = make_cosmological(_file(table, N=8, L=64.0 / h, cosmo={"h_scaled_units": False}))
    for kind in ("dm", "gas"):
        np.testing.assert_allclose(other[kind].pos, 1000.0 * base[kind].pos, rtol=UNITS_RTOL, atol=1e-9)
        np.testing.assert_allclose(other[kind].vel, base[kind].vel, rtol=UNITS_RTOL, atol=1e-12)
        np.testing.assert_allclose(other[kind].mass, base[kind].mass, rtol=UNITS_RTOL)
        np.testing.assert_allclose(mpc[kind].pos, base[kind].pos / h, rtol=UNITS_RTOL, atol=1e-12)
        np.testing.assert_allclose(mpc[kind].vel, base[kind].vel, rtol=UNITS_RTOL, atol=1e-12)
        np.testing.assert_allclose(mpc[kind].mass, base[kind].mass / h, rtol=UNITS_RTOL)
    # A = (gamma - 1) u / rho^(gamma - 1): u is the same, rho in 1e10 Msun / Mpc^3 is h^2 times the h-scaled one
    g = 5.0 / 3.0
    assert mpc["gas"].entropy[0] == pytest.approx(base["gas"].entropy[0] * h ** (2 * (1 - g)), rel=UNITS_RTOL)


def test_reproducible_threads_seed_and_phase_flip(table):
    p = _file(table, N=16)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = make_cosmological(p, workers=1)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = make_cosmological(p, workers=2)
    finally:
        numba.set_num_threads(old)
    for kind in ("dm", "gas"):
        assert np.array_equal(a[kind].pos, b[kind].pos)
        assert np.array_equal(a[kind].vel, b[kind].vel)
    c = make_cosmological(_file(table, N=16, seed=8))
    assert not np.allclose(c["dm"].pos, a["dm"].pos)
    # phase flip: the Zel'dovich displacement and velocity change sign exactly
    z = make_cosmological(_file(table, N=16, order=1))
    zf = make_cosmological(_file(table, N=16, order=1, phase_flip=True))
    for kind, shift in (("dm", 0.0), ("gas", 0.5)):
        q = lpt.lattice_positions(16, 64.0, shift)
        np.testing.assert_allclose(_disp(zf[kind].pos, q, 64.0), -_disp(z[kind].pos, q, 64.0), atol=1e-12)
        np.testing.assert_array_equal(zf[kind].vel, -z[kind].vel)
    # ... and the 2LPT term (quadratic) does not
    f2 = make_cosmological(_file(table, N=16, phase_flip=True))
    q = lpt.lattice_positions(16, 64.0)
    s_plus = _disp(a["dm"].pos, q, 64.0) + _disp(f2["dm"].pos, q, 64.0)  # = 2 D2 psi2
    s_zel = _disp(a["dm"].pos, z["dm"].pos, 64.0)  # = D2 psi2
    np.testing.assert_allclose(s_plus, 2 * s_zel, atol=1e-12)


# ---------------------------------------------------------------------- gas thermodynamics
def test_recfast_temperature():
    p = _params()
    cosmo = p.Cosmology.model()
    t150, xe150 = recombination_state(cosmo, 150.0)
    assert TB150_RANGE[0] < t150 < TB150_RANGE[1] < T_CMB_K * 151
    assert 1e-4 < xe150 < 1e-3
    t1000, _ = recombination_state(cosmo, 1000.0)
    assert t1000 == pytest.approx(T_CMB_K * 1001, rel=TB1000_RTOL)


@pytest.mark.parametrize("given", [None, 250.0])
def test_gas_entropy_uniform_from_temperature(table, given):
    a = 1.0 / 151.0
    p = _file(table, N=8, a=a, gas_temperature_K=given)
    parts = make_cosmological(p)
    A = parts["gas"].entropy
    assert np.all(A == A[0])
    if given is None:
        temp, x_e = recombination_state(p.Cosmology.model(), 150.0)
    else:
        temp, x_e = given, 0.0
    mu = 1.0 / (0.76 * (1.0 + x_e) + 0.24 / 4.0)
    g, h = 5.0 / 3.0, 0.72
    # independently in cgs: P / rho = k T / (mu m_p), A = (P/rho) rho^(1-gamma), rho = Omega_b rho_c / a^3
    rho_cgs = 0.044 * critical_density_cgs(h) / a**3
    A_cgs = BOLTZMANN_ERG_PER_K * temp / (mu * PROTON_MASS_G) * rho_cgs ** (1 - g)
    # internal: u in (km/s)^2, rho in (1e10 Msun/h) / (Mpc/h)^3
    rho_unit = (MPC_H["mass_in_g"] / h) / (MPC_H["length_in_cm"] / h) ** 3
    A_int = A_cgs / MPC_H["velocity_in_cm_per_s"] ** 2 * rho_unit ** (g - 1)
    assert A[0] == pytest.approx(A_int, rel=1e-10)
    assert gas_entropy(p) == A[0]


# ---------------------------------------------------------------------- IC file and command
def test_write_read_round_trip(tmp_path, table):
    """Files with GADGET velocities (what from_file assumes for cosmological runs) read back to the arrays;
    the default file stores p itself, with the Header's VelocityConvention."""
    p = _file(table, N=8)
    path = tmp_path / "ics.hdf5"
    parts = write_initial_conditions(p, path, gadget_velocities=True)
    back = read_initial_conditions(str(path), p)
    for kind in ("dm", "gas"):
        for name in ("pos", "mass", "ids"):
            assert np.array_equal(getattr(back[kind], name), getattr(parts[kind], name)), (kind, name)
        np.testing.assert_allclose(back[kind].vel, parts[kind].vel, rtol=1e-14, atol=0)
    assert np.array_equal(back["gas"].entropy, parts["gas"].entropy)
    with h5py.File(path, "r") as f:
        assert f["Header"].attrs["VelocityConvention"].decode() == VELOCITY_CONVENTION_GADGET
    path_p = tmp_path / "ics_p.hdf5"
    write_initial_conditions(p, path_p, parts)
    with h5py.File(path_p, "r") as f:
        hdr = f["Header"].attrs
        assert hdr["Time"] == pytest.approx(0.01) and hdr["Redshift"] == pytest.approx(99.0)
        assert hdr["VelocityConvention"].decode() == VELOCITY_CONVENTION
        assert list(hdr["NumPart_Total"][:2]) == [512, 512]
        assert hdr["MassTable"][1] == parts["dm"].mass[0] and hdr["MassTable"][0] == parts["gas"].mass[0]
        assert hdr["BoxSize"] == 64.0 and hdr["HubbleParam"] == 0.72 and hdr["OmegaBaryon"] == 0.044
        assert "InternalEnergy" not in f["PartType0"]
        for kind, group in (("gas", "PartType0"), ("dm", "PartType1")):
            assert np.array_equal(f[group]["Velocities"][...], parts[kind].vel)
            assert np.array_equal(f[group]["Coordinates"][...], parts[kind].pos)


def test_reader_honours_velocity_convention(tmp_path, table):
    p = _file(table, N=8)
    path = tmp_path / "ics_p.hdf5"
    parts = write_initial_conditions(p, path)
    back = read_initial_conditions(str(path), p)
    assert np.array_equal(back["dm"].vel, parts["dm"].vel)


def _stand_in_glass(path, n, seed=3):
    """A jittered lattice in the unit box written as a glass file (stand-in for a relaxed glass)."""
    from eunha.ics.glass import write_glass

    rng = np.random.default_rng(seed)
    pos = (lpt.lattice_positions(n, 1.0, 0.5) + rng.uniform(-0.3, 0.3, (n**3, 3)) / n) % 1.0
    write_glass(path, pos)
    return pos


def test_glass_pre_ics(tmp_path, table):
    n, L = 12, 64.0
    glass_unit = _stand_in_glass(tmp_path / "glass.hdf5", 6)
    p = _file(table, N=n, pre_ics="glass", glass_file=str(tmp_path / "glass.hdf5"), order=1, fixed=True)
    parts = make_cosmological(p)
    from eunha.ics.glass import tile_glass

    q_dm = tile_glass(glass_unit, 2) * L
    assert parts["dm"].n == parts["gas"].n == n**3
    assert np.all((parts["dm"].pos >= 0) & (parts["dm"].pos < L))
    # exact Zel'dovich displacement of the same field at the glass positions, by a direct Fourier sum
    lp = linear_power(p)
    d1 = p.Cosmology.model().D1(0.01)
    w = lpt.white_noise_k(n, 7, fixed_amplitude=True)
    amp = lambda k: np.sqrt(lp.p_matter(k) / 1.0) * lp.ratio("cdm", k)
    dk = lpt.linear_density_k(w, L, amp) / n**3
    kx, ky, kz = lpt.wave_vectors(n, L)
    K = np.stack(np.meshgrid(kx, ky, kz, indexing="ij"), axis=-1)
    wz = np.where((kz > 0) & (kz < kz[-1]), 2.0, 1.0)[None, None, :] * np.ones(dk.shape)
    sel = np.abs(dk) > 0
    Ks, ds, ws = K[sel], dk[sel], wz[sel]
    k2 = np.sum(Ks**2, axis=1)
    phase = np.exp(1j * (q_dm @ Ks.T))  # (N, modes)
    exact = np.stack([np.real(phase @ (ws * 1j * Ks[:, d] * ds / k2)) for d in range(3)], axis=1) * d1
    got = _disp(parts["dm"].pos, q_dm, L)
    err = np.sqrt(np.mean((got - exact) ** 2) / np.mean(exact**2))
    assert err < GLASS_RTOL
    # gas: the same glass shifted by half a mean spacing
    q_gas = (q_dm + 0.5 * L / n) % L
    assert np.max(np.abs(_disp(parts["gas"].pos, q_gas, L))) < L / n


def test_ics_command(tmp_path, table):
    d = {
        "Run": {"box_size": 64.0, "seed": 3, "name": "cmd"},
        "Units": MPC_H,
        "Cosmology": {"enabled": True},
        "Gravity": {"enabled": True},
        "TimeIntegration": {"time_begin": 0.02, "time_end": 1.0},
        "InitialConditions": {"type": "cosmological", "particles_per_side": 8, "gas": True,
                              "power_spectrum": "file", "power_spectrum_file": table},
    }
    pfile = tmp_path / "ics.yml"
    pfile.write_text(yaml.safe_dump(d))
    parser = argparse.ArgumentParser()
    add_ics_arguments(parser)
    args = parser.parse_args([str(pfile), "--plot", str(tmp_path / "pk.png")])
    assert ics_command(args) == 0
    out = tmp_path / "ics_ics.hdf5"
    assert out.exists() and (tmp_path / "pk.png").stat().st_size > 0
    with h5py.File(out, "r") as f:
        assert f["PartType1/Coordinates"].shape == (512, 3)
    bad = parser.parse_args([str(pfile), "-P", "InitialConditions:particles_per_side=1"])
    with pytest.raises(ValueError, match="particles_per_side"):
        ics_command(bad)
    # through the command line: one line, exit status 2
    from eunha.cli import main

    assert main(["ics", str(pfile), "-P", "InitialConditions:particles_per_side=1"]) == 2
    assert not Path(tmp_path / "nothing.hdf5").exists()
    assert math.isfinite(float(np.sum(read_initial_conditions(str(out), validate_parameters(d))["dm"].mass)))
