"""Crash safety of snapshot and restart writes.

* ``kill -9``: a child process writes a large file again and again under one final name (the contents of
  each version are a function of a counter k stored in the file); it is killed with SIGKILL at random
  moments.  Afterwards the final name must hold a complete, valid file (read_restart verifies the checksum;
  a snapshot's arrays must all equal its k), k never goes backwards, and leftover temporary files are
  ignored by latest_restart / glob("snapshot_*.hdf5") and cleaned up by the next write.
* A full disk (ENOSPC) is simulated by monkeypatching the HDF5 dataset creation and fsync; a real OS-level
  write failure by a file-size limit (RLIMIT_FSIZE -> EFBIG) in a child process.  The error names the file
  and the OS error, the previous file is intact, no temporary is left.
* An unwritable directory (chmod 0o500, or a path below a regular file when running as root) fails clearly.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from eunha.io import atomic
from eunha.io.atomic import ensure_writable_directory
from eunha.io.restart import RestartError, latest_restart, read_restart, write_restart
from eunha.io.snapshot import SnapshotDataset, SnapshotError, read_snapshot, write_snapshot

ROOT = Path(__file__).resolve().parents[2]

#: particles per written file: 200k x (3 + 1) float64 = 6.4 MB, ~30-100 ms per write here, so that most kills
#: land inside a write
N_CHILD = 200_000
#: kills per test, at delays drawn from a fixed seed
N_KILLS = 6
#: longest delay after the child's first output line before the kill [s]
MAX_DELAY = 0.4
UNITS = {"length_in_cm": 1.0, "mass_in_g": 1.0, "velocity_in_cm_per_s": 1.0}
STEP = 7

CHILD_RESTART = textwrap.dedent("""
    import sys
    import numpy as np
    from eunha.io.restart import write_restart
    d, n, k = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    print("go", flush=True)
    while True:
        write_restart(d, {step}, {{"dm": {{"pos": np.full((n, 3), float(k)),
                                           "ids": np.arange(n, dtype=np.int64) + k}}}},
                      {{"k": k, "rng": np.random.default_rng(k).bit_generator.state}}, f"k: {{k}}\\n", "test", keep=1)
        k += 1
""").format(step=STEP)

CHILD_SNAPSHOT = textwrap.dedent("""
    import sys
    import numpy as np
    from eunha.io.snapshot import SnapshotDataset, write_snapshot
    d, n, k, nfiles = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    print("go", flush=True)
    while True:
        g = {{1: {{"Coordinates": SnapshotDataset(np.full((n, 3), float(k))),
                   "Masses": SnapshotDataset(np.full(n, float(k))),
                   "ParticleIDs": SnapshotDataset(np.arange(n, dtype=np.int64) + k)}}}}
        write_snapshot(d + "/snapshot_0000.hdf5", g, time=float(k), box=np.ones(3), dimension=3,
                       unit_system={units}, parameters={{}}, extra_header={{"K": k}}, files_per_snapshot=nfiles)
        k += 1
