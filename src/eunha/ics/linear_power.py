r"""Linear power spectra, CDM/baryon transfer ratios and the recombination temperature (CAMB wrapper).

Everything here is in ``h``-scaled cosmological units: ``k`` in h/Mpc and ``P`` in (Mpc/h)^3, with the
continuum convention ``<delta(k) delta*(k')> = (2 pi)^3 P(k) delta_D(k - k')`` (the one of
:mod:`eunha.analysis.power_spectrum`).  Conversion to a run's internal units is done by the caller
(:mod:`eunha.ics.cosmological`).

What is tabulated (:class:`LinearPower`)
----------------------------------------
* ``P_m(k)``: the total-matter linear power spectrum at ``z = 0``, normalised so that the rms of the
  linear density in top-hat spheres of radius 8 Mpc/h is ``sigma8``;
* ``r_cdm(k) = T_cdm / T_m`` and ``r_b(k) = T_b / T_m`` at the starting redshift ``z_init``, with
  ``T_m = (Omega_cdm T_cdm + Omega_b T_b) / Omega_m`` the mass-weighted mean (signed ratios, so that
  ``delta_s = r_s delta_m`` keeps the relative sign of the two species).

The initial-condition generator uses the *back-scaled* spectra (the standard choice for N-body ICs whose
particles are then integrated with the code's own growth factor ``D1``)::

    P_s(k, a_init) = P_m(k, z = 0) [D1(a_init) / D1(1)]^2 r_s(k)^2,      s = cdm, baryon,

i.e. the total-matter amplitude is that of ``z = 0`` scaled back with the code's ``D1`` (matter +
Lambda, no radiation unless ``Omega_r``), and only the *shape* difference between CDM and baryons at
``z_init`` comes from CAMB.

CAMB set-up (:func:`camb_linear_power`)
---------------------------------------
``H0 = 100 h``, ``ombh2 = Omega_b h^2``, ``omch2 = (Omega_m - Omega_b) h^2``, ``omk = 1 - Omega_m -
Omega_lambda - Omega_r`` (CAMB then puts its own photons and massless neutrinos into the budget, so its
dark-energy density differs from ``Omega_lambda`` by ``~1e-4``), no massive neutrinos (``mnu = 0``, so
``Omega_m`` is CDM + baryons as in :class:`eunha.cosmology.Cosmology`), helium fraction ``Y_He = 1 - X``
with ``X = 0.76`` (:data:`HYDROGEN_MASS_FRACTION`), ``T_CMB = 2.7255`` K, ``n_s``, and ``A_s`` rescaled
by ``(sigma8 / sigma8_CAMB)^2`` after one run with ``A_s = 2e-9`` (transfer functions do not depend on
``A_s``).  Only transfer functions are computed (no C_l), with CAMB's default accuracy, up to a ``kmax``
rounded up to a power of two (at least :data:`MIN_KMAX_H` so that CAMB's own ``sigma8`` integral
converges).  Results are cached in-process (:func:`camb_linear_power` and :func:`recombination_state` are
memoised on their arguments).  Beyond the tabulated range ``P`` is extrapolated as a power law in ``k``
with the slope of the last two points; the ratios are held at their end values.

The gas temperature at ``z_init`` comes from CAMB's recombination history (Recfast, Seager, Sasselov &
Scott 1999, as in the paper's section 6.5): ``T_b`` and ``x_e = n_e / n_H`` from
``CAMBdata.get_background_redshift_evolution``.  For this module's default WMAP-5 cosmology (the paper's)
``T_b(z = 150) = 311.9 K`` (the CMB has 411.5 K there: the gas has started to decouple) and
``x_e = 2.9e-4``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

__all__ = [
    "HYDROGEN_MASS_FRACTION",
    "MIN_KMAX_H",
    "T_CMB_K",
    "LinearPower",
    "camb_linear_power",
    "linear_power_from_file",
    "mean_molecular_weight",
    "recombination_state",
    "sigma_tophat",
]

logger = logging.getLogger(__name__)

#: Primordial hydrogen mass fraction X (helium Y = 1 - X), as fixed for this project.
HYDROGEN_MASS_FRACTION = 0.76
#: CMB temperature today [K] (Fixsen 2009), CAMB's default.
T_CMB_K = 2.7255
#: Smallest CAMB kmax [h/Mpc]: CAMB's sigma8 integral is converged to < 1e-4 there.
MIN_KMAX_H = 8.0
#: Reference A_s of the first CAMB run (rescaled to sigma8 afterwards; P is linear in A_s).
_AS_REFERENCE = 2.0e-9
#: Fine log-k points per decade of the sigma8 integral over a tabulated spectrum.
_SIGMA_POINTS_PER_DECADE = 400


def sigma_tophat(k, pk, radius: float = 8.0) -> float:
    r"""rms linear density in a top-hat sphere: ``sigma^2(R) = int dk k^2 P(k) W^2(kR) / (2 pi^2)``.

    ``W(x) = 3 (sin x - x cos x) / x^3``.  ``k`` [h/Mpc] and ``pk`` [(Mpc/h)^3] are a table (increasing
    ``k``); the integral runs over its range on a fine logarithmic grid (``P`` interpolated log-log).
    """
    k = np.asarray(k, dtype=np.float64)
    pk = np.asarray(pk, dtype=np.float64)
    if k.ndim != 1 or k.shape != pk.shape or k.size < 4 or np.any(np.diff(k) <= 0) or np.any(pk <= 0):
        raise ValueError("sigma_tophat needs an increasing k table and positive P of equal length (>= 4)")
    lk = np.log(k)
    n = max(64, int(_SIGMA_POINTS_PER_DECADE * (lk[-1] - lk[0]) / math.log(10.0)))
    x = np.linspace(lk[0], lk[-1], n)
    spl = CubicSpline(lk, np.log(pk))
    kk = np.exp(x)
    y = kk * radius
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(y < 1e-3, 1.0 - y * y / 10.0, 3.0 * (np.sin(y) - y * np.cos(y)) / y**3)
    integrand = kk**3 * np.exp(spl(x)) * w * w / (2.0 * math.pi**2)  # d/dlnk
    return float(math.sqrt(np.trapezoid(integrand, x)))


@dataclass(frozen=True)
class LinearPower:
    """A tabulated linear spectrum: ``P_m(k, z = 0)`` (sigma8-normalised) and the species ratios.

    Attributes
    ----------
    k : ``k`` [h/Mpc], increasing.
    p_matter0 : total-matter ``P_m(k, z = 0)`` [(Mpc/h)^3].
    ratio_cdm, ratio_baryon : ``T_cdm / T_m`` and ``T_b / T_m`` (signed) at the initial redshift.
    z_init : redshift of the ratios (``None`` for a file table, whose ratios are those of ``z = 0``).
    source : ``"camb"`` or the table's path.
    As : primordial amplitude giving ``sigma8`` (CAMB only; ``nan`` for a table).
    """

    k: np.ndarray
    p_matter0: np.ndarray
    ratio_cdm: np.ndarray
    ratio_baryon: np.ndarray
    z_init: float | None
    source: str
    As: float = float("nan")

    def _spline(self):
        lk = np.log(self.k)
        return lk, CubicSpline(lk, np.log(self.p_matter0))

    def p_matter(self, k_h) -> np.ndarray:
        """``P_m(k, z = 0)`` [(Mpc/h)^3] at ``k`` [h/Mpc] (power-law extrapolation outside the table)."""
        k_h = np.asarray(k_h, dtype=np.float64)
        if np.any(k_h <= 0):
            raise ValueError("k must be positive")
        lk, spl = self._spline()
        x = np.log(k_h)
        out = np.empty_like(x)
        inside = (x >= lk[0]) & (x <= lk[-1])
        out[inside] = spl(x[inside])
        lp = np.log(self.p_matter0)
        lo = x < lk[0]
        if np.any(lo):
            s = (lp[1] - lp[0]) / (lk[1] - lk[0])
            out[lo] = lp[0] + s * (x[lo] - lk[0])
        hi = x > lk[-1]
        if np.any(hi):
            s = (lp[-1] - lp[-2]) / (lk[-1] - lk[-2])
            out[hi] = lp[-1] + s * (x[hi] - lk[-1])
        return np.exp(out)

    def ratio(self, species: str, k_h) -> np.ndarray:
        """``T_s / T_m`` at ``k`` [h/Mpc] for ``species`` ``"cdm"``, ``"baryon"`` or ``"matter"`` (= 1)."""
        k_h = np.asarray(k_h, dtype=np.float64)
        if species == "matter":
            return np.ones_like(k_h)
        table = {"cdm": self.ratio_cdm, "baryon": self.ratio_baryon}.get(species)
        if table is None:
            raise ValueError(f"species must be 'cdm', 'baryon' or 'matter', got {species!r}")
        return np.interp(np.log(np.maximum(k_h, 1e-300)), np.log(self.k), table)

    def p_species0(self, species: str, k_h) -> np.ndarray:
        """Back-scaled ``P_m(k, 0) r_s(k)^2`` [(Mpc/h)^3]: multiply by ``(D1(a)/D1(1))^2`` for ``a``."""
        return self.p_matter(k_h) * self.ratio(species, k_h) ** 2

    def sigma8(self) -> float:
        """Top-hat ``sigma8`` of ``P_m(k, 0)`` over the table's range (:func:`sigma_tophat`)."""
        return sigma_tophat(self.k, self.p_matter0, 8.0)


