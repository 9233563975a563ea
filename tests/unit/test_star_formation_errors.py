"""Star formation (katz92) and SN II feedback (okamoto08) refuse what they cannot do before any work, in one
line naming the culprit.

Out-of-range single parameters (StarFormation.efficiency) are refused when the parameters are read
(``eunha.config.ConfigError``, pydantic bounds); combinations, data files and the particles are refused by the
models' ``check`` when the run is built (``eunha.simulation.RunError`` from ``Simulation(...)``), before the output
directory exists.
"""

import os
from pathlib import Path

import pytest

from eunha.config import load_parameters
from eunha.config.loader import ConfigError
from eunha.simulation import RunError, Simulation

ROOT = Path(__file__).resolve().parents[2]
POPULATION = ROOT / "examples" / "star_formation" / "single_population.yml"
SF_BOX = ROOT / "examples" / "star_formation" / "uniform_box.yml"
PLUMMER = ROOT / "examples" / "plummer" / "plummer.yml"
_ENV = os.environ.get("EUNHA_DATA_DIR", "")
DATA = Path(_ENV) if _ENV else ROOT.parent / "shared" / "data"
SMALL = ["InitialConditions:particles_per_side=8", "Run:box_size=3.0", "Output:times=[]", "Restarts:enabled=false"]

needs_data = pytest.mark.skipif(not (DATA / "yields").is_dir(), reason="no yields/lifetimes data (EUNHA_DATA_DIR)")


@pytest.fixture
def data_env(monkeypatch):
    monkeypatch.setenv("EUNHA_DATA_DIR", str(DATA))


def _refused(params, tmp_path, pattern):
    """Simulation(...) raises a one-line RunError matching ``pattern`` and writes nothing."""
    out = tmp_path / "out"
    with pytest.raises(RunError, match=pattern) as info:
        Simulation(params, out)
    assert "\n" not in str(info.value)
    assert not out.exists()
    return str(info.value)


@pytest.mark.parametrize("value,bound", [("0", "greater than 0"), ("1.5", "less than or equal to 1")])
def test_efficiency_out_of_range_is_refused_when_read(value, bound):
    with pytest.raises(ConfigError, match=rf"StarFormation\.efficiency: Input should be {bound} \(got {value}\)"
                       ) as info:
        load_parameters(SF_BOX, [f"StarFormation:efficiency={value}"])
    assert "\n" not in str(info.value)


@needs_data
@pytest.mark.parametrize("overrides,pattern", [
    (["Feedback:imf_min_mass=100", "Feedback:imf_max_mass=50"],
     r"^Feedback\.imf_min_mass = 100\.0 must be below Feedback\.imf_max_mass = 50\.0$"),
    (["Feedback:imf_min_mass=1", "Feedback:imf_max_mass=1"], r"^Feedback\.imf_min_mass = 1\.0 must be below"),
    (["Feedback:sn_min_mass=20", "Feedback:sn_max_mass=10"],
     r"^Feedback\.sn_min_mass = 20\.0 must be below Feedback\.sn_max_mass = 10\.0$"),
    (["Feedback:sn_max_mass=120"],
     r"^Feedback: SN II mass limits \[m_lo, m_hi\] = \[8, 120\] Msun outside the IMF's mass range "
     r"\[m_min, m_max\] = \[0\.1, 100\] Msun \(m_hi > m_max = 100\) \(set by Feedback\.sn_min_mass, "
     r"sn_max_mass, imf_min_mass, imf_max_mass, lifetimes\)$"),
    (["Feedback:sn_min_mass=0.05"], r"^Feedback: SN II mass limits .* outside the IMF's mass range .*m_lo < m_min"),
    (["Feedback:sn_max_mass=120", "Feedback:imf_max_mass=150"],
     r"^Feedback: SN II mass limits \[m_lo, m_hi\] = \[8, 120\] Msun outside the lifetime table's mass range "
     r"\[0\.8, 100\] Msun \(m_hi > 100; .*tms_hpt2000_raiteri1996\.csv\) \(set by Feedback\.sn_min_mass.*\)$"),
    (["Feedback:sn_min_mass=0.5"], r"^Feedback: SN II mass limits .* lifetime table's mass range \[0\.8, 100\] "
                                   r"Msun \(m_lo < 0\.8;"),
])
def test_feedback_mass_limits(tmp_path, data_env, overrides, pattern):
    _refused(load_parameters(POPULATION, SMALL + overrides), tmp_path, pattern)


def test_a_missing_yields_file_names_the_file_and_the_directories(tmp_path, monkeypatch):
    monkeypatch.delenv("EUNHA_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    empty = tmp_path / "empty"
    empty.mkdir()
    msg = _refused(load_parameters(POPULATION, SMALL + [f"Feedback:data_dir={empty}"]), tmp_path,
                   r"^data file ww95_elements\.csv not found; searched: ")
    assert f"{empty} (Feedback.data_dir)" in msg and f"{empty / 'yields'} (Feedback.data_dir)" in msg
    assert "(user data directory)" in msg and str(tmp_path / "xdg") in msg
    assert "set Feedback.data_dir or EUNHA_DATA_DIR" in msg


@needs_data
def test_a_malformed_yields_file_names_file_row_and_column(tmp_path, data_env):
    src = (DATA / "yields" / "ww95_elements.csv").read_text().splitlines()
    header = next(i for i, line in enumerate(src) if line.startswith("Z,"))
    cells = src[header + 3].split(",")
    column = src[header].split(",").index("M_ej_total")
    cells[column] = "abc"
    src[header + 3] = ",".join(cells)
    (tmp_path / "yields").mkdir()
    bad = tmp_path / "yields" / "ww95_elements.csv"
    bad.write_text("\n".join(src) + "\n")  # the lifetimes still come from EUNHA_DATA_DIR
    row = header + 4  # 1-based line number
    _refused(load_parameters(POPULATION, SMALL + [f"Feedback:data_dir={tmp_path}"]), tmp_path,
             rf"^Feedback: yield file {bad}, row {row}, column 'M_ej_total': 'abc' is not a number$")


def test_star_formation_needs_cooling(tmp_path, data_env):
    _refused(load_parameters(POPULATION, SMALL + ["StarFormation:model=katz92", "Feedback:model=none"]), tmp_path,
             r"^StarFormation\.model katz92 needs a cooling model \(Cooling\.model is none\)")


def test_star_formation_needs_gas(tmp_path):
    _refused(load_parameters(PLUMMER, ["StarFormation:model=katz92"]), tmp_path,
             r"^StarFormation\.model katz92 needs gas particles; the initial conditions have none$")


@needs_data
def test_feedback_needs_gas(tmp_path, data_env):
    _refused(load_parameters(PLUMMER, ["Feedback:model=okamoto08"]), tmp_path,
             r"^Feedback\.model okamoto08 needs gas particles with hydrodynamics")


@needs_data
def test_feedback_needs_stars_or_star_formation(tmp_path, data_env):
    cooling = DATA / "cooling"
    if not (cooling / "CloudyData_UVB=HM2012.h5").is_file():
        pytest.skip("no cooling tables")
    params = load_parameters(SF_BOX, ["InitialConditions:particles_per_side=8", "StarFormation:model=none",
                                      "Feedback:model=okamoto08", f"Cooling:tables_dir={cooling}",
                                      "Output:times=[]"])
    _refused(params, tmp_path, r"^Feedback\.model okamoto08 needs star particles: from a star formation model "
                               r"\(StarFormation\.model\) or in the initial conditions$")