""").format(units=UNITS)


def _restart_payload(n, k):
    return {"dm": {"pos": np.full((n, 3), float(k)), "ids": np.arange(n, dtype=np.int64) + k}}


def _check_restart(path: Path) -> int:
    particles, state, yaml_text, version = read_restart(path)  # verifies the checksum
    k = state["k"]
    n = len(particles["dm"]["pos"])
    np.testing.assert_array_equal(particles["dm"]["pos"], np.full((n, 3), float(k)))
    np.testing.assert_array_equal(particles["dm"]["ids"], np.arange(n) + k)
    assert state["rng"] == np.random.default_rng(k).bit_generator.state
    assert yaml_text == f"k: {k}\n" and version == "test"
    return k


def _check_snapshot(base: Path) -> int:
    snap = read_snapshot(base)
    k = snap["header"]["K"]
    d = snap["PartType1"]
    n = len(d["ParticleIDs"])
    assert n == N_CHILD
    np.testing.assert_array_equal(d["Coordinates"], np.full((n, 3), float(k)))
    np.testing.assert_array_equal(d["Masses"], np.full(n, float(k)))
    np.testing.assert_array_equal(d["ParticleIDs"], np.arange(n) + k)
    return k


def _temporaries(directory: Path, pid: int | None = None) -> list[Path]:
    tag = ".tmp-" if pid is None else f".tmp-{pid}"
    return [p for p in directory.iterdir() if p.name.endswith(tag) or (pid is None and tag in p.name)]


def _kill_loop(script: str, args: list[str], check, directory: Path, k_first: int, seed: int) -> int:
    """Start the child N_KILLS times and SIGKILL it, checking the final file after each kill.  Even rounds
    kill at a random moment up to MAX_DELAY after the child is ready; odd rounds wait until the child's
    temporary file appears and kill 0-50 ms later (inside that write, or in the next one).
    Returns how many kills left this child's temporary file behind (landed inside a write)."""
    rng = np.random.default_rng(seed)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    k_last = k_first
    mid_write = 0
    for i in range(N_KILLS):
        k0 = 1000 * (i + 1)
        proc = subprocess.Popen([sys.executable, "-c", script, str(directory), str(N_CHILD), str(k0), *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        try:
            line = proc.stdout.readline()
            assert line.strip() == b"go", proc.stderr.read().decode()
            if i % 2:
                deadline = time.monotonic() + 20.0
                while not _temporaries(directory, proc.pid) and time.monotonic() < deadline:
                    time.sleep(0.0005)
                time.sleep(rng.uniform(0.0, 0.05))
            else:
                time.sleep(rng.uniform(0.0, MAX_DELAY))
        finally:
            proc.kill()  # SIGKILL
            proc.wait()
        assert proc.returncode == -9
        if _temporaries(directory, proc.pid):
            mid_write += 1
        k = check()
        # the file under the final name is the previous complete one or one written by this child
        assert k == k_last or k >= k0, (k, k_last, k0)
        k_last = k
    return mid_write


def test_kill_during_restart_writes(tmp_path):
    write_restart(tmp_path, STEP, _restart_payload(1000, 0), {"k": 0, "rng": np.random.default_rng(0).bit_generator.state},
                  "k: 0\n", "test", keep=1)
    final = tmp_path / f"restart_{STEP:08d}.hdf5"
    assert _check_restart(final) == 0
    mid_write = _kill_loop(CHILD_RESTART, [], lambda: _check_restart(final), tmp_path, 0, seed=11)
    assert mid_write >= 1, "no kill landed inside a write: the test did not test anything"
    # leftovers are ignored by the restart search and do not look like restart files or snapshots
    assert all(p.name.startswith(".") and not p.name.endswith(".hdf5") for p in _temporaries(tmp_path))
    path, (_, state, _, _) = latest_restart(tmp_path)
    assert path == final and state["k"] == _check_restart(final)
    assert sorted(tmp_path.glob("*.hdf5")) == [final]
    # the next write removes the temporaries of the dead writers
    write_restart(tmp_path, STEP + 1, _restart_payload(10, 5), {"k": 5, "rng": np.random.default_rng(5).bit_generator.state},
                  "k: 5\n", "test", keep=1)
    assert _temporaries(tmp_path) == []
    assert [p.name for p in tmp_path.iterdir()] == [f"restart_{STEP + 1:08d}.hdf5"]


@pytest.mark.parametrize("nfiles", [1, 3])
def test_kill_during_snapshot_writes(tmp_path, nfiles):
    g = {1: {"Coordinates": SnapshotDataset(np.zeros((N_CHILD, 3))), "Masses": SnapshotDataset(np.zeros(N_CHILD)),
             "ParticleIDs": SnapshotDataset(np.arange(N_CHILD, dtype=np.int64))}}
    base = tmp_path / "snapshot_0000.hdf5"
    write_snapshot(base, g, time=0.0, box=np.ones(3), dimension=3, unit_system=UNITS, parameters={},
                   extra_header={"K": 0}, files_per_snapshot=nfiles)
    assert _check_snapshot(base) == 0
    mid_write = _kill_loop(CHILD_SNAPSHOT, [str(nfiles)], lambda: _check_snapshot(base), tmp_path, 0,
                           seed=12 + nfiles)
    assert mid_write >= 1, "no kill landed inside a write: the test did not test anything"
    finals = sorted(p.name for p in tmp_path.glob("snapshot_*.hdf5"))
    expected = ["snapshot_0000.hdf5"] if nfiles == 1 else [f"snapshot_0000.{i}.hdf5" for i in range(nfiles)]
    assert finals == expected  # temporaries are hidden and end in .tmp-<pid>


def test_mixed_multi_file_set_is_refused(tmp_path):
    """What a crash between the renames of a set overwriting an older set would leave: detected, not read."""
    g = {1: {"Masses": SnapshotDataset(np.ones(4)), "ParticleIDs": SnapshotDataset(np.arange(4))}}
    kw = {"time": 0.0, "box": np.ones(3), "dimension": 3, "unit_system": UNITS, "parameters": {},
          "files_per_snapshot": 2}
    (tmp_path / "old").mkdir()
    write_snapshot(tmp_path / "old" / "s.hdf5", g, **kw)
    write_snapshot(tmp_path / "s.hdf5", g, **kw)
    os.replace(tmp_path / "old" / "s.1.hdf5", tmp_path / "s.1.hdf5")
    with pytest.raises(SnapshotError, match=r"s\.1\.hdf5: belongs to another snapshot set"):
        read_snapshot(tmp_path / "s.hdf5")


def test_crash_between_the_renames_of_a_set_keeps_the_older_set(tmp_path, caplog):
    """A writer dies after the first of the three renames that replace a set: eunha reads the complete older
    set (file 0 and the hard-link backups), and the next write restores it before writing the new one."""
    script = textwrap.dedent("""
        import os, sys
        import numpy as np
        from eunha.io import atomic
        from eunha.io.snapshot import SnapshotDataset, write_snapshot
        d = sys.argv[1]
        def write(k):
            g = {1: {"Masses": SnapshotDataset(np.full(30, float(k))),
                     "ParticleIDs": SnapshotDataset(np.arange(30, dtype=np.int64) + k)}}
            write_snapshot(d + "/snapshot_0005.hdf5", g, time=float(k), box=np.ones(3), dimension=3,
                           unit_system={"length_in_cm": 1.0, "mass_in_g": 1.0, "velocity_in_cm_per_s": 1.0},
                           parameters={}, extra_header={"K": k}, files_per_snapshot=3)
        write(1)
        real, done = os.replace, []
        def replace_then_die(a, b):
            real(a, b)
            done.append(b)
            if len(done) == 1:
                os._exit(3)
        atomic.os.replace = replace_then_die
        write(2)
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, timeout=60,
                          env=env, check=False)
    assert proc.returncode == 3, proc.stderr.decode()
    with h5py.File(tmp_path / "snapshot_0005.1.hdf5", "r") as f:
        assert f["Header"].attrs["K"] == 2  # renamed before the crash: the final names hold a mixed set
    with h5py.File(tmp_path / "snapshot_0005.0.hdf5", "r") as f:
        assert f["Header"].attrs["K"] == 1
    with caplog.at_level("WARNING", logger="eunha.io.snapshot"):
        snap = read_snapshot(tmp_path / "snapshot_0005.hdf5")
    assert snap["header"]["K"] == 1 and "incompletely written set" in caplog.text
    np.testing.assert_array_equal(snap["PartType1"]["Masses"], np.full(30, 1.0))
    np.testing.assert_array_equal(snap["PartType1"]["ParticleIDs"], np.arange(30) + 1)
    g = {1: {"Masses": SnapshotDataset(np.full(30, 3.0)), "ParticleIDs": SnapshotDataset(np.arange(30) + 3)}}
    write_snapshot(tmp_path / "snapshot_0005.hdf5", g, time=3.0, box=np.ones(3), dimension=3, unit_system=UNITS,
                   parameters={}, extra_header={"K": 3}, files_per_snapshot=3)
    assert read_snapshot(tmp_path / "snapshot_0005.hdf5")["header"]["K"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"snapshot_0005.{i}.hdf5" for i in range(3)]


# -- full disk, OS write errors ----------------------------------------------------------------------------
def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_during_restart_write(tmp_path, monkeypatch):
    write_restart(tmp_path, 1, _restart_payload(100, 1), {"k": 1, "rng": np.random.default_rng(1).bit_generator.state},
                  "k: 1\n", "test", keep=1)
    before = (tmp_path / "restart_00000001.hdf5").read_bytes()
    calls = {"n": 0}
    real = h5py.Group.create_dataset

    def create_then_fail(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 1:  # the disk fills up after the first dataset
            _enospc()
        return real(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_then_fail)
    with pytest.raises(RestartError) as info:
        write_restart(tmp_path, 2, _restart_payload(100, 2), {"k": 2}, "", "test", keep=1)
    msg = str(info.value)
    assert "\n" not in msg and "restart_00000002.hdf5" in msg and "No space left on device" in msg
    monkeypatch.undo()
    assert [p.name for p in tmp_path.iterdir()] == ["restart_00000001.hdf5"]  # no temporary, old file kept
    assert (tmp_path / "restart_00000001.hdf5").read_bytes() == before
    assert _check_restart(tmp_path / "restart_00000001.hdf5") == 1


@pytest.mark.parametrize("nfiles", [1, 2])
def test_full_disk_at_fsync_of_snapshot(tmp_path, monkeypatch, nfiles):
    g = {0: {"Masses": SnapshotDataset(np.ones(5)), "ParticleIDs": SnapshotDataset(np.arange(5))}}
    kw = {"time": 0.0, "box": np.ones(3), "dimension": 3, "unit_system": UNITS, "parameters": {},
          "files_per_snapshot": nfiles}
    names = write_snapshot(tmp_path / "snapshot_0001.hdf5", g, **kw)
    before = {p: p.read_bytes() for p in names}
    calls = {"n": 0}
    real = os.fsync

    def fsync_fails_late(fd):
        calls["n"] += 1
        if calls["n"] == nfiles:  # the last file of the set
            _enospc()
        return real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync_fails_late)
    with pytest.raises(SnapshotError, match=r"snapshot_0001\.\S*hdf5: cannot write snapshot: No space left on device"):
        write_snapshot(tmp_path / "snapshot_0001.hdf5", g, **kw)
    monkeypatch.undo()
    assert sorted(tmp_path.iterdir()) == sorted(names)
    assert all(p.read_bytes() == before[p] for p in names)


def test_file_size_limit_is_a_clear_error(tmp_path):
    """A real write failure inside HDF5 (EFBIG from a 1 MiB RLIMIT_FSIZE) in a child process."""
    script = textwrap.dedent("""
        import resource, signal, sys
        import numpy as np
        from eunha.io.restart import RestartError, write_restart
        d = sys.argv[1]
        write_restart(d, 1, {"dm": {"pos": np.zeros((100, 3))}}, {"k": 1}, "", "test", keep=2)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, resource.RLIM_INFINITY))
        try:
            write_restart(d, 2, {"dm": {"pos": np.zeros((200000, 3))}}, {"k": 2}, "", "test", keep=2)
        except RestartError as exc:
            print(exc)
    """)
    proc = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True, text=True, timeout=60,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert "restart_00000002.hdf5: cannot write restart file: File too large" in proc.stdout
    assert [p.name for p in tmp_path.iterdir()] == ["restart_00000001.hdf5"]
    read_restart(tmp_path / "restart_00000001.hdf5")


# -- unwritable directories --------------------------------------------------------------------------------
def _unwritable(tmp_path) -> tuple[Path, str]:
    """A directory where files cannot be created, and the expected OS error text."""
    if os.geteuid() == 0:  # root ignores permissions: a path below a regular file fails for everyone
        blocker = tmp_path / "file"
        blocker.write_text("x")
        return blocker / "sub", "Not a directory"
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    return d, "Permission denied"


def test_unwritable_directory(tmp_path):
    target, reason = _unwritable(tmp_path)
    g = {0: {"Masses": SnapshotDataset(np.ones(3)), "ParticleIDs": SnapshotDataset(np.arange(3))}}
    try:
        with pytest.raises(SnapshotError, match=f"snapshot_0000.hdf5: cannot write snapshot: {reason}"):
            write_snapshot(target / "snapshot_0000.hdf5", g, time=0.0, box=np.ones(3), dimension=3,
                           unit_system=UNITS, parameters={})
        with pytest.raises(RestartError, match=reason):
            write_restart(target, 3, _restart_payload(5, 3), {"k": 3}, "", "test", keep=1)
        with pytest.raises(RestartError, match=f"{target}: cannot .* the restart directory: {reason}"):
            ensure_writable_directory(target, error=RestartError, what="restart")
        with pytest.raises(RestartError, match="no usable restart file in"):
            latest_restart(target)
    finally:
        if target.exists() and os.geteuid() != 0:
            target.chmod(0o700)


def test_start_up_free_space_check(tmp_path):
    ensure_writable_directory(tmp_path / "new" / "dir", needed_bytes=1)
    assert (tmp_path / "new" / "dir").is_dir() and list((tmp_path / "new" / "dir").iterdir()) == []
    with pytest.raises(SnapshotError, match="not enough free space for the output files"):
        ensure_writable_directory(tmp_path, needed_bytes=2**62, error=SnapshotError)
