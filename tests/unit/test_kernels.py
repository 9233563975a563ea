"""Unit tests of the SPH kernels and the periodic helpers in eunha.hydro.kernels.

Convention under test: h is the kernel support radius, W(r, h) = sigma_d h^-d F(r/h),
W = 0 for r >= h.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from eunha.hydro import kernels as K

# quad of a piecewise polynomial with the break point given is exact to ~1e-15; 1e-10 is the spec.
NORM_TOL = 1e-10
# central finite differences with step 1e-6 h: truncation ~1e-12, cancellation ~1e-10 relative.
FD_STEP = 1e-6
FD_TOL = 1e-7
# the identity dW/dh = -(d W + r dW/dr)/h holds algebraically: only round-off.
IDENTITY_TOL = 1e-12

KERNELS = [
    ("cubic_spline", K.kernel_w, K.kernel_dwdr, K.kernel_dwdh),
    ("wendland_c2", K.wendland_c2_w, K.wendland_c2_dwdr, K.wendland_c2_dwdh),
]
DIMS = [1, 2, 3]
# sample points avoid the break at q = 1/2 and the ends, where one-sided FD would be needed
Q_SAMPLES = np.array([0.03, 0.11, 0.27, 0.41, 0.49, 0.51, 0.63, 0.77, 0.9, 0.98])


def _shell(r, ndim):
    """Surface of the unit-radius 'sphere' times r^(d-1): 2, 2 pi r, 4 pi r^2."""
    return {1: 2.0, 2: 2.0 * math.pi * r, 3: 4.0 * math.pi * r * r}[ndim]


@pytest.mark.parametrize("name,w,dwdr,dwdh", KERNELS)
@pytest.mark.parametrize("ndim", DIMS)
@pytest.mark.parametrize("h", [1.0, 0.37])
def test_normalisation(name, w, dwdr, dwdh, ndim, h):
    val, _ = quad(lambda r: _shell(r, ndim) * w(r, h, ndim), 0.0, h, points=[0.5 * h],
                  epsabs=1e-13, epsrel=1e-13, limit=200)
    assert abs(val - 1.0) < NORM_TOL


@pytest.mark.parametrize("name,w,dwdr,dwdh", KERNELS)
@pytest.mark.parametrize("ndim", DIMS)
def test_derivatives_against_finite_differences(name, w, dwdr, dwdh, ndim):
    h = 0.8
    for q in Q_SAMPLES:
        r = q * h
        dr = FD_STEP * h
        fd_r = (w(r + dr, h, ndim) - w(r - dr, h, ndim)) / (2 * dr)
        fd_h = (w(r, h + dr, ndim) - w(r, h - dr, ndim)) / (2 * dr)
        scale = w(0.0, h, ndim) / h  # natural size of a derivative
        assert abs(dwdr(r, h, ndim) - fd_r) < FD_TOL * scale, (q, dwdr(r, h, ndim), fd_r)
        assert abs(dwdh(r, h, ndim) - fd_h) < FD_TOL * scale, (q, dwdh(r, h, ndim), fd_h)


@pytest.mark.parametrize("name,w,dwdr,dwdh", KERNELS)
@pytest.mark.parametrize("ndim", DIMS)
def test_dwdh_identity(name, w, dwdr, dwdh, ndim):
    h = 1.3
    for q in np.linspace(0.0, 1.2, 49):
        r = q * h
        rhs = -(ndim * w(r, h, ndim) + r * dwdr(r, h, ndim)) / h
        assert abs(dwdh(r, h, ndim) - rhs) < IDENTITY_TOL * w(0.0, h, ndim) / h


@pytest.mark.parametrize("name,w,dwdr,dwdh", KERNELS)
@pytest.mark.parametrize("ndim", DIMS)
def test_support_sign_and_monotonic(name, w, dwdr, dwdh, ndim):
    h = 2.0
    qs = np.linspace(0.0, 1.0, 401)
    vals = np.array([w(q * h, h, ndim) for q in qs])
    ders = np.array([dwdr(q * h, h, ndim) for q in qs])
    assert np.all(vals[:-1] > 0.0) and vals[-1] == 0.0
    assert np.all(np.diff(vals) < 0.0)
    assert np.all(ders <= 0.0) and ders[0] == 0.0 and ders[-1] == 0.0
    for r in (h, 1.5 * h, 10 * h):
        assert w(r, h, ndim) == 0.0 and dwdr(r, h, ndim) == 0.0 and dwdh(r, h, ndim) == 0.0


@pytest.mark.parametrize("ndim", DIMS)
def test_cubic_spline_values(ndim):
    sigma = {1: 4.0 / 3.0, 2: 40.0 / (7.0 * math.pi), 3: 8.0 / math.pi}[ndim]
    h = 0.5
    assert K.kernel_w(0.0, h, ndim) == pytest.approx(sigma / h**ndim, rel=1e-15)
    # at q = 1/2 both branches give 1/4
    assert K.kernel_w(0.25, h, ndim) == pytest.approx(0.25 * sigma / h**ndim, rel=1e-14)
    assert K.kernel_w(0.25 - 1e-12, h, ndim) == pytest.approx(0.25 * sigma / h**ndim, rel=1e-10)
    # dF/dq = -3/2 on both sides of q = 1/2
    assert K.kernel_dwdr(0.25, h, ndim) == pytest.approx(-1.5 * sigma / h ** (ndim + 1), rel=1e-14)
    assert K.kernel_dwdr(0.25 - 1e-12, h, ndim) == pytest.approx(
        -1.5 * sigma / h ** (ndim + 1), rel=1e-10
    )
    assert K.kernel_norm(ndim, K.CUBIC_SPLINE) == pytest.approx(sigma, rel=1e-15)


def test_kernel_id():
    assert K.kernel_id("cubic_spline") == K.CUBIC_SPLINE
    assert K.kernel_id("Wendland_C2") == K.WENDLAND_C2
    assert K.kernel_id(1) == 1
    with pytest.raises(ValueError):
        K.kernel_id("gaussian")
    with pytest.raises(ValueError):
        K.kernel_id(7)


def test_min_image():
    L = 2.5
    rng = np.random.default_rng(3)
    for dx in np.concatenate([rng.uniform(-L, L, 200), [0.5 * L, -0.5 * L, L, -L, 0.0]]):
        d = K.min_image(dx, L, True)
        assert -0.5 * L <= d <= 0.5 * L
        assert abs((d - dx) / L - round((d - dx) / L)) < 1e-14  # differs by whole periods
        assert K.min_image(-dx, L, True) == -d  # exactly odd
        assert K.min_image(dx, L, False) == dx
        assert K.min_image(dx, 0.0, True) == dx  # box <= 0: axis not periodic


def test_pair_separation_antisymmetric():
    rng = np.random.default_rng(4)
    pos = rng.random((50, 3))
    box = np.ones(3)
    for _ in range(200):
        i, j = rng.integers(0, 50, 2)
        a = K.pair_separation(pos, i, j, box, True)
        b = K.pair_separation(pos, j, i, box, True)
        assert a[0] == -b[0] and a[1] == -b[1] and a[2] == -b[2] and a[3] == b[3]
        assert a[3] <= math.sqrt(3) / 2 + 1e-15
