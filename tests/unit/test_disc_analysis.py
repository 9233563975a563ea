"""Disc-galaxy analyses (eunha.analysis.disc_analysis, eunha.analysis.disc_command): Kennicutt-Schmidt surface
densities of a uniform disc within the Poisson error, Sigma_SFR of young stars exactly, the power-law fit's slope
and error, the SPH projection (kernel integral, mass conservation at any h, flat slab, uniform T), the phase
diagram's mass and T(u), and the three ``eunha analyse`` commands on a real run's snapshot and on synthetic ones
(figures and tables written and parsed; one-line errors naming the file)."""

import math
from pathlib import Path

import numpy as np
import pytest

from eunha.analysis import disc_analysis as da
from eunha.analysis.disc_command import DiscSnapshot, ks_measure, map_measure, phase_measure
from eunha.cli import main
from eunha.constants import BOLTZMANN_ERG_PER_K, KPC_CM, PROTON_MASS_G, SOLAR_MASS_G, YEAR_S
from eunha.io.snapshot import SnapshotDataset, write_snapshot

ROOT = Path(__file__).resolve().parents[2]
DATA = Path("/work/shared/data")
#: kpc, 1e10 Msun, km/s (the disc example's units; time unit 977.8 Myr)
UNITS = {"length_in_cm": KPC_CM, "mass_in_g": 1e10 * SOLAR_MASS_G, "velocity_in_cm_per_s": 1e5}
T_UNIT_YR = KPC_CM / 1e5 / YEAR_S
MSUN = 1e-10  # one Msun in internal mass units


def write_disc_snapshot(path, gas=None, stars=None, time=1.0, dimension=3, parameters=None, birth=True):
    """A snapshot in eunha's layout; ``gas`` / ``stars``: dicts of arrays in internal units (pos, mass, and
    for gas h, rho, u, optionally sfr; for stars optionally birth, initial_mass)."""
    groups = {}
    if gas is not None:
        n = len(gas["mass"])
        g = {"ParticleIDs": SnapshotDataset(np.arange(n)), "Masses": SnapshotDataset(gas["mass"], (0, 1, 0, 0)),
             "Coordinates": SnapshotDataset(gas["pos"], (1, 0, 0, 0), 1.0),
             "Velocities": SnapshotDataset(gas.get("vel", np.zeros((n, 3))), (1, 0, -1, 0)),
             "SmoothingLength": SnapshotDataset(gas.get("h", np.full(n, 0.5)), (1, 0, 0, 0), 1.0),
             "Density": SnapshotDataset(gas.get("rho", np.full(n, 1e-2)), (-3, 1, 0, 0), -3.0),
             "InternalEnergy": SnapshotDataset(gas.get("u", np.full(n, 100.0)), (2, 0, -2, 0))}
        if "sfr" in gas:
            g["StarFormationRate"] = SnapshotDataset(gas["sfr"], (0, 1, -1, 0))
        groups[0] = g
    if stars is not None:
        n = len(stars["mass"])
        s = {"ParticleIDs": SnapshotDataset(np.arange(n) + 10**6),
             "Masses": SnapshotDataset(stars["mass"], (0, 1, 0, 0)),
             "Coordinates": SnapshotDataset(stars["pos"], (1, 0, 0, 0), 1.0)}
        if birth:
            s["BirthTime"] = SnapshotDataset(stars.get("birth", np.full(n, time - 5.0)), (0, 0, 1, 0))
        if "initial_mass" in stars:
            s["InitialMass"] = SnapshotDataset(stars["initial_mass"], (0, 1, 0, 0))
        groups[4] = s
    write_snapshot(path, groups, time=time, box=np.full(3, 100.0), dimension=dimension, unit_system=UNITS,
                   parameters=parameters or {"Hydro:gamma": 5.0 / 3.0, "Cooling:model": "none"})
    return path


def uniform_disc(rng, n, radius, mass_total):
    r = radius * np.sqrt(rng.random(n))
    phi = 2 * np.pi * rng.random(n)
    pos = np.stack([r * np.cos(phi), r * np.sin(phi), rng.normal(0, 0.05, n)], axis=1)
    return {"pos": pos, "mass": np.full(n, mass_total / n)}


# --------------------------------------------------------------------------------------------- KS


