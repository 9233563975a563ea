"""A 2D initial-condition file as SWIFT's ``examples/HydroTests/KelvinHelmholtz_2D/makeIC.py`` writes it, run
unchanged: ``Header/Dimension = 2``, ``BoxSize = [1, 1, 0.1]``, per-particle scalars of shape (N, 1) in float32,
uint64 ``ParticleIDs`` of shape (N, 1).  Malformed files give one line naming the file, the dataset and its
shape; ``Run.box_size`` takes one length per used dimension."""

import h5py
import numpy as np
import pytest
import yaml
from pydantic import ValidationError

from eunha.config import load_parameters
from eunha.config.schema import Parameters
from eunha.ics.from_file import read_initial_conditions
from eunha.simulation import Simulation

GAMMA = 5.0 / 3.0
P0 = 2.5
RHO_IN, RHO_OUT = 2.0, 1.0  # the central layer 0.25 <= y < 0.75 and the outskirts
L_OUT = 26  # lattice particles per side in the outskirts; the central layer: int(26 sqrt 2) = 36 (986 in all)


def _lattice(n):
    x = (np.arange(n) + 0.5) / n
    gx, gy = np.meshgrid(x, x, indexing="ij")
    return gx.ravel(), gy.ravel()


def _swift_kh_file(path, **override):
    """A SWIFT-KH-like file (makeIC.py's layout and dtypes); ``override`` replaces PartType0 datasets (None:
    drop) or, with a ``Header_`` prefix, Header attributes."""
    l_in = int(L_OUT * np.sqrt(RHO_IN / RHO_OUT))
    xo, yo = _lattice(L_OUT)
    xi, yi = _lattice(l_in)
    outer = (yo < 0.25) | (yo >= 0.75)
    inner = (yi >= 0.25) & (yi < 0.75)
    x = np.concatenate([xo[outer], xi[inner]])
    y = np.concatenate([yo[outer], yi[inner]])
    n = x.size
    rho = np.where((y >= 0.25) & (y < 0.75), RHO_IN, RHO_OUT)
    # one lattice cell of area 1/L^2 per particle
    m = np.concatenate([np.full(outer.sum(), RHO_OUT / L_OUT**2), np.full(inner.sum(), RHO_IN / l_in**2)])
    coords = np.zeros((n, 3))
    coords[:, 0], coords[:, 1] = x, y
    vel = np.zeros((n, 3))
    vel[:, 0] = np.where(rho == RHO_IN, 0.5, -0.5)
    sigma = 0.05 / np.sqrt(2.0)
    vel[:, 1] = 0.1 * np.sin(4 * np.pi * x) * (np.exp(-((y - 0.25) ** 2) / (2 * sigma**2))
                                               + np.exp(-((y - 0.75) ** 2) / (2 * sigma**2)))
    u = P0 / ((GAMMA - 1.0) * rho)
    h = np.where(rho == RHO_IN, 1.2348 / l_in, 1.2348 / L_OUT)
    data = {
        "Coordinates": coords,  # makeIC.py: dtype 'd'
        "Velocities": vel.astype(np.float32),
        "Masses": m.reshape(n, 1).astype(np.float32),
        "SmoothingLength": h.reshape(n, 1).astype(np.float32),
        "InternalEnergy": u.reshape(n, 1).astype(np.float32),
        "ParticleIDs": np.arange(1, n + 1, dtype=np.uint64).reshape(n, 1),  # dtype 'L'
    }
    header = {
        "BoxSize": [1.0, 1.0, 0.1],
        "NumPart_Total": [n, 0, 0, 0, 0, 0],
        "NumPart_Total_HighWord": [0, 0, 0, 0, 0, 0],
        "NumPart_ThisFile": [n, 0, 0, 0, 0, 0],
        "Time": 0.0,
        "NumFilesPerSnapshot": 1,
        "MassTable": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "Flag_Entropy_ICs": 0,
        "Dimension": 2,
    }
    for key, value in override.items():
        target = header if key.startswith("Header_") else data
        key = key.removeprefix("Header_")
        if value is None:
            target.pop(key, None)
        else:
            target[key] = value
    with h5py.File(path, "w") as f:
        hdr = f.create_group("Header")
        for key, value in header.items():
            hdr.attrs[key] = value
        units = f.create_group("Units")
        for key in ("Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", "Unit time in cgs (U_t)"):
            units.attrs[key] = 1.0
        units.attrs["Unit current in cgs (U_I)"] = 1.0
        units.attrs["Unit temperature in cgs (U_T)"] = 1.0
        g = f.create_group("PartType0")
        for key, value in data.items():
            g.create_dataset(key, data=value)
    return path, data


