"""An isolated disc galaxy in equilibrium: exponential stellar and gas discs in fixed external potentials.

The model of the paper's section 6.4, after Hernquist (1993, ApJS 86, 389), built the way MakeDisk-era codes
build it.  All quantities are in internal units (the caller converts); the disc lies in the x-y plane about the
origin, rotating counter-clockwise seen from +z.

Surface densities (eq. 2.1 of Hernquist 1993, both discs with the same scale length ``R_d``), truncated at
``R_max`` with the mass inside kept::

    Sigma(R) = M / (2 pi R_d^2 f(R_max / R_d)) exp(-R / R_d),     f(x) = 1 - (1 + x) exp(-x)

Stars: ``rho_*(R, z) = Sigma_*(R) / (2 z_0) sech^2(z / z_0)`` (the isothermal sheet).

Rotation curve (:func:`circular_velocity_sq`): ``v_c^2 = R dPhi/dR`` in the mid-plane, the discs' own part from
the potential of the thick stellar layer and the thin gas layer by their Hankel transforms (:func:`_disc_vc_sq`),
plus the external potentials' ``-R a_R``.  The razor-thin formula (Freeman 1970) would overestimate the discs'
``v_c^2`` by 12% at R = 2 kpc, 8.5% at R_d and 3% at 3 R_d for the paper's z_0 / R_d = 0.09;
``tests/unit/test_disc_galaxy.py`` checks the thick-disc curve against direct summation over the realised
particles.

Epicyclic quantities: ``Omega^2 = v_c^2 / R^2``, ``kappa^2 = 2 Omega^2 (1 + dln v_c / dln R)``.

Stellar velocities (Hernquist 1993, section 2.2, the epicyclic approximation):

* ``sigma_z^2(R, z)`` from the vertical Jeans equation in the total vertical field (stars, gas and external
  potentials; :func:`stellar_vertical_dispersion`): the isolated sheet's ``pi G Sigma_* z_0`` without gas and
  external potentials;
* ``sigma_R^2 ∝ exp(-R / R_d)``, normalised by Toomre's ``Q = sigma_R kappa / (3.36 G Sigma_*) = Q_ref`` at
  ``R_ref``;
* ``sigma_phi^2 = sigma_R^2 kappa^2 / (4 Omega^2)``;
* the mean rotation with asymmetric drift (Hernquist eq. 2.28 for ``rho sigma_R^2 ∝ exp(-2 R / R_d)``):
  ``<v_phi>^2 = v_c^2 + sigma_R^2 (1 - kappa^2 / (4 Omega^2) - 2 R / R_d)``, 0 where that is negative;
* Gaussian velocities about those means.

Gas (:func:`gas_vertical_structure`): isothermal at sound speed ``c_s`` in vertical hydrostatic equilibrium,
``c_s^2 dln rho_g / dz = -g_z``, with the discs' vertical field in the plane-parallel approximation
``g_z = 2 pi G [Sigma_* tanh(z / z_0) + Sigma_g(<|z|)]`` plus the external potentials' exact ``-a_z``;
iterated to a fixed point at every radius of a grid (the gas's self-gravity changes its own profile).  Without
stars and external potentials the solution is the self-gravitating isothermal sheet
``sech^2(z / z_g)``, ``z_g = c_s^2 / (pi G Sigma_g)`` (the unit test).  The gas rotates at
``v_phi^2 = v_c^2 + c_s^2 dln rho_g / dln R`` (its radial pressure gradient), 0 where that is negative.

Sampling: scrambled Halton points (``scipy.stats.qmc``) for every coordinate and velocity (normal deviates by
the inverse normal CDF): a quasi-random set fills the radial and vertical profiles with far less shot noise than
independent random numbers at the same N, so the disc starts closer to its smooth equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = [
    "DiscModel",
    "circular_velocity_sq",
    "disc_mass_fraction",
    "epicyclic",
    "gas_vertical_structure",
    "radial_grid",
    "realise_disc",
    "sample_exponential_radii",
    "stellar_kinematics",
    "stellar_vertical_dispersion",
    "vertical_grid",
]

#: Toomre's constant for a stellar disc (Q = sigma_R kappa / (3.36 G Sigma))
TOOMRE_STELLAR = 3.36


def disc_mass_fraction(x):
    """Mass fraction of an exponential disc inside ``x = R / R_d``: ``1 - (1 + x) exp(-x)``."""
    x = np.asarray(x, dtype=np.float64)
    return -np.expm1(-x) - x * np.exp(-x)


def sample_exponential_radii(u, r_d, r_max):
    """Radii of an exponential disc truncated at ``r_max`` from uniform deviates ``u`` in (0, 1): the inverse of
    ``f(R / R_d) / f(R_max / R_d)`` by bisection (60 halvings, to round-off)."""
    u = np.asarray(u, dtype=np.float64) * disc_mass_fraction(r_max / r_d)
    lo = np.zeros_like(u)
    hi = np.full_like(u, r_max / r_d)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = disc_mass_fraction(mid) < u
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi) * r_d


def _thin_disc_vc_sq(r, sigma0, r_d, G):
    """Freeman (1970): ``4 pi G Sigma_0 R_d y^2 [I0 K0 - I1 K1](y)``, y = R / (2 R_d), with the scaled Bessel
    functions (``I_n(y) K_n(y) = i_ne(y) k_ne(y)``) so that large y does not overflow."""
    from scipy.special import i0e, i1e, k0e, k1e

    y = np.maximum(np.asarray(r, dtype=np.float64), 1e-300) / (2.0 * r_d)
    return 4.0 * math.pi * G * sigma0 * r_d * y * y * (i0e(y) * k0e(y) - i1e(y) * k1e(y))


def sech2_vertical_transform(a):
    """``Z(a) = int sech^2(z / z_0) / (2 z_0) exp(-k |z|) dz`` for ``a = k z_0``: ``a/2 [psi(a/4 + 1/2) -
    psi(a/4)] - 1`` (from ``int_0^inf tanh(u) e^(-a u) du = [psi(a/4 + 1/2) - psi(a/4)]/2 - 1/a``); 1 at a = 0,
    ``1/a`` for large a."""
    from scipy.special import digamma

    a = np.asarray(a, dtype=np.float64)
    small = a < 1e-8
    safe = np.where(small, 1.0, a)
    return np.where(small, 1.0, 0.5 * safe * (digamma(0.25 * safe + 0.5) - digamma(0.25 * safe)) - 1.0)


#: wavenumbers of the Hankel integral of :func:`_disc_vc_sq`, in units of 1/R_d: 0 to K_MAX, N_K points
_K_MAX = 400.0
_N_K = 8001


def _disc_vc_sq(r, model):
    """Mid-plane ``v_c^2`` of both exponential discs with their thickness: the stars a sech^2 layer of z_0, the
    gas thin (its vertical profile is not separable and it is thinner than z_0 where its mass is), from the
    Hankel-transform potential of an axisymmetric layer (Binney & Tremaine 2008, section 2.6)::

        v_c^2(R) = 2 pi G R int_0^inf k J_1(k R) S(k) Z(k) dk,    S(k) = Sigma_0 R_d^2 / (1 + k^2 R_d^2)^(3/2)

    (S: the Hankel transform of Sigma_0 exp(-R / R_d); Z: :func:`sech2_vertical_transform`, 1 for the gas).
    Trapezoidal rule over k R_d in [0, 400] with 8001 points (the thin layer's integrand falls only as k^-2 J_1,
    so the range matters more than the spacing: 8001 points agree with 40001 to 1.4e-6); with Z = 1 it
    reproduces Freeman's closed form to 2e-4 for R >= 0.1 R_d (``tests/unit/test_disc_galaxy.py``)."""
    from scipy.special import j1

    r = np.atleast_1d(np.asarray(r, dtype=np.float64))
    rd = model.r_d
    k = np.linspace(0.0, _K_MAX / rd, _N_K)
    s_star = model.sigma0(model.m_star) * rd * rd / (1.0 + (k * rd) ** 2) ** 1.5
    s_gas = model.sigma0(model.m_gas) * rd * rd / (1.0 + (k * rd) ** 2) ** 1.5
    weight = k * (s_star * sech2_vertical_transform(k * model.z0) + s_gas)
    w = np.full(k.size, k[1] - k[0])
    w[0] = w[-1] = 0.5 * (k[1] - k[0])
    out = np.empty(r.size)
    for a in range(0, r.size, 64):  # (64, N_K) blocks bound the memory
        rr = r[a : a + 64]
        out[a : a + 64] = 2.0 * math.pi * model.G * rr * (j1(np.outer(rr, k)) @ (weight * w))
    return out


