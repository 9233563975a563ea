"""The simple stellar population behind SN II feedback (eunha.feedback.population) and the data-file lookup
(eunha.data_files).

Data: ``$EUNHA_DATA_DIR`` if set, else the shared data tree next to the checkout
(``<checkout>/../shared/data``, files in ``yields/`` and ``lifetimes/``).  Reference integrals are independent
scipy quad integrations.
"""

import csv
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from eunha.data_files import DataFileError, find_data_file
from eunha.feedback.population import (
    LIFETIMES_FILE,
    LIFETIMES_SUBDIR,
    YIELDS_FILE,
    YIELDS_SUBDIR,
    KroupaIMF,
    Lifetimes,
    SNIIPopulation,
    Yields,
)

_ENV = os.environ.get("EUNHA_DATA_DIR", "")
DATA = Path(_ENV) if _ENV else Path(__file__).resolve().parents[2].parent / "shared" / "data"
YIELDS = DATA / YIELDS_SUBDIR / YIELDS_FILE
LIFETIMES = DATA / LIFETIMES_SUBDIR / LIFETIMES_FILE

needs_data = pytest.mark.skipif(not (YIELDS.is_file() and LIFETIMES.is_file()),
                                reason=f"SN II data files not found: {YIELDS} and {LIFETIMES} "
                                       f"(set EUNHA_DATA_DIR to the data tree that holds yields/ and lifetimes/)")

QUAD = {"epsabs": 0.0, "epsrel": 1e-13, "limit": 200}


@pytest.fixture(scope="module")
def lifetimes():
    return Lifetimes.load(LIFETIMES)


@pytest.fixture(scope="module")
def yields():
    return Yields.load(YIELDS)


@pytest.fixture(scope="module")
def pop(lifetimes, yields):
    return SNIIPopulation(KroupaIMF(0.1, 100.0), lifetimes, yields)


def table_rows(path):
    """The data rows of a CSV data file as dicts (read independently of the module under test)."""
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


# ----------------------------------------------------------------------------------------------- IMF


def kroupa_reference(m_min=0.1, m_max=100.0):
    """Kroupa (2001) written from the definition, normalised numerically: phi(m) per Msun formed."""
    def shape(m):
        return m ** -1.3 if m < 0.5 else 0.5 * m ** -2.3
    pts = [0.5] if m_min < 0.5 < m_max else None
    norm = quad(lambda m: m * shape(m), m_min, m_max, points=pts, **QUAD)[0]
    return lambda m: shape(m) / norm


@pytest.mark.parametrize("m_min,m_max", [(0.1, 100.0), (0.01, 0.4), (0.6, 50.0), (0.08, 120.0)])
def test_imf_normalisation_and_integrals_vs_quad(m_min, m_max):
    imf = KroupaIMF(m_min, m_max)
    pts = [0.5] if m_min < 0.5 < m_max else None
    assert quad(lambda m: m * imf.phi(m), m_min, m_max, points=pts, **QUAD)[0] == pytest.approx(1.0, rel=1e-10)
    assert imf.mass(m_min, m_max) == pytest.approx(1.0, rel=1e-13)
    lo = np.array([m_min, 0.2, 0.45, 1.0, 8.0, 0.3 * m_max])
    hi = np.array([m_max, 0.7, 0.55, 8.0, m_max, 0.9 * m_max])
    n, m = imf.number(lo, hi), imf.mass(lo, hi)
    for k in range(lo.size):
        a, b = max(lo[k], m_min), min(hi[k], m_max)
        if b <= a:
            assert n[k] == 0.0 and m[k] == 0.0
            continue
        p = [0.5] if a < 0.5 < b else None
        assert n[k] == pytest.approx(quad(imf.phi, a, b, points=p, **QUAD)[0], rel=1e-10, abs=1e-300)
        assert m[k] == pytest.approx(quad(lambda x: x * imf.phi(x), a, b, points=p, **QUAD)[0], rel=1e-10)
    # against the definition written independently
    ref = kroupa_reference(m_min, m_max)
    x = np.geomspace(m_min, m_max, 37)
    np.testing.assert_allclose(imf.phi(x), [ref(v) for v in x], rtol=1e-10)
    assert imf.phi(0.999 * m_min) == 0.0 and imf.phi(1.001 * m_max) == 0.0