def _params_file(tmp_path, box_size=1.0, dimension=2, ic_name="kh_ics.hdf5"):
    doc = {
        "Run": {"name": "kh_swift", "dimension": dimension, "box_size": box_size, "periodic": True},
        "InitialConditions": {"type": "file", "path": ic_name},
        "Hydro": {"gamma": GAMMA, "n_ngb": 20},
        "Gravity": {"enabled": False},
        "TimeIntegration": {"time_begin": 0.0, "time_end": 0.002},
        "Output": {"times": [], "check_after_run": False},
        "Restarts": {"enabled": False},
    }
    path = tmp_path / "params.yml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_swift_kh_file_runs_unchanged(tmp_path):
    ics, data = _swift_kh_file(tmp_path / "kh_ics.hdf5")
    params = load_parameters(_params_file(tmp_path, box_size=[1.0, 1.0]))
    parts = read_initial_conditions(params.InitialConditions.path, params)
    gas = parts["gas"]
    n = len(data["Coordinates"])
    assert set(parts) == {"gas"} and gas.n == n == 986
    np.testing.assert_array_equal(gas.mass, data["Masses"][:, 0].astype(np.float64))
    np.testing.assert_array_equal(gas.ids, data["ParticleIDs"][:, 0].astype(np.int64))
    np.testing.assert_array_equal(gas.pending_internal_energy, data["InternalEnergy"][:, 0].astype(np.float64))
    np.testing.assert_array_equal(gas.pos[:, :2], data["Coordinates"][:, :2])
    assert np.all(gas.pos[:, 2] == 0.0) and np.all(gas.vel[:, 2] == 0.0)
    # the two layers' total masses: rho * area (0.5 each)
    assert gas.mass.sum() == pytest.approx(0.5 * RHO_IN + 0.5 * RHO_OUT, rel=1e-6)

    sim = Simulation(params, tmp_path / "out")
    summary = sim.run(stop_after_steps=3)
    assert summary.steps >= 1
    out = sim.particles["gas"]
    assert out.n == n
    np.testing.assert_array_equal(np.sort(out.ids), np.arange(1, n + 1))
    assert np.all(np.isfinite(out.pos)) and np.all(out.pos[:, 2] == 0.0)
    # pressure equilibrium: P = A rho^gamma = (gamma - 1) rho u = 2.5, up to the SPH density estimate
    assert np.median(out.entropy * out.rho**GAMMA) == pytest.approx(P0, rel=0.05)


def test_header_dimension_must_match_run(tmp_path):
    ics, _ = _swift_kh_file(tmp_path / "kh_ics.hdf5")
    with pytest.raises(ValueError) as err:
        params = load_parameters(_params_file(tmp_path, dimension=3))
        read_initial_conditions(params.InitialConditions.path, params)
    msg = str(err.value)
    assert "\n" not in msg
    assert str(ics) in msg and "Header Dimension = 2" in msg and "Run.dimension = 3" in msg


@pytest.mark.parametrize(
    ("override", "dataset", "shape"),
    [
        ({"Masses": np.ones((986, 2), dtype=np.float32)}, "PartType0/Masses", "(986, 2)"),
        ({"InternalEnergy": np.ones((985, 1), dtype=np.float32)}, "PartType0/InternalEnergy", "(985, 1)"),
        ({"ParticleIDs": np.arange(1, 987, dtype=np.uint64).reshape(986, 1, 1)}, "PartType0/ParticleIDs",
         "(986, 1, 1)"),
        ({"Masses": np.array([b"heavy"] * 986)}, "PartType0/Masses", "(986,)"),
    ],
    ids=["scalar_as_N2", "wrong_length", "ids_3d", "non_numeric"],
)
def test_malformed_dataset_one_line(tmp_path, override, dataset, shape):
    ics, _ = _swift_kh_file(tmp_path / "kh_ics.hdf5", **override)
    params = load_parameters(_params_file(tmp_path))
    with pytest.raises(ValueError) as err:
        read_initial_conditions(params.InitialConditions.path, params)
    msg = str(err.value)
    assert "\n" not in msg
    assert str(ics) in msg and dataset in msg and shape in msg


