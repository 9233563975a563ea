"""Star formation (katz92, paper eqs. 30-32) in a static uniform box, and its random numbers.

* The stellar mass formed in examples/star_formation/uniform_box.yml (4 kpc box: same n_H, 64x heavier particles,
  cheaper Courant steps) for 12^3 and 16^3 particles against M_*(t) = M_0 [1 - (1 + t / (2 tau_0))^-2]
  (examples/star_formation/check.py, an independent derivation from the box's mean density): within 3% where the
  binomial statistical error is below 1%, within 3% + 3 sigma everywhere.
* A short 8^3 run forming most of its gas into stars: identical snapshots (every PartType0 / PartType4 dataset,
  ParticleIDs order, BirthTime, Masses) and logs for 1 and 2 numba threads, and for a run split by a restart.
* eunha.rng.uniforms: order independent (a function of ID, counter and key only), uniform, streams uncorrelated.
* Energy: the gas's thermal energy locked into stars is recorded in E_lost: E_lost (last column of timesteps.txt)
  equals the cooling's losses plus the sum over the formed stars of m u at their formation (u read through the
  hydro scheme's accessor when the conversion is requested) to 1e-6, and E_tot falls by that sum (to 2%, the
  work of the now irregular gas); E_tot - (E_gained - E_lost) is not checked (the cooling's floor gains).

Measured (2 cores): largest deviation where sigma < 1%: +0.3% (12^3; only the last point has sigma < 1%), +1.5%
(16^3); the model's SFR exceeds the mean-density rate by 3-4% once the lattice is thinned (SPH density of the
remaining, now irregular, gas is 6-8% above its mean: examples/star_formation/README.md).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numba
import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "star_formation"
TABLES = Path(os.environ.get("EUNHA_DATA_DIR", ROOT.parent / "shared" / "data" / "cooling"))
if (TABLES / "cooling").is_dir():  # EUNHA_DATA_DIR may name the whole data tree
    TABLES = TABLES / "cooling"
HAVE_TABLES = (TABLES / "CloudyData_noUVB.h5").exists()
needs_tables = pytest.mark.skipif(not HAVE_TABLES, reason=f"cooling tables not found in {TABLES} (set EUNHA_DATA_DIR)")

#: the example's criteria (examples/star_formation/check.py)
TOL, SIGMA_GOOD = 0.03, 0.01
#: snapshot times of the reduced runs (the example's time_end is 8.5)
TIMES = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.5]
SIZES = (12, 16)
#: the energy check: E_lost against its reconstruction (sums of the same numbers in another order)
ENERGY_REL_TOL = 1e-6


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _check_module():
    return _load(EXAMPLE / "check.py", "sf_uniform_box_check")


def _restart_helpers():
    # the snapshot / log comparisons of the restart tests (_datasets, _assert_same_snapshots, _log_columns)
    return _load(ROOT / "tests" / "consistency" / "test_restart_bitwise.py", "restart_bitwise_helpers")


def _box_params(n, extra=()):
    times = ", ".join(f"{t:g}" for t in TIMES)
    return load_parameters(EXAMPLE / "uniform_box.yml", [
        f"InitialConditions:particles_per_side={n}", "Run:box_size=4.0", f"Output:times=[{times}]",
        f"Cooling:tables_dir={TABLES}", "Restarts:enabled=false", "Output:check_after_run=false",
        "Output:log_every=100000", *extra])


_RUNS: dict = {}


def _box_run(n, tmp_path_factory):
    """The reduced example with n^3 particles (once per session), recording what E_lost should hold: the
    cooling's own losses and m u of every gas particle turned into a star, at its conversion request."""
    if n in _RUNS:
        return _RUNS[n]
    from eunha.cooling.cloudy import CloudyCooling
    from eunha.subgrid import StepContext

    record = {"sf_lost": 0.0, "cooling_lost": 0.0, "cooling_gained": 0.0, "converted_mass": 0.0, "per_step": {},
              "sf_lost_by_step": {}, "cooling_lost_by_step": {}}
    convert, cool = StepContext.convert, CloudyCooling.apply

    def recording_convert(self, source, index, target, values=None):
        if source == "gas" and target == "stars":
            gas = self.particles["gas"]
            idx = np.asarray(index, dtype=np.int64)
            u = self.hydro.physical_internal_energy(gas, idx, self.a)
            record["sf_lost"] += float(np.sum(gas.mass[idx] * u))
            record["converted_mass"] += float(np.sum(gas.mass[idx]))
            record["per_step"][self.step] = record["per_step"].get(self.step, 0.0) + float(np.sum(gas.mass[idx]))
            record["sf_lost_by_step"][self.step] = record["sf_lost"]
        return convert(self, source, index, target, values)

    def recording_cool(self, ctx):
        lost, gained = ctx.energy_lost, ctx.energy_gained
        cool(self, ctx)
        record["cooling_lost"] += ctx.energy_lost - lost
        record["cooling_gained"] += ctx.energy_gained - gained
        record["cooling_lost_by_step"][ctx.step] = record["cooling_lost"]
        record["sf_lost_by_step"].setdefault(ctx.step, record["sf_lost"])

    out = tmp_path_factory.mktemp(f"sf_box_{n}")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(StepContext, "convert", recording_convert)
        mp.setattr(CloudyCooling, "apply", recording_cool)
        summary = Simulation(_box_params(n), out).run(progress=False)
    _RUNS[n] = (summary, out, record)
    return _RUNS[n]


