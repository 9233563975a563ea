"""A snapshot written by a real (tiny) Sedov run loads, without conversion, in h5py, yt and pynbody.

yt and pynbody are optional (``pip install eunha[test]`` installs them); their tests skip when absent.
"""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from eunha.io.snapshot_fields import HYDROGEN_MASS_FRACTION

ROOT = Path(__file__).resolve().parents[2]
SEDOV = ROOT / "examples" / "sedov" / "sedov.yml"

#: sums of 1728 float64 masses in a different order differ by a few ulp: far below this
MASS_SUM_RTOL = 1e-10
#: yt and pynbody read the Density dataset unchanged (a float64 copy)
EXACT_RTOL = 1e-12
#: yt uses X = 0.76 as eunha does but the hydrogen-atom mass (not m_p) in mu m_H: 6.7e-4 apart
YT_TEMPERATURE_RTOL = 2e-3
#: pynbody assumes a helium fraction Y = 0.245 (eunha: 0.24), which moves mu by ~0.5%
PYNBODY_TEMPERATURE_RTOL = 1e-2

K_B = 1.380649e-16  # erg/K
M_P = 1.67262192e-24  # g


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory) -> Path:
    """A 12^3 Sedov run to t = 0.01 through the command line (the code path users take)."""
    out = tmp_path_factory.mktemp("sedov")
    cmd = [sys.executable, "-m", "eunha.cli", "run", str(SEDOV), "--output-dir", str(out), "--quiet",
           "-P", "InitialConditions:particles_per_side=12", "-P", "TimeIntegration:time_end=0.01",
           "-P", "Output:times=[]", "-P", "Output:check_after_run=false",
           # physical units, so that temperatures are realistic numbers: kpc, 1e10 Msun, km/s
           "-P", "Units:length_in_cm=3.085678e21", "-P", "Units:mass_in_g=1.98841e43",
           "-P", "Units:velocity_in_cm_per_s=1e5"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    path = out / "snapshot_0000.hdf5"
    assert path.exists()
    return path


def _file(path):
    with h5py.File(path, "r") as f:
        g = f["PartType0"]
        data = {k: g[k][...] for k in g}
        units = dict(f["Units"].attrs)
        header = dict(f["Header"].attrs)
    return data, units, header


def _temperature(u_code, units, gamma=5.0 / 3.0, x_h=HYDROGEN_MASS_FRACTION, x_e=None):
    """T = (gamma - 1) u mu m_p / k_B, mu = 4 / (1 + 3 X + 4 X x_e), u converted to (cm/s)^2."""
    mu = 4.0 / (1.0 + 3.0 * x_h + 4.0 * x_h * x_e)
    return (gamma - 1.0) * u_code * units["UnitVelocity_in_cm_per_s"] ** 2 * mu * M_P / K_B


def test_h5py_layout(snapshot):
    data, units, header = _file(snapshot)
    n = header["NumPart_ThisFile"][0]
    assert n == 12**3 and header["NumPart_Total"][0] == n and header["NumFilesPerSnapshot"] == 1
    for name in ("Coordinates", "Velocities", "Masses", "ParticleIDs", "InternalEnergy", "Density",
                 "SmoothingLength", "Pressure", "Entropy", "ElectronAbundance"):
        assert len(data[name]) == n, name
    assert header["Code"] == b"eunha" and header["Redshift"] == 0.0
    with h5py.File(snapshot, "r") as f:
        h = f["PartType0/SmoothingLength"].attrs
        assert h["Kernel support"] == b"h"
        rho = f["PartType0/Density"].attrs
        assert rho["a-scale exponent"] == -3.0 and rho["aexp-scale-exponent"] == -3.0
        factor = rho["Conversion factor to CGS (not including cosmological corrections)"]
        assert factor == pytest.approx(units["UnitMass_in_g"] / units["UnitLength_in_cm"] ** 3, rel=1e-14)
    # the blast is there: internal energy spans many decades, and the gas moves
    assert data["InternalEnergy"].max() / data["InternalEnergy"].min() > 1e3
    assert np.all(np.isfinite(data["Density"])) and np.all(data["Density"] > 0)


def test_yt_projection_and_phase(snapshot, tmp_path):
    yt = pytest.importorskip("yt")
    yt.set_log_level(40)
    data, units, _ = _file(snapshot)
    ds = yt.load(str(snapshot))  # no arguments: the file alone is enough to load and plot
    ad = ds.all_data()
    assert ad["gas", "mass"].size == len(data["Masses"])
    total = float(ad["gas", "mass"].to("code_mass").sum())
    assert total == pytest.approx(float(np.sum(data["Masses"])), rel=MASS_SUM_RTOL)
    order = np.argsort(ad["PartType0", "ParticleIDs"].d)
    ref = np.argsort(data["ParticleIDs"])
    np.testing.assert_allclose(ad["gas", "density"].to("code_density").d[order], data["Density"][ref],
                               rtol=EXACT_RTOL)

    proj = yt.ProjectionPlot(ds, "z", ("gas", "density"))
    png = proj.save(str(tmp_path / "projection.png"))[0]
    assert Path(png).stat().st_size > 1000
    image = np.asarray(proj.frb["gas", "density"])
    assert np.all(np.isfinite(image)) and image.max() > 0
    phase = yt.PhasePlot(ad, ("gas", "density"), ("gas", "temperature"), ("gas", "mass"))
    png = phase.save(str(tmp_path / "phase.png"))[0]
    assert Path(png).stat().st_size > 1000

    # with the file's units given to yt (its GADGET frontend takes them from the caller), masses in grams
    # and temperatures are physical
    base = {k: float(units[k]) for k in ("UnitLength_in_cm", "UnitMass_in_g", "UnitVelocity_in_cm_per_s")}
    ds2 = yt.load(str(snapshot), unit_base=base)
    ad2 = ds2.all_data()
    mass_g = float(ad2["gas", "mass"].to("g").sum())
    assert mass_g == pytest.approx(float(np.sum(data["Masses"])) * base["UnitMass_in_g"], rel=MASS_SUM_RTOL)
    order2 = np.argsort(ad2["PartType0", "ParticleIDs"].d)
    t_yt = ad2["gas", "temperature"].to("K").d[order2]
    t_ref = _temperature(data["InternalEnergy"][ref], units, x_e=data["ElectronAbundance"][ref])
    np.testing.assert_allclose(t_yt, t_ref, rtol=YT_TEMPERATURE_RTOL)


def test_pynbody_density_and_temperature(snapshot):
    pynbody = pytest.importorskip("pynbody")
    import warnings

    data, units, _ = _file(snapshot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = pynbody.load(str(snapshot))
        gas = s.gas
        assert len(gas) == len(data["Masses"])
        assert s.properties["a"] == 1.0 and s.properties["h"] == 1.0
        np.testing.assert_array_equal(np.asarray(gas["iord"]), data["ParticleIDs"])
        np.testing.assert_allclose(np.asarray(gas["rho"]), data["Density"], rtol=EXACT_RTOL)
        rho_cgs = np.asarray(gas["rho"].in_units("g cm**-3"))
        factor = units["UnitMass_in_g"] / units["UnitLength_in_cm"] ** 3
        np.testing.assert_allclose(rho_cgs, data["Density"] * factor, rtol=1e-10)
        temp = np.asarray(gas["temp"].in_units("K"))
    t_ref = _temperature(data["InternalEnergy"], units, x_e=data["ElectronAbundance"])
    np.testing.assert_allclose(temp, t_ref, rtol=PYNBODY_TEMPERATURE_RTOL)
