"""Restarts continue a run bit for bit (issue 6): SPH with block steps, gravity with block steps, a comoving
TreePM run; SIGTERM through the command line; a corrupt newest restart falls back to the previous one; a NaN
writes a restart of the last good state; changed particle parameters are refused."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.io.restart import list_restarts, read_restart
from eunha.simulation import NonFiniteError, RunError, Simulation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

CASES = {
    # 1D SPH shock tube on block steps with the limiter (wake-ups happen)
    "sph_block_steps": (EXAMPLES / "riemann" / "problem3.yml",
                        ["InitialConditions:particles_left=160", "TimeIntegration:time_end=0.004",
                         "Output:times=[0.002]"], 57),
    # 3D SPH point explosion on block steps: the neighbour tree is refitted between rebuilds, so the restart
    # must rebuild it in both runs (Simulation.write_restart -> hydro.invalidate_tree)
    "sph_block_steps_3d": (EXAMPLES / "sedov" / "sedov.yml",
                           ["InitialConditions:particles_per_side=12", "TimeIntegration:time_end=0.02",
                            "Output:times=[0.01]"], 17),
    # N-body Plummer sphere on block steps
    "gravity_block_steps": (EXAMPLES / "plummer" / "plummer.yml",
                            ["InitialConditions:particles=600", "TimeIntegration:time_end=0.6",
                             "Output:times=[0.25]", "Output:initial_snapshot=false"], 23),
    # comoving TreePM (ln a timeline, kick/drift factors)
    "comoving_treepm": (EXAMPLES / "zeldovich" / "zeldovich.yml",
                        ["InitialConditions:particles_per_side=[4,8,8]", "Gravity:pm_grid=32",
                         "Output:times=[0.1]", "TimeIntegration:time_end=0.2"], 41),
}
#: header attributes that identify a file rather than describe the state (a random id of each multi-file set)
NON_DATA_HEADER_KEYS = {"SnapshotSetID"}
COMMON = ["Output:check_after_run=false", "Output:log_every=100000"]


def _params(case, extra=()):
    path, overrides, _ = CASES[case]
    return load_parameters(path, overrides + COMMON + list(extra))


def _datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[...]
        f.visititems(visit)
        out["Header"] = {k: v for k, v in f["Header"].attrs.items()}
    return out


def _assert_same_snapshots(snaps_a, snaps_b):
    assert [s.name for s in snaps_a] == [s.name for s in snaps_b]
    for sa, sb in zip(snaps_a, snaps_b):
        da, db = _datasets(sa), _datasets(sb)
        assert da.keys() == db.keys()
        for k in da:
            if k == "Header":
                for key in da[k]:
                    if key in NON_DATA_HEADER_KEYS:
                        continue
                    assert np.array_equal(da[k][key], db[k][key]), (sa.name, key)
            else:
                assert da[k].dtype == db[k].dtype and np.array_equal(da[k], db[k]), (sa.name, k)


def _log_columns(path):
    """timesteps.txt without its wall-clock columns (named wall_* in the header)."""
    lines = path.read_text().splitlines()
    names = next(line[1:].split() for line in lines if line.startswith("# step "))
    keep = [i for i, name in enumerate(names) if not name.startswith("wall_")]
    rows = [line.split() for line in lines if not line.startswith("#")]
    return [[r[i] for i in keep] for r in rows]


@pytest.mark.parametrize("case", sorted(CASES))
def test_stopped_and_restarted_run_is_bitwise_identical(case, tmp_path):
    params = _params(case)
    full = Simulation(params, tmp_path / "full").run()
    stop_at = CASES[case][2]
    first = Simulation(params, tmp_path / "split").run(stop_after_steps=stop_at)
    assert first.extra["stopped_by"] == "stop_after_steps" and first.steps == stop_at
    assert len(first.extra["restart_files"]) == 1
    second = Simulation(params, tmp_path / "split", restart=True).run()
    assert second.steps == full.steps
    _assert_same_snapshots(full.snapshots, second.snapshots)
    assert _log_columns(tmp_path / "full" / "timesteps.txt") == _log_columns(tmp_path / "split" / "timesteps.txt")


def test_corrupt_newest_restart_is_skipped(tmp_path, caplog):
    params = _params("gravity_block_steps")
    full = Simulation(params, tmp_path / "full").run()
    out = tmp_path / "split"
    Simulation(params, out).run(stop_after_steps=10)
    Simulation(params, out, restart=True).run(stop_after_steps=20)
    restarts = list_restarts(out / "restart")
    assert [s for s, _ in restarts] == [10, 20]
    newest = restarts[-1][1]
    raw = bytearray(newest.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 64] = bytes(64)  # zero a block in the middle of the data
    newest.write_bytes(bytes(raw))
    with pytest.raises(Exception):
        read_restart(newest)
    sim = Simulation(params, out, restart=True)
    assert sim.step_count == 10 and "restart_00000020" in caplog.text
    _assert_same_snapshots(full.snapshots, sim.run().snapshots)


def test_no_restart_file_is_a_clear_error(tmp_path):
    with pytest.raises(RunError, match="no usable restart file"):
        Simulation(_params("gravity_block_steps"), tmp_path / "none", restart=True)


def test_changed_particle_parameters_are_refused(tmp_path):
    params = _params("gravity_block_steps")
    Simulation(params, tmp_path / "r").run(stop_after_steps=5)
    changed = _params("gravity_block_steps", ["InitialConditions:particles=700"])
    with pytest.raises(RunError, match="InitialConditions"):
        Simulation(changed, tmp_path / "r", restart=True)


def test_nan_writes_a_restart_of_the_last_good_state(tmp_path, monkeypatch):
    from eunha.gravity.runner import GravitySolver

    params = _params("gravity_block_steps", ["Restarts:last_good_copy=true"])
    original = GravitySolver.accelerate
    calls = {"n": 0}

    def poisoned(self, particles, active, want_potential, **kw):
        calls["n"] += 1
        out = original(self, particles, active, want_potential, **kw)
        if calls["n"] == 30:
            particles["dm"].acc[active["dm"][0]] = np.nan
        return out

    monkeypatch.setattr(GravitySolver, "accelerate", poisoned)
    sim = Simulation(params, tmp_path / "nan")
    with pytest.raises(NonFiniteError, match="restart file of the last good state") as err:
        sim.run()
    assert "non-finite acc for dm particle ID" in str(err.value)
    (step, path), = list_restarts(tmp_path / "nan" / "restart")
    particles, state, _, _ = read_restart(path)
    assert step == state["step_count"] < 29  # the failing step is not in it
    assert np.all(np.isfinite(particles["dm"]["acc"])) and np.all(np.isfinite(particles["dm"]["pos"]))
    # and the run continues from it (with the poison gone) to the same end as an uninterrupted run
    monkeypatch.setattr(GravitySolver, "accelerate", original)
    full = Simulation(params, tmp_path / "full").run()
    _assert_same_snapshots(full.snapshots, Simulation(params, tmp_path / "nan", restart=True).run().snapshots)


def test_sigterm_writes_a_restart_and_the_run_continues(tmp_path):
    """The batch-system case: `eunha run` gets SIGTERM, exits 0 with a message, `--restart` finishes the run
    with the same final snapshot as an uninterrupted run."""
    overrides = ["InitialConditions:particles=600", "TimeIntegration:time_end=3.0", "Output:times=[]",
                 "Output:initial_snapshot=false", "Output:check_after_run=false", "Output:log_every=1"]
    params_file = EXAMPLES / "plummer" / "plummer.yml"
    out = tmp_path / "sig"
    cmd = [sys.executable, "-m", "eunha.cli", "run", str(params_file), "--output-dir", str(out)]
    for o in overrides:
        cmd += ["-P", o]
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    log = out / "timesteps.txt"
    deadline = time.time() + 120
    while time.time() < deadline:
        if log.exists() and len(log.read_text().splitlines()) > 30:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "stopped by SIGTERM" in err and "--restart" in err
    restarts = list_restarts(out / "restart")
    assert len(restarts) == 1
    assert not list(out.glob("snapshot_*.hdf5"))  # stopped before the end
    done = subprocess.run(cmd + ["--restart"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    full = Simulation(load_parameters(params_file, overrides), tmp_path / "full").run()
    _assert_same_snapshots(full.snapshots, sorted(out.glob("snapshot_*.hdf5")))


def test_progress_bar_shows_time_and_step(tmp_path, capsys):
    Simulation(_params("comoving_treepm"), tmp_path / "bar").run(progress=True)
    err = capsys.readouterr().err
    assert "100.0%" in err and "a = 0.20000" in err and "step" in err