@needs_tables
@pytest.mark.parametrize("n", SIZES)
def test_uniform_box_follows_the_prediction(n, tmp_path_factory, record_property):
    _, out, _ = _box_run(n, tmp_path_factory)
    t, meas, pred, sig, n0 = _check_module().analyse(out)
    assert n0 == n**3 and len(t) == len(TIMES)
    rel = meas / pred - 1.0
    good = sig < SIGMA_GOOD
    worst_good = float(np.max(np.abs(rel[good]))) if good.any() else float("nan")
    worst_sigma = float(np.max(np.abs(rel) / sig))
    print(f"\n{n}^3: t, M*/M0 measured, predicted, rel. diff, stat. error")
    for row in zip(t, meas, pred, rel, sig):
        print("  %6.3f  %.5f  %.5f  %+6.2f%%  %5.2f%%" % (row[0], row[1], row[2], 100 * row[3], 100 * row[4]))
    print(f"  largest |diff| where sigma < 1%: {100 * worst_good:.2f}%; largest |diff| / sigma: {worst_sigma:.2f}")
    record_property("largest_deviation_sigma_below_1pc", worst_good)
    record_property("largest_deviation_in_sigma", worst_sigma)
    assert np.all(np.abs(rel[good]) < TOL), (rel, sig)
    assert np.all(np.abs(rel) < TOL + 3 * sig), (rel, sig)
    # the last point (87% of the gas turned into stars) has sigma < 1% at both sizes
    assert good[-1]


