"""Restart files: exact round trip of particles and state, checksum, refusal of damaged files, rotation."""

import logging

import h5py
import numpy as np
import pytest

from eunha import particles as particles_module
from eunha.io.restart import (
    RestartError,
    latest_restart,
    list_restarts,
    particle_arrays_for_restart,
    particles_from_restart,
    read_restart,
    write_restart,
)
from eunha.io.snapshot import SnapshotDataset, write_snapshot
from eunha.particles import DM_FIELDS, FieldSpec, ParticleSet

YAML = "Run:\n  name: test\nTimeIntegration:\n  time_end: 1.0\n"


def _random_set(kind, n, seed):
    """A ParticleSet whose every field holds random bits of its dtype (floats include nan, inf, -0.0 and
    subnormals), so that any conversion on the way through the file would show."""
    rng = np.random.default_rng(seed)
    ps = ParticleSet.empty(kind, n)
    for spec, arr in ps:
        raw = rng.integers(0, 256, arr.nbytes, dtype=np.uint8)
        ps.data[spec.name] = raw.view(arr.dtype).reshape(arr.shape).copy()
    if kind == "gas":
        ps.data["rho"][:4] = [np.nan, -np.inf, -0.0, 5e-324]
        ps.pending_internal_energy = rng.random(n)
    return ps


def _state():
    return {
        "ti_current": 2**62 + 12345,
        "step_count": 1234,
        "snapshot_count": np.int64(3),
        "pending_output_times": [0.1, 0.1 + 0.2, 1.0 / 3.0],
        "energy_initial": float("nan"),
        "bounds": (-float("inf"), 5e-324),
        "phase_times": {"tree": 1.25, "density": 2.5, "io": 0.0},
        "rng": np.random.default_rng(42).bit_generator.state,  # PCG64: 128-bit integers
        "bins": np.array([0, 3, 5, -1], dtype=np.int8),
        "f32": np.float32(0.1),
        "flag": np.bool_(True),
        "blob": b"\x00\xffraw",
        "nothing": None,
        "nested": {"deeper": {"list": [1, 2.5, "x", None, [np.arange(3.0)]]}},
    }


def _assert_same(a, b):
    assert type(a) is type(b), (a, b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()
    elif isinstance(a, dict):
        assert list(a) == list(b)  # insertion order kept
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b)
    else:
        assert a == b and (not isinstance(a, np.generic) or a.dtype == b.dtype)


def test_particles_and_state_round_trip_bit_for_bit(tmp_path):
    sets = {kind: _random_set(kind, n, seed) for kind, n, seed in (("gas", 37, 1), ("dm", 50, 2), ("stars", 0, 3))}
    arrays = {kind: particle_arrays_for_restart(ps) for kind, ps in sets.items()}
    state = _state()
    path = write_restart(tmp_path, 1234, arrays, state, YAML, "0.1.0", keep=2)
    assert path.name == "restart_00001234.hdf5"
    parts, state2, yaml2, version = read_restart(path)
    assert yaml2 == YAML and version == "0.1.0"
    _assert_same(state, state2)
    for kind, ps in sets.items():
        back = particles_from_restart(kind, parts[kind])
        assert back.n == ps.n
        for spec, arr in back:
            if spec.restart:
                assert arr.dtype == spec.dtype and arr.tobytes() == ps.data[spec.name].tobytes(), spec.name
            else:  # not kept: the initial value of ParticleSet.empty, to be recomputed
                np.testing.assert_array_equal(arr, ParticleSet.empty(kind, ps.n).data[spec.name])
    np.testing.assert_array_equal(particles_from_restart("gas", parts["gas"]).pending_internal_energy,
                                  sets["gas"].pending_internal_energy)
    assert particles_from_restart("dm", parts["dm"]).pending_internal_energy is None
    # the random stream continues where it stopped
    g = np.random.Generator(np.random.PCG64())
    g.bit_generator.state = state2["rng"]
    np.testing.assert_array_equal(g.random(5), np.random.default_rng(42).random(5))


def test_a_field_added_to_the_registry_travels(tmp_path, monkeypatch):
    extra = FieldSpec("potential", np.float64, 1, None, (2.0, 0.0, -2.0, 0.0), 0.0, "test field")
    monkeypatch.setitem(particles_module.REGISTRY, "dm", DM_FIELDS + (extra,))
    ps = ParticleSet.empty("dm", 4)
    ps.set("potential", [1.0, 2.0, 3.0, 4.0])
    path = write_restart(tmp_path, 1, {"dm": particle_arrays_for_restart(ps)}, {}, "", "", keep=1)
    back = particles_from_restart("dm", read_restart(path)[0]["dm"])
    np.testing.assert_array_equal(back.potential, [1.0, 2.0, 3.0, 4.0])
    monkeypatch.undo()
    # the same file read by a code without the field: ignored with a warning, not an error
    back = particles_from_restart("dm", read_restart(path)[0]["dm"])
    assert "potential" not in back.data