def _readonly(a) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


def _import_camb():
    try:
        import camb
    except ImportError:
        raise ValueError("the camb package is needed for CAMB spectra and the Recfast temperature "
                         "(pip install camb), or use power_spectrum: file and gas_temperature_K") from None
    return camb


def _camb_params(Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, As):
    camb = _import_camb()

    pars = camb.CAMBparams()
    pars.set_cosmology(
        H0=100.0 * h,
        ombh2=Omega_b * h * h,
        omch2=(Omega_m - Omega_b) * h * h,
        omk=1.0 - Omega_m - Omega_lambda - Omega_r,
        mnu=0.0,
        num_massive_neutrinos=0,
        YHe=1.0 - HYDROGEN_MASS_FRACTION,
        TCMB=T_CMB_K,
    )
    pars.InitPower.set_params(As=As, ns=n_s)
    pars.WantCls = False
    return pars


def _cosmo_key(cosmo) -> tuple:
    sigma8 = cosmo.sigma8 if cosmo.sigma8 is not None else 0.8
    n_s = cosmo.n_s if cosmo.n_s is not None else 0.96
    return (float(cosmo.Omega_m), float(cosmo.Omega_b), float(cosmo.Omega_lambda), float(cosmo.Omega_r),
            float(cosmo.h), float(n_s), float(sigma8))