def _external_field(potentials, r, z, G):
    """(-a_R at (R, 0, 0), -a_z at (R, 0, z)) of the external potentials: arrays shaped like ``r`` and
    ``(len(r), len(z))``."""
    from ..gravity import external_accelerations

    r = np.asarray(r, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if not potentials:
        return np.zeros_like(r), np.zeros((r.size, z.size))
    p = np.zeros((r.size, 3))
    p[:, 0] = r
    g_r = -external_accelerations(p, potentials, G=G)[:, 0]
    rr, zz = np.meshgrid(r, z, indexing="ij")
    q = np.stack([rr.ravel(), np.zeros(rr.size), zz.ravel()], axis=1)
    g_z = -external_accelerations(q, potentials, G=G)[:, 2].reshape(rr.shape)
    return g_r, g_z


def _cumulative_z(f, z):
    """``int_0^z f dz'`` along the last axis of ``f`` (rows over radius) by the trapezoidal rule on the grid ``z``."""
    out = np.zeros_like(f)
    out[:, 1:] = np.cumsum(0.5 * (f[:, 1:] + f[:, :-1]) * np.diff(z)[None, :], axis=1)
    return out


@dataclass
class DiscModel:
    """The model's parameters in internal units.

    ``m_star``, ``m_gas``: disc masses; ``r_d``: scale length; ``z0``: stellar scale height (sech^2);
    ``r_max``: truncation radius; ``q_ref``, ``r_ref``: Toomre Q of the stars at radius r_ref; ``cs2``: the gas's
    isothermal sound speed squared (``k T / (mu m_H)``); ``potentials``: external potentials
    (:func:`eunha.gravity.make_external` entries); ``G``: Newton's constant."""

    m_star: float
    m_gas: float
    r_d: float
    z0: float
    r_max: float
    q_ref: float
    r_ref: float
    cs2: float
    potentials: list
    G: float

    def sigma0(self, mass):
        """Central surface density of a disc of ``mass`` (the truncated mass kept)."""
        return mass / (2.0 * math.pi * self.r_d**2 * float(disc_mass_fraction(self.r_max / self.r_d)))

    def surface_density(self, r, mass):
        return self.sigma0(mass) * np.exp(-np.asarray(r, dtype=np.float64) / self.r_d)

    @cached_property
    def rotation(self):
        """Cubic spline of ``ln v_c^2`` in ``ln R`` on 400 radii from 1e-3 R_d to R_max (the Hankel integral
        once, not per particle; interpolation error below 1e-7)."""
        from scipy.interpolate import CubicSpline

        r = np.geomspace(1e-3 * self.r_d, self.r_max, 400)
        disc = _disc_vc_sq(r, self)
        g_r, _ = _external_field(self.potentials, r, np.zeros(1), self.G)
        vc2 = disc + r * g_r
        if np.any(vc2 <= 0.0):
            raise ValueError(f"disc_galaxy: no circular orbit at R = {r[np.argmax(vc2 <= 0.0)]:.4g} (internal units): "
                             f"the net radial force points outwards")
        return CubicSpline(np.log(r), np.log(vc2))


def circular_velocity_sq(model: DiscModel, r):
    """``v_c^2(R)`` in the mid-plane: both discs (:func:`_disc_vc_sq`, with the stellar disc's thickness) plus
    the external potentials, interpolated in :attr:`DiscModel.rotation` (solid-body ``v_c^2 ∝ R^2`` inside
    its first radius)."""
    return epicyclic(model, r)[0]


def epicyclic(model: DiscModel, r):
    """``(v_c^2, Omega^2, kappa^2)`` at radii ``r`` (> 0), with ``kappa^2 = 2 Omega^2 (1 + dln v_c / dln R)``
    and the logarithmic slope from the derivative of the spline :attr:`DiscModel.rotation`."""
    spline = model.rotation
    r = np.asarray(r, dtype=np.float64)
    x0, x1 = spline.x[0], spline.x[-1]
    lr = np.log(np.maximum(r, 1e-300))
    inside = lr < x0
    x = np.clip(lr, x0, x1)
    vc2 = np.exp(spline(x))
    slope = 0.5 * spline(x, 1)
    vc2 = np.where(inside, vc2 * np.exp(2.0 * (lr - x0)), vc2)
    slope = np.where(inside, 1.0, slope)
    with np.errstate(divide="ignore", invalid="ignore"):
        omega2 = vc2 / (r * r)
    kappa2 = 2.0 * omega2 * (1.0 + slope)
    return vc2, omega2, kappa2


def stellar_kinematics(model: DiscModel, r):
    """``(mean v_phi, sigma_R, sigma_phi)`` of the stars at radii ``r`` (Hernquist 1993, section 2.2; sigma_z:
    :func:`stellar_vertical_dispersion`).

    Raises ``ValueError`` naming the radius where the model has no epicyclic equilibrium: ``kappa^2 <= 0``
    (a rotation curve falling faster than Keplerian), or a radial dispersion above the circular velocity
    beyond one scale length (the disc too heavy for its halo at the asked Q)."""
    r = np.asarray(r, dtype=np.float64)
    vc2, omega2, kappa2 = epicyclic(model, r)
    bad = np.flatnonzero(~(kappa2 > 0.0))
    if bad.size:
        raise ValueError(
            f"disc_galaxy: kappa^2 = {kappa2[bad[0]]:.4g} <= 0 at R = {r[bad[0]]:.4g} (internal units): the rotation "
            f"curve falls faster than Keplerian there and the epicyclic approximation has no solution; check the "
            f"external potentials and the disc masses")
    _, _, k2_ref = epicyclic(model, np.array([model.r_ref]))
    s_ref = float(model.surface_density(model.r_ref, model.m_star))
    sigma_r_ref = model.q_ref * TOOMRE_STELLAR * model.G * s_ref / math.sqrt(float(k2_ref[0]))
    sigma_r2 = sigma_r_ref**2 * np.exp(-(r - model.r_ref) / model.r_d)
    ratio = kappa2 / (4.0 * omega2)
    sigma_phi2 = sigma_r2 * ratio
    vphi2 = vc2 + sigma_r2 * (1.0 - ratio - 2.0 * r / model.r_d)
    hot = np.flatnonzero((r >= model.r_d) & ((sigma_r2 >= vc2) | (vphi2 < 0.0)))
    if hot.size:
        i = hot[0]
        raise ValueError(
            f"disc_galaxy: the disc is too heavy for its halo: Toomre Q = {model.q_ref:g} at R = {model.r_ref:.4g} "
            f"needs a radial dispersion of {math.sqrt(sigma_r2[i]):.4g} at R = {r[i]:.4g} against a circular velocity "
            f"of {math.sqrt(max(vc2[i], 0.0)):.4g} (internal units): the disc would not be supported by rotation. "
            f"Lower the disc masses or Q, or deepen the external potentials")
    return np.sqrt(np.maximum(vphi2, 0.0)), np.sqrt(sigma_r2), np.sqrt(sigma_phi2)


def gas_vertical_structure(model: DiscModel, r, z, *, tol=1e-10, max_iter=500):
    """Isothermal gas in vertical hydrostatic equilibrium at radii ``r`` on the height grid ``z`` (ascending,
    ``z[0] = 0``): returns ``rho_g`` with shape ``(len(r), len(z))``, normalised so that ``2 int_0^zmax rho_g dz
    = Sigma_g(R)`` (trapezoidal rule on the grid).

    Fixed-point iteration of ``rho_g = rho_0 exp(-psi / c_s^2)``, ``psi(z) = int_0^z g_z dz'`` with the
    plane-parallel disc field and the external potentials' exact ``-a_z`` (module docstring), with damping 1/2,
    until the largest relative change of ``rho_g(z = 0)`` is below ``tol``.  Raises ``ValueError`` if it does
    not converge."""
    r = np.asarray(r, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if z[0] != 0.0 or np.any(np.diff(z) <= 0.0):
        raise ValueError("gas_vertical_structure: z must start at 0 and increase")
    G = model.G
    sig_s = model.surface_density(r, model.m_star)[:, None]
    sig_g = model.surface_density(r, model.m_gas)
    _, g_ext = _external_field(model.potentials, r, z, G)
    star_term = 2.0 * math.pi * G * sig_s * np.tanh(z[None, :] / model.z0)

    def cumtrapz(f):
        return _cumulative_z(f, z)

    def normalise(rho):
        col = 2.0 * cumtrapz(rho)[:, -1]
        return rho * (sig_g / np.where(col > 0.0, col, 1.0))[:, None]

    rho = normalise(np.cosh(z[None, :] / model.z0) ** -2.0 * np.ones((r.size, 1)))
    for _ in range(max_iter):
        g = star_term + 2.0 * math.pi * G * 2.0 * cumtrapz(rho) + g_ext
        psi = cumtrapz(g)
        new = normalise(np.exp(-(psi - psi[:, :1]) / model.cs2))
        change = np.max(np.abs(new[:, 0] - rho[:, 0]) / np.maximum(new[:, 0], 1e-300))
        rho = 0.5 * (rho + new)
        if change < tol:
            return normalise(rho)
    raise ValueError(f"disc_galaxy: the gas's vertical equilibrium did not converge in {max_iter} iterations "
                     f"(last relative change {change:.3g})")


def stellar_vertical_dispersion(model: DiscModel, r, z, rho_gas):
    """``sigma_z^2(R, z)`` of the stars from the vertical Jeans equation in the total vertical field,
    ``sigma_z^2(z) = int_z^inf rho_*(z') g_z(z') dz' / rho_*(z)``, ``rho_* ∝ sech^2(z / z_0)``, on the grid of
    :func:`gas_vertical_structure` (``rho_gas`` its result on ``r`` x ``z``).  ``g_z`` holds the stellar layer
    (``2 pi G Sigma_* tanh(z / z_0)``), the gas column and the external potentials: without the last two it is
    the isolated sheet's ``pi G Sigma_* z_0`` at every height; the bulge's field raises it severalfold in the
    inner kiloparsecs (an isolated-sheet dispersion there lets the layer collapse within 10 Myr)."""
    r = np.asarray(r, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    G = model.G
    col = 2.0 * _cumulative_z(rho_gas, z)
    _, g_ext = _external_field(model.potentials, r, z, G)
    sig_s = model.surface_density(r, model.m_star)[:, None]
    g = 2.0 * math.pi * G * (sig_s * np.tanh(z[None, :] / model.z0) + col) + g_ext
    prof = np.cosh(z / model.z0) ** -2.0
    f = prof[None, :] * g
    upper = _cumulative_z(f[:, ::-1], -z[::-1])[:, ::-1]  # int_z^zmax, summed from the top (no cancellation)
    return upper / prof[None, :]


def _deviates(n, dim, seed, sampling):
    """``(n, dim)`` uniform deviates in the open interval (0, 1): scrambled Halton points or independent random
    numbers."""
    if n == 0:
        return np.zeros((0, dim))
    if sampling == "quasi_random":
        from scipy.stats import qmc

        u = qmc.Halton(d=dim, scramble=True, seed=np.random.default_rng(seed)).random(n)
    else:
        u = np.random.default_rng(seed).random((n, dim))
    return np.clip(u, 1e-12, 1.0 - 1e-12)


def _cylindrical_to_cartesian(r, phi, z, v_r, v_phi, v_z):
    c, s = np.cos(phi), np.sin(phi)
    pos = np.stack([r * c, r * s, z], axis=1)
    vel = np.stack([v_r * c - v_phi * s, v_r * s + v_phi * c, v_z], axis=1)
    return pos, vel


def vertical_grid(model: DiscModel, n=400):
    """The height grid of the gas's vertical structure: 0, then logarithmic from 1e-3 z_0 to R_max."""
    return np.concatenate([[0.0], np.geomspace(1e-3 * model.z0, model.r_max, n - 1)])


def radial_grid(model: DiscModel, n=160):
    """The radii of the gas's vertical structure: logarithmic from 1e-3 R_d to R_max."""
    return np.geomspace(1e-3 * model.r_d, model.r_max, n)


def realise_disc(model: DiscModel, n_star: int, n_gas: int, seed: int, sampling: str = "quasi_random"):
    """Particles of the model: ``{"stars": (pos, vel), "gas": (pos, vel)}`` (``(n, 3)`` arrays each; the centre
    of mass and its velocity are *not* removed here).

    Stars: R from the truncated exponential, z = z_0 artanh(2u - 1), phi uniform, Gaussian velocities with the
    radial and azimuthal dispersions and the mean rotation of :func:`stellar_kinematics` and the vertical
    dispersion of :func:`stellar_vertical_dispersion` at the star's (R, z).  Gas: R as the stars, |z| from the
    cumulative vertical profile of :func:`gas_vertical_structure` (interpolated between the grid's radii and
    heights), rotating at ``sqrt(v_c^2 + c_s^2 dln rho_g / dln R)`` (0 where negative) with no dispersion."""
    from scipy.interpolate import RegularGridInterpolator
    from scipy.special import ndtri

    out = {}
    rg = radial_grid(model)
    zg = vertical_grid(model)
    rho = gas_vertical_structure(model, rg, zg)
    sigma_z2 = stellar_vertical_dispersion(model, rg, zg, rho)
    u = _deviates(n_star, 6, seed, sampling)
    r = sample_exponential_radii(u[:, 0], model.r_d, model.r_max)
    phi = 2.0 * math.pi * u[:, 1]
    z = model.z0 * np.arctanh(2.0 * u[:, 2] - 1.0)
    vphi, s_r, s_phi = stellar_kinematics(model, r)
    jeans = RegularGridInterpolator((np.log(rg), zg), sigma_z2, bounds_error=False, fill_value=None)
    s_z = np.sqrt(np.maximum(jeans(np.stack([np.log(np.clip(r, rg[0], rg[-1])), np.minimum(np.abs(z), zg[-1])],
                                            axis=1)), 0.0))
    out["stars"] = _cylindrical_to_cartesian(r, phi, z, s_r * ndtri(u[:, 3]), vphi + s_phi * ndtri(u[:, 4]),
                                             s_z * ndtri(u[:, 5]))
    # the whole disc's kinematics also on a grid: the validity checks of stellar_kinematics for every radius
    # (not only where particles happened to fall)
    stellar_kinematics(model, rg)

    u = _deviates(n_gas, 3, seed + 1, sampling)
    r = sample_exponential_radii(u[:, 0], model.r_d, model.r_max)
    phi = 2.0 * math.pi * u[:, 1]
    cum = _cumulative_z(rho, zg)
    cum /= cum[:, -1:]
    s = 2.0 * u[:, 2] - 1.0
    a = np.abs(s)
    lr = np.log(np.clip(r, rg[0], rg[-1]))
    k = np.clip(np.searchsorted(np.log(rg), lr) - 1, 0, rg.size - 2)
    w = (lr - np.log(rg[k])) / (np.log(rg[k + 1]) - np.log(rg[k]))
    zabs = np.empty(n_gas)
    for row in np.unique(k):  # one vectorised inversion per grid interval (at most len(rg) - 1 of them)
        sel = k == row
        z_lo = np.interp(a[sel], cum[row], zg)
        z_hi = np.interp(a[sel], cum[row + 1], zg)
        zabs[sel] = (1.0 - w[sel]) * z_lo + w[sel] * z_hi
    z = np.sign(s) * zabs
    lnrho = np.log(np.maximum(rho, 1e-300 * rho.max()))
    dlnrho = np.gradient(lnrho, np.log(rg), axis=0)
    slope = RegularGridInterpolator((np.log(rg), zg), dlnrho, bounds_error=False, fill_value=None)
    dl = slope(np.stack([lr, np.minimum(zabs, zg[-1])], axis=1))
    vc2 = circular_velocity_sq(model, r)
    v_gas = np.sqrt(np.maximum(vc2 + model.cs2 * dl, 0.0))
    zero = np.zeros(n_gas)
    out["gas"] = _cylindrical_to_cartesian(r, phi, z, zero, v_gas, zero)
    return out