def test_imf_continuous_clipped_and_empty():
    imf = KroupaIMF()
    assert imf.phi(0.5 * (1 - 1e-12)) == pytest.approx(imf.phi(0.5), rel=1e-10)
    assert imf.number(0.01, 1000.0) == imf.number(0.1, 100.0)     # limits clipped to [m_min, m_max]
    assert imf.number(10.0, 9.0) == 0.0 and imf.mass(200.0, 300.0) == 0.0
    assert imf.number(np.full((2, 3), 8.0), 100.0).shape == (2, 3)


def test_n_sn_total_kroupa_8_100():
    """Kroupa 0.1-100 Msun: 0.011132 SN II (8-100 Msun) per Msun formed (not the 0.0118 of the brief)."""
    ref = kroupa_reference(0.1, 100.0)
    n_ref = quad(ref, 8.0, 100.0, **QUAD)[0]
    imf = KroupaIMF(0.1, 100.0)
    assert imf.number(8.0, 100.0) == pytest.approx(n_ref, rel=1e-10)
    assert n_ref == pytest.approx(0.011132, abs=1e-6)


@pytest.mark.parametrize("kw,name", [({"m_min": 0.0}, "m_min"), ({"m_min": -1.0}, "m_min"),
                                     ({"m_min": 100.0, "m_max": 100.0}, "m_max"),
                                     ({"m_min": 5.0, "m_max": 1.0}, "m_max"),
                                     ({"m_max": float("inf")}, "m_max")])
def test_imf_rejects_bad_limits(kw, name):
    with pytest.raises(ValueError, match=name):
        KroupaIMF(**kw)


# ----------------------------------------------------------------------------------------- lifetimes


@needs_data
@pytest.mark.parametrize("column", ["t_MS_HPT00_Myr", "t_RVN96_Myr"])
def test_lifetimes_equal_table_at_grid_points(column):
    lt = Lifetimes.load(LIFETIMES, column)
    rows = table_rows(LIFETIMES)
    m = np.array([float(r["M_Msun"]) for r in rows])
    z = np.array([float(r["Z"]) for r in rows])
    t = np.array([float(r[column]) for r in rows])
    assert len(rows) == lt.masses.size * lt.metallicities.size == 25 * 7
    np.testing.assert_allclose(lt.lifetime_Myr(m, z), t, rtol=1e-12)


@needs_data
def test_lifetime_readme_check_values(lifetimes):
    """Within half a unit of the README's last printed digit (the table has t_MS(8, 0.02) = 37.15 Myr, which the
    README prints as 37.2)."""
    assert lifetimes.lifetime_Myr(8.0, 0.02) == pytest.approx(37.2, abs=0.05 + 1e-9)
    assert lifetimes.lifetime_Myr(100.0, 0.02) == pytest.approx(3.35, abs=0.005 + 1e-9)
    assert lifetimes.lifetime_Myr(1.0, 0.02) == pytest.approx(11.0e3, abs=50.0)
    rvn = Lifetimes.load(LIFETIMES, "t_RVN96_Myr")
    assert rvn.lifetime_Myr(8.0, 0.02) == pytest.approx(38.0, abs=0.05 + 1e-9)


@needs_data
def test_turnoff_mass_inverts_lifetime(lifetimes):
    m = np.geomspace(8.0, 100.0, 41)
    # nodes, between nodes, and outside the table's 1e-4 ... 0.03 (clamped)
    z = np.array([1e-4, 2.3e-4, 4e-4, 1e-3, 2e-3, 6.1e-3, 0.013, 0.02, 0.027, 0.03, 1e-6, 0.0, 0.05])
    M, Z = np.meshgrid(m, z)
    t = lifetimes.lifetime_Myr(M, Z)
    np.testing.assert_allclose(lifetimes.turnoff_mass(t, Z), M, rtol=1e-8)
    # clamping: outside the range = the end of the range
    np.testing.assert_array_equal(lifetimes.lifetime_Myr(m, 1e-6), lifetimes.lifetime_Myr(m, 1e-4))
    np.testing.assert_array_equal(lifetimes.lifetime_Myr(m, 0.05), lifetimes.lifetime_Myr(m, 0.03))
    # between nodes: the lifetime lies between the nodes' lifetimes
    lo, hi = lifetimes.lifetime_Myr(m, 0.008), lifetimes.lifetime_Myr(m, 0.02)
    mid = lifetimes.lifetime_Myr(m, 0.013)
    assert np.all(mid >= np.minimum(lo, hi) - 1e-12) and np.all(mid <= np.maximum(lo, hi) + 1e-12)