def test_2d_coordinates_refused_in_3d(tmp_path):
    coords = np.random.default_rng(1).random((986, 2))
    ics, _ = _swift_kh_file(tmp_path / "kh_ics.hdf5", Coordinates=coords, Velocities=None, Header_Dimension=None,
                            Header_BoxSize=1.0)
    params = load_parameters(_params_file(tmp_path, dimension=3))
    with pytest.raises(ValueError) as err:
        read_initial_conditions(params.InitialConditions.path, params)
    msg = str(err.value)
    assert "\n" not in msg and str(ics) in msg and "PartType0/Coordinates" in msg and "(986, 2)" in msg


@pytest.mark.parametrize(
    ("ids", "text"),
    [
        (np.array([2**63 + 5] + list(range(2, 987)), dtype=np.uint64).reshape(986, 1), "signed 64-bit"),
        (np.array([-1] + list(range(2, 987)), dtype=np.int32), "negative ID -1"),
    ],
    ids=["uint64_too_large", "negative"],
)
def test_bad_ids_refused(tmp_path, ids, text):
    ics, _ = _swift_kh_file(tmp_path / "kh_ics.hdf5", ParticleIDs=ids)
    params = load_parameters(_params_file(tmp_path))
    with pytest.raises(ValueError, match=text) as err:
        read_initial_conditions(params.InitialConditions.path, params)
    assert str(ics) in str(err.value) and "ParticleIDs" in str(err.value)


@pytest.mark.parametrize("dtype", [np.int16, np.uint32, np.int64, np.float64])
def test_any_id_and_float_width(tmp_path, dtype):
    n = 986
    ics, data = _swift_kh_file(tmp_path / "kh_ics.hdf5", ParticleIDs=np.arange(1, n + 1).astype(dtype),
                               Masses=None, Header_MassTable=[1.5e-3, 0, 0, 0, 0, 0],
                               InternalEnergy=np.full((n, 1), 3.75, dtype=np.float64))
    params = load_parameters(_params_file(tmp_path))
    gas = read_initial_conditions(params.InitialConditions.path, params)["gas"]
    np.testing.assert_array_equal(gas.ids, np.arange(1, n + 1))
    assert np.all(gas.mass == 1.5e-3) and np.all(gas.pending_internal_energy == 3.75)


def test_box_size_mismatch_of_used_components(tmp_path):
    _swift_kh_file(tmp_path / "kh_ics.hdf5", Header_BoxSize=[1.0, 2.0, 0.1])
    params = load_parameters(_params_file(tmp_path))
    with pytest.raises(ValueError, match=r"Header BoxSize .* differs from Run.box_size \[1.0, 1.0\]"):
        read_initial_conditions(params.InitialConditions.path, params)


def _run(box_size, dimension=2):
    return Parameters.model_validate({
        "Run": {"dimension": dimension, "box_size": box_size},
        "InitialConditions": {"type": "file", "path": "ics.hdf5"},
        "Gravity": {"enabled": False},
        "TimeIntegration": {"time_end": 1.0},
    }).Run


def test_box_size_one_length_per_used_dimension():
    assert _run([1.0, 1.0]).box_vector() == [1.0, 1.0, 1.0]
    assert _run([2.0, 0.5]).box_vector()[:2] == [2.0, 0.5]
    assert _run([3.0], dimension=1).box_vector() == [3.0, 3.0, 3.0]
    assert _run([1.0, 2.0, 3.0]).box_vector() == [1.0, 2.0, 3.0]
    assert _run(2.0).box_vector() == [2.0, 2.0, 2.0]
    for bad, dim in (([1, 1, 1, 1], 2), ([1.0, 1.0], 1), ([1.0, 1.0], 3)):
        with pytest.raises(ValidationError) as err:
            _run(bad, dimension=dim)
        msg = str(err.value)
        assert "Run.box_size" in msg and f"Run.dimension = {dim}" in msg and f"{len(bad)} lengths" in msg