def _kmax_bucket(kmax_h: float) -> float:
    """``kmax`` rounded up to a power of two, at least :data:`MIN_KMAX_H` (so nearby calls share a cache)."""
    k = max(float(kmax_h), MIN_KMAX_H)
    return float(2.0 ** math.ceil(math.log2(k)))


def camb_linear_power(cosmo, z_init: float, kmax_h: float) -> LinearPower:
    """Total-matter ``P(k, z = 0)`` normalised to ``cosmo.sigma8`` and the CDM/baryon ratios at ``z_init``.

    Parameters
    ----------
    cosmo
        :class:`eunha.cosmology.Cosmology` (``Omega_m``, ``Omega_b``, ``Omega_lambda``, ``Omega_r``,
        ``h``, ``n_s``, ``sigma8``; ``None`` for the last two means 0.96 and 0.8).
    z_init
        Redshift of the transfer ratios (the start of the run).
    kmax_h
        Largest ``k`` [h/Mpc] needed (rounded up to a power of two, at least :data:`MIN_KMAX_H`).

    Returns
    -------
    LinearPower
        Cached: repeated calls with the same cosmology, ``z_init`` and ``kmax`` bucket do not rerun CAMB.
    """
    if not z_init >= 0.0:
        raise ValueError(f"z_init must be >= 0, got {z_init}")
    if not cosmo.Omega_b > 0.0:
        raise ValueError("CAMB needs Omega_b > 0 (its recombination fails without baryons); for a baryon-free "
                         "spectrum use power_spectrum: file")
    return _camb_linear_power_cached(_cosmo_key(cosmo), round(float(z_init), 10), _kmax_bucket(kmax_h))


