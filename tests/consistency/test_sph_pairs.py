"""Consistency tests of the entropy-conserving SPH loops (eunha.hydro.entropy_sph).

Neighbour lists are built here with scipy's cKDTree (the project's tree is tested elsewhere):
density lists = exact kNN (self included), h = distance to the k-th; force lists = all j with
r_ij < max(h_i, h_j).
"""

import math

import numba
import numpy as np
import pytest
from scipy.spatial import cKDTree

from eunha.hydro.entropy_sph import balsara_switch, sound_speed, sph_density, sph_forces

# sums of O(N k) terms of both signs in float64: cancellation leaves ~1e-15 of sum |term|.
MOMENTUM_TOL = 1e-12
# the viscous work / heating and pressure work / compression balances are algebraic pair identities.
ENERGY_TOL = 1e-12
# an independent dense numpy evaluation of the same sums: only summation-order round-off.
REFERENCE_TOL = 1e-11
# simple-cubic lattice density error of the cubic spline: 2.8e-5 (h = 2a, k = 33), 3.6e-4
# (h = sqrt(6) a, k = 64); k = 50 (h = sqrt(5) a) gives 4.2e-3 and is therefore not used.
LATTICE_RHO_TOL = 1e-3
# grad-h factor on the same lattices: 0.980 and 1.020.
LATTICE_F_TOL = 0.03
# uniform pressure on a perfect lattice: contributions cancel to round-off (~1e-15 of P/(rho h)).
UNIFORM_ACC_TOL = 1e-10
# 1D sine wave, N = 200, N_ngb = 7 (h = 3 dx): measured max error 3.6e-4 of the amplitude, from
# kernel smoothing ~ (k h)^2 and the lattice sum; dropping the grad-h factor would give 1.7e-2.
SINE_ACC_TOL = 2e-3
# linear velocity fields on a lattice: with the grad-h factor the div/curl estimators are exact up
# to round-off in the interior (measured ~1e-14); without it they would be off by 2% (h = 2a).
VELGRAD_TOL = 1e-10

GAMMA = 5.0 / 3.0


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
def knn_lists(pos, ndim, k, box, periodic):
    """Exact kNN (self included) and h = distance to the k-th, via cKDTree."""
    x = np.ascontiguousarray(pos[:, :ndim])
    tree = cKDTree(x, boxsize=box[:ndim] if periodic else None)
    d, idx = tree.query(x, k=k)
    return tree, d[:, -1].copy(), idx.astype(np.int64)


def force_lists(tree, h):
    """CSR lists of all j with r_ij < max(h_i, h_j) (self included), for all particles."""
    sdm = tree.sparse_distance_matrix(tree, h.max(), output_type="ndarray")
    i, j, d = sdm["i"], sdm["j"], sdm["v"]
    keep = d < np.maximum(h[i], h[j])
    i, j = i[keep], j[keep]
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    offsets = np.zeros(len(h) + 1, np.int64)
    np.cumsum(np.bincount(i, minlength=len(h)), out=offsets[1:])
    return offsets, j.astype(np.int64)


def lattice(n1, ndim):
    g = (np.arange(n1) + 0.5) / n1
    grids = np.meshgrid(*([g] * ndim), indexing="ij")
    pos = np.zeros((n1**ndim, 3))
    for a in range(ndim):
        pos[:, a] = grids[a].ravel()
    return pos


def random_setup(ndim, n, k, seed, periodic=True):
    rng = np.random.default_rng(seed)
    pos = np.zeros((n, 3))
    pos[:, :ndim] = rng.random((n, ndim))
    vel = np.zeros((n, 3))
    vel[:, :ndim] = rng.normal(size=(n, ndim))
    mass = rng.uniform(0.5, 1.5, n) / n
    box = np.ones(3)
    tree, h, idx = knn_lists(pos, ndim, k, box, periodic)
    offsets, nb = force_lists(tree, h)
    entropy = rng.uniform(0.5, 2.0, n)
    return dict(pos=pos, vel=vel, mass=mass, h=h, idx=idx, offsets=offsets, nb=nb,
                entropy=entropy, box=box, ndim=ndim, periodic=periodic)


