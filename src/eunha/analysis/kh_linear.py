"""Linear theory of the Kelvin-Helmholtz instability of smooth, periodic shear layers (compressible, inviscid).

The reference growth rate for the McNally et al. (2012) set-up, whose smoothed profiles (their eq. 1) have no
closed-form dispersion relation.  Equilibrium: density rho0(y), x-velocity U(y), uniform pressure P0, v_y = 0, in
a domain periodic in y with period 1 (box units).  A perturbation q(y) exp(i (k x - omega t)) of the compressible
Euler equations obeys (rho' decouples: it is advected and does not act back at uniform P0)::

    omega u = k U u - i U' v + k p / rho0
    omega v = k U v - i p_y / rho0
    omega p = k U p + gamma P0 k u - i gamma P0 v_y

an eigenvalue problem omega q = A q for q = (u, v, p), discretised here with Fourier collocation on n points
(spectral differentiation, periodic: both shear layers and their coupling are included).  The growth rate is
sigma = max Im(omega) over the modes that the grid resolves (the eigenvector's Fourier amplitudes in the top third
of wavenumbers below ``resolved_tol`` of the total); the mode amplitude of a run grows as exp(sigma t) once the seed
has projected onto this mode (McNally's M is linear in the perturbation).

Validated (tests/unit/test_kh_linear.py) against Michalke (1964): a tanh shear layer U = (dU/2) tanh(y/delta) of
uniform density in the incompressible limit has the largest growth rate 0.1897 dU/(2 delta) at k delta = 0.4446;
and, for the compressible terms, against the sound waves of a uniform gas at rest, omega = c sqrt(k^2 + (2 pi m)^2).

Units: y in box units (period 1), k in radians per box length, U and sqrt(P0/rho0) in any velocity unit; sigma
and omega in the inverse time unit that goes with them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["LinearMode", "fourier_derivative_matrix", "linear_growth_rate", "linear_operator"]


@dataclass(frozen=True)
class LinearMode:
    """The fastest-growing resolved mode: ``growth_rate`` = Im(omega), ``phase_speed`` = Re(omega) / k,
    ``y`` the collocation points and ``u, v, p`` its eigenfunctions (complex, normalised to max |v| = 1)."""

    growth_rate: float
    phase_speed: float
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    p: np.ndarray


def fourier_derivative_matrix(n: int, period: float = 1.0) -> np.ndarray:
    """First-derivative Fourier collocation matrix on n equispaced points of [0, period) (n even; Trefethen 2000,
    Spectral Methods in MATLAB, ch. 3): D[j, l] = (pi / period) (-1)^(j - l) cot(pi (j - l) / n), D[j, j] = 0."""
    if n % 2 or n < 4:
        raise ValueError(f"n must be even and >= 4, got {n}")
    d = np.arange(n)[:, None] - np.arange(n)[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        D = (np.pi / period) * np.where(d == 0, 0.0, (-1.0) ** d / np.tan(np.pi * d / n))
    return np.where(d == 0, 0.0, D)


def _spectral_tail(f: np.ndarray) -> float:
    """Fraction of |FFT(f)|^2 in the top third of the resolved wavenumbers."""
    a = np.abs(np.fft.fft(f)) ** 2
    n = f.size
    kk = np.abs(np.fft.fftfreq(n) * n)
    tot = a.sum()
    return float(a[kk > n / 3].sum() / tot) if tot > 0 else 0.0


def linear_operator(rho: Callable, U: Callable, P0: float, gamma: float, k: float, n: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(y, A): the collocation points and the (3n, 3n) matrix of ``omega q = A q`` for q = (u, v, p) at the points
    (module docstring)."""
    y = np.arange(n) / n
    r = np.asarray(rho(y), dtype=np.float64)
    Uy = np.asarray(U(y), dtype=np.float64)
    if np.any(r <= 0) or not np.all(np.isfinite(r)) or not np.all(np.isfinite(Uy)):
        raise ValueError("rho must be positive and finite, U finite")
    D = fourier_derivative_matrix(n)
    dU = D @ Uy
    Z = np.zeros((n, n))
    I = np.eye(n)
    kU = np.diag(k * Uy)
    A = np.block([
        [kU, np.diag(-1j * dU), np.diag(k / r)],
        [Z, kU, -1j * D / r[:, None]],
        [gamma * P0 * k * I, -1j * gamma * P0 * D, kU],
    ])
    return y, A


def linear_growth_rate(rho: Callable, U: Callable, P0: float, gamma: float, k: float, n: int = 512,
                       resolved_tol: float = 1e-3) -> LinearMode:
    """The fastest-growing resolved linear mode of wavenumber ``k`` (module docstring).

    ``rho(y)``, ``U(y)``: vectorised callables, periodic with period 1; ``P0`` the uniform pressure; ``n`` the
    number of collocation points (even).  Raises ValueError if no growing mode is resolved.
    """
    y, A = linear_operator(rho, U, P0, gamma, k, n)
    w, V = np.linalg.eig(A)
    floor = 1e-9 * np.max(np.abs(w))  # round-off: a stable operator's real eigenvalues come out with |Im| ~ 1e-13
    for idx in np.argsort(-w.imag):
        if w[idx].imag <= floor:
            break
        u, v, p = V[:n, idx], V[n:2 * n, idx], V[2 * n:, idx]
        if max(_spectral_tail(u), _spectral_tail(v), _spectral_tail(p)) < resolved_tol:
            s = v[np.argmax(np.abs(v))]
            return LinearMode(float(w[idx].imag), float(w[idx].real / k), y, u / s, v / s, p / s)
    raise ValueError(f"no resolved growing mode at k = {k} with n = {n}")
