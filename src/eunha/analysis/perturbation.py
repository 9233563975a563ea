"""Eulerian perturbation theory of one realisation on a mesh: the density to third order.

Used to check the growth of the lowest-k modes of a cosmological box (examples/cosmo_dm) beyond linear theory.
The fundamental mode of a 64 Mpc/h box has ``Delta^2 ~ 0.3`` at z = 0, so its power departs from
``D1^2`` at the few-per-cent level through mode coupling; this module computes that departure for the
*same initial field* the run started from, independently of the N-body code.

Standard perturbation theory (SPT; Goroff et al. 1986, Jain & Bertschinger 1994, Bernardeau et al. 2002
eqs. 43-44) with the Einstein-de Sitter time dependence ``delta_n ∝ D1^n`` (the Lambda-CDM kernels differ
from it by < 1% of the correction)::

    delta_n(k) = sum_{m=1}^{n-1} [(2n+1) A(theta_m, delta_{n-m}) + 2 B(theta_m, theta_{n-m})] / ((2n+3)(n-1))
    theta_n(k) = sum_{m=1}^{n-1} [3 A(theta_m, delta_{n-m}) + 2n B(theta_m, theta_{n-m})] / ((2n+3)(n-1))

with ``theta = -div v / (a H f)`` (``theta_1 = delta_1``) and the mode-coupling convolutions

    A(X, Y)(k) = sum_{k1+k2=k} alpha(k1, k2) X(k1) Y(k2),   alpha = (k . k1) / k1^2
    B(X, Y)(k) = sum_{k1+k2=k} beta(k1, k2) X(k1) Y(k2),    beta = k^2 (k1 . k2) / (2 k1^2 k2^2)

evaluated as products in real space: ``A(X, Y) = div(Y grad lapinv X)`` and
``B(X, Y) = lap(grad lapinv X . grad lapinv Y) / 2`` (``lapinv`` the inverse Laplacian).  The linear field
has modes ``|n_i| < N/2`` on an ``N^3`` mesh; the products are formed on a ``2N`` mesh, on which
``delta_2`` is exact (modes up to ``N - 2`` per component) and the aliasing of the third-order products only
reaches modes with some ``|n_i| >= N/2 + 3`` - the low-k modes used here are exact.

Power of one realisation to fourth order in the linear amplitude, ``D = D1(a)`` (``D1(1) = 1``)::

    P(k, a) = D^2 P11 + D^3 P12 + D^4 (P22 + P13) + O(D^5)
    P11 = V |delta_1|^2,  P12 = 2 V Re(delta_1^* delta_2),  P22 = V |delta_2|^2,  P13 = 2 V Re(delta_1^* delta_3)

(``delta_k = DFT / n^3``).  ``P12`` changes sign with the phases of the initial field and cancels in the mean
of a phase-flipped pair (Angulo & Pontzen 2016); ``P22 + P13`` is the one-loop correction of that pair.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft

from .power_spectrum import bin_modes

__all__ = ["embed_modes", "spt_density_fields", "spt_power_terms", "binned_spt_power", "spt_growth_error"]


def _k_vectors(m: int, box: float):
    kf = 2.0 * math.pi / box
    kx = kf * np.fft.fftfreq(m, d=1.0 / m)
    kz = kf * np.arange(m // 2 + 1, dtype=np.float64)
    return kx[:, None, None], kx[None, :, None], kz[None, None, :]


def embed_modes(field_k: np.ndarray, m: int) -> np.ndarray:
    """Put the rfftn coefficients of an ``n^3`` mesh into the rfftn layout of an ``m^3`` mesh (``m >= n``).

    Coefficients keep their integer wave vector; the normalisation (``delta_k = DFT / n^3``) is the
    caller's.  The Nyquist planes of the small mesh must be zero (they are in eunha's ICs).
    """
    n = field_k.shape[0]
    if field_k.shape != (n, n, n // 2 + 1):
        raise ValueError(f"field_k must have the rfftn shape of an n^3 mesh, got {field_k.shape}")
    if m < n:
        raise ValueError("the target mesh must not be smaller")
    freq = np.fft.fftfreq(n, d=1.0 / n).astype(np.int64)
    idx = freq % m
    out = np.zeros((m, m, m // 2 + 1), dtype=np.complex128)
    out[np.ix_(idx, idx, np.arange(n // 2 + 1))] = field_k
    return out


class _Mesh:
    """FFT helpers on the ``m^3`` product mesh (``delta_k = rfftn(delta) / m^3``)."""

    def __init__(self, m: int, box: float, workers: int | None):
        self.m, self.box, self.workers = m, box, workers
        self.kx, self.ky, self.kz = _k_vectors(m, box)
        k2 = self.kx**2 + self.ky**2 + self.kz**2
        k2[0, 0, 0] = 1.0
        self.inv_k2 = 1.0 / k2
        self.inv_k2[0, 0, 0] = 0.0
        self.k2 = k2
        self.k2[0, 0, 0] = 0.0
        self.norm = float(m) ** 3

    def to_real(self, fk):
        return scipy.fft.irfftn(fk * self.norm, s=(self.m,) * 3, workers=self.workers)

    def to_k(self, f):
        return scipy.fft.rfftn(f, workers=self.workers) / self.norm

    def grad_lapinv(self, fk):
        """Real-space ``grad lapinv X``: ``-i k X / k^2``."""
        c = -1j * fk * self.inv_k2
        return [self.to_real(c * kk) for kk in (self.kx, self.ky, self.kz)]

    def alpha_term(self, u_x, y_real):
        """``A(X, Y)_k = i k . FT[Y grad lapinv X]``."""
        out = np.zeros((self.m, self.m, self.m // 2 + 1), dtype=np.complex128)
        for comp, kk in zip(u_x, (self.kx, self.ky, self.kz)):
            out += 1j * kk * self.to_k(y_real * comp)
        return out

    def beta_term(self, u_x, u_y):
        """``B(X, Y)_k = -k^2 FT[grad lapinv X . grad lapinv Y] / 2``."""
        dot = u_x[0] * u_y[0] + u_x[1] * u_y[1] + u_x[2] * u_y[2]
        return -0.5 * self.k2 * self.to_k(dot)


def spt_density_fields(delta1_k: np.ndarray, box: float, order: int = 3, workers: int | None = None):
    """SPT density orders ``delta_1 .. delta_order`` of one linear field (module docstring).

    Parameters
    ----------
    delta1_k
        rfftn coefficients ``DFT(delta_1) / n^3`` of the linear density at ``D1 = 1`` on an ``n^3`` mesh
        (``V |delta_k|^2`` estimates ``P``), zero at ``k = 0`` and on the Nyquist planes.
    box
        Box side (any length unit).
    order
        Highest order (2 or 3).

    Returns
    -------
    list of numpy.ndarray
        ``[delta_1, ..., delta_order]`` as rfftn coefficients (same normalisation) on the ``2n^3`` mesh.
    """
    if order not in (2, 3):
        raise ValueError("order must be 2 or 3")
    n = delta1_k.shape[0]
    m = 2 * n
    mesh = _Mesh(m, float(box), workers)
    d1 = embed_modes(delta1_k, m)
    d1[0, 0, 0] = 0.0
    deltas = {1: d1}
    thetas = {1: d1}
    real_d = {1: mesh.to_real(d1)}
    grads = {1: mesh.grad_lapinv(d1)}  # of theta_n
    for nn in range(2, order + 1):
        dn = np.zeros_like(d1)
        tn = np.zeros_like(d1)
        for mm in range(1, nn):
            a_term = mesh.alpha_term(grads[mm], real_d[nn - mm])
            b_term = mesh.beta_term(grads[mm], grads[nn - mm])
            dn += (2 * nn + 1) * a_term + 2.0 * b_term
            tn += 3.0 * a_term + 2.0 * nn * b_term
        denom = float((2 * nn + 3) * (nn - 1))
        dn /= denom
        tn /= denom
        dn[0, 0, 0] = 0.0
        tn[0, 0, 0] = 0.0
        deltas[nn], thetas[nn] = dn, tn
        if nn < order:
            real_d[nn] = mesh.to_real(dn)
            grads[nn] = mesh.grad_lapinv(tn)
    return [deltas[i] for i in range(1, order + 1)]


def spt_power_terms(fields, box: float) -> dict[str, np.ndarray]:
    """Per-mode ``P11, P12, P22, P13`` (module docstring) on the rfftn layout of the fields' mesh."""
    V = float(box) ** 3
    d1, d2, d3 = fields
    return {
        "P11": V * (d1.real**2 + d1.imag**2),
        "P12": 2.0 * V * (d1.conj() * d2).real,
        "P22": V * (d2.real**2 + d2.imag**2),
        "P13": 2.0 * V * (d1.conj() * d3).real,
    }