def run_all(s, alpha=1.0, use_balsara=True, targets=None, dkw=None, **kw):
    n = len(s["mass"])
    all_t = np.arange(n, dtype=np.int64)
    d = sph_density(s["pos"], s["vel"], s["mass"], s["h"], all_t, s["idx"],
                    ndim=s["ndim"], box=s["box"], periodic=s["periodic"], **kw, **(dkw or {}))
    if use_balsara:
        c = sound_speed(s["entropy"], d["rho"], GAMMA)
        bal = balsara_switch(d["div_v"], d["curl_v"], c, s["h"])
    else:
        bal = np.ones(n)
    if targets is None:
        targets, offsets, nb = all_t, s["offsets"], s["nb"]
    else:
        offsets = np.concatenate([[0], np.cumsum(np.diff(s["offsets"])[targets])]).astype(np.int64)
        nb = np.concatenate([s["nb"][s["offsets"][t]:s["offsets"][t + 1]] for t in targets])
    f = sph_forces(s["pos"], s["vel"], s["mass"], s["h"], d["rho"], s["entropy"], d["f_gradh"],
                   bal, targets, offsets, nb, ndim=s["ndim"], box=s["box"],
                   periodic=s["periodic"], gamma=GAMMA, alpha=alpha, return_viscous=True, **kw)
    return d, f, bal


# ----------------------------------------------------------------------------------------------
# conservation
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("ndim,n,k", [(1, 300, 7), (2, 400, 20), (3, 500, 40)])
def test_momentum_conserved_periodic(ndim, n, k):
    s = random_setup(ndim, n, k, seed=10 + ndim)
    _, f, bal = run_all(s)
    assert 0.0 < bal.min() < bal.max() <= 1.0
    ma = s["mass"][:, None] * f["acc"]
    rel = np.abs(ma.sum(axis=0)).max() / np.abs(ma).sum()
    assert rel < MOMENTUM_TOL
    mv = s["mass"][:, None] * f["acc_visc"]
    assert np.abs(mv).sum() > 0.0
    assert np.abs(mv.sum(axis=0)).max() / np.abs(mv).sum() < MOMENTUM_TOL


def test_angular_momentum_conserved_isolated():
    """Non-periodic 3D cloud: pair forces are central, so sum m x cross a = 0 too."""
    s = random_setup(3, 400, 32, seed=5, periodic=False)
    _, f, _ = run_all(s)
    ma = s["mass"][:, None] * f["acc"]
    assert np.abs(ma.sum(axis=0)).max() / np.abs(ma).sum() < MOMENTUM_TOL
    torque = np.cross(s["pos"], ma)
    scale = np.abs(torque).sum()
    assert np.abs(torque.sum(axis=0)).max() / scale < MOMENTUM_TOL


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
def test_viscous_heating_balances_viscous_work(kernel):
    """d/dt sum m A rho^(g-1)/(g-1) from the viscous dA/dt = - sum m v . a_visc (round-off)."""
    s = random_setup(3, 500, 40, seed=21)
    d, f, _ = run_all(s, kernel=kernel)
    work = s["mass"] * np.einsum("ij,ij->i", s["vel"], f["acc_visc"])
    heat = s["mass"] * d["rho"] ** (GAMMA - 1.0) / (GAMMA - 1.0) * f["dentropy_dt"]
    assert np.all(f["dentropy_dt"] >= 0.0) and heat.sum() > 0.0
    assert abs(work.sum() + heat.sum()) / np.abs(work).sum() < ENERGY_TOL


def test_pressure_work_matches_compression():
    """sum m v . a_P = sum m P div_v / rho (dE_kin/dt = -dE_th/dt with drho/dt = -rho div v).

    Ties the force loop to the density loop's div v (which carries the grad-h factor).
    """
    s = random_setup(3, 500, 40, seed=22)
    d, f, _ = run_all(s, alpha=0.0)
    p = s["entropy"] * d["rho"] ** GAMMA
    work = s["mass"] * np.einsum("ij,ij->i", s["vel"], f["acc"])
    comp = s["mass"] * p * d["div_v"] / d["rho"]
    assert abs(work.sum() - comp.sum()) / np.abs(work).sum() < ENERGY_TOL


def test_no_viscosity_no_entropy_change():
    s = random_setup(3, 300, 32, seed=23)
    _, f, _ = run_all(s, alpha=0.0)
    assert np.all(f["dentropy_dt"] == 0.0)
    assert np.all(f["acc_visc"] == 0.0)
    _, f1, _ = run_all(s, alpha=1.0)
    assert np.any(f1["dentropy_dt"] > 0.0)


# ----------------------------------------------------------------------------------------------
# against a dense, independent numpy evaluation
# ----------------------------------------------------------------------------------------------
def _spline(q, ndim):
    sig = {1: 4.0 / 3.0, 2: 40.0 / (7.0 * np.pi), 3: 8.0 / np.pi}[ndim]
    w = np.where(q < 0.5, 1 - 6 * q**2 + 6 * q**3, np.where(q < 1, 2 * (1 - q) ** 3, 0.0))
    dw = np.where(q < 0.5, -12 * q + 18 * q**2, np.where(q < 1, -6 * (1 - q) ** 2, 0.0))
    return sig * w, sig * dw