def test_uniform_disc_patches_and_annuli(tmp_path):
    """Uniform Sigma = 10 Msun pc^-2 out to 6 kpc, 40,000 particles: every patch fully inside the disc (about
    200 particles each) and every 0.5 kpc annulus within 4 Poisson sigma (1/sqrt(N_expected)), their means
    within 3 sigma of the mean; the shrinking-sphere centre within 0.1 kpc of the disc's."""
    rng = np.random.default_rng(1)
    sigma0, R = 10.0, 6.0
    n = 40_000
    M = sigma0 * 1e6 * np.pi * R**2  # Msun
    gas = uniform_disc(rng, n, R, M * MSUN)
    # no stars: the gas SFR path, with zero SFR
    gas["sfr"] = np.zeros(n)
    snap = DiscSnapshot(write_disc_snapshot(tmp_path / "uni.hdf5", gas=gas))
    res = ks_measure(snap, patch_kpc=0.75, annulus_width=0.5, radius_kpc=R, centre=["0", "0", "0"], sfr_from="gas")
    p = res["patches"]
    corner = np.hypot(np.abs(p["x"]) + 0.375, np.abs(p["y"]) + 0.375)
    full = corner < R
    assert full.sum() > 100
    n_exp = n * 0.75**2 / (np.pi * R**2)
    rel = p["Sigma_gas"][full] / sigma0 - 1.0
    assert np.all(np.abs(rel) < 4.0 / math.sqrt(n_exp))
    assert abs(rel.mean()) < 3.0 / math.sqrt(n_exp * full.sum())
    a = res["annuli"]
    n_ann = n * (a["R_out"] ** 2 - a["R_in"] ** 2) / R**2
    rel_a = a["Sigma_gas"] / sigma0 - 1.0
    assert a["Sigma_gas"].size == 12
    assert np.all(np.abs(rel_a) < 4.0 / np.sqrt(n_ann))
    assert int(a["N_gas"].sum()) == n
    # zero SFR everywhere: reported as such, nothing fitted
    assert res["fit_patches"]["n_fit"] == 0 and res["fit_patches"]["n_zero"] == p["Sigma_gas"].size
    assert np.all(np.isnan(p["offset_dex"]))
    c = snap.centre(["auto"])
    assert np.hypot(c[0], c[1]) < 0.1


def test_young_star_sfr_exact(tmp_path):
    """Stars of known ages and masses: Sigma_SFR = (mass of those younger than 20 Myr, InitialMass where
    given) / 20 Myr / area, to round-off, in the patch and annulus holding them; older stars count nothing."""
    t_now = 2.0  # internal time units
    ages_myr = np.array([1.0, 5.0, 19.9, 20.1, 100.0, 3.0, 4000.0])
    masses = np.array([1e5, 2e5, 3e5, 4e5, 5e5, 6e5, 7e5])  # Msun
    init = masses * 1.25
    pos = np.array([[0.2, 0.3, 0.0]] * 5 + [[3.1, 0.2, 0.1], [0.1, 0.1, 0.0]])
    stars = {"pos": pos, "mass": masses * MSUN, "initial_mass": init * MSUN,
             "birth": t_now - ages_myr * 1e6 / T_UNIT_YR}
    gas = {"pos": np.array([[0.2, 0.3, 0.0], [3.1, 0.2, 0.0], [-3.0, -3.0, 0.0]]),
           "mass": np.full(3, 1e6 * MSUN)}
    snap = DiscSnapshot(write_disc_snapshot(tmp_path / "young.hdf5", gas=gas, stars=stars, time=t_now))
    ages = snap.star_ages_yr()
    np.testing.assert_allclose(ages, ages_myr * 1e6, rtol=1e-9)
    res = ks_measure(snap, patch_kpc=0.75, annulus_width=0.5, radius_kpc=4.0, age_Myr=20.0,
                     centre=["0", "0", "0"])
    p = res["patches"]
    first = (p["x"] == 0.375) & (p["y"] == 0.375)
    expected = (init[0] + init[1] + init[2]) / 20e6 / 0.75**2
    assert p["Sigma_SFR"][first][0] == pytest.approx(expected, rel=1e-12)
    assert p["N_sf"][first][0] == 3
    second = (p["x"] == 3.375) & (p["y"] == 0.375)
    assert p["Sigma_SFR"][second][0] == pytest.approx(init[5] / 20e6 / 0.75**2, rel=1e-12)
    a = res["annuli"]
    ring = (a["R_in"] == 3.0)
    assert a["Sigma_SFR"][ring][0] == pytest.approx(init[5] / 20e6 / (np.pi * (3.5**2 - 3.0**2)), rel=1e-12)
    inner = a["R_in"] == 0.0  # R = 0.36: stars 0-2 young, 3, 4 old; star 6 (4 Gyr) too
    assert a["Sigma_SFR"][inner][0] == pytest.approx((init[:3].sum()) / 20e6 / (np.pi * 0.25), rel=1e-12)
    # the gas patches: 1e6 Msun / 0.5625 kpc^2 in Msun pc^-2
    assert p["Sigma_gas"][first][0] == pytest.approx(1e6 / 0.5625e6, rel=1e-12)
    assert p["offset_dex"][first][0] == pytest.approx(
        math.log10(expected) - math.log10(2.5e-4 * (1e6 / 0.5625e6) ** 1.4), rel=1e-12)
    assert int(np.sum(p["Sigma_SFR"] == 0)) == res["fit_patches"]["n_zero"] == 1


