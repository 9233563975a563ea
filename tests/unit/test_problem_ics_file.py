"""`eunha ics` for the non-cosmological built-in problems (eunha.ics.problem_file) and the file reader's optional
fields (eunha.ics.from_file.OPTIONAL_DATASETS): the disc galaxy written by `eunha ics` and read back with
`InitialConditions: {type: file}` gives the same particles (positions, velocities, masses, IDs, the gas's u and
metallicity, the stars' birth times, initial masses and metallicities, to the bit), and a run from the file is
bitwise the run from the problem.  Without BirthTime the 5 Gyr old disc would be born at t = 0 and explode."""

from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from eunha.cli import main as eunha_main
from eunha.config import load_parameters
from eunha.ics import make_initial_conditions
from eunha.io.snapshot import read_snapshot

ROOT = Path(__file__).resolve().parents[2]
DISC = ROOT / "examples" / "disc" / "disc_stability.yml"
SETTINGS = ["InitialConditions:particles=2000", "InitialConditions:gas_metallicity=0.01",
            "TimeIntegration:time_end=0.0005", "Output:times=[0.0005]", "Output:initial_snapshot=false",
            "Output:check_after_run=false"]


def _file_params(tmp_path, ics):
    raw = yaml.safe_load(DISC.read_text())
    raw["InitialConditions"] = {"type": "file", "path": str(ics)}
    path = tmp_path / "from_file.yml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.fixture()
def disc_file(tmp_path):
    ics = tmp_path / "disc_ics.hdf5"
    args = ["ics", str(DISC), "-o", str(ics)]
    for s in SETTINGS:
        args += ["-P", s]
    assert eunha_main(args) == 0
    return ics


def test_the_disc_written_by_eunha_ics_reads_back_to_the_same_particles(tmp_path, disc_file):
    direct = make_initial_conditions(load_parameters(DISC, SETTINGS))
    yml = _file_params(tmp_path, disc_file)
    back = make_initial_conditions(load_parameters(yml, [s for s in SETTINGS if s.startswith(("Time", "Output"))]))
    assert set(back) == set(direct) == {"gas", "stars"}
    for kind in ("gas", "stars"):
        a, b = direct[kind], back[kind]
        for name in ("pos", "vel", "mass", "ids", "metallicity"):
            assert np.array_equal(a.data[name], b.data[name]), (kind, name)
    assert np.array_equal(np.broadcast_to(direct["gas"].pending_internal_energy, (direct["gas"].n,)),
                          back["gas"].pending_internal_energy)
    for name in ("birth_time", "initial_mass"):
        assert np.array_equal(direct["stars"].data[name], back["stars"].data[name]), name
    assert np.all(back["stars"].birth_time < -4.0)  # 5 Gyr before the start, in units of 977.8 Myr
    with h5py.File(disc_file, "r") as f:
        assert np.array_equal(f["PartType4/StellarFormationTime"][...], f["PartType4/BirthTime"][...])
        assert f["Header"].attrs["Problem"] == b"disc_galaxy"


def test_a_run_from_the_file_is_the_run_from_the_problem(tmp_path, disc_file):
    out_a, out_b = tmp_path / "a", tmp_path / "b"
    args = ["run", str(DISC), "--output-dir", str(out_a), "--quiet"]
    for s in SETTINGS:
        args += ["-P", s]
    assert eunha_main(args) == 0
    args = ["run", str(_file_params(tmp_path, disc_file)), "--output-dir", str(out_b), "--quiet"]
    for s in SETTINGS:
        if s.startswith(("Time", "Output")):
            args += ["-P", s]
    assert eunha_main(args) == 0
    a, b = read_snapshot(out_a / "snapshot_0000.hdf5"), read_snapshot(out_b / "snapshot_0000.hdf5")
    for group in ("PartType0", "PartType4"):
        for name in ("Coordinates", "Velocities", "InternalEnergy", "Masses"):
            if name in a[group]:
                assert np.array_equal(np.asarray(a[group][name]), np.asarray(b[group][name])), (group, name)


def test_eunha_ics_refuses_the_cosmological_options_and_file_problems(tmp_path, capsys, disc_file):
    rc = eunha_main(["ics", str(DISC), "--plot", str(tmp_path / "p.png"), "-o", str(tmp_path / "x.hdf5")])
    assert rc != 0 and "--plot" in capsys.readouterr().err
    rc = eunha_main(["ics", str(_file_params(tmp_path, disc_file)), "-o", str(tmp_path / "y.hdf5")])
    assert rc != 0 and "a file already" in capsys.readouterr().err


def test_invalid_optional_fields_are_named(tmp_path, disc_file):
    with h5py.File(disc_file, "r+") as f:
        z = f["PartType4/Metallicity"][...]
        z[3] = 1.5
        f["PartType4/Metallicity"][...] = z
    with pytest.raises(Exception, match=r"PartType4/Metallicity: invalid value 1.5"):
        make_initial_conditions(load_parameters(_file_params(tmp_path, disc_file)))
