"""A snapshot with a star particle (PartType4) and enriched gas opens in yt and pynbody, and their values equal the
HDF5 datasets.

The snapshot: the single_population problem (8^3 gas, 3 kpc box, one 1e6 Msun star of Z = 0.02 born 37.1 Myr
before the start) run for 0.2 Myr, so that the star explodes (HPT00 t_MS(8 Msun) = 37.15 Myr) and the final
snapshot has a star with Masses < InitialMass and gas with Metallicity > 0.

Neither yt's GADGET frontend nor pynbody knows the name ``BirthTime``; snapshots also carry it as GADGET-4's
``StellarFormationTime``, from which yt derives ``age`` and pynbody ``aform``; ages are also computed from the raw
BirthTime array they read: age = Header Time - BirthTime (non-cosmological).
yt and pynbody are optional; their tests skip when absent.
"""

import os
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "star_formation" / "single_population.yml"
_ENV = os.environ.get("EUNHA_DATA_DIR", "")
DATA = Path(_ENV) if _ENV else ROOT.parent / "shared" / "data"
MYR = 1.0 / 977.792221  # one Myr in kpc / (km/s)
STAR_AGE_MYR = 37.1
#: readers hand back the float64 datasets unchanged (or unit conversions of them)
EXACT_RTOL = 1e-12
#: sums of 512 float64 values in another order
SUM_RTOL = 1e-10


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory) -> Path:
    if not (DATA / "yields").is_dir():
        pytest.skip("no yields/lifetimes data (EUNHA_DATA_DIR)")
    from eunha.config import load_parameters
    from eunha.simulation import Simulation

    old = os.environ.get("EUNHA_DATA_DIR")
    os.environ["EUNHA_DATA_DIR"] = str(DATA)
    try:
        params = load_parameters(EXAMPLE, [
            "InitialConditions:particles_per_side=8", "Run:box_size=3.0", f"InitialConditions:star_age_Myr={STAR_AGE_MYR}",
            f"TimeIntegration:time_end={0.2 * MYR}", "Feedback:max_star_timestep_Myr=0.1", "Output:times=[]",
            "Output:initial_snapshot=true", "Output:check_after_run=false", "Restarts:enabled=false"])
        summary = Simulation(params, tmp_path_factory.mktemp("stars")).run()
    finally:
        if old is None:
            os.environ.pop("EUNHA_DATA_DIR", None)
        else:
            os.environ["EUNHA_DATA_DIR"] = old
    path = summary.snapshots[-1]
    with h5py.File(path, "r") as f:
        assert f["PartType4/SNIIDone"][0] == 1, "the star should have exploded"
    return path


def _file(path):
    with h5py.File(path, "r") as f:
        stars = {k: f["PartType4"][k][...] for k in f["PartType4"]}
        gas = {k: f["PartType0"][k][...] for k in ("Masses", "Metallicity", "ParticleIDs")}
        header = dict(f["Header"].attrs)
        units = dict(f["Units"].attrs)
    return stars, gas, header, units


def test_h5py_star_datasets(snapshot):
    stars, gas, header, _ = _file(snapshot)
    assert header["NumPart_ThisFile"][4] == 1 and header["NumPart_Total"][4] == 1
    for name in ("BirthTime", "Metallicity", "Masses", "InitialMass", "ParticleIDs", "Coordinates"):
        assert len(stars[name]) == 1, name
    age_myr = (header["Time"] - stars["BirthTime"][0]) / MYR
    assert age_myr == pytest.approx(STAR_AGE_MYR + 0.2, rel=1e-6)
    assert stars["Metallicity"][0] == 0.02
    assert 0.7 < stars["Masses"][0] / stars["InitialMass"][0] < 0.9  # lost its ejecta (18.7%)
    assert gas["Metallicity"].max() > 0 and np.count_nonzero(gas["Metallicity"]) >= 8
    # mass conserved: what the star lost is in the gas
    with h5py.File(str(snapshot).replace("_0001", "_0000"), "r") as f0:
        m0 = float(np.sum(f0["PartType0/Masses"][...])) + float(np.sum(f0["PartType4/Masses"][...]))
    assert float(np.sum(gas["Masses"])) + float(np.sum(stars["Masses"])) == pytest.approx(m0, rel=1e-12)