def test_power_law_fit_slope_and_error():
    """Points on Sigma_SFR = A Sigma^1.4 with 0.25 dex lognormal scatter: the slope within 3 sigma of 1.4 and
    its error within 15% of the analytic sigma / sqrt(S_xx); over 300 realisations the slopes' spread matches
    that error to 10%.  Points below the gas threshold or with zero SFR are not fitted; the latter are counted."""
    rng = np.random.default_rng(7)
    s, n = 0.25, 150
    x = rng.uniform(0.0, 2.5, n)
    g = 10.0**x
    analytic = s / math.sqrt(np.sum((x - x.mean()) ** 2))
    slopes = []
    for k in range(300):
        sfr = 2.5e-4 * g**1.4 * 10.0 ** rng.normal(0.0, s, n)
        f = da.fit_power_law(g, sfr)
        slopes.append(f["slope"])
        if k == 0:
            assert abs(f["slope"] - 1.4) < 3 * f["slope_err"]
            assert f["slope_err"] == pytest.approx(analytic, rel=0.15)
            assert f["scatter_dex"] == pytest.approx(s, rel=0.15)
            assert f["log_amplitude"] == pytest.approx(math.log10(2.5e-4), abs=3 * f["log_amplitude_err"])
            assert f["n_fit"] == n and f["n_zero"] == 0
    assert np.std(slopes) == pytest.approx(analytic, rel=0.1)
    assert abs(np.mean(slopes) - 1.4) < 3 * analytic / math.sqrt(300)
    sfr = 2.5e-4 * g**1.4
    sfr[:10] = 0.0
    f = da.fit_power_law(g, sfr, gas_threshold=10.0)
    above = g > 10.0
    assert f["n_zero"] == int(np.sum(above[:10])) and f["n_fit"] == int(np.sum(above[10:]))
    assert f["slope"] == pytest.approx(1.4, rel=1e-12) and f["slope_err"] < 1e-10


# --------------------------------------------------------------------------------------------- projection


def test_projected_kernel_integral():
    """g(q) integrates to 1 over the plane (trapezoid on the table, 1e-6) and its centre is 6/pi (the cubic
    spline's column through its centre)."""
    tab = da.projected_kernel_table()
    q = np.linspace(0.0, 1.0, tab.size)
    assert np.trapezoid(2 * np.pi * q * tab, q) == pytest.approx(1.0, abs=1e-6)
    assert tab[0] == pytest.approx(6.0 / np.pi, rel=1e-12)
    assert tab[-1] == 0.0 and np.all(np.diff(tab) <= 0)


