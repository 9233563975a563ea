"""Review findings, each with the measurement that decided it:

* a kernel support above half a periodic box is refused (the neighbour search uses the minimum image only);
* the grad-h factor's clip [F_GRADH_MIN, F_GRADH_MAX] does not act on random particle sets at the default
  n_ngb in 3D (the old upper clip of 3 did: random 3D sets reach f = 3.25);
* the energy correction's dh/dt on a lattice, where several neighbours tie at the N-th distance, equals the
  finite-difference rate of the N-th nearest distance (brute force), not the rate of an arbitrary tied member;
* the progress line's ETA extrapolates the rate measured after the first step (numba compilation excluded).
"""

from pathlib import Path

import numpy as np
import pytest

from eunha.config import load_parameters
from eunha.config.schema import HydroSection
from eunha.diagnostics import Diagnostics
from eunha.hydro import EntropySPH
from eunha.hydro.entropy_sph.density import F_GRADH_MAX, F_GRADH_MIN, sph_density
from eunha.simulation import RunError, Simulation
from eunha.tree import build_tree, knn

ROOT = Path(__file__).resolve().parents[2]
SEDOV = ROOT / "examples" / "sedov" / "sedov.yml"

#: dh/dt against a forward finite difference of the brute-force N-th distance (step 1e-8 of the spacing)
HDOT_RTOL = 1e-5


def test_support_above_half_the_box_is_refused(tmp_path):
    # 4^3 particles and 48 neighbours: h = 0.56 L > L / 2
    params = load_parameters(SEDOV, ["InitialConditions:particles_per_side=4", "Hydro:n_ngb=48",
                                     "Output:check_after_run=false"])
    with pytest.raises(RunError, match=r"smoothing length .* > half the periodic box"):
        Simulation(params, tmp_path).run()


@pytest.mark.parametrize("ndim,k", [(3, 32), (3, 48), (2, 32)])
def test_gradh_clip_does_not_act_on_random_particles(ndim, k):
    rng = np.random.default_rng(1)
    n = 20000
    pos = np.zeros((n, 3))
    pos[:, :ndim] = rng.random((n, ndim))
    box = np.ones(3)
    tree = build_tree(pos, ndim=ndim, box=box, periodic=True, leaf_size=8)
    targets = np.arange(n, dtype=np.int64)
    dist, idx = knn(tree, k, targets)
    h = dist[:, k - 1].copy()
    free = sph_density(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h, targets, idx, ndim=ndim, box=box,
                       periodic=True, f_min=1e-6, f_max=1e6)["f_gradh"]
    assert free.min() > F_GRADH_MIN and free.max() < F_GRADH_MAX
    if (ndim, k) == (3, 32):
        assert free.max() > 3.0  # the old clip [1/3, 3] acted here


def _nth_distance(pos, i, k, box):
    d = pos - pos[i]
    d -= box * np.round(d / box)
    return np.sort(np.sqrt(np.sum(d * d, axis=1)))[k - 1]


def test_energy_correction_rate_of_a_tied_shell():
    n_side, k = 8, 32  # the 32nd neighbour lies in the 6-member shell at twice the spacing
    x = (np.arange(n_side) + 0.5) / n_side
    pos = np.stack(np.meshgrid(x, x, x, indexing="ij"), axis=-1).reshape(-1, 3).copy()
    vel = np.zeros_like(pos)
    vel[:, 0] = 0.3 * np.sin(2 * np.pi * pos[:, 0]) + 0.1 * np.cos(2 * np.pi * pos[:, 1])
    vel[:, 1] = 0.2 * np.cos(2 * np.pi * pos[:, 2])
    box = np.ones(3)
    scheme = EntropySPH(HydroSection(n_ngb=k, energy_correction=True), 3, box, True)
    scheme.build(pos)
    targets = np.arange(0, len(pos), 37, dtype=np.int64)
    dist, idx = knn(scheme._tree, k + 1, targets)
    h = np.zeros(len(pos))
    h[targets] = dist[:, k - 1]
    got = scheme._hdot(pos, vel, targets, {j: dist[:, j] for j in range(dist.shape[1])},
                       np.ascontiguousarray(idx[:, k - 1]), h, k)
    # forward difference: at a tie the N-th distance has a kink (backwards the tied set's order reverses)
    eps = 1e-8 / n_side
    expected = np.array([(_nth_distance(pos + eps * vel, i, k, box) - _nth_distance(pos, i, k, box)) / eps
                         for i in targets])
    np.testing.assert_allclose(got, expected, rtol=HDOT_RTOL, atol=1e-9)
    # the rate of whichever tied particle the search returned as the N-th is wrong for some targets
    n_th = idx[:, k - 1]
    d = pos[targets] - pos[n_th]
    d -= box * np.round(d / box)
    arbitrary = np.sum(d * (vel[targets] - vel[n_th]), axis=1) / np.sqrt(np.sum(d * d, axis=1))
    assert np.max(np.abs(arbitrary - expected)) > 1e-2


def test_eta_excludes_the_first_step():
    params = load_parameters(SEDOV, [])
    from eunha.timestep.clock import make_clock
    from eunha.timestep.timeline import Timeline

    diag = Diagnostics(params, make_clock(params), Timeline(0.0, 1.0, 40, None), None)
    diag.energy_initial = diag.energy_last = 1.0
    diag._wall_start -= 30.0  # the first step compiled for 30 s and reached 1% of the run
    diag.log_step(1, 0.01, 0.01, 10, (np.nan,) * 3, {})
    wall0, frac0 = diag._rate_origin
    assert frac0 == pytest.approx(0.01) and wall0 >= 30.0
    # then 0.5 s per 1%: at 2% the remaining 98% take 49 s (extrapolating from t = 0 would say ~3000 s)
    assert diag.eta(wall0 + 0.5, 0.02) == pytest.approx(49.0)
    assert np.isnan(diag.eta(wall0, 0.01))
