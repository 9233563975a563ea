"""Snapshot layout, round trip and atomic writes."""

import numpy as np
import pytest

from eunha.io.snapshot import SnapshotDataset, SnapshotError, atomic_h5_write, read_snapshot, write_snapshot


def _groups(n=10):
    rng = np.random.default_rng(1)
    return {0: {
        "Coordinates": SnapshotDataset(rng.random((n, 3)), (1, 0, 0, 0), 1.0, "pos"),
        "Masses": SnapshotDataset(np.ones(n), (0, 1, 0, 0)),
        "ParticleIDs": SnapshotDataset(np.arange(n, dtype=np.int64)),
        "Density": SnapshotDataset(rng.random(n), (-3, 1, 0, 0), -3.0),
    }}


UNITS = {"length_in_cm": 3.085678e21, "mass_in_g": 1.98841e43, "velocity_in_cm_per_s": 1e5}


def test_round_trip_and_header(tmp_path):
    g = _groups()
    path = tmp_path / "snapshot_0000.hdf5"
    write_snapshot(path, g, time=0.5, box=np.array([1.0, 1.0, 1.0]), dimension=3, unit_system=UNITS,
                   parameters={"Hydro:gamma": 1.4, "Output:times": [0.1, 0.2]})
    snap = read_snapshot(path)
    h = snap["header"]
    for key in ("BoxSize", "Time", "Redshift", "NumPart_ThisFile", "NumPart_Total", "NumPart_Total_HighWord",
                "MassTable", "NumFilesPerSnapshot", "Omega0", "OmegaLambda", "OmegaBaryon", "HubbleParam",
                "Dimension"):
        assert key in h, key
    assert h["Time"] == 0.5 and h["NumPart_ThisFile"][0] == 10
    np.testing.assert_array_equal(snap["PartType0"]["Density"], g[0]["Density"].data)
    assert snap["parameters"]["Hydro:gamma"] == 1.4
    assert snap["parameters"]["UnitLength_in_cm"] == UNITS["length_in_cm"]
    import h5py

    with h5py.File(path) as f:
        d = f["PartType0/Density"]
        assert d.attrs["U_L exponent"] == -3 and d.attrs["U_M exponent"] == 1
        factor = d.attrs["Conversion factor to CGS (not including cosmological corrections)"]
        assert factor == pytest.approx(UNITS["mass_in_g"] / UNITS["length_in_cm"] ** 3)
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_failed_write_keeps_previous_file(tmp_path):
    path = tmp_path / "snap.hdf5"
    write_snapshot(path, _groups(), time=1.0, box=np.ones(3), dimension=3, unit_system=UNITS, parameters={})
    before = path.read_bytes()

    def broken(f):
        f.create_dataset("x", data=np.arange(3))
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        atomic_h5_write(path, broken)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["snap.hdf5"]


def test_unwritable_directory(tmp_path):
    with pytest.raises(SnapshotError, match="cannot write"):
        write_snapshot(tmp_path / "missing_dir" / "s.hdf5", _groups(), time=0.0, box=np.ones(3), dimension=3,
                       unit_system=UNITS, parameters={})


def test_read_errors(tmp_path):
    with pytest.raises(SnapshotError, match="not found"):
        read_snapshot(tmp_path / "none.hdf5")
    bad = tmp_path / "bad.hdf5"
    bad.write_bytes(b"garbage" * 10)
    with pytest.raises(SnapshotError, match="not a readable HDF5"):
        read_snapshot(bad)
