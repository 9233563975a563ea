"""Power-spectrum estimator: exact plane waves, Poisson shot noise against its exact aliased
expectation, a Gaussian random field on particles, determinism, mass assignment."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
import scipy.fft

from eunha.analysis.power_spectrum import (
    assign_mass,
    bin_modes,
    density_contrast_k,
    gaussian_random_field,
    power_spectrum,
)

#: Plane waves on a node lattice are exact: only round-off remains.
EXACT_RTOL = 1e-12
#: Power in the empty bins of the plane-wave tests, relative to the filled bin (round-off).
LEAK_REL = 1e-20
#: Largest |z| of one bin (~30 bins, exponential-ish statistics): 4.5 sigma.
Z_MAX = 4.5
#: Mean of z^2 over the bins must be consistent with 1 (30 bins: sd ~0.26).
CHI2_DOF_RANGE = (0.4, 1.9)
#: The interlaced, deconvolved Poisson spectrum is flat to this up to k_Ny/2 (brief: ~2%;
#: theory: < 0.1 %, statistical sd of the measurement 0.38 %).
FLAT_TOL = 0.02
#: Residual aliasing of the interlaced shot noise below k_Ny/2 in theory (measured 4e-4).
FLAT_THEORY_TOL = 2e-3
#: Thread-count / reordering: reordering changes summation order only.
REORDER_RTOL = 1e-12

SCHEMES = {"cic": 2, "tsc": 3}


def _node_lattice(n, L):
    g = np.arange(n) * L / n
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


# ------------------------------------------------------------------ plane waves
@pytest.mark.parametrize("scheme", ["cic", "tsc"])
@pytest.mark.parametrize("corrected", [False, True], ids=["raw", "interlaced+deconvolved"])
def test_plane_wave_exact(scheme, corrected):
    """delta = A cos(k0.x) with masses on the mesh-node lattice.

    delta_{+-k0} = A/2, so P = V A^2/4 on each of the two modes and V A^2 / (2 n_modes) for the
    bin.  Particles on the nodes give the raw mesh factor T1 = prod_d t1(x_d), x_d = pi n_d/n
    (CIC: t1 = 1; TSC: weights 1/8, 3/4, 1/8 give t1 = 3/4 + cos(2 x_d)/4); the mesh of the
    positions shifted by half a cell has T2 = prod_d cos(x_d) exp(-i k.s), so the interlaced
    coefficient is (T1 + T2)/2 (the phase exp(+i k.s) undoes the shift), and the deconvolved
    one is divided by prod_d sinc(x_d)^p.
    """
    L, n, amp = 2.0, 16, 0.3
    pos = _node_lattice(n, L)
    n0 = np.array([3, 1, 2])
    mass = 1.0 + amp * np.cos(pos @ (2 * np.pi * n0 / L))
    r = power_spectrum(
        pos, L, n, mass=mass, assignment=scheme, interlace=corrected, deconvolve=corrected
    )
    x = np.pi * n0 / n
    t1 = np.prod(np.ones(3) if scheme == "cic" else 0.75 + 0.25 * np.cos(2 * x))
    t = 0.5 * (t1 + np.prod(np.cos(x))) if corrected else t1
    if corrected:
        t /= np.prod(np.sinc(n0 / n)) ** SCHEMES[scheme]
    ib = int(np.argmin(np.abs(r["k"] / r["k_fundamental"] - np.linalg.norm(n0))))
    expected = L**3 * amp**2 / 4.0 * t**2 * 2.0 / r["n_modes"][ib]
    assert r["P"][ib] == pytest.approx(expected, rel=EXACT_RTOL)
    assert np.max(np.abs(np.delete(r["P"], ib))) < LEAK_REL * expected
    # the shot noise of unequal masses
    assert r["shot_noise"] == pytest.approx(L**3 * np.sum(mass**2) / np.sum(mass) ** 2, rel=1e-14)


def test_plane_wave_axis_and_mode_count():
    """Wave along z, raw estimator: V A^2/4 per mode; the k0 bin holds the 2 + other modes."""
    L, n, amp = 1.0, 8, 0.1
    pos = _node_lattice(n, L)
    mass = 1.0 + amp * np.cos(2 * np.pi * 2 * pos[:, 2] / L)
    r = power_spectrum(pos, L, n, mass=mass, interlace=False, deconvolve=False)
    nm = r["n_modes"]
    # bins of width k_f centred on 1..n/2: count |n| in [i - 1/2, i + 1/2) over the full cube
    f = np.fft.fftfreq(n, 1.0 / n)
    nn = np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + f[None, None, :] ** 2).ravel()
    ref = [np.sum((nn >= i - 0.5) & (nn < i + 0.5)) for i in range(1, n // 2 + 1)]
    np.testing.assert_array_equal(nm, ref)
    assert r["P"][1] * nm[1] / 2 == pytest.approx(L**3 * amp**2 / 4, rel=EXACT_RTOL)
    # first bin: 6 modes at |n| = 1 and 12 at |n| = sqrt(2); k is their mean |k|
    kmean = (6 + 12 * math.sqrt(2.0)) / 18 * 2 * np.pi / L
    np.testing.assert_allclose(r["k"][0], kmean, rtol=1e-14)


# ------------------------------------------------------------------ Poisson shot noise
def _alias_sums(n, p):
    """Per dimension, S0(x) = sum_m sinc^2p(x + pi m), S1 = sum_m (-1)^m sinc^2p(x + pi m),
    divided by sinc^2p(x), on the rfft layout axes (x = pi n_d / n)."""
    m = np.arange(-60, 61)
    out = []
    for f in (np.fft.fftfreq(n, 1.0 / n), np.arange(n // 2 + 1.0)):
        y = f[:, None] / n + m[None, :]  # in units of pi: np.sinc(y) = sin(pi y)/(pi y)
        s = np.sinc(y) ** (2 * p)
        w0 = np.sinc(f / n) ** (2 * p)
        out.append((s.sum(1) / w0, (s * (-1.0) ** m).sum(1) / w0))
    return out


def _expected_shot_ratio(n, p, interlace):
    """<P>/P_shot per mode: sum over images G_m of W^2(k + G_m) / W^2(k), interlacing keeping
    only even m_x + m_y + m_z (half the sum of prod S0 and prod S1)."""
    (sx0, sx1), (sz0, sz1) = _alias_sums(n, p)
    e0 = sx0[:, None, None] * sx0[None, :, None] * sz0[None, None, :]
    if not interlace:
        return e0
    e1 = sx1[:, None, None] * sx1[None, :, None] * sz1[None, None, :]
    return 0.5 * (e0 + e1)


@pytest.fixture(scope="module")
def poisson_points():
    rng = np.random.default_rng(20240501)
    return rng.random((100_000, 3))


@pytest.mark.parametrize("scheme", ["cic", "tsc"])
@pytest.mark.parametrize("interlace", [True, False])
def test_poisson_shot_noise_matches_exact_aliasing(poisson_points, scheme, interlace):
    """Uniform random points: <P(k)> = (V/N) sum_m W^2(k+G_m)/W^2(k) exactly (deconvolved)."""
    L, n = 1.0, 64
    r = power_spectrum(poisson_points, L, n, assignment=scheme, interlace=interlace)
    assert r["shot_noise"] == pytest.approx(L**3 / poisson_points.shape[0], rel=1e-14)
    e = bin_modes(_expected_shot_ratio(n, SCHEMES[scheme], interlace), L)
    np.testing.assert_array_equal(e["n_modes"], r["n_modes"])
    ratio = r["P"] / r["shot_noise"]
    z = (ratio - e["value"]) / e["value"] * np.sqrt(r["n_modes"] / 2.0)
    assert np.max(np.abs(z)) < Z_MAX
    assert CHI2_DOF_RANGE[0] < np.mean(z**2) < CHI2_DOF_RANGE[1]
    if not interlace:  # the aliased excess near k_Ny is large, so the comparison has teeth
        assert e["value"][-1] > 1.2


def test_poisson_flat_to_half_nyquist():
    """With interlacing and deconvolution the shot noise is flat up to k_Ny/2."""
    L, n = 1.0, 128
    pts = np.random.default_rng(7).random((200_000, 3))
    r = power_spectrum(pts, L, n, assignment="cic", interlace=True)
    sel = r["k"] <= 0.5 * r["k_nyquist"]
    nm = r["n_modes"][sel]
    mean = np.sum(r["P"][sel] * nm) / np.sum(nm) / r["shot_noise"]
    assert abs(mean - 1.0) < FLAT_TOL
    theory = bin_modes(_expected_shot_ratio(n, 2, True), L)["value"][sel]
    assert np.max(np.abs(theory - 1.0)) < FLAT_THEORY_TOL
    sub = power_spectrum(pts, L, n, assignment="cic", subtract_shot_noise=True)
    np.testing.assert_allclose(sub["P"], r["P"] - r["shot_noise"], rtol=1e-14, atol=0)


# ------------------------------------------------------------------ Gaussian random field
def test_gaussian_random_field_on_grid():
    """The generator: <V |delta_k|^2> / P(k) = 1 over all modes; reproducible from the seed."""
    L, n = 50.0, 32
    kf = 2 * np.pi / L

    def pk(k):
        return 7.0 * (k / kf) ** -1.5

    d = gaussian_random_field(n, L, pk, seed=11)
    np.testing.assert_array_equal(d, gaussian_random_field(n, L, pk, seed=11))
    assert abs(d.mean()) < 1e-12
    dk = scipy.fft.rfftn(d) / n**3
    f = np.fft.fftfreq(n, 1.0 / n)
    h = np.arange(n // 2 + 1)
    kk = kf * np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + h[None, None, :] ** 2)
    kk[0, 0, 0] = kf
    ratio = L**3 * np.abs(dk) ** 2 / pk(kk)
    ratio[0, 0, 0] = 1.0
    b = bin_modes(ratio, L)
    z = (b["value"] - 1.0) * np.sqrt(b["n_modes"] / 2.0)
    assert np.max(np.abs(z)) < Z_MAX
    assert CHI2_DOF_RANGE[0] < np.mean(z**2) < CHI2_DOF_RANGE[1]


@pytest.fixture(scope="module")
def grf_particles():
    """Poisson sample (3 per fine cell) of 1 + delta, delta a band-limited power law on a 64^3
    mesh, each particle uniform in its fine cell (a piecewise-constant intensity)."""
    L, nf, ng = 100.0, 64, 32
    kf, kny = 2 * np.pi / L, np.pi * ng / L

    def shape(k):
        return (k / kf) ** -2.5 * (k <= kny)

    d0 = gaussian_random_field(nf, L, shape, seed=3)
    amp = (0.2 / d0.std()) ** 2  # rms 0.2: 1 + delta > 0 everywhere

    def pk(k):
        return amp * shape(k)

    d = np.sqrt(amp) * d0
    assert d.min() > -1.0
    rng = np.random.default_rng(5)
    cnt = rng.poisson(3.0 * (1.0 + d).ravel())
    cells = np.repeat(np.arange(nf**3), cnt)
    ijk = np.stack(np.unravel_index(cells, (nf, nf, nf)), axis=1)
    pos = (ijk + rng.random((cells.size, 3))) * (L / nf)
    return {"pos": pos, "delta": d, "pk": pk, "L": L, "nf": nf, "ng": ng}


@pytest.mark.parametrize("scheme", ["cic", "tsc"])
def test_gaussian_random_field_on_particles(grf_particles, scheme):
    """P(k) - shot of the particles recovers (a) the input power law within cosmic variance and
    (b) the realised field's own modes within shot-noise scatter, for k <= k_Ny/2.

    The sampled density is piecewise constant on the fine cells (side Delta_f), so its spectrum
    is the mesh one times prod_d sinc^2(k_d Delta_f / 2), included in the expectations.
    """
    g = grf_particles
    L, nf, ng = g["L"], g["nf"], g["ng"]
    r = power_spectrum(g["pos"], L, ng, assignment=scheme, subtract_shot_noise=True)
    kf = 2 * np.pi / L
    f = np.fft.fftfreq(ng, 1.0 / ng)
    h = np.arange(ng // 2 + 1)
    win = (
        np.sinc(f / nf)[:, None, None] ** 2
        * np.sinc(f / nf)[None, :, None] ** 2
        * np.sinc(h / nf)[None, None, :] ** 2
    )
    kk = kf * np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + h[None, None, :] ** 2)
    kk[0, 0, 0] = kf
    ens = bin_modes(g["pk"](kk) * win, L)["value"]
    fi = np.where(f >= 0, f, nf + f).astype(int)
    dk = (scipy.fft.rfftn(g["delta"]) / nf**3)[np.ix_(fi, fi, h)]
    real = bin_modes(L**3 * np.abs(dk) ** 2 * win, L)["value"]
    sel = r["k"] <= 0.5 * r["k_nyquist"]
    nm, ps, shot = r["n_modes"][sel], r["P"][sel], r["shot_noise"]
    z_cv = (ps - ens[sel]) / ((ens[sel] + shot) / np.sqrt(nm / 2))
    sig_sn = np.sqrt(2 * real[sel] * shot + shot**2) / np.sqrt(nm / 2)
    z_sn = (ps - real[sel]) / sig_sn
    assert np.max(np.abs(z_cv)) < Z_MAX
    assert np.max(np.abs(z_sn)) < Z_MAX
    assert np.mean(z_sn**2) < CHI2_DOF_RANGE[1]
    assert shot < 0.5 * ens[sel][-1]  # signal-dominated, so the comparison is meaningful


# ------------------------------------------------------------------ mesh assignment
def _reference_assign(pos, mass, n, L, p):
    """Plain numpy CIC/TSC/NGP with np.add.at."""
    u = (pos / L % 1.0) * n
    if p == 2:
        i0 = np.floor(u).astype(int)
        t = u - i0
        w = [1 - t, t]
    elif p == 3:
        i = np.floor(u + 0.5).astype(int)
        t = u - i
        i0 = i - 1
        w = [0.5 * (0.5 - t) ** 2, 0.75 - t**2, 0.5 * (0.5 + t) ** 2]
    else:
        i0 = np.floor(u + 0.5).astype(int)
        w = [np.ones_like(u)]
    grid = np.zeros((n, n, n))
    for a in range(p):
        for b in range(p):
            for c in range(p):
                idx = ((i0[:, 0] + a) % n, (i0[:, 1] + b) % n, (i0[:, 2] + c) % n)
                np.add.at(grid, idx, mass * w[a][:, 0] * w[b][:, 1] * w[c][:, 2])
    return grid


@pytest.mark.parametrize("scheme,p", [("ngp", 1), ("cic", 2), ("tsc", 3)])
def test_assign_mass_against_reference(scheme, p):
    rng = np.random.default_rng(3)
    L, n = 3.0, 10
    pos = rng.random((2000, 3)) * 3 * L - L  # outside the box too: wrapped
    mass = rng.random(2000) + 0.5
    grid = assign_mass(pos, L, n, mass, scheme)
    np.testing.assert_allclose(grid, _reference_assign(pos, mass, n, L, p), rtol=1e-12, atol=1e-13)
    assert grid.sum() == pytest.approx(mass.sum(), rel=1e-13)


def test_deterministic_across_threads_and_periodic(poisson_points):
    pos = poisson_points[:20_000]
    n_thr = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = assign_mass(pos, 1.0, 32, None, "tsc")
        dk1 = density_contrast_k(pos, 1.0, 32, assignment="tsc")
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        two = assign_mass(pos, 1.0, 32, None, "tsc")
        dk2 = density_contrast_k(pos, 1.0, 32, assignment="tsc")
    finally:
        numba.set_num_threads(n_thr)
    np.testing.assert_array_equal(one, two)
    np.testing.assert_array_equal(dk1, dk2)
    # periodic images and particle order change only the summation order
    perm = np.random.default_rng(1).permutation(pos.shape[0])
    shifted = pos[perm] + np.array([1.0, -2.0, 3.0])
    a = power_spectrum(pos, 1.0, 32)
    b = power_spectrum(shifted, 1.0, 32)
    np.testing.assert_allclose(a["P"], b["P"], rtol=REORDER_RTOL)


def test_log_bins_and_inputs(poisson_points):
    r = power_spectrum(poisson_points, 1.0, 32, n_bins=8)
    assert np.all(np.diff(r["k"]) > 0)
    assert r["k_edges"][0, 0] < r["k_fundamental"] and r["k_edges"][-1, 1] > r["k_nyquist"]
    lin = power_spectrum(poisson_points, 1.0, 32)
    # the same modes: all |k| in [k_f, k_Ny] (linear bins also hold (k_Ny, k_Ny + k_f/2))
    f = np.fft.fftfreq(32, 1.0 / 32)
    nn = np.sqrt(f[:, None, None] ** 2 + f[None, :, None] ** 2 + f[None, None, :] ** 2)
    assert r["n_modes"].sum() == np.sum((nn >= 1) & (nn <= 16))
    assert lin["n_modes"].sum() == np.sum((nn > 0) & (nn < 16.5))
    with pytest.raises(ValueError):
        power_spectrum(poisson_points, 1.0, 32, assignment="pcs")
    with pytest.raises(ValueError):
        power_spectrum(poisson_points[:, :2], 1.0, 32)
    with pytest.raises(ValueError):
        power_spectrum(poisson_points, [1.0, 1.0, 2.0], 32)


def test_explicit_k_edges(poisson_points):
    """Explicit edges: the default edges reproduce the default bins; coarser edges are the mode-weighted merge of
    the fine bins; bad edges fail before any mesh work."""
    L, n = 1.0, 32
    lin = power_spectrum(poisson_points, L, n)
    kf = 2.0 * math.pi / L
    same = power_spectrum(poisson_points, L, n, k_edges=kf * (np.arange(n // 2 + 1) + 0.5))
    for key in ("k", "P", "n_modes", "k_edges"):
        np.testing.assert_array_equal(same[key], lin[key])
    # bins twice as wide, [k_f/2, 5k_f/2), [5k_f/2, 9k_f/2), ...: each is two default bins
    wide = power_spectrum(poisson_points, L, n, k_edges=kf * (np.arange(0, n // 2 + 1, 2) + 0.5))
    nm, P, k = lin["n_modes"], lin["P"], lin["k"]
    merged_n = nm[0::2] + nm[1::2]
    np.testing.assert_array_equal(wide["n_modes"], merged_n)
    np.testing.assert_allclose(wide["P"], (P[0::2] * nm[0::2] + P[1::2] * nm[1::2]) / merged_n, rtol=1e-12)
    np.testing.assert_allclose(wide["k"], (k[0::2] * nm[0::2] + k[1::2] * nm[1::2]) / merged_n, rtol=1e-12)
    for bad in ([1.0], [3.0, 2.0], [-1.0, 2.0], [0.0, np.nan]):
        with pytest.raises(ValueError, match="k_edges"):
            power_spectrum(poisson_points, L, n, k_edges=bad)
    with pytest.raises(ValueError, match="not both"):
        power_spectrum(poisson_points, L, n, n_bins=4, k_edges=[1.0, 2.0])