def test_missing_or_mistyped_field_refused():
    arrays = particle_arrays_for_restart(ParticleSet.empty("dm", 3))
    with pytest.raises(RestartError, match="lack the field 'ti_end'"):
        particles_from_restart("dm", {k: v for k, v in arrays.items() if k != "ti_end"})
    with pytest.raises(RestartError, match="dm/time_bin: restart data have dtype int64"):
        particles_from_restart("dm", {**arrays, "time_bin": arrays["time_bin"].astype(np.int64)})


@pytest.mark.parametrize("bad", [{1: 2.0}, {"x": object()}, {"x": np.array([object()])}, {"__tuple__": 1}])
def test_unsupported_state_refused_before_writing(tmp_path, bad):
    with pytest.raises(RestartError, match="state"):
        write_restart(tmp_path, 1, {}, bad, "", "", keep=1)
    assert list(tmp_path.iterdir()) == []


def _write(directory, step, k):
    ps = ParticleSet.from_arrays("dm", pos=np.full((64, 3), float(k)), vel=np.zeros((64, 3)), mass=np.ones(64),
                                 ids=np.arange(64))
    return write_restart(directory, step, {"dm": particle_arrays_for_restart(ps)}, {"k": k}, YAML, "v", keep=10)


def test_damaged_files_refused_with_clear_errors(tmp_path):
    good = _write(tmp_path, 1, 1)
    data = good.read_bytes()
    with h5py.File(good, "r") as f:
        offset = f["Particles/dm/pos"].id.get_offset()  # contiguous: the raw bytes of the array
    flipped = bytearray(data)
    flipped[offset + 100] ^= 0x01
    cases = {
        "flipped.hdf5": (bytes(flipped), "checksum mismatch, the file is corrupt"),
        "truncated.hdf5": (data[: len(data) // 2], "truncated or not an HDF5 file"),
        "empty.hdf5": (b"", "truncated or not an HDF5 file"),
    }
    for name, (content, message) in cases.items():
        (tmp_path / name).write_bytes(content)
        with pytest.raises(RestartError, match=f"{name}: {message}"):
            read_restart(tmp_path / name)
    g = {1: {"Masses": SnapshotDataset(np.ones(2)), "ParticleIDs": SnapshotDataset(np.arange(2))}}
    write_snapshot(tmp_path / "snap.hdf5", g, time=0.0, box=np.ones(3), dimension=3,
                   unit_system={"length_in_cm": 1.0, "mass_in_g": 1.0, "velocity_in_cm_per_s": 1.0}, parameters={})
    with pytest.raises(RestartError, match="snap.hdf5: not an eunha restart file"):
        read_restart(tmp_path / "snap.hdf5")
    nochecksum = tmp_path / "nochecksum.hdf5"
    nochecksum.write_bytes(data)
    with h5py.File(nochecksum, "a") as f:
        del f.attrs["SHA256"]
    with pytest.raises(RestartError, match="nochecksum.hdf5: incomplete restart file"):
        read_restart(nochecksum)
    with pytest.raises(RestartError, match="none.hdf5: restart file not found"):
        read_restart(tmp_path / "none.hdf5")


def test_latest_skips_damaged_newer_files(tmp_path, caplog):
    _write(tmp_path, 10, 10)
    _write(tmp_path, 20, 20)
    newest = _write(tmp_path, 30, 30)
    newest.write_bytes(newest.read_bytes()[:-1000])  # truncated
    with caplog.at_level(logging.WARNING, logger="eunha.io.restart"):
        path, (_, state, yaml_text, _) = latest_restart(tmp_path)
    assert path.name == "restart_00000020.hdf5" and state == {"k": 20} and yaml_text == YAML
    assert "restart_00000030.hdf5" in caplog.text and "truncated" in caplog.text
    for p in tmp_path.iterdir():
        p.write_bytes(b"junk")
    with pytest.raises(RestartError, match=r"no usable restart file in .*rejected: restart_00000030.hdf5, "
                                           r"restart_00000020.hdf5, restart_00000010.hdf5"):
        latest_restart(tmp_path)
    with pytest.raises(RestartError, match="no usable restart file in"):
        latest_restart(tmp_path / "missing")


def test_rotation_keeps_the_newest(tmp_path):
    ps = {"dm": particle_arrays_for_restart(ParticleSet.empty("dm", 2))}
    for step in (5, 10, 15, 20):
        write_restart(tmp_path, step, ps, {}, "", "", keep=2)
    assert [s for s, _ in list_restarts(tmp_path)] == [15, 20]
    # continued from step 15 (say 20 was damaged): later steps are left alone, older ones rotate
    write_restart(tmp_path, 17, ps, {}, "", "", keep=2)
    assert [s for s, _ in list_restarts(tmp_path)] == [15, 17, 20]
    write_restart(tmp_path, 18, ps, {}, "", "", keep=2)
    assert [s for s, _ in list_restarts(tmp_path)] == [17, 18, 20]
    # same step again: replaced atomically
    write_restart(tmp_path, 18, ps, {"again": True}, "", "", keep=2)
    assert read_restart(tmp_path / "restart_00000018.hdf5")[1] == {"again": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "restart_00000017.hdf5", "restart_00000018.hdf5", "restart_00000020.hdf5"]
