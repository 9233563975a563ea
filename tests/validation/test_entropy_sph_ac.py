"""The second hydro scheme, ``entropy_sph_ac`` (entropy SPH + artificial conduction + Cullen & Dehnen viscosity
switch, eunha.hydro.entropy_sph_ac.scheme), against the paper's ``entropy_sph``: Riemann problems, Sedov, a
hydrostatic contact discontinuity in 2D, and conservation in a periodic 2D box.

Numbers measured on this code (2 cores), see the constants.
"""

from pathlib import Path

import numpy as np
import pytest

import eunha.simulation as simulation
from eunha.analysis.riemann_check import riemann_errors
from eunha.analysis.sedov_check import sedov_metrics
from eunha.config import load_parameters
from eunha.config.schema import Parameters
from eunha.io.snapshot import read_snapshot
from eunha.particles import ParticleSet
from eunha.simulation import Simulation

ROOT = Path(__file__).resolve().parents[2]
AC = "Hydro:scheme=entropy_sph_ac"
GAMMA = 5.0 / 3.0


# -- 2D boxes built directly as particle sets -----------------------------------------------------------------
def _lattice(nx, ny, y0, y1):
    """Cell-centred lattice of nx x ny points in [0, 1) x [y0, y1)."""
    xs = (np.arange(nx) + 0.5) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)