@needs_data
def test_turnoff_mass_ends_and_monotone(lifetimes):
    for z in (1e-4, 0.004, 0.02):
        t_max_mass = lifetimes.lifetime_Myr(100.0, z)
        t_min_mass = lifetimes.lifetime_Myr(0.8, z)
        assert lifetimes.turnoff_mass(0.99 * t_max_mass, z) == np.inf
        assert lifetimes.turnoff_mass(0.0, z) == np.inf
        assert lifetimes.turnoff_mass(t_max_mass, z) == pytest.approx(100.0, rel=1e-12)
        assert lifetimes.turnoff_mass(1.01 * t_min_mass, z) == 0.8
        ages = np.geomspace(t_max_mass, t_min_mass, 500)
        assert np.all(np.diff(lifetimes.turnoff_mass(ages, z)) < 0)
    with pytest.raises(ValueError, match="outside the lifetime table"):
        lifetimes.lifetime_Myr(120.0, 0.02)
    with pytest.raises(ValueError, match="outside the lifetime table"):
        lifetimes.lifetime_Myr([1.0, 0.5], 0.02)


# -------------------------------------------------------------------------------------------- yields


@needs_data
def test_yields_readme_spot_values(yields):
    np.testing.assert_array_equal(np.round(yields.metal_mass([15.0, 20.0, 25.0, 40.0], 0.019), 2),
                                  [1.43, 3.08, 5.03, 8.45])
    assert round(float(yields.ejected_mass(15.0, 0.019)), 2) == 13.65


@needs_data
def test_yield_interpolation_rules(yields):
    rows = table_rows(YIELDS)
    for r in rows:                                     # the table's own points
        m, z = float(r["M_nominal"]), float(r["Z"])
        assert yields.metal_mass(m, z) == pytest.approx(float(r["Metals"]), rel=1e-12)
        assert yields.ejected_mass(m, z) == pytest.approx(float(r["M_ej_total"]), rel=1e-12)
    z = np.array([0.0, 1e-5, 4e-4, 0.01, 0.019])
    for a, b in ((8.0, 11.0), (9.5, 11.0), (60.0, 40.0), (100.0, 40.0)):   # held at the end fractions
        for fa, fb in zip(yields.fractions(a, z), yields.fractions(b, z)):
            np.testing.assert_array_equal(fa, fb)
    # linear in M between WW95 masses, linear in Z between nodes, clamped outside [0, 0.019]
    f13, f15 = yields.fractions(13.0, 0.0019), yields.fractions(15.0, 0.0019)
    for f, lo, hi in zip(yields.fractions(14.0, 0.0019), f13, f15):
        assert f == pytest.approx(0.5 * (lo + hi), rel=1e-12)
    zl, zh = 1.9e-3, 1.9e-2
    for f, lo, hi in zip(yields.fractions(22.0, 0.25 * zl + 0.75 * zh), yields.fractions(22.0, zl),
                         yields.fractions(22.0, zh)):
        assert f == pytest.approx(0.25 * lo + 0.75 * hi, rel=1e-12)
    for fa, fb in zip(yields.fractions(25.0, 0.03), yields.fractions(25.0, 0.019)):
        assert fa == fb
    for fa, fb in zip(yields.fractions(25.0, -1e-3), yields.fractions(25.0, 0.0)):
        assert fa == fb


# ---------------------------------------------------------------------------------------- population