@lru_cache(maxsize=16)
def _camb_linear_power_cached(key: tuple, z_init: float, kmax_h: float) -> LinearPower:
    camb = _import_camb()
    from camb import model

    Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, sigma8 = key
    zs = [z_init, 0.0] if z_init > 0.0 else [0.0]
    try:
        pars = _camb_params(Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, _AS_REFERENCE)
        pars.set_matter_power(redshifts=zs, kmax=kmax_h * h, nonlinear=False, silent=True)
        pars.NonLinear = model.NonLinear_none
        res = camb.get_results(pars)
    except camb.CAMBError as exc:
        raise ValueError(f"CAMB failed for this cosmology: {exc}") from None
    s8_ref = float(res.get_sigma8_0())
    scale = (sigma8 / s8_ref) ** 2
    kh, z_out, pk = res.get_linear_matter_power_spectrum(var1="delta_tot", var2="delta_tot",
                                                          hubble_units=True, k_hunit=True)
    i0 = int(np.argmin(np.abs(np.asarray(z_out) - 0.0)))
    p0 = np.asarray(pk[i0], dtype=np.float64) * scale
    tr = res.get_matter_transfer_data()
    # CAMB stores the transfer redshifts in decreasing order
    z_tr = np.asarray(sorted(zs, reverse=True))
    iz = int(np.argmin(np.abs(z_tr - z_init)))
    k_tr = np.asarray(tr.transfer_data[model.Transfer_kh - 1, :, iz], dtype=np.float64)
    t_c = np.asarray(tr.transfer_data[model.Transfer_cdm - 1, :, iz], dtype=np.float64)
    t_b = np.asarray(tr.transfer_data[model.Transfer_b - 1, :, iz], dtype=np.float64)
    Omega_c = Omega_m - Omega_b
    t_m = (Omega_c * t_c + Omega_b * t_b) / Omega_m
    k = np.asarray(kh, dtype=np.float64)
    r_c = np.interp(np.log(k), np.log(k_tr), t_c / t_m)
    r_b = np.interp(np.log(k), np.log(k_tr), t_b / t_m)
    logger.info(
        "CAMB: sigma8 %.4f -> %.4f (A_s = %.4e), %d k from %.3g to %.3g h/Mpc, T_b/T_cdm at z=%g and "
        "k=1 h/Mpc: %.4f",
        s8_ref, sigma8, _AS_REFERENCE * scale, k.size, k[0], k[-1], z_init,
        float(np.interp(0.0, np.log(k), r_b / r_c)),
    )
    return LinearPower(k=_readonly(k), p_matter0=_readonly(p0), ratio_cdm=_readonly(r_c),
                       ratio_baryon=_readonly(r_b), z_init=z_init, source="camb", As=_AS_REFERENCE * scale)


def linear_power_from_file(path: str | Path, cosmo) -> LinearPower:
    """A table ``k [h/Mpc], P_cdm, P_baryon [(Mpc/h)^3]`` at ``z = 0`` (whitespace columns, ``#`` comments).

    The total matter ``P_m = [(Omega_cdm sqrt(P_cdm) + Omega_b sqrt(P_b)) / Omega_m]^2`` (the two species
    taken fully correlated, as in linear theory) is rescaled so that its top-hat ``sigma8`` over the table's
    range (:func:`sigma_tophat`) equals ``cosmo.sigma8``; the ratios are ``sqrt(P_s / P_m)`` (those of
    ``z = 0``: the table carries no ``z_init`` information).  With ``Omega_b = 0`` the baryon column is
    ignored.
    """
    path = Path(path)
    try:
        tab = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read the power-spectrum table ({exc})") from None
    if tab.shape[1] < 3 or tab.shape[0] < 4:
        raise ValueError(f"{path}: need >= 4 rows of 3 columns (k [h/Mpc], P_cdm, P_baryon), got {tab.shape}")
    k, pc, pb = (np.asarray(tab[:, i], dtype=np.float64) for i in range(3))
    if not np.all(np.isfinite(tab[:, :3])) or np.any(k <= 0) or np.any(np.diff(k) <= 0):
        raise ValueError(f"{path}: k must be positive, finite and strictly increasing")
    if np.any(pc <= 0) or (cosmo.Omega_b > 0 and np.any(pb <= 0)):
        raise ValueError(f"{path}: the power spectra must be positive")
    fb = cosmo.Omega_b / cosmo.Omega_m
    amp_m = (1.0 - fb) * np.sqrt(pc) + fb * np.sqrt(np.maximum(pb, 0.0))
    pm = amp_m**2
    sigma8 = cosmo.sigma8 if cosmo.sigma8 is not None else 0.8
    s8 = sigma_tophat(k, pm, 8.0)
    scale = (sigma8 / s8) ** 2
    logger.info("power-spectrum table %s: %d rows, sigma8 %.4f -> %.4f", path, k.size, s8, sigma8)
    return LinearPower(k=_readonly(k), p_matter0=_readonly(pm * scale), ratio_cdm=_readonly(np.sqrt(pc) / amp_m),
                       ratio_baryon=_readonly(np.sqrt(np.maximum(pb, 0.0)) / amp_m), z_init=None,
                       source=str(path))