def _contact_particles(n=32, rho_in=4.0, pressure=2.5):
    """Band |y - 0.5| < 0.25 at density 4 on a lattice of spacing dx/2, density 1 outside on spacing dx (equal
    masses m = dx^2), P = 2.5 everywhere, at rest; u = P / ((gamma - 1) rho_nominal)."""
    dx = 1.0 / n
    outer = np.concatenate([_lattice(n, n // 4, 0.0, 0.25), _lattice(n, n // 4, 0.75, 1.0)])
    inner = _lattice(2 * n, n, 0.25, 0.75)
    pos = np.concatenate([outer, inner])
    rho_nom = np.concatenate([np.full(len(outer), 1.0), np.full(len(inner), rho_in)])
    gas = ParticleSet.from_arrays("gas", pos=pos, vel=np.zeros_like(pos), mass=np.full(len(pos), dx * dx),
                                  ids=np.arange(1, len(pos) + 1, dtype=np.int64))
    gas.pending_internal_energy = pressure / ((GAMMA - 1.0) * rho_nom)
    return gas


def _random_box_particles(n=24, sigma=0.5, seed=3):
    """Uniform lattice, density 1, P = 1 (c = 1.29), random velocities of rms sigma per component."""
    pos = _lattice(n, n, 0.0, 1.0)
    rng = np.random.default_rng(seed)
    vel = np.zeros_like(pos)
    vel[:, :2] = rng.normal(0.0, sigma, (len(pos), 2))
    vel[:, :2] -= vel[:, :2].mean(axis=0)
    gas = ParticleSet.from_arrays("gas", pos=pos, vel=vel, mass=np.full(len(pos), 1.0 / len(pos)),
                                  ids=np.arange(1, len(pos) + 1, dtype=np.int64))
    gas.pending_internal_energy = np.full(len(pos), 1.0 / (GAMMA - 1.0))
    return gas


def _run_2d(tmp_path, monkeypatch, gas, scheme, t_end, hydro=None, ti=None):
    doc = {
        "Run": {"dimension": 2, "box_size": 1.0, "periodic": True},
        # the IC section only has to validate: the particles come from ``gas`` below
        "InitialConditions": {"type": "uniform_box", "particles_per_side": 2, "density": 1.0, "pressure": 1.0},
        "Hydro": {"scheme": scheme, "gamma": GAMMA, "n_ngb": 32, **(hydro or {})},
        "TimeIntegration": {"time_end": t_end, "courant": 0.15, **(ti or {})},
        "Output": {"times": [t_end], "check_after_run": False},
    }
    params = Parameters.model_validate(doc)
    monkeypatch.setattr(simulation, "make_initial_conditions", lambda p: {"gas": gas})
    summary = Simulation(params, tmp_path / scheme).run()
    return summary, read_snapshot(summary.snapshots[-1])["PartType0"]


# -- Riemann problems ----------------------------------------------------------------------------------------
#: Problems 1 and 3 at the examples' default resolution (examples/riemann/*.yml) and their tolerances (issue 2: L1 <= 0.015, 0.05,
#: 0.08 for problems 1, 2, 3; examples/riemann/check.py), tightened to the errors measured with entropy_sph_ac
#: plus ~30% so that a real regression fails: measured (L1 of rho, v, P) problem 1 0.0059, 0.0060, 0.0073;
#: problem 2 0.0040, 0.0027, 0.0050; problem 3 0.0220, 0.0055, 0.0098 (the paper scheme: 0.0050, 0.0046,
#: 0.0071 / 0.0035, 0.0023, 0.0046 / 0.0136, 0.0050, 0.0115).  Conduction widens problem 3's contact in the thin
#: post-shock shell (L1(rho) 0.0102 at this resolution with conduction_alpha 0) and removes its pressure blip (L1(P) below
#: the paper scheme's).  At a third of this resolution (tests/validation/test_riemann.py's cases) the scheme is
#: over the paper scheme's own low-resolution bounds on problem 1 L1(v) (0.0205 against 0.020) and problem 3
#: L1(rho) (0.044 against 0.034): the viscosity floor alpha_min = 0.5 leaves more post-shock ringing with 7
#: neighbours, and conduction needs a resolved shell.
CASES = [
    ("problem1", None, 0.2, (0.0078, 0.0078, 0.0095)),
    ("problem2", 320, 0.15, (0.014, 0.006, 0.0175)),  # a quarter of the resolution (as test_riemann.py): 0.0115, 0.0050, 0.0142
    ("problem3", None, 0.012, (0.029, 0.0072, 0.013)),
]


@pytest.mark.parametrize("problem, n_left, t_cmp, tols", CASES)
def test_riemann(problem, n_left, t_cmp, tols, tmp_path):
    params = load_parameters(ROOT / "examples" / "riemann" / f"{problem}.yml",
                             [AC, f"Output:times=[{t_cmp}]", f"TimeIntegration:time_end={t_cmp}"]
                             + ([f"InitialConditions:particles_left={n_left}"] if n_left else []))
    summary = Simulation(params, tmp_path / problem).run()
    ic = params.InitialConditions
    errs = riemann_errors(summary.snapshots[-1], (ic.left.rho, ic.left.P, ic.left.v),
                          (ic.right.rho, ic.right.P, ic.right.v), params.Hydro.gamma, 2.0)
    print(problem, errs)
    assert errs["L1_rho"] < tols[0], errs
    assert errs["L1_v"] < tols[1], errs
    assert errs["L1_P"] < tols[2], errs


# -- Sedov -------------------------------------------------------------------------------------------------
#: measured at 24^3, t = 0.1: shock radius -0.3% (the paper scheme: -2.0%), energy error 1.3% (paper scheme
#: 0.91%), peak binned density 1.95 (2.07)
SEDOV_RADIUS_TOL = 0.03
SEDOV_ENERGY_TOL = 0.03


def test_sedov_24(tmp_path):
    params = load_parameters(ROOT / "examples" / "sedov" / "sedov.yml",
                             [AC, "InitialConditions:particles_per_side=24", "Output:times=[]",
                              "Output:check_after_run=false"])
    summary = Simulation(params, tmp_path).run()
    m = sedov_metrics(summary.snapshots[-1], 1.0, 1.0, params.Hydro.gamma)
    print(m, summary.energy_relative_error)
    assert abs(m["shock_radius_error"]) < SEDOV_RADIUS_TOL, m
    assert m["rho_peak"] > 1.8, m
    assert summary.energy_relative_error < SEDOV_ENERGY_TOL, summary.energy_relative_error


# -- hydrostatic contact -----------------------------------------------------------------------------------
#: rms of P / <P> - 1 over all particles at t = 1 (2 sound crossings of the band), 24 x 24 outer lattice:
#: entropy_sph 0.115 (max deviation 34%: the pressure blip at the density jump), entropy_sph_ac 0.043 (max 8%)
CONTACT_SCATTER_TOL = 0.06
#: the band's centre rows: entropy_sph 4.062, entropy_sph_ac 4.124 (lattice kernel sum bias ~ +1.5%)
CONTACT_DENSITY_RTOL = 0.05


def test_hydrostatic_contact(tmp_path, monkeypatch):
    n = 24
    summary, gas = _run_2d(tmp_path, monkeypatch, _contact_particles(n), "entropy_sph_ac", 1.0)
    p = gas["Pressure"]
    scatter = float(np.sqrt(np.mean((p / p.mean() - 1.0) ** 2)))
    centre = np.abs(gas["Coordinates"][:, 1] - 0.5) < 0.5 / n
    rho_c = float(gas["Density"][centre].mean())
    print("pressure scatter", scatter, "centre density", rho_c)
    assert centre.sum() == 2 * 2 * n
    assert scatter < CONTACT_SCATTER_TOL
    assert abs(rho_c / 4.0 - 1.0) < CONTACT_DENSITY_RTOL


# -- conservation ----------------------------------------------------------------------------------------
#: total energy over t = 0.3 in a periodic 24^2 box with random velocities (rms 0.5 per component, c = 1.29),
#: one global step: entropy_sph 1.1e-4, entropy_sph_ac 3.5e-5 (conduction conserves sum m u pair by pair)
ENERGY_TOL = 3e-4
#: |sum m v| / sum m |v|: both schemes 2e-16
MOMENTUM_TOL = 1e-13


@pytest.mark.parametrize("scheme", ["entropy_sph", "entropy_sph_ac"])
def test_energy_and_momentum(scheme, tmp_path, monkeypatch):
    summary, gas = _run_2d(tmp_path, monkeypatch, _random_box_particles(), scheme, 0.3,
                           ti={"individual_steps": False})
    m, v = gas["Masses"], gas["Velocities"]
    mom = np.abs(np.sum(m[:, None] * v, axis=0)).max() / np.sum(m * np.linalg.norm(v, axis=1))
    print(scheme, summary.energy_relative_error, mom)
    assert summary.energy_relative_error < ENERGY_TOL
    assert mom < MOMENTUM_TOL