def dense_reference(s, alpha, bal):
    pos, vel, m, h, A, ndim = s["pos"], s["vel"], s["mass"], s["h"], s["entropy"], s["ndim"]
    dx = pos[:, None, :] - pos[None, :, :]
    if s["periodic"]:
        dx -= np.round(dx)  # unit box
    r = np.sqrt((dx**2).sum(-1))
    hi = h[:, None]
    w_i, dw_i = _spline(r / hi, ndim)
    rho = (m[None, :] * w_i / hi**ndim).sum(1)
    drho = (m[None, :] * -(ndim * w_i + (r / hi) * dw_i) / hi ** (ndim + 1)).sum(1)
    fgr = 1.0 / (1.0 + h * drho / (ndim * rho))
    g_i = dw_i / hi ** (ndim + 1)  # dW/dr(r_ij, h_i)
    g_j = _spline(r / h[None, :], ndim)[1] / h[None, :] ** (ndim + 1)  # dW/dr(r_ij, h_j)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where(r[..., None] > 0, dx / r[..., None], 0.0)
    dv = vel[:, None, :] - vel[None, :, :]
    P = A * rho**GAMMA
    c = np.sqrt(GAMMA * P / rho)
    fp = fgr * P / rho**2
    acc_p = -(m[None, :, None] * (fp[:, None] * g_i + fp[None, :] * g_j)[..., None] * e).sum(1)
    w = (dv * e).sum(-1)
    inside = (r < np.maximum(hi, h[None, :])) & (r > 0)
    appr = inside & (w < 0)
    vs = c[:, None] + c[None, :] - 3 * w
    Pi = np.where(appr, -0.5 * alpha * vs * w / (0.5 * (rho[:, None] + rho[None, :])), 0.0)
    Pi *= 0.5 * (bal[:, None] + bal[None, :])
    gbar = 0.5 * (g_i + g_j)
    acc_v = -(m[None, :, None] * (Pi * gbar)[..., None] * e).sum(1)
    dadt = (GAMMA - 1) / (2 * rho ** (GAMMA - 1)) * (m[None, :] * Pi * gbar * w).sum(1)
    pair_vsig = np.where(inside, c[:, None] + c[None, :] - 3 * np.minimum(w, 0), 0)
    vsig = np.maximum(2 * c, pair_vsig.max(1))
    return dict(rho=rho, drho_dh=drho, f_gradh=fgr, acc=acc_p + acc_v, acc_visc=acc_v,
                dentropy_dt=dadt, vsig_max=vsig)


@pytest.mark.parametrize("ndim,periodic", [(3, True), (3, False), (2, True), (1, True)])
def test_against_dense_reference(ndim, periodic):
    n, k = {1: (60, 6), 2: (80, 15), 3: (120, 30)}[ndim]
    s = random_setup(ndim, n, k, seed=30 + ndim, periodic=periodic)
    d, f, bal = run_all(s, dkw=dict(f_min=1e-6, f_max=1e6))  # no clipping: compare the raw eq. 19
    ref = dense_reference(s, 1.0, bal)
    for key in ("rho", "drho_dh", "f_gradh"):
        assert np.allclose(d[key], ref[key], rtol=REFERENCE_TOL, atol=0.0), key
    for key in ("acc", "acc_visc"):
        scale = np.abs(ref[key]).max()
        assert np.abs(f[key] - ref[key]).max() < REFERENCE_TOL * scale, key
    assert np.abs(f["dentropy_dt"] - ref["dentropy_dt"]).max() < REFERENCE_TOL * np.abs(
        ref["dentropy_dt"]).max()
    assert np.allclose(f["vsig_max"], ref["vsig_max"], rtol=REFERENCE_TOL, atol=0.0)


# ----------------------------------------------------------------------------------------------
# exact-ish physics on lattices
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [33, 64])
def test_lattice_density(k):
    n1 = 10
    pos = lattice(n1, 3)
    n = len(pos)
    box = np.ones(3)
    _, h, idx = knn_lists(pos, 3, k, box, True)
    d = sph_density(pos, np.zeros((n, 3)), np.full(n, 1.0 / n), h, np.arange(n), idx,
                    ndim=3, box=box, periodic=True)
    assert np.abs(d["rho"] - 1.0).max() < LATTICE_RHO_TOL
    assert np.abs(d["f_gradh"] - 1.0).max() < LATTICE_F_TOL
    assert np.abs(d["div_v"]).max() == 0.0 and np.abs(d["curl_v"]).max() == 0.0