@pytest.mark.parametrize("h_pixels", [20.0, 100.0, 2.3, 0.8, 0.3])
def test_single_particle_sums_to_its_mass(h_pixels):
    """One particle of mass 3 off the pixel grid: sum(map) dA = 3 to 1e-12 at any h (h < pixel: all in the
    pixel holding it); for h >> pixel the pixel values are m g(R/h) / h^2 to 1e-3 (the renormalisation is
    small); h = 100 pixels (wider than WIDE_FOOTPRINT_PIXELS: analytic total) to 1e-5."""
    n, width = 200 if h_pixels < 50 else 400, 10.0
    dx = width / n
    x0, y0, m = 0.1234, -0.3071, 3.0
    h = h_pixels * dx
    out = da.sph_project([x0], [y0], [h], [m], (-5, 5, -5, 5), n)[0]
    total = out.sum() * dx * dx
    assert total == pytest.approx(m, rel=1e-5 if h_pixels > da.WIDE_FOOTPRINT_PIXELS else 1e-12)
    if h_pixels < 0.5:
        i, j = int((x0 + 5) / dx), int((y0 + 5) / dx)
        assert out[i, j] * dx * dx == pytest.approx(m, rel=1e-12)
        assert np.count_nonzero(out) == 1
    if h_pixels >= 20:
        c = -5 + (np.arange(n) + 0.5) * dx
        X, Y = np.meshgrid(c, c, indexing="ij")
        exact = m * da.projected_kernel(np.hypot(X - x0, Y - y0), h)
        assert np.max(np.abs(out - exact)) < 1e-3 * exact.max()


def test_edges_and_random_particles_conserve_mass():
    """A particle centred on the map's edge puts half its mass inside (1e-3, h = 30 pixels); random particles
    with h from 0.1 to 20 pixels whose footprints lie inside put exactly their mass."""
    n, dx = 100, 0.1
    out = da.sph_project([0.0], [5.0], [3.0], [1.0], (0, 10, 0, 10), n)[0]
    assert out.sum() * dx * dx == pytest.approx(0.5, abs=1e-3)
    rng = np.random.default_rng(3)
    k = 500
    h = 10.0 ** rng.uniform(-2, np.log10(2.0), k)
    x, y = rng.uniform(2.1, 7.9, k), rng.uniform(2.1, 7.9, k)
    m = rng.uniform(0.5, 2.0, k)
    maps = da.sph_project(x, y, h, np.stack([m, 2 * m]), (0, 10, 0, 10), n)
    assert maps[0].sum() * dx * dx == pytest.approx(m.sum(), rel=1e-12)
    np.testing.assert_allclose(maps[1], 2 * maps[0], rtol=1e-14)


def test_uniform_slab_flat_and_uniform_temperature(tmp_path):
    """A uniform slab (cubic lattice, spacing d = 0.25 kpc, h = 4 d = 13 pixels) gives a flat face-on map of its
    surface density (mean to 1e-3, pixel scatter < 1e-4; measured 1.4e-5.  The ripple is the lattice's own: the
    cubic spline summed over a square lattice at h = 2.5 d varies by 0.12%, at 3 d by 0.05%, whatever the
    pixels); gas of one temperature gives T exactly in the
    density-weighted map (sum m T W / sum m W); mu = 0.59 inverts u to T."""
    d = 0.25
    q = (np.arange(-40, 40) + 0.5) * d  # 20 kpc wide, 1 kpc thick
    z = (np.arange(-2, 2) + 0.5) * d
    X, Y, Z = np.meshgrid(q, q, z, indexing="ij")
    pos = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    npart = pos.shape[0]
    m_each = 1e5  # Msun
    T0 = 8000.0
    u_cgs = BOLTZMANN_ERG_PER_K * T0 / ((2.0 / 3.0) * 0.59 * PROTON_MASS_G)
    gas = {"pos": pos, "mass": np.full(npart, m_each * MSUN), "h": np.full(npart, 4.0 * d),
           "u": np.full(npart, u_cgs / 1e10)}
    snap = DiscSnapshot(write_disc_snapshot(tmp_path / "slab.hdf5", gas=gas))
    res = map_measure(snap, "surface_density", "face-on", width_kpc=10.0, pixels=128, centre=["0", "0", "0"])
    m = res["maps"]["face-on"]
    sigma0 = 4 * m_each / (d * 1e3) ** 2  # Msun pc^-2
    assert m.mean() == pytest.approx(sigma0, rel=1e-3)
    assert m.std() / m.mean() < 1e-4
    res = map_measure(snap, "temperature", "both", width_kpc=10.0, pixels=32, centre=["0", "0", "0"])
    for v in ("face-on", "edge-on"):
        t = res["maps"][v]
        good = np.isfinite(t)
        assert good.sum() > 100
        np.testing.assert_allclose(t[good], T0, rtol=1e-10)
    assert "mu = 0.59" in res["t_source"]