def recombination_state(cosmo, z: float) -> tuple[float, float]:
    """Gas temperature ``T_b`` [K] and ionisation ``x_e = n_e / n_H`` at redshift ``z`` from CAMB (Recfast).

    Only the background and thermal history are computed (``camb.get_background``); cached.
    """
    if not z >= 0.0:
        raise ValueError(f"z must be >= 0, got {z}")
    if not cosmo.Omega_b > 0.0:
        raise ValueError("the Recfast temperature needs Omega_b > 0")
    return _recombination_cached(_cosmo_key(cosmo), round(float(z), 10))


@lru_cache(maxsize=16)
def _recombination_cached(key: tuple, z: float) -> tuple[float, float]:
    camb = _import_camb()

    Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, _ = key
    try:
        pars = _camb_params(Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, _AS_REFERENCE)
        res = camb.get_background(pars)
    except camb.CAMBError as exc:
        raise ValueError(f"CAMB (Recfast) failed for this cosmology: {exc}") from None
    ev = res.get_background_redshift_evolution(np.array([z]), ["T_b", "x_e"], format="dict")
    t_b, x_e = float(ev["T_b"][0]), float(ev["x_e"][0])
    logger.info("Recfast (CAMB): T_b = %.2f K, x_e = %.3e at z = %g (T_CMB = %.2f K)", t_b, x_e, z,
                T_CMB_K * (1.0 + z))
    return t_b, x_e


def mean_molecular_weight(x_e: float, X: float = HYDROGEN_MASS_FRACTION) -> float:
    """``mu = 1 / (X (1 + x_e) + Y / 4)`` with ``x_e = n_e / n_H`` (helium's electrons included in x_e).

    Particles per hydrogen mass: ``n_H + n_He + n_e = (X + Y/4 + X x_e) rho / m_p``; neutral primordial gas
    (``x_e = 0``) has ``mu = 1.2195`` for ``X = 0.76``.
    """
    if x_e < 0:
        raise ValueError(f"x_e must be >= 0, got {x_e}")
    return 1.0 / (X * (1.0 + x_e) + (1.0 - X) / 4.0)


def camb_halofit_power(cosmo, z: float, k_h: np.ndarray, halofit_version: str = "takahashi") -> np.ndarray:
    """CAMB's non-linear matter power spectrum (halofit) at redshift ``z`` for ``k_h`` [h/Mpc], in (Mpc/h)^3.

    Same CAMB set-up as :func:`camb_linear_power` (``A_s`` normalised to ``cosmo.sigma8``); halofit version
    ``takahashi`` (Takahashi et al. 2012, the revised Smith et al. 2003 fit) unless told otherwise.  Used to
    check the z = 0 power spectrum of a dark-matter run (examples/cosmo_dm).
    """
    camb = _import_camb()
    from camb import model

    k_h = np.asarray(k_h, dtype=np.float64)
    lin = camb_linear_power(cosmo, 0.0, float(np.max(k_h)) * 2.0)
    Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, _ = _cosmo_key(cosmo)
    pars = _camb_params(Omega_m, Omega_b, Omega_lambda, Omega_r, h, n_s, lin.As)
    pars.set_matter_power(redshifts=[float(z)], kmax=float(np.max(k_h)) * 2.0 * h, nonlinear=True, silent=True)
    pars.NonLinear = model.NonLinear_pk
    pars.NonLinearModel.set_params(halofit_version=halofit_version)
    try:
        res = camb.get_results(pars)
    except camb.CAMBError as exc:
        raise ValueError(f"CAMB failed for this cosmology: {exc}") from None
    kh, _, pk = res.get_nonlinear_matter_power_spectrum(var1="delta_tot", var2="delta_tot", hubble_units=True,
                                                        k_hunit=True)
    return np.exp(np.interp(np.log(k_h), np.log(kh), np.log(np.asarray(pk[0], dtype=np.float64))))