@pytest.mark.parametrize("ndim,n1,k", [(3, 8, 33), (2, 16, 21), (1, 64, 7)])
def test_uniform_pressure_no_acceleration(ndim, n1, k):
    pos = lattice(n1, ndim)
    n = len(pos)
    box = np.ones(3)
    tree, h, idx = knn_lists(pos, ndim, k, box, True)
    offsets, nb = force_lists(tree, h)
    mass = np.full(n, 1.0 / n)
    vel = np.zeros((n, 3))
    d = sph_density(pos, vel, mass, h, np.arange(n), idx, ndim=ndim, box=box, periodic=True)
    A = np.full(n, 2.0)
    f = sph_forces(pos, vel, mass, h, d["rho"], A, d["f_gradh"], np.ones(n), np.arange(n), offsets,
                   nb, ndim=ndim, box=box, periodic=True, gamma=GAMMA)
    scale = (A * d["rho"] ** GAMMA / (d["rho"] * h)).max()  # P / (rho h)
    assert np.abs(f["acc"]).max() < UNIFORM_ACC_TOL * scale
    assert np.all(f["dentropy_dt"] == 0.0)
    c = sound_speed(A, d["rho"], GAMMA)
    assert np.allclose(f["vsig_max"], 2 * c, rtol=1e-14)  # at rest: vsig = c_i + c_j = 2c


def test_sine_wave_pressure_gradient_1d():
    """P = P0 (1 + eps sin 2 pi x) on a uniform 1D lattice: a = -P'/rho."""
    n, k = 200, 7
    pos = lattice(n, 1)
    box = np.ones(3)
    tree, h, idx = knn_lists(pos, 1, k, box, True)
    offsets, nb = force_lists(tree, h)
    mass = np.full(n, 1.0 / n)
    vel = np.zeros((n, 3))
    d = sph_density(pos, vel, mass, h, np.arange(n), idx, ndim=1, box=box, periodic=True)
    p0, eps = 1.0, 0.01
    x = pos[:, 0]
    A = p0 * (1 + eps * np.sin(2 * np.pi * x)) / d["rho"] ** GAMMA
    f = sph_forces(pos, vel, mass, h, d["rho"], A, d["f_gradh"], np.ones(n), np.arange(n), offsets,
                   nb, ndim=1, box=box, periodic=True, gamma=GAMMA)
    amp = 2 * np.pi * p0 * eps
    exact = -amp * np.cos(2 * np.pi * x) / d["rho"]
    assert np.abs(f["acc"][:, 0] - exact).max() < SINE_ACC_TOL * amp
    assert np.all(f["acc"][:, 1:] == 0.0)


def test_velocity_gradient_estimators_and_balsara():
    n1, k = 10, 33
    pos = lattice(n1, 3)
    n = len(pos)
    box = np.ones(3)
    _, h, idx = knn_lists(pos, 3, k, box, False)  # isolated: linear fields are not periodic
    interior = np.all(np.abs(pos - 0.5) < 0.5 - 1.01 * h.max(), axis=1)
    assert interior.sum() > 0
    mass = np.full(n, 1.0 / n)
    c = np.full(n, 1e-3)
    # uniform compression v = -D x: div v = -3 D, curl v = 0
    D = 0.7
    d = sph_density(pos, -D * pos, mass, h, np.arange(n), idx, ndim=3, box=None, periodic=False)
    assert np.allclose(d["div_v"][interior], -3 * D, rtol=VELGRAD_TOL)
    assert np.abs(d["curl_v"][interior]).max() < VELGRAD_TOL * D
    b = balsara_switch(d["div_v"], d["curl_v"], c, h)[interior]
    assert np.all(b > 0.98)
    # rigid rotation about z: v = Omega z x r, div v = 0, |curl v| = 2 Omega
    om = 1.3
    vel = np.zeros((n, 3))
    vel[:, 0] = -om * (pos[:, 1] - 0.5)
    vel[:, 1] = om * (pos[:, 0] - 0.5)
    d = sph_density(pos, vel, mass, h, np.arange(n), idx, ndim=3, box=None, periodic=False)
    assert np.abs(d["div_v"][interior]).max() < VELGRAD_TOL * om
    assert np.allclose(d["curl_v"][interior], 2 * om, rtol=VELGRAD_TOL)
    b = balsara_switch(d["div_v"], d["curl_v"], c, h)[interior]
    assert np.all(b < 0.02)