def binned_spt_power(delta1_k: np.ndarray, box: float, workers: int | None = None,
                     k_edges=None) -> dict[str, np.ndarray]:
    """``P11, P12, P22, P13`` in the linear ``k_f`` bins of :func:`eunha.analysis.power_spectrum.bin_modes`.

    The bins are those of a power spectrum measured on a ``2n`` mesh (as :mod:`eunha.analysis.cosmo_check`
    does), or ``k_edges`` (:func:`~eunha.analysis.power_spectrum.bin_modes`; e.g. common bins for boxes of
    different size).  Returns ``k`` and the four terms (each ``P`` at ``D1 = 1``).
    """
    fields = spt_density_fields(delta1_k, box, order=3, workers=workers)
    terms = spt_power_terms(fields, box)
    out = {}
    for name, values in terms.items():
        b = bin_modes(values, box, k_edges=k_edges)
        out[name] = b["value"]
        out["k"] = b["k"]
    return out


def spt_growth_error(terms: dict, d1: float, d1_init: float, p12_weight: float = 1.0) -> np.ndarray:
    """Predicted ``sqrt(P(a) / P(a_init)) / (D1(a) / D1(a_init)) - 1`` per bin from the SPT terms.

    ``p12_weight``: 1 for the run of ``terms``' field, -1 for its phase-flipped partner (``delta_1 -> -delta_1``
    flips ``P12`` only), 0 for the mean of the pair.  The initial power is taken to the same order.
    """

    def power(d):
        return d * d * terms["P11"] + p12_weight * d**3 * terms["P12"] + d**4 * (terms["P22"] + terms["P13"])

    return np.sqrt(power(d1) / power(d1_init)) / (d1 / d1_init) - 1.0
