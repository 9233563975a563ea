"""Radiative cooling in a static uniform box (examples/cooling) against the exact solution of the same tables.

The example runs checked with examples/cooling/check.py: T(t) within 2% of scipy's implicit solution while
T > 2e4 K and the time from 1e6 K to 1e5 K within 2%, for shielded gas with metals (16 steps instead of 64; all
three integrators), metal-free shielded gas (the example's 128 steps, the tabulated integrator: the case where
an interpolated map's per-step errors would add up) and UV-exposed gas at n_H = 0.01, which must also reach the
tables' equilibrium temperature within 2%; the radiated energy is recorded and the run's energy check closes.
The tabulated integrator's lattice itself: steps compose (N steps of dt/N end where one step of dt does), an
equilibrium is approached from either side and never crossed, and only the cells the gas passes are computed.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "cooling"
TABLES = Path(os.environ.get("EUNHA_DATA_DIR", ROOT.parent / "shared" / "data" / "cooling"))
pytestmark = pytest.mark.skipif(not (TABLES / "CloudyData_noUVB.h5").exists(),
                                reason=f"cooling tables not found in {TABLES} (set EUNHA_DATA_DIR)")

#: the example's criteria (examples/cooling/check.py)
T_TOL = TIME_TOL = EQ_TOL = 0.02
#: the conserved energy (with E_gained / E_lost) of a static box: round-off of the sums
ENERGY_TOL = 1e-10


def _check_module():
    spec = importlib.util.spec_from_file_location("cooling_check", EXAMPLE / "check.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(tmp_path, name, extra=(), steps=16):
    params = load_parameters(EXAMPLE / f"{name}.yml", [])
    t_end = params.TimeIntegration.time_end
    times = ", ".join(f"{k * t_end / steps:.15g}" for k in range(1, steps))
    params = load_parameters(EXAMPLE / f"{name}.yml", [
        f"Cooling:tables_dir={TABLES}", f"TimeIntegration:max_step={1.01 * t_end / steps:.15g}",
        f"Output:times=[{times}]", "Output:check_after_run=false", *extra])
    out = tmp_path / name
    return Simulation(params, out).run(), out


@pytest.mark.parametrize("integrator", ["table", "substeps", "exact"])
def test_shielded_box_with_metals_follows_the_exact_solution(tmp_path, integrator):
    summary, out = _run(tmp_path, "cooling_box", [f"Cooling:integrator={integrator}"], steps=16)
    ok, r = _check_module().check_run(out)
    assert not r["exposed"]
    assert r["T_error"] < T_TOL, r["T_error"]
    assert abs(r["time_error"]) < TIME_TOL, r["time_error"]
    assert ok
    # energy bookkeeping: the radiated energy is recorded, and the energy check closes
    log = np.loadtxt(out / "timesteps.txt")
    lost = log[-1, -1]
    assert lost > 0.9 * summary.energy_initial  # most of the thermal energy was radiated
    assert summary.energy_relative_error < ENERGY_TOL


def test_metal_free_box_follows_the_exact_solution_with_the_tabulated_integrator(tmp_path):
    # 15 Myr of slow cooling, then 1e5 -> 1e4 K within ~30 kyr: a time offset of 1e-4 of the run is ~2% in T at a
    # snapshot inside the drop (examples/cooling/README.md); the example's 128 steps
    summary, out = _run(tmp_path, "cooling_box_primordial", ["Cooling:integrator=table"], steps=128)
    ok, r = _check_module().check_run(out)
    assert not r["exposed"]
    assert r["T_error"] < T_TOL, r["T_error"]
    assert abs(r["time_error"]) < TIME_TOL, r["time_error"]
    assert ok
    assert summary.energy_relative_error < ENERGY_TOL


@pytest.mark.parametrize("integrator", ["table", "substeps"])
def test_uv_exposed_box_reaches_the_equilibrium_temperature(tmp_path, integrator):
    _, out = _run(tmp_path, "cooling_box_exposed", [f"Cooling:integrator={integrator}"], steps=64)
    ok, r = _check_module().check_run(out)
    assert r["exposed"]
    assert r["T_error"] < T_TOL, r["T_error"]
    assert abs(r["time_error"]) < TIME_TOL, r["time_error"]
    assert abs(r["eq_error"]) < EQ_TOL, (r["eq_error"], r["T_eq"])
    assert ok


def _lattice(exposed):
    from eunha.cooling.cloudy import _CoolingTimeTable, _u_of_T
    from eunha.cooling.tables import CoolingTables

    tables = CoolingTables.load(TABLES)
    tabs = tuple(tables.table_arrays())
    X = tables.hydrogen_mass_fraction
    lattice = _CoolingTimeTable(tabs, 0.0, exposed, X, 5.0 / 3.0, 10.0, float(tables.T_max))

    def u_of_T(log_nH, T):
        return _u_of_T(tabs, log_nH, T, 0.0, exposed, X, 5.0 / 3.0)

    return tables, lattice, u_of_T


def test_tabulated_steps_compose_and_only_the_cells_passed_are_computed():
    from eunha.cooling.cloudy import _cool

    tables, lattice, u_of_T = _lattice(False)
    # two particles at lattice columns (log n_H, Z nodes), two between them
    log_nH = np.array([-1.0, -1.0, -0.73, -1.05])
    Z = np.array([0.0, 1.0, 0.5, 0.05])
    u0 = np.array([u_of_T(x, T) for x, T in zip(log_nH, (1e6, 1e6, 3e5, 1e6))])
    dt = np.full(4, 3.0e13)  # ~1 Myr
    one = lattice.advance(log_nH, u0, Z, 16 * dt)
    u, u_exact = u0, u0
    args = (tuple(tables.table_arrays()), log_nH)
    rest = (np.zeros(4, dtype=bool), tables.hydrogen_mass_fraction, 5.0 / 3.0, np.zeros(4), dt, 1, 100, 10.0,
            float(tables.T_max))
    for _ in range(16):
        u = lattice.advance(log_nH, u, Z, dt)
        u_exact = _cool(*args, u_exact, Z, 0.0, *rest)
    assert np.all(u_exact < 0.5 * u0)  # all of them cooled through the fast drop below 1e5 K
    # at a lattice column the same tabulated times serve any step size
    assert np.allclose(u[:2], one[:2], rtol=1e-10, atol=0)
    # between columns the results of the columns are interpolated per step: close to the exact integrator's
    assert np.allclose(u, u_exact, rtol=0.02, atol=0), u / u_exact - 1
    # 4 particles, up to 4 columns each, a few blocks of 8 cells each: far from the whole lattice
    assert lattice.blocks_computed < 0.01 * lattice.done.size


def test_tabulated_integrator_approaches_the_equilibrium_without_crossing_it():
    tables, lattice, u_of_T = _lattice(True)
    log_nH = -2.0
    # the stable one: heating below it
    T_eq = next(T for T in tables.equilibrium_temperatures(10**log_nH, 1.0, 0.0, True)
                if tables.net_rate(np.array([10**log_nH]), np.array([0.99 * T]), np.array([1.0]), 0.0,
                                   np.array([True]))[0] > 0)
    u_eq = u_of_T(log_nH, T_eq)
    u = np.array([u_of_T(log_nH, T) for T in (1e6, 1.1 * T_eq, 0.9 * T_eq, 100.0)])
    above = u > u_eq
    for dt in (1e12, 1e13, 1e14, 1e15, 1e16):
        u = lattice.advance(np.full(4, log_nH), u, np.ones(4), np.full(4, dt))
        assert np.all(u[above] > u_eq * (1 - 1e-9)) and np.all(u[~above] < u_eq * (1 + 1e-9))
    assert np.allclose(u, u_eq, rtol=1e-6)