# ----------------------------------------------------------------------------------------------
# small cases, subsets, determinism
# ----------------------------------------------------------------------------------------------
def test_two_particles_head_on():
    """Two particles approaching along x: vsig = 2c + 3|v_rel|, repulsive viscosity, heating."""
    pos = np.array([[0.0, 0, 0], [0.3, 0, 0]])
    vel = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    mass = np.ones(2)
    h = np.ones(2)
    rho = np.ones(2)
    A = np.full(2, 0.6)
    c = math.sqrt(GAMMA * 0.6)
    t = np.arange(2)
    off = np.array([0, 2, 4])
    nb = np.array([0, 1, 0, 1])
    f = sph_forces(pos, vel, mass, h, rho, A, np.ones(2), np.ones(2), t, off, nb, ndim=1, box=None,
                   periodic=False, gamma=GAMMA, return_viscous=True)
    assert np.allclose(f["vsig_max"], 2 * c + 6.0, rtol=1e-15)
    from eunha.hydro.kernels import kernel_dwdr
    g = kernel_dwdr(0.3, 1.0, 1)
    pi_ij = -0.5 * (2 * c + 6.0) * (-2.0)  # alpha = 1, rho_ij = 1
    assert f["acc_visc"][0, 0] == pytest.approx(pi_ij * g, rel=1e-14)  # -m Pi g (-1): pushes -x
    assert f["acc_visc"][0, 0] < 0 < f["acc_visc"][1, 0]
    assert f["acc_pressure"][0, 0] == pytest.approx(2 * 0.6 * g, rel=1e-14)
    assert np.allclose(f["dentropy_dt"], (GAMMA - 1) / 2 * pi_ij * g * -2.0, rtol=1e-14)
    # receding: no viscosity, vsig = 2c; a lone particle: vsig = 2c
    f = sph_forces(pos, -vel, mass, h, rho, A, np.ones(2), np.ones(2), t, off, nb, ndim=1,
                   box=None, periodic=False, gamma=GAMMA, return_viscous=True)
    assert np.all(f["acc_visc"] == 0.0) and np.all(f["dentropy_dt"] == 0.0)
    assert np.allclose(f["vsig_max"], 2 * c, rtol=1e-15)
    f = sph_forces(pos, vel, mass, h, rho, A, np.ones(2), np.ones(2), t[:1], np.array([0, 1]),
                   np.array([0]), ndim=1, box=None, periodic=False, gamma=GAMMA)
    assert f["vsig_max"][0] == pytest.approx(2 * c, rel=1e-15) and np.all(f["acc"] == 0.0)


def test_coincident_particles_finite():
    s = random_setup(3, 200, 32, seed=40)
    s["pos"][1] = s["pos"][0]
    tree, h, idx = knn_lists(s["pos"], 3, 32, s["box"], True)
    s["h"], s["idx"] = h, idx
    s["offsets"], s["nb"] = force_lists(tree, h)
    d, f, _ = run_all(s)
    for key in ("rho", "drho_dh", "f_gradh", "div_v", "curl_v"):
        assert np.all(np.isfinite(d[key])), key
    for key in ("acc", "dentropy_dt", "vsig_max"):
        assert np.all(np.isfinite(f[key])), key


def test_subset_of_targets_identical():
    s = random_setup(3, 400, 32, seed=41)
    _, f_all, _ = run_all(s)
    sub = np.array([5, 17, 3, 250, 399, 0], dtype=np.int64)
    _, f_sub, _ = run_all(s, targets=sub)
    for key in ("acc", "dentropy_dt", "vsig_max"):
        assert np.array_equal(f_sub[key], f_all[key][sub]), key
    d_all = sph_density(s["pos"], s["vel"], s["mass"], s["h"], np.arange(400), s["idx"], ndim=3,
                        box=s["box"], periodic=True)
    d_sub = sph_density(s["pos"], s["vel"], s["mass"], s["h"], sub, s["idx"][sub], ndim=3,
                        box=s["box"], periodic=True)
    for key in d_all:
        assert np.array_equal(d_sub[key], d_all[key][sub]), key


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_thread_count_bitwise():
    s = random_setup(3, 600, 40, seed=42)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        d1, f1, _ = run_all(s)
        numba.set_num_threads(2)
        d2, f2, _ = run_all(s)
    finally:
        numba.set_num_threads(old)
    for key in d1:
        assert np.array_equal(d1[key], d2[key]), key
    for key in f1:
        assert np.array_equal(f1[key], f2[key]), key