# --------------------------------------------------------------------------------------------- phase


def test_phase_mass_and_temperature(tmp_path):
    """The histogram holds the whole gas mass; T from u with fully ionised mu = 0.59 gives back T."""
    rng = np.random.default_rng(5)
    n = 3000
    T = 10.0 ** rng.uniform(2, 7, n)
    u_cgs = BOLTZMANN_ERG_PER_K * T / ((2.0 / 3.0) * 0.59 * PROTON_MASS_G)
    np.testing.assert_allclose(da.temperature_from_u(u_cgs, 0.59), T, rtol=1e-13)
    rho_int = 10.0 ** rng.uniform(-6, 1, n)
    gas = {"pos": rng.normal(0, 3, (n, 3)), "mass": rng.uniform(1, 2, n) * 1e5 * MSUN, "rho": rho_int,
           "u": u_cgs / 1e10}
    snap = DiscSnapshot(write_disc_snapshot(tmp_path / "ph.hdf5", gas=gas))
    res = phase_measure(snap, bins=[40, 30], equilibrium=False)
    assert res["H"].shape == (40, 30)
    assert res["H"].sum() == pytest.approx(snap.gas["mass"].sum(), rel=1e-12)
    st = snap.gas_state()
    np.testing.assert_allclose(st["T"], T, rtol=1e-10)
    rho_cgs = rho_int * 1e10 * SOLAR_MASS_G / KPC_CM**3
    np.testing.assert_allclose(st["n_H"], 0.76 * rho_cgs / PROTON_MASS_G, rtol=1e-12)


@pytest.mark.skipif(not (DATA / "cooling" / "CloudyData_noUVB.h5").is_file(), reason="cooling tables not here")
def test_phase_with_cloudy_tables(tmp_path):
    """A cloudy_tables run: T from the tables' molecular weight (hot gas fully ionised: mu = 1/(X (2 + 3y)),
    X = 0.716) and the equilibrium curve of the tables in the table."""
    X = 0.716
    mu_ion = 1.0 / (X * (2.0 + 3.0 * (1.0 - X) / (4.0 * X)))
    T = np.array([2e6, 5e6, 1e7])
    u_cgs = BOLTZMANN_ERG_PER_K * T / ((2.0 / 3.0) * mu_ion * PROTON_MASS_G)
    gas = {"pos": np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), "mass": np.full(3, 1e5 * MSUN),
           "rho": np.full(3, 1e-3), "u": u_cgs / 1e10}
    params = {"Hydro:gamma": 5.0 / 3.0, "Cooling:model": "cloudy_tables", "Cooling:tables_dir": str(DATA)}
    snap = DiscSnapshot(write_disc_snapshot(tmp_path / "hot.hdf5", gas=gas, parameters=params))
    res = phase_measure(snap, bins=[10], nH_range=(-4, 0), T_range=(1, 8))
    assert "cooling tables' mu" in res["source"]
    st = snap.gas_state()
    np.testing.assert_allclose(st["T"], T, rtol=2e-3)
    assert len(res["teq"]) > 10 and all(r for x, r, e in res["teq"] if e)


# --------------------------------------------------------------------------------------------- CLI


@pytest.fixture(scope="module")
def real_snapshot(tmp_path_factory):
    """The last snapshot of a short real run of the disc example (2,000 particles, 1e-3 time units)."""
    out = tmp_path_factory.mktemp("disc_run")
    rc = main(["run", str(ROOT / "examples" / "disc" / "disc_stability.yml"), "-P",
               "InitialConditions:particles=2000", "-P", "TimeIntegration:time_end=0.001", "-P", "Output:times=[0.001]",
               "--output-dir", str(out), "--quiet"])
    assert rc == 0
    return max(out.glob("snapshot_*.hdf5"))


