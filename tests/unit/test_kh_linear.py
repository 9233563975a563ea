"""Linear Kelvin-Helmholtz theory (eunha.analysis.kh_linear) against Michalke (1964) and its own convergence."""

import numpy as np
import pytest

from eunha.analysis.kh_linear import fourier_derivative_matrix, linear_growth_rate, linear_operator


def test_fourier_derivative_is_spectral():
    n = 32
    y = np.arange(n) / n
    D = fourier_derivative_matrix(n)
    f = np.sin(2 * np.pi * 3 * y) + 0.5 * np.cos(2 * np.pi * 5 * y)
    df = 2 * np.pi * (3 * np.cos(2 * np.pi * 3 * y) - 2.5 * np.sin(2 * np.pi * 5 * y))
    np.testing.assert_allclose(D @ f, df, atol=1e-10)
    with pytest.raises(ValueError, match="even"):
        fourier_derivative_matrix(31)


def test_sound_waves_of_a_uniform_flow():
    """The compressible terms: a uniform gas moving at U0 carries sound waves omega = k U0 +- c sqrt(k^2 +
    (2 pi m)^2), c^2 = gamma P0 / rho0, each m != 0 twice (+-m) and each sign of omega -- a factor in gamma P0, in p / rho or in a
    derivative term would move them (the Michalke test, incompressible, does not see these terms)."""
    n, k, P0, gamma, rho0, U0 = 32, 3 * np.pi, 2.0, 1.4, 1.3, 0.3
    _, A = linear_operator(lambda y: rho0 + 0 * y, lambda y: U0 + 0 * y, P0, gamma, k, n)
    w = np.linalg.eigvals(A)
    assert np.max(np.abs(w.imag)) < 1e-10  # no growth without shear
    shifted = np.sort(np.abs(w.real - k * U0))
    acoustic = shifted[shifted > 1e-8 * k]  # the n advected vorticity modes sit at omega = k U0
    c = np.sqrt(gamma * P0 / rho0)
    # m = 0 also gets the Nyquist mode's pair (the collocation derivative of the Nyquist mode is 0)
    for m, mult in ((0, 4), (1, 4), (2, 4)):
        expected = c * np.sqrt(k**2 + (2 * np.pi * m) ** 2)
        assert np.sum(np.isclose(acoustic, expected, rtol=1e-10)) == mult, (m, expected)


def test_michalke_tanh_layer():
    """U = (dU/2) tanh(y/delta), uniform density, incompressible limit (sound speed 100 dU): the largest growth
    rate is 0.1897 dU/(2 delta) at k delta = 0.4446 (Michalke 1964).  Two layers 25 delta apart in the periodic
    domain couple by e^{-k/2} ~ 1e-5 of the rate; measured 0.18971 at n = 384."""
    delta = 0.02
    U = lambda y: 0.5 * (np.tanh((y - 0.25) / delta) - np.tanh((y - 0.75) / delta) - 1.0)  # noqa: E731
    mode = linear_growth_rate(lambda y: np.ones_like(y), U, 1.0e4, 5.0 / 3.0, 0.4446 / delta, n=384)
    assert mode.growth_rate / (0.5 / delta) == pytest.approx(0.1897, rel=1e-3)
    assert abs(mode.phase_speed) < 1e-6  # symmetric layer: the mode does not travel


def _mcnally(y, a1, a2, L=0.025):
    am = 0.5 * (a1 - a2)
    y = np.mod(y, 1.0)
    return np.select([y < 0.25, y < 0.5, y < 0.75],
                     [a1 - am * np.exp((y - 0.25) / L), a2 + am * np.exp((0.25 - y) / L),
                      a2 + am * np.exp((y - 0.75) / L)], a1 - am * np.exp((0.75 - y) / L))


def test_mcnally_rate_converged_and_bounded():
    """McNally et al. (2012) eq. 1 at k = 4 pi: 2.832 at n = 256 and 384 (to 1e-4), below the sharp incompressible
    interface's k dU sqrt(rho1 rho2) / (rho1 + rho2) = 5.92, travelling towards the dense layer's velocity."""
    rates = []
    for n in (256, 384):
        mode = linear_growth_rate(lambda y: _mcnally(y, 1.0, 2.0), lambda y: _mcnally(y, 0.5, -0.5), 2.5, 5.0 / 3.0,
                                  4 * np.pi, n=n)
        rates.append(mode.growth_rate)
        assert -0.167 < mode.phase_speed < 0.0  # between the density-weighted mean velocity and the mean
    assert rates[1] == pytest.approx(rates[0], rel=1e-4)
    assert rates[1] == pytest.approx(2.832, abs=2e-3)
    assert rates[1] < 4 * np.pi * np.sqrt(2.0) / 3.0


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError, match="positive"):
        linear_growth_rate(lambda y: -np.ones_like(y), lambda y: np.zeros_like(y), 1.0, 5 / 3, 1.0, n=16)
    with pytest.raises(ValueError, match="no resolved growing mode"):  # no shear: stable
        linear_growth_rate(lambda y: np.ones_like(y), lambda y: np.zeros_like(y), 1.0, 5 / 3, 4 * np.pi, n=32)