@needs_data
def test_n_sn_remaining(pop):
    assert pop.n_sn_total == pytest.approx(0.011132, abs=1e-6)
    for z in (1e-4, 1e-3, 0.0067, 0.02, 0.05):
        t1, t2 = pop.t_first_Myr(z), pop.t_last_Myr(z)
        assert 3.0 < t1 < 4.0 and 35.0 < t2 < 40.0
        early = np.array([0.0, 0.5 * t1, 0.999999 * t1, t1])
        np.testing.assert_allclose(pop.n_sn_remaining(early, z), pop.n_sn_total, rtol=1e-12)
        np.testing.assert_array_equal(pop.n_sn_remaining(np.array([1.000001 * t2, 2 * t2, 1e5]), z), 0.0)
        ages = np.linspace(0.0, 1.2 * t2, 400)
        n = pop.n_sn_remaining(ages, z)
        assert np.all(np.diff(n) <= 0) and np.all(np.diff(n[(ages > t1) & (ages < t2)]) < 0)
        for age in np.linspace(t1, t2, 9)[1:-1]:
            mt = pop.lifetimes.turnoff_mass(age, z)
            assert pop.n_sn_remaining(age, z) == pytest.approx(quad(pop.imf.phi, 8.0, mt, **QUAD)[0], rel=1e-8)
    ages = np.array([[1.0, 5.0, 10.0], [20.0, 30.0, 50.0]])
    e = pop.energy_remaining_erg(ages, [0.02, 1e-3, 4e-4])
    assert e.shape == (2, 3)
    np.testing.assert_allclose(e, pop.n_sn_remaining(ages, [0.02, 1e-3, 4e-4]) * 1e51, rtol=1e-15)


def ejecta_quad(pop, age, z):
    """(ejected mass, metals) per Msun formed from a quad over the interpolated yield function."""
    mt = min(pop.m_hi, pop.lifetimes.turnoff_mass(age, z))
    if mt <= pop.m_lo:
        return 0.0, 0.0
    pts = [m for m in pop.yields.masses if pop.m_lo < m < mt]
    return tuple(quad(lambda m, k=k: float(pop.yields.fractions(m, z)[k]) * m * pop.imf.phi(m), pop.m_lo, mt,
                      points=pts, **QUAD)[0] for k in (0, 1))


@needs_data
def test_ejecta_remaining_vs_quad(pop):
    cases = [(0.0, 0.0004), (0.0, 0.02), (0.0, 0.0), (0.0, 0.01), (0.0, 0.05), (5.0, 0.0004), (10.0, 0.001),
             (20.0, 0.02), (7.3, 0.005), (36.0, 0.0001), (50.0, 0.02)]
    ages, zs = np.array([c[0] for c in cases]), np.array([c[1] for c in cases])
    ej, mz = pop.ejecta_remaining(ages, zs)
    for k, (age, z) in enumerate(cases):
        r_ej, r_mz = ejecta_quad(pop, age, z)
        assert ej[k] == pytest.approx(r_ej, rel=1e-8, abs=1e-14)
        assert mz[k] == pytest.approx(r_mz, rel=1e-8, abs=1e-14)
    assert ej[-1] == 0.0 and mz[-1] == 0.0
    # decreasing with age, between the metallicity nodes linear in Z
    e_age = pop.ejecta_remaining(np.linspace(0, 40, 200), 0.01)
    assert np.all(np.diff(e_age[0]) <= 0) and np.all(np.diff(e_age[1]) <= 0)


@needs_data
def test_ejecta_grid_convergence(lifetimes, yields):
    ages = np.array([0.0, 4.0, 6.5, 12.0, 25.0])
    z = np.array([0.0004, 0.02, 0.003, 1e-5, 0.0])
    ref = [ejecta_quad(SNIIPopulation(KroupaIMF(), lifetimes, yields), a, b) for a, b in zip(ages, z)]
    ref = np.array(ref).T
    errs = []
    for n in (20, 50, 200, 2000):
        got = np.array(SNIIPopulation(KroupaIMF(), lifetimes, yields, n_grid=n).ejecta_remaining(ages, z))
        errs.append(np.max(np.abs(got / ref - 1)))
    # measured: 2.1e-5, 7.5e-7, 1.5e-9, 2.5e-13 (cubic Hermite on Gauss-Legendre cell integrals: ~h^4)
    assert errs[0] < 1e-4 and errs[-1] < 1e-10
    assert errs[0] > errs[1] > 50 * errs[2] > 0