def test_cli_commands_on_a_real_run(real_snapshot, tmp_path, capsys):
    s = str(real_snapshot)
    ks_txt, ks_png = tmp_path / "ks.txt", tmp_path / "ks.png"
    assert main(["analyse", "ks", s, "--plot", str(ks_png), "--output", str(ks_txt)]) == 0
    rows = np.genfromtxt(ks_txt, dtype=None, encoding="ascii", comments="#")
    kinds = {r[0] for r in rows}
    assert kinds == {"patch", "annulus"} and len(rows[0]) == 13
    assert ks_png.stat().st_size > 1000
    ph_txt, ph_png = tmp_path / "ph.txt", tmp_path / "ph.png"
    assert main(["analyse", "phase", s, "--bins", "30", "--plot", str(ph_png), "--output", str(ph_txt),
                 "--tables-dir", str(DATA)]) == 0
    tab = np.loadtxt(ph_txt)
    snap = DiscSnapshot(real_snapshot)
    assert tab[:, 4].sum() == pytest.approx(snap.gas["mass"].sum(), rel=1e-5)
    assert ph_png.stat().st_size > 1000
    for out in ("map.npz", "map.txt"):
        png = tmp_path / (out + ".png")
        assert main(["analyse", "map", s, "--pixels", "32", "--plot", str(png), "--output", str(tmp_path / out)]) == 0
        assert png.stat().st_size > 1000
    z = np.load(tmp_path / "map.npz")
    assert z["face_on"].shape == (32, 32) and str(z["unit"]) == "Msun pc^-2"
    assert np.loadtxt(tmp_path / "map.txt").shape == (64, 32)
    assert main(["analyse", "map", s, "--pixels", "16", "--species", "stars", "--projection", "face-on",
                 "--quantity", "surface_density", "--output", str(tmp_path / "st.npz")]) == 0
    assert main(["analyse", "map", s, "--pixels", "16", "--quantity", "temperature", "--align",
                 "--output", str(tmp_path / "T.npz")]) == 0
    T = np.load(tmp_path / "T.npz")["edge_on"]
    assert np.nanmin(T) > 5e3 and np.nanmax(T) < 1e6
    capsys.readouterr()


def test_cli_ks_from_gas_sfr_stdout(tmp_path, capsys):
    rng = np.random.default_rng(2)
    gas = uniform_disc(rng, 2000, 5.0, 1e9 * MSUN)
    gas["sfr"] = np.where(rng.random(2000) < 0.5, 1e-3 * MSUN * T_UNIT_YR, 0.0)  # 1e-3 Msun/yr each
    p = write_disc_snapshot(tmp_path / "sf.hdf5", gas=gas)
    assert main(["analyse", "ks", str(p), "--sfr-from", "gas", "--annuli-kpc", "0", "1", "2", "4",
                 "--centre", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    rows = [line.split() for line in out.splitlines() if line.startswith("annulus")]
    assert len(rows) == 3
    total = sum(float(r[9]) for r in rows)
    assert total == pytest.approx(1e-3 * np.count_nonzero(gas["sfr"][np.hypot(*gas["pos"][:, :2].T) < 4]),
                                  rel=1e-9)


def _error(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("eunha: error: ")
    return err


def test_cli_errors(tmp_path, capsys):
    missing = tmp_path / "nope.hdf5"
    for cmd in ("ks", "phase", "map"):
        assert str(missing) in _error(["analyse", cmd, str(missing)], capsys)
    stars = {"pos": np.zeros((5, 3)), "mass": np.ones(5) * MSUN}
    no_gas = write_disc_snapshot(tmp_path / "nogas.hdf5", stars=stars)
    for cmd in ("ks", "phase", "map"):
        err = _error(["analyse", cmd, str(no_gas)], capsys)
        assert str(no_gas) in err and "no gas" in err
    rng = np.random.default_rng(0)
    gas = uniform_disc(rng, 100, 5.0, 1e8 * MSUN)
    gas_only = write_disc_snapshot(tmp_path / "gasonly.hdf5", gas=gas)
    err = _error(["analyse", "ks", str(gas_only)], capsys)
    assert str(gas_only) in err and "PartType4" in err
    err = _error(["analyse", "ks", str(gas_only), "--sfr-from", "gas"], capsys)
    assert str(gas_only) in err and "StarFormationRate" in err
    no_birth = write_disc_snapshot(tmp_path / "nobirth.hdf5", gas=gas, stars=stars, birth=False)
    err = _error(["analyse", "ks", str(no_birth)], capsys)
    assert str(no_birth) in err and "BirthTime" in err
    flat = write_disc_snapshot(tmp_path / "flat.hdf5", gas=gas, dimension=2)
    for cmd in ("ks", "phase", "map"):
        err = _error(["analyse", cmd, str(flat)], capsys)
        assert str(flat) in err and "3D" in err