def test_yt_reads_the_stars(snapshot):
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    stars, gas, header, units = _file(snapshot)
    ds = yt.load(str(snapshot))
    ad = ds.all_data()
    assert ad["PartType4", "Masses"].size == 1
    np.testing.assert_array_equal(ad["PartType4", "ParticleIDs"].d, stars["ParticleIDs"])
    np.testing.assert_allclose(ad["PartType4", "Masses"].to("code_mass").d, stars["Masses"], rtol=EXACT_RTOL)
    np.testing.assert_allclose(ad["PartType4", "particle_mass"].to("code_mass").d, stars["Masses"], rtol=EXACT_RTOL)
    np.testing.assert_allclose(ad["PartType4", "InitialMass"].d, stars["InitialMass"], rtol=EXACT_RTOL)
    np.testing.assert_allclose(ad["PartType4", "Metallicity"].d, stars["Metallicity"], rtol=EXACT_RTOL)
    np.testing.assert_allclose(ad["PartType4", "metallicity"].d, stars["Metallicity"], rtol=EXACT_RTOL)
    # ages from the raw BirthTime (yt reads it as dimensionless code time) and the dataset's current time
    birth = ad["PartType4", "BirthTime"].d
    np.testing.assert_array_equal(birth, stars["BirthTime"])
    age = (float(ds.current_time.to("code_time")) - birth) / MYR
    np.testing.assert_allclose(age, (header["Time"] - stars["BirthTime"]) / MYR, rtol=EXACT_RTOL)
    # yt's own star ages, from the StellarFormationTime copy (GADGET-4's name) and the dataset's time
    np.testing.assert_allclose(ad["PartType4", "age"].to("Myr").d, STAR_AGE_MYR + 0.2, rtol=1e-5)
    # the enriched gas
    order = np.argsort(ad["PartType0", "ParticleIDs"].d)
    ref = np.argsort(gas["ParticleIDs"])
    np.testing.assert_allclose(ad["PartType0", "Metallicity"].d[order], gas["Metallicity"][ref], rtol=EXACT_RTOL)
    total = float(ad["PartType0", "Masses"].to("code_mass").sum() + ad["PartType4", "Masses"].to("code_mass").sum())
    assert total == pytest.approx(float(np.sum(gas["Masses"]) + np.sum(stars["Masses"])), rel=SUM_RTOL)
    # with the file's units, masses in grams
    base = {k: float(units[k]) for k in ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")}
    ad2 = yt.load(str(snapshot), unit_base=base).all_data()
    np.testing.assert_allclose(ad2["PartType4", "Masses"].to("g").d, stars["Masses"] * base["UnitMass_in_g"],
                               rtol=EXACT_RTOL)


def test_pynbody_reads_the_stars(snapshot):
    pynbody = pytest.importorskip("pynbody")
    stars, gas, header, units = _file(snapshot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = pynbody.load(str(snapshot))
        st = s.s
        assert len(st) == 1 and len(s.gas) == len(gas["Masses"])
        np.testing.assert_array_equal(np.asarray(st["iord"]), stars["ParticleIDs"])
        np.testing.assert_allclose(np.asarray(st["mass"]), stars["Masses"], rtol=EXACT_RTOL)
        np.testing.assert_allclose(np.asarray(st["mass"].in_units("g")), stars["Masses"] * units["UnitMass_in_g"],
                                   rtol=EXACT_RTOL)
        np.testing.assert_allclose(np.asarray(st["metals"]), stars["Metallicity"], rtol=EXACT_RTOL)
        np.testing.assert_allclose(np.asarray(st["InitialMass"]), stars["InitialMass"], rtol=EXACT_RTOL)
        birth = np.asarray(st["BirthTime"])
        np.testing.assert_array_equal(birth, stars["BirthTime"])
        # pynbody's formation "expansion factor" from StellarFormationTime (GADGET-4's name; in a non-cosmological
        # run it holds the time, so pynbody's cosmological tform/age do not apply there)
        np.testing.assert_array_equal(np.asarray(st["aform"]), stars["BirthTime"])
        np.testing.assert_allclose(np.asarray(s.gas["metals"]), gas["Metallicity"], rtol=EXACT_RTOL)
        time = float(s.properties["time"].in_units("s")) if hasattr(s.properties["time"], "in_units") else None
    # ages from the raw BirthTime: the header time (pynbody's properties['time'] in physical units) minus it
    age = (header["Time"] - birth) / MYR
    assert age[0] == pytest.approx(STAR_AGE_MYR + 0.2, rel=1e-6)
    if time is not None:
        unit_time_s = units["UnitLength_in_cm"] / units["UnitVelocity_in_cm_per_s"]
        assert time == pytest.approx(header["Time"] * unit_time_s, rel=1e-6)