@needs_data
def test_population_limits_checked(lifetimes, yields):
    with pytest.raises(ValueError, match=r"SN II mass limits .* outside the IMF"):
        SNIIPopulation(KroupaIMF(0.1, 100.0), lifetimes, yields, m_hi=120.0)
    with pytest.raises(ValueError, match=r"SN II mass limits .* outside the IMF"):
        SNIIPopulation(KroupaIMF(10.0, 100.0), lifetimes, yields, m_lo=8.0)
    with pytest.raises(ValueError, match=r"SN II mass limits .* outside the lifetime table"):
        SNIIPopulation(KroupaIMF(0.1, 120.0), lifetimes, yields, m_hi=120.0)
    with pytest.raises(ValueError, match=r"SN II mass limits .* outside the lifetime table"):
        SNIIPopulation(KroupaIMF(0.1, 100.0), lifetimes, yields, m_lo=0.5)
    with pytest.raises(ValueError, match="m_lo < m_hi"):
        SNIIPopulation(KroupaIMF(), lifetimes, yields, m_lo=20.0, m_hi=20.0)
    with pytest.raises(ValueError, match="energy_per_sn_erg"):
        SNIIPopulation(KroupaIMF(), lifetimes, yields, energy_per_sn_erg=-1.0)


@needs_data
def test_from_files():
    p = SNIIPopulation.from_files(YIELDS, LIFETIMES, lifetime_column="t_RVN96_Myr", m_lo=10.0,
                                  energy_per_sn_erg=2e51)
    assert p.lifetimes.column == "t_RVN96_Myr" and p.m_lo == 10.0
    assert p.n_sn_total == pytest.approx(KroupaIMF().number(10.0, 100.0), rel=1e-15)
    assert p.energy_remaining_erg(0.0, 0.02) == pytest.approx(2e51 * p.n_sn_total, rel=1e-15)
    assert p.t_last_Myr(0.02) == pytest.approx(Lifetimes.load(LIFETIMES, "t_RVN96_Myr").lifetime_Myr(10.0, 0.02))


# ----------------------------------------------------------------------------------------- bad files


def edited(src: Path, dst: Path, line_no: int, old: str, new: str) -> Path:
    """Copy src to dst with the first ``old`` of 1-based line ``line_no`` replaced by ``new``."""
    lines = src.read_text().splitlines(keepends=True)
    assert old in lines[line_no - 1]
    lines[line_no - 1] = lines[line_no - 1].replace(old, new, 1)
    dst.write_text("".join(lines))
    return dst


def header_line(path: Path) -> int:
    return next(n for n, s in enumerate(path.read_text().splitlines(), 1) if not s.startswith("#"))


@needs_data
def test_bad_lifetime_files(tmp_path):
    h = header_line(LIFETIMES)
    bad = edited(LIFETIMES, tmp_path / "a.csv", h, "t_MS_HPT00_Myr", "t_MS")
    with pytest.raises(ValueError, match=rf"a\.csv, row {h} \(header\): no column 't_MS_HPT00_Myr'"):
        Lifetimes.load(bad)
    with pytest.raises(ValueError, match="no column 't_XYZ'"):
        Lifetimes.load(LIFETIMES, "t_XYZ")
    row = h + 10
    cells = LIFETIMES.read_text().splitlines()[row - 1].split(",")
    bad = edited(LIFETIMES, tmp_path / "b.csv", row, "," + cells[2] + ",", ",3O.5,")
    with pytest.raises(ValueError, match=rf"b\.csv, row {row}, column 't_MS_HPT00_Myr': '3O\.5' is not a number"):
        Lifetimes.load(bad)
    bad = edited(LIFETIMES, tmp_path / "c.csv", row, "," + cells[2] + ",", ",-1,")
    with pytest.raises(ValueError, match=rf"c\.csv, row {row}, column 't_MS_HPT00_Myr'.*not > 0"):
        Lifetimes.load(bad)
    lines = LIFETIMES.read_text().splitlines(keepends=True)
    (tmp_path / "d.csv").write_text("".join(lines[:row - 1] + lines[row:]))     # one (M, Z) missing
    with pytest.raises(ValueError, match=r"d\.csv, columns 'M_Msun'/'Z': not a rectangular grid"):
        Lifetimes.load(tmp_path / "d.csv")
    (tmp_path / "e.csv").write_text("".join(lines + [lines[row - 1]]))          # one (M, Z) twice
    with pytest.raises(ValueError, match=rf"e\.csv, row {len(lines) + 1}.*repeats row {row}"):
        Lifetimes.load(tmp_path / "e.csv")
    with pytest.raises(FileNotFoundError, match="nothere.csv"):
        Lifetimes.load(tmp_path / "nothere.csv")