@needs_tables
def test_thermal_energy_of_formed_stars_is_recorded_as_lost(tmp_path_factory):
    import h5py

    summary, out, record = _box_run(SIZES[0], tmp_path_factory)
    log = np.loadtxt(out / "timesteps.txt")
    e_gained, e_lost = log[:, -2], log[:, -1]
    assert e_lost[-1] > 0 and record["sf_lost"] > 0
    # E_lost = cooling losses + sum over the formed stars of m u at their formation (gains: cooling only)
    expected = record["cooling_lost"] + record["sf_lost"]
    assert abs(e_lost[-1] - expected) <= ENERGY_REL_TOL * expected, (e_lost[-1], record)
    assert abs(e_gained[-1] - record["cooling_gained"]) <= ENERGY_REL_TOL * max(expected, 1e-300), (e_gained[-1], record)
    # the stars carry the converted mass: sfr.txt's last line (written after the step's conversions) holds all
    # of it; the final snapshot is written before the last step's conversions are carried out (the loop converts
    # after Output.write_due), so it lacks the stars of that step (the last step formed some at 12^3)
    with h5py.File(summary.snapshots[-1], "r") as f:
        stars = f["PartType4"]
        m_star, m_init = stars["Masses"][:].sum(), stars["InitialMass"][:].sum()
    sfr = np.loadtxt(out / "sfr.txt")
    from eunha.constants import SOLAR_MASS_G

    msun = _box_params(SIZES[0]).Units.mass_in_g / SOLAR_MASS_G  # internal mass unit in Msun
    assert np.isclose(sfr[-1, 4], record["converted_mass"] * msun, rtol=1e-9)  # M_formed
    assert np.isclose(sfr[-1, 7], record["converted_mass"] * msun, rtol=1e-9)  # M_stars
    last = record["per_step"].get(int(log[-1, 0]), 0.0)
    assert np.isclose(m_init, m_star, rtol=1e-12)
    assert (np.isclose(m_star, record["converted_mass"], rtol=1e-12)
            or np.isclose(m_star, record["converted_mass"] - last, rtol=1e-12)), (m_star, record["converted_mass"], last)
    assert int(sfr[-1, 6]) == int(sfr[-1, 5]) > 0
    # the thermal energy the gas loses is the one locked into stars: E_tot falls by sf_lost plus the cooling's
    # net losses, so the run's conserved quantity E_tot - (E_gained - E_lost) stays (measured: 0.8% of sf_lost;
    # the converted particles' neighbours keep their u through the density drop, hydro.hold_internal_energy;
    # without that their u fell with their SPH density and the 10 K floor of the cooling put back half of sf_lost)
    full = np.isfinite(log[:, 7])
    e_tot = log[full, 7]
    e_cons = e_tot - (e_gained[full] - e_lost[full])
    step_last = int(log[full][-1, 0])
    # energies are taken after the step's models and conversions: that step's new stars are no longer in E_int
    sf_lost_then = record["sf_lost_by_step"][step_last]
    unexplained = (e_tot[-1] - e_tot[0]) + sf_lost_then + record["cooling_lost_by_step"][step_last]
    print(f"\nE_tot {e_tot[0]:.6g} -> {e_tot[-1]:.6g}; E_lost {e_lost[-1]:.6g} (stars {record['sf_lost']:.6g}, "
          f"cooling {record['cooling_lost']:.6g}); E_gained {e_gained[-1]:.6g}; E_tot + locked-in energy "
          f"changed by {unexplained:.3g}; E_tot - (E_gained - E_lost) changed by {e_cons[-1] - e_cons[0]:.3g}")
    assert abs(e_cons[-1] - e_cons[0]) < 0.02 * sf_lost_then, (e_cons[-1] - e_cons[0], sf_lost_then, unexplained)


# -- bit for bit: threads and restarts ---------------------------------------------------------------------------

#: 8^3 particles, c* = 0.1: P = 1 - exp(-c* dt / t_dyn) ~ 4% per step, 326 of the 512 form stars in the 32 steps
#: (with c* = 1, 87% form in 8 steps and the 67 left need h > L/2 for their 32 neighbours: the run stops)
SHORT = ["InitialConditions:particles_per_side=8", "Run:box_size=4.0", "StarFormation:efficiency=0.1",
         "TimeIntegration:time_end=1.0", "Output:times=[0.25, 0.5, 0.75]", f"Cooling:tables_dir={TABLES}",
         "Output:check_after_run=false", "Output:log_every=100000"]


def _short_params(extra=()):
    return load_parameters(EXAMPLE / "uniform_box.yml", SHORT + list(extra))


def _assert_stars_formed(snapshot, minimum):
    import h5py

    with h5py.File(snapshot, "r") as f:
        assert "PartType4" in f and f["PartType4/ParticleIDs"].shape[0] >= minimum
        for key in ("ParticleIDs", "BirthTime", "Masses", "InitialMass", "BirthDensity"):
            assert key in f["PartType4"], key


def _assert_same_logs(a: Path, b: Path, helpers):
    assert helpers._log_columns(a / "timesteps.txt") == helpers._log_columns(b / "timesteps.txt")
    assert (a / "sfr.txt").read_text() == (b / "sfr.txt").read_text()


@needs_tables
def test_star_formation_one_and_two_threads_bitwise(tmp_path, monkeypatch):
    # the pattern of tests/consistency/test_run_determinism.py
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has a single thread on this machine")
    import eunha.parallel

    monkeypatch.setattr(eunha.parallel, "SERIAL_BELOW", 0)  # force the parallel path of small kernels
    helpers = _restart_helpers()
    params = _short_params(["Restarts:enabled=false"])
    old = numba.get_num_threads()
    runs = {}
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            runs[threads] = Simulation(params, tmp_path / f"t{threads}").run(progress=False)
    finally:
        numba.set_num_threads(old)
    _assert_stars_formed(runs[1].snapshots[-1], 8**3 // 2)
    helpers._assert_same_snapshots(runs[1].snapshots, runs[2].snapshots)
    _assert_same_logs(tmp_path / "t1", tmp_path / "t2", helpers)


@needs_tables
def test_star_formation_restart_bitwise(tmp_path):
    # the pattern of tests/consistency/test_restart_bitwise.py
    helpers = _restart_helpers()
    params = _short_params()
    full = Simulation(params, tmp_path / "full").run(progress=False)
    stop_at = 13  # after some stars formed, between snapshots
    first = Simulation(params, tmp_path / "split").run(stop_after_steps=stop_at, progress=False)
    assert first.extra["stopped_by"] == "stop_after_steps" and first.steps == stop_at
    sfr = np.loadtxt(tmp_path / "split" / "sfr.txt")
    assert 0 < sfr[-1, 5] < 8**3  # stars exist at the restart and more form after it
    second = Simulation(params, tmp_path / "split", restart=True).run(progress=False)
    assert second.steps == full.steps
    _assert_stars_formed(full.snapshots[-1], 8**3 // 2)
    helpers._assert_same_snapshots(full.snapshots, second.snapshots)
    _assert_same_logs(tmp_path / "full", tmp_path / "split", helpers)


# -- the counter-based generator ------------------------------------------------------------------------------------

N_DRAWS = 1_000_000


def test_uniforms_are_order_independent():
    from eunha.rng import stream_key, uniforms

    rng = np.random.default_rng(7)
    key = stream_key("star_formation", 1)
    ids = rng.permutation(np.arange(1, 200_001, dtype=np.int64))
    counters = rng.integers(0, 2**40, ids.size)
    u = uniforms(ids, counters, key)
    perm = rng.permutation(ids.size)
    np.testing.assert_array_equal(uniforms(ids[perm], counters[perm], key), u[perm])
    # any subset gives the same numbers (a domain, the active particles)
    sub = np.sort(rng.choice(ids.size, 1000, replace=False))
    np.testing.assert_array_equal(uniforms(ids[sub], counters[sub], key), u[sub])
    # a scalar counter is broadcast
    np.testing.assert_array_equal(uniforms(ids[:10], 12345, key), uniforms(ids[:10], np.full(10, 12345), key))
    assert np.all((u >= 0.0) & (u < 1.0))


def test_uniforms_are_uniform_and_streams_uncorrelated():
    from eunha.rng import stream_key, uniforms

    ids = np.arange(1, N_DRAWS + 1, dtype=np.int64)  # consecutive IDs: the worst case for a weak hash
    counter = np.int64(2**35)
    k1, k2 = stream_key("star_formation", 1), stream_key("star_formation", 2)
    u = uniforms(ids, counter, k1)
    assert np.all((u >= 0.0) & (u < 1.0))
    assert abs(u.mean() - 0.5) < 5 * np.sqrt(1.0 / 12.0 / N_DRAWS)
    # Var((u - 1/2)^2) = 1/80 - 1/144 = 1/180
    assert abs(np.mean((u - 0.5) ** 2) - 1.0 / 12.0) < 5 * np.sqrt(1.0 / 180.0 / N_DRAWS)
    assert abs(np.var(u) - 1.0 / 12.0) < 5 * np.sqrt(1.0 / 180.0 / N_DRAWS)
    hist = np.bincount((u * 100).astype(np.int64), minlength=100)
    chi2 = float(np.sum((hist - N_DRAWS / 100) ** 2 / (N_DRAWS / 100)))
    assert chi2 < 99 + 5 * np.sqrt(2 * 99), chi2
    others = {
        "seed": uniforms(ids, counter, k2),
        "stream": uniforms(ids, counter, stream_key("feedback", 1)),
        "next counter": uniforms(ids, counter + 1, k1),
        "next ID": uniforms(ids + 1, counter, k1),
    }
    for name, v in others.items():
        corr = np.corrcoef(u, v)[0, 1]
        assert abs(corr) < 0.005, (name, corr)
    # successive draws of one stream (neighbouring IDs) are uncorrelated too
    assert abs(np.corrcoef(u[:-1], u[1:])[0, 1]) < 0.005