@needs_data
def test_bad_yield_files(tmp_path):
    h = header_line(YIELDS)
    bad = edited(YIELDS, tmp_path / "a.csv", h, ",Metals,", ",Metal,")
    with pytest.raises(ValueError, match=rf"a\.csv, row {h} \(header\): no column 'Metals'"):
        Yields.load(bad)
    row = h + 7
    cells = YIELDS.read_text().splitlines()[row - 1].split(",")
    bad = edited(YIELDS, tmp_path / "b.csv", row, "," + cells[4] + ",", ",n/a,")
    with pytest.raises(ValueError, match=rf"b\.csv, row {row}, column 'M_ej_total': 'n/a' is not a number"):
        Yields.load(bad)
    lines = YIELDS.read_text().splitlines(keepends=True)
    (tmp_path / "c.csv").write_text("".join(lines[:row - 1] + lines[row:]))
    with pytest.raises(ValueError, match=r"c\.csv, columns 'Z'/'M_nominal': not a rectangular grid"):
        Yields.load(tmp_path / "c.csv")
    bad = edited(YIELDS, tmp_path / "d.csv", row, "," + cells[7] + ",", ",99,")
    with pytest.raises(ValueError, match=rf"d\.csv, row {row}, column 'Metals': 99 exceeds M_ej_total"):
        Yields.load(bad)
    (tmp_path / "e.csv").write_text("".join(lines[:row - 1] + ["1,2,3\n"] + lines[row:]))
    with pytest.raises(ValueError, match=rf"e\.csv, row {row}: 3 cells"):
        Yields.load(tmp_path / "e.csv")


# -------------------------------------------------------------------------------------- find_data_file


def test_find_data_file(tmp_path, monkeypatch):
    monkeypatch.delenv("EUNHA_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    run_dir, env_dir = tmp_path / "run", tmp_path / "env"
    (run_dir / "yields").mkdir(parents=True)
    (env_dir / "yields").mkdir(parents=True)
    (run_dir / "yields" / "y.csv").write_text("x")
    (env_dir / "y.csv").write_text("x")
    assert find_data_file("y.csv", "yields", run_dir) == run_dir / "yields" / "y.csv"
    (run_dir / "y.csv").write_text("x")
    assert find_data_file("y.csv", "yields", run_dir) == run_dir / "y.csv"     # <dir>/<name> first
    monkeypatch.setenv("EUNHA_DATA_DIR", str(env_dir))
    assert find_data_file("y.csv", "yields") == env_dir / "y.csv"
    (tmp_path / "xdg" / "eunha" / "lifetimes").mkdir(parents=True)
    (tmp_path / "xdg" / "eunha" / "lifetimes" / "t.csv").write_text("x")
    assert find_data_file("t.csv", "lifetimes", run_dir) == tmp_path / "xdg" / "eunha" / "lifetimes" / "t.csv"

    with pytest.raises(DataFileError) as err:
        find_data_file("missing.csv", "yields", run_dir, parameter="Feedback.data_dir")
    msg = str(err.value)
    assert isinstance(err.value, FileNotFoundError) and "\n" not in msg
    assert "missing.csv" in msg and "EUNHA_DATA_DIR" in msg and "Feedback.data_dir" in msg
    for d in (run_dir, run_dir / "yields", env_dir, env_dir / "yields", tmp_path / "xdg" / "eunha",
              tmp_path / "xdg" / "eunha" / "yields"):
        assert str(d) in msg
    assert f"{run_dir} (Feedback.data_dir)" in msg and f"{env_dir} ($EUNHA_DATA_DIR)" in msg
    assert "(user data directory)" in msg


@needs_data
def test_find_data_file_on_the_data_tree(monkeypatch):
    monkeypatch.setenv("EUNHA_DATA_DIR", str(DATA))
    assert find_data_file(YIELDS_FILE, YIELDS_SUBDIR) == YIELDS
    assert find_data_file(LIFETIMES_FILE, LIFETIMES_SUBDIR) == LIFETIMES
