r"""Grackle-format CLOUDY heating and cooling tables (paper section 5.1): location, loading, interpolation,
ionisation state, cooling times and the numba kernels the cooling model calls per particle.

Tables
------
Two files of the Grackle project (Smith et al. 2017), found by :func:`find_table`:

* ``CloudyData_UVB=HM2012.h5``: gas exposed to the Haardt & Madau (2012) UV background.
  ``CoolingRates/{Primordial,Metals}/{Cooling,Heating}`` of shape (n_nH, n_z, n_T) on the grid of the
  attributes ``Parameter1`` (log10 n_H / cm^-3), ``Parameter2`` (redshift) and ``Temperature`` (K), and
  ``UVBRates`` (redshift ``z``; photo-ionisation rates ``Chemistry/k24`` (H I), ``k25`` (He II), ``k26``
  (He I) in s^-1, Grackle's reaction numbering, doc/source/Network.rst of grackle-project/grackle;
  photo-heating rates ``Photoheating/pi*``).
* ``CloudyData_noUVB.h5``: no radiation field, collisional ionisation equilibrium (CIE): (n_nH, n_T) tables
  ``Primordial/Cooling``, ``Metals/Cooling`` and the mean molecular weight ``Primordial/MMW``.  The file has
  no ``Heating`` datasets (Grackle reads ``Heating`` only with a UV background); a missing ``Heating`` is zero.

Rates are :math:`\Lambda / n_H^2` in erg cm^3 s^-1 (Grackle's convention): the energy lost per unit volume
and time is :math:`n_H^2 \Lambda_{\rm cool}`, the energy gained :math:`n_H^2 \Lambda_{\rm heat}`; both are
tabulated positive.  Metal rates are for solar metallicity and scale linearly with :math:`Z / Z_\odot`.

Interpolation (as Grackle, ``interpolators_g.F``): the tables are kept as :math:`\log_{10}` of the rates
(values <= 0, and the one NaN of the 2013 HM2012 file at ``Metals/Heating[0, 8, 157]``, become
``SMALL_LOG_VALUE = -99``, Grackle's floor; an interpolated value below 1e-90 is returned as 0), and
:math:`\log_{10}\Lambda` is interpolated linearly in :math:`\log_{10} n_H`, :math:`z` and
:math:`\log_{10} T` (trilinear for the UV table, bilinear for the no-UV table).  The UV
photo-ionisation rates are interpolated linearly in :math:`\ln k` against :math:`\ln(1+z)` (Grackle's
``update_UVbackground_rates.c``).

Redshift axis.  The last two redshifts of the UV table are both 14.849: the last plane is identical to the
no-UV table (checked: every rate equal, heating zero), so it is dropped and the 3D grid ends at its last
distinct redshift ``z_max`` = 14.849.  At ``z >= z_max`` "UV-exposed" gas uses the no-UV table, as Grackle does
(``cool1d_cloudy_g.F``: ``zr >= clPar2(dim-1)`` selects the last plane and switches heating off): there is no UV
background before reionisation anyway (``z_reionisation`` = 8.9 < z_max).

Off-table values.  The :class:`CoolingTables` methods raise :class:`CoolingTableRangeError` (a
:class:`CoolingTableError` and a ``ValueError``) naming the axis and the value, e.g. ``log n_H = 5.2 is above
the table's 4``, for n_H or T outside ``[nH_min, nH_max]``, ``[T_min, T_max]`` (10 K .. 1e9 K) and for
negative redshift; the caller clamps (the cooling model decides, e.g. a temperature floor at ``T_min``).  Any
redshift >= 0 is accepted (above ``z_max`` the no-UV table is used).  The numba kernels cannot raise per
particle: they clamp every axis of the table look-ups to the table's edges (constant continuation, no
extrapolation); only the analytic Compton term sees the unclamped T.

Additions to the tables (Grackle's tabulated mode, ``primordial_chemistry = 0``, ``cool1d_multi_g.F``):

* Compton cooling (heating below T_CMB) off the CMB,

  .. math:: n_H^2 \Lambda_C = \frac{4 \sigma_T a_{\rm rad} k_B T_{\rm CMB}^4}{m_e c} (T - T_{\rm CMB}) n_e,
     \qquad T_{\rm CMB} = 2.7255 (1+z)\,{\rm K},

  i.e. :math:`\Lambda_C = C_0 (1+z)^4 (T - T_{\rm CMB}) x_e / n_H` with :math:`x_e = n_e/n_H` and
  :math:`C_0 = 5.616\times10^{-36}` erg s^-1 K^-1 (Grackle: 5.65e-36 with T_CMB,0 = 2.73 K).  The tables do not
  contain it: at log n_H = -8, T = 1e7 K the tabulated primordial cooling is 1.44e-22 at z = 0 and 4.73e-22 at
  z = 7.91 (ratio 3.3, where CMB Compton would scale as (1+z)^4 = 6.3e3), while the CMB Compton term alone
  would be 6.7e-21 at z = 0, 47 times the tabulated total.  (The z-dependence that is there follows the UV
  background's intensity, 10 times higher at z = 2.16 than at z = 0: presumably Compton scattering off the
  background's own photons, part of CLOUDY's radiation field.)  So it is added, as Grackle does; it goes into
  ``cooling`` where T > T_CMB and into ``heating`` where T < T_CMB.
* The CMB temperature floor of the metal cooling (Grackle's ``cmb_temperature_floor``, default on): where
  :math:`\log_{10}(T / T_{\rm CMB}) < 2` the metal cooling at T_CMB is added as heating,
  :math:`\Lambda_{\rm heat} \mathrel{+}= (Z/Z_\odot) \Lambda_{\rm met}(T_{\rm CMB})`, so metal-line cooling
  vanishes at T = T_CMB.  Below the table (T_CMB < 10 K, i.e. z < 2.67) the rate at 10 K is used (Grackle
  extrapolates there).  The primordial tables get no floor (as in Grackle).

Ionisation state.  For shielded / pre-reionisation gas (the no-UV table) n_e/n_H comes from CLOUDY's ``MMW``
table.  CLOUDY's composition is n_He/n_H = y_t = 0.1 and ``MMW`` is the mean particle mass in atomic mass
units: :math:`\mu_t = M_t / (1 + y_t + x_e)` with :math:`M_t = 1.00794 + 0.1 \times 4.002602 = 1.408198`
(mass per H nucleus in u), so

.. math:: x_e = M_t / \mu_t - (1 + y_t),

clipped to :math:`[0, 1 + 2 y_t]`.  Check: the table's largest value, 1.280175 (T = 10 K), gives
x_e = -1.6e-6 (neutral: 1.408198 / 1.1 = 1.280180), its smallest, 0.612204 (hot gas), gives x_e = 1.2002
(fully ionised: 1.408198 / 2.3 = 0.612260).  For another composition it is rescaled to the same fraction of
full ionisation, :math:`x_e \to x_e (1 + 2y) / (1 + 2y_t)`.  For UV-exposed gas (the UV table, which in this
2013 release has no MMW) the electron abundance is the photo-ionisation equilibrium of H and He of Katz,
Weinberg & Hernquist (1996, ApJS 105, 19; section 3 and their Table 2 rates; written out in
:func:`kwh_ionisation_state`), with :math:`\Gamma_{\gamma H^0}` = k24, :math:`\Gamma_{\gamma He^0}` = k26,
:math:`\Gamma_{\gamma He^+}` = k25, solved for n_e to a relative 1e-10.  The molecular weight follows from x_e
in the simulation's convention (particle mass in units of m_H = the proton mass, Grackle's ``mass_h``):

.. math:: \mu = \frac{\rho}{m_H n} = \frac{1}{X (1 + y + x_e)}, \qquad
   y = \frac{n_{He}}{n_H} = \frac{1 - X}{4 X},

(metals are not counted: < 0.1 % at solar metallicity); neutral :math:`\mu = 1/(X(1+y))` = 1.2707, fully
ionised :math:`1/(X(2+3y))` = 0.6079 for X = 0.716.

Hydrogen mass fraction.  The CLOUDY runs assume n_He/n_H = 0.1, i.e. X = 1.00794 / 1.408198 = 0.716, and
the rates are per n_H^2; the initial conditions of a run may assume X = 0.76 (the value yt, pynbody and the
``none`` cooling model use for temperatures).  The cooling uses its own X, ``Cooling.hydrogen_mass_fraction``
(default 0.716, the tables' composition), consistently for n_H = X rho / m_H (:meth:`CoolingTables.
hydrogen_number_density`), for y = n_He/n_H and for mu; only the gas density is taken from the run, so the
rates are always used for the composition they were computed for.  The snapshot's ``ElectronAbundance``
written by a model using these tables is n_e/n_H of *that* composition (the model should store its X, e.g.
as the dataset's ``Hydrogen mass fraction`` attribute as the ``none`` model does), and readers must pair it
with that X to get temperatures: T = (gamma - 1) u mu m_H / k_B with mu = 1 / (X (1 + y + x_e)).

Kernels
-------
:meth:`CoolingTables.table_arrays` returns a tuple of C-contiguous float64 arrays (:data:`TABLE_ARRAYS` names
them, in order); the ``@njit`` functions :func:`net_du_dt`, :func:`cooling_rates_of`,
:func:`electron_abundance_of` and :func:`mu_of` take that tuple unpacked, followed by the particle's
scalars, and can be called from another njit function as ``net_du_dt(*arrays, log_nH, T, Z_ratio, z,
exposed, X)`` (numba unpacks a tuple in a call).  The six arrays (three grids, three packed tables) keep the
cost of passing them small (each array argument of a non-inlined njit call costs ~6 ns).  See
:func:`net_du_dt`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numba import njit

from ..constants import (
    BOLTZMANN_ERG_PER_K,
    ELECTRON_MASS_G,
    PROTON_MASS_G,
    RADIATION_CONSTANT_CGS,
    SPEED_OF_LIGHT_CM_PER_S,
    THOMSON_CROSS_SECTION_CM2,
)

__all__ = [
    "COMPTON_COEFFICIENT",
    "DEFAULT_HYDROGEN_MASS_FRACTION",
    "DEFAULT_SOLAR_METALLICITY",
    "FETCH_COMMAND",
    "NO_UVB_TABLE",
    "SHIELDING_THRESHOLD",
    "SMALL_LOG_VALUE",
    "TABLE_ARRAYS",
    "TABLE_QUANTITY_INDEX",
    "T_CMB0",
    "UVB_TABLE",
    "Z_REIONISATION",
    "CoolingTableError",
    "CoolingTableRangeError",
    "CoolingTables",
    "cooling_rates_of",
    "electron_abundance_of",
    "find_table",
    "kwh_ionisation_state",
    "mu_of",
    "net_du_dt",
    "search_directories",
    "user_data_dir",
    "uv_exposed",
]

#: file of the rates with the Haardt & Madau (2012) UV background
UVB_TABLE = "CloudyData_UVB=HM2012.h5"
#: file of the rates without a radiation field (collisional ionisation equilibrium)
NO_UVB_TABLE = "CloudyData_noUVB.h5"
#: the command that downloads the tables (named in the "not found" error)
FETCH_COMMAND = "eunha data fetch"
#: log10 of a rate <= 0 (Grackle's SMALL_LOG_VALUE in initialize_cloudy_data.c)
SMALL_LOG_VALUE = -99.0
#: X of the tables' composition (n_He/n_H = 0.1: 1.00794 / (1.00794 + 0.4002602))
DEFAULT_HYDROGEN_MASS_FRACTION = 0.716
#: solar metal mass fraction the metal rates are normalised to (Grackle's SolarMetalFractionByMass)
DEFAULT_SOLAR_METALLICITY = 0.01295
#: paper section 5.1: instantaneous reionisation redshift and self-shielding threshold n_H [cm^-3]
Z_REIONISATION = 8.9
SHIELDING_THRESHOLD = 0.014
#: CMB temperature today [K] (Fixsen 2009)
T_CMB0 = 2.7255
#: 4 sigma_T a_rad k_B T_CMB0^4 / (m_e c) [erg s^-1 K^-1]: n_H^2 Lambda_C = C0 (1+z)^4 (T - T_CMB) n_e
COMPTON_COEFFICIENT = (4.0 * THOMSON_CROSS_SECTION_CM2 * RADIATION_CONSTANT_CGS * T_CMB0**4 * BOLTZMANN_ERG_PER_K
                       / (ELECTRON_MASS_G * SPEED_OF_LIGHT_CM_PER_S))
#: CLOUDY's composition: n_He / n_H and the mass per H nucleus in atomic mass units
TABLE_HELIUM_RATIO = 0.1
TABLE_MASS_PER_H_AMU = 1.00794 + TABLE_HELIUM_RATIO * 4.002602
#: relative tolerance of the photo-ionisation equilibrium solve (on n_e)
KWH_TOLERANCE = 1e-10
#: interpolated log10 rates below this are zero (they involve a SMALL_LOG_VALUE corner: the table has a 0 there)
LOG_ZERO = -90.0
#: grid values are compared in log10 with this slack (round-off of log10 of the attributes)
_GRID_SLACK = 1e-9

#: the arrays of :meth:`CoolingTables.table_arrays`, in order
TABLE_ARRAYS = (
    "log_nH",     # (n_nH,) log10 n_H / cm^-3
    "redshift",   # (n_z,) redshifts of the UV table (distinct; ends at z_max)
    "log_T",      # (n_T,) log10 T / K
    "uvb_rates",  # (4, n_nH, n_z, n_T) log10 of the UV table's primordial cooling, heating, metal cooling, heating
    "cie_rates",  # (5, n_nH, n_T) the same of the no-UV table (heating SMALL_LOG_VALUE if absent), and n_e/n_H
    #               of the tables' composition from its MMW (linear, not log)
    "uvb_photo",  # (4, n_uvb) ln(1 + z) of UVBRates/z, ln k24 (H I), ln k26 (He I), ln k25 (He II) [s^-1]
)
#: first-axis indices of uvb_rates / cie_rates / uvb_photo
PRIM_COOL, PRIM_HEAT, METAL_COOL, METAL_HEAT, CIE_XE = 0, 1, 2, 3, 4
PHOTO_LOG1PZ, PHOTO_HI, PHOTO_HEI, PHOTO_HEII = 0, 1, 2, 3
#: quantity name (:meth:`CoolingTables.interpolate`) -> first-axis index of uvb_rates / cie_rates
TABLE_QUANTITY_INDEX = {"primordial_cooling": PRIM_COOL, "primordial_heating": PRIM_HEAT,
                        "metal_cooling": METAL_COOL, "metal_heating": METAL_HEAT}


class CoolingTableError(FileNotFoundError):
    """A cooling table is missing or malformed, or a value is off the table (one-line message)."""


class CoolingTableRangeError(CoolingTableError, ValueError):
    """A density, temperature or redshift outside the tables (names the axis and the value)."""


# --------------------------------------------------------------------------------------------- location


def user_data_dir() -> Path:
    """The user data directory: ``$XDG_DATA_HOME/eunha``, or ``~/.local/share/eunha`` (XDG base-directory spec:
    an unset, empty or relative ``XDG_DATA_HOME`` is ignored)."""
    xdg = os.environ.get("XDG_DATA_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg) / "eunha"
    return Path.home() / ".local" / "share" / "eunha"


def search_directories(tables_dir=None) -> list[tuple[Path, str]]:
    """Directories :func:`find_table` searches, in order, each with where it came from: ``tables_dir``
    (``Cooling.tables_dir``), ``$EUNHA_DATA_DIR``, the user data directory."""
    out = []
    if tables_dir not in (None, ""):
        out.append((Path(tables_dir).expanduser(), "Cooling.tables_dir or --tables-dir"))
    env = os.environ.get("EUNHA_DATA_DIR", "")
    if env:
        out.append((Path(env).expanduser(), "$EUNHA_DATA_DIR"))
    out.append((user_data_dir(), "user data directory"))
    return out


def find_table(name: str, tables_dir=None) -> Path:
    """Path of the table file ``name``, searched in ``tables_dir``, ``$EUNHA_DATA_DIR`` and :func:`user_data_dir`,
    in each directly and in its ``cooling/`` subdirectory (so one data tree with ``cooling/``, ``yields/`` and
    ``lifetimes/`` serves every model).

    Raises
    ------
    CoolingTableError
        (a FileNotFoundError) with one line naming the file, the directories searched and the command that
        fetches it.
    """
    dirs = search_directories(tables_dir)
    for d, _ in dirs:
        for p in (d / name, d / "cooling" / name):
            if p.is_file():
                return p
    where = "; ".join(f"{d} ({why})" for d, why in dirs)
    raise CoolingTableError(f"cooling table {name} not found in: {where}; download it with: {FETCH_COMMAND} "
                            f"(or {FETCH_COMMAND} --dest DIR and set Cooling.tables_dir or EUNHA_DATA_DIR to DIR)")


# --------------------------------------------------------------------------------------------- the rule


def uv_exposed(n_H, redshift, z_reionisation=Z_REIONISATION, shielding_threshold=SHIELDING_THRESHOLD):
    r"""The paper's rule (section 5.1): gas sees the UV background iff the universe is reionised and the gas is
    not self-shielded,

    .. math:: {\rm exposed} = (z \le z_{\rm re}) \wedge (n_H \le n_H^s),

    with ``shielding_threshold`` = None meaning no self-shielding.  Equalities fall on the exposed side: the box
    "is instantaneously full of UV photons" at z_re itself, and the background is blocked for n_H *above*
    n_H^s.  ``n_H`` [cm^-3] (array) and ``redshift`` broadcast; returns a bool array.
    """
    n_H = np.asarray(n_H, dtype=np.float64)
    z = np.asarray(redshift, dtype=np.float64)
    out = z <= z_reionisation
    if shielding_threshold is not None:
        out = out & (n_H <= shielding_threshold)
    return np.broadcast_to(out, np.broadcast_shapes(n_H.shape, z.shape)).copy()


# --------------------------------------------------------------------------------------------- kernels


@njit(cache=True)
def _locate(grid, x):
    """Cell index i and fraction f of x in the increasing ``grid``, clamped to the edges (first guess from the
    mean spacing, exact for the uniform n_H and T grids; a few steps on the redshift grid)."""
    n = grid.shape[0]
    if not x > grid[0]:  # also NaN
        return 0, 0.0
    if x >= grid[n - 1]:
        return n - 2, 1.0
    i = int((x - grid[0]) / (grid[n - 1] - grid[0]) * (n - 1))
    i = min(max(i, 0), n - 2)
    while i > 0 and x < grid[i]:
        i -= 1
    while i < n - 2 and x >= grid[i + 1]:
        i += 1
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


@njit(cache=True)
def _pow10(v):
    """10**v of an interpolated log10 rate; 0 below LOG_ZERO (a tabulated zero took part)."""
    return 10.0**v if v > LOG_ZERO else 0.0


@njit(cache=True)
def _bilinear(tab, q, i, fi, k, fk):
    """Bilinear interpolation of ``tab[q]`` (2D) in cell (i, k) at fractions (fi, fk)."""
    a = tab[q, i, k] * (1.0 - fk) + tab[q, i, k + 1] * fk
    b = tab[q, i + 1, k] * (1.0 - fk) + tab[q, i + 1, k + 1] * fk
    return a * (1.0 - fi) + b * fi


@njit(cache=True)
def _trilinear(tab, q, i, fi, j, fj, k, fk):
    """Trilinear interpolation of ``tab[q]`` (3D) in cell (i, j, k) at fractions (fi, fj, fk)."""
    c00 = tab[q, i, j, k] * (1.0 - fk) + tab[q, i, j, k + 1] * fk
    c01 = tab[q, i, j + 1, k] * (1.0 - fk) + tab[q, i, j + 1, k + 1] * fk
    c10 = tab[q, i + 1, j, k] * (1.0 - fk) + tab[q, i + 1, j, k + 1] * fk
    c11 = tab[q, i + 1, j + 1, k] * (1.0 - fk) + tab[q, i + 1, j + 1, k + 1] * fk
    c0 = c00 * (1.0 - fj) + c01 * fj
    c1 = c10 * (1.0 - fj) + c11 * fj
    return c0 * (1.0 - fi) + c1 * fi


@njit(cache=True)
def _kwh_coefficients(T):
    """KWH96 Table 2 rate coefficients at T [K]: recombination (alpha_H+, alpha_He+ + alpha_d, alpha_He++)
    and collisional ionisation (Gamma_eH0, Gamma_eHe0, Gamma_eHe+), all in cm^3 s^-1."""
    sq = math.sqrt(T)
    t3 = (T * 1e-3) ** -0.2
    t6 = 1.0 / (1.0 + (T * 1e-6) ** 0.7)
    col = sq / (1.0 + math.sqrt(T * 1e-5))
    a_hp = 8.4e-11 / sq * t3 * t6
    a_hep = 1.5e-10 * T**-0.6353 + 1.9e-3 * T**-1.5 * math.exp(-470000.0 / T) * (1.0 + 0.3 * math.exp(-94000.0 / T))
    a_hepp = 3.36e-10 / sq * t3 * t6
    g_h0 = 5.85e-11 * col * math.exp(-157809.1 / T)
    g_he0 = 2.38e-11 * col * math.exp(-285335.4 / T)
    g_hep = 5.68e-12 * col * math.exp(-631515.0 / T)
    return a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep


@njit(cache=True)
def _kwh_fractions(x, n_H, y, a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep, G_HI, G_HeI, G_HeII):
    """Abundances per H nucleus (x_HI, x_HII, x_HeI, x_HeII, x_HeIII) at n_e = x n_H (KWH96 section 3)."""
    ne = x * n_H
    x_h0 = a_hp / (a_hp + g_h0 + G_HI / ne)
    b = g_he0 + G_HeI / ne
    r2 = (g_hep + G_HeII / ne) / a_hepp
    d = b + a_hep + r2 * b
    return x_h0, 1.0 - x_h0, y * a_hep / d, y * b / d, y * r2 * b / d


@njit(cache=True)
def _kwh_xe(n_H, T, y, G_HI, G_HeI, G_HeII):
    """n_e/n_H of photo-ionisation equilibrium: the root of g(x) - x (g decreasing), Illinois in ln x."""
    a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep = _kwh_coefficients(T)
    xmax = 1.0 + 2.0 * y
    lo = math.log(1e-20)
    hi = math.log(xmax)
    f = _kwh_fractions(math.exp(lo), n_H, y, a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep, G_HI, G_HeI, G_HeII)
    g = f[1] + f[3] + 2.0 * f[4]
    flo = g - math.exp(lo)
    if flo <= 0.0:  # neutral to 1e-20: no radiation and T too low for collisions
        return max(g, 0.0)
    f = _kwh_fractions(xmax, n_H, y, a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep, G_HI, G_HeI, G_HeII)
    fhi = f[1] + f[3] + 2.0 * f[4] - xmax
    if fhi >= 0.0:
        return xmax
    side = 0
    c = hi
    for _ in range(200):
        c = (lo * fhi - hi * flo) / (fhi - flo)
        xc = math.exp(c)
        f = _kwh_fractions(xc, n_H, y, a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep, G_HI, G_HeI, G_HeII)
        fc = f[1] + f[3] + 2.0 * f[4] - xc
        if abs(fc) <= KWH_TOLERANCE * xc or hi - lo < KWH_TOLERANCE:
            break
        if fc > 0.0:
            lo, flo = c, fc
            if side == 1:
                fhi *= 0.5
            side = 1
        else:
            hi, fhi = c, fc
            if side == -1:
                flo *= 0.5
            side = -1
    return math.exp(c)


@njit(cache=True)
def _uvb_rates(photo, z):
    """Photo-ionisation rates Gamma_HI, Gamma_HeI, Gamma_HeII [s^-1] at z: ln k linear in ln(1+z), clamped."""
    j, f = _locate(photo[PHOTO_LOG1PZ], math.log(1.0 + z))
    g1 = math.exp(photo[PHOTO_HI, j] * (1.0 - f) + photo[PHOTO_HI, j + 1] * f)
    g2 = math.exp(photo[PHOTO_HEI, j] * (1.0 - f) + photo[PHOTO_HEI, j + 1] * f)
    g3 = math.exp(photo[PHOTO_HEII, j] * (1.0 - f) + photo[PHOTO_HEII, j + 1] * f)
    return g1, g2, g3


@njit(cache=True, inline="always")
def _xe_body(log_nH_grid, z_grid, log_T_grid, cie, photo, log_nH, T, z, exposed, X, i, fi, k, fk):
    """n_e/n_H at a located (n_H, T): KWH96 equilibrium with the UV rates, or the CIE table rescaled to X."""
    y = (1.0 - X) / (4.0 * X)
    if exposed and z < z_grid[z_grid.shape[0] - 1]:
        g1, g2, g3 = _uvb_rates(photo, z)
        lt = min(max(math.log10(T), log_T_grid[0]), log_T_grid[log_T_grid.shape[0] - 1])
        ln = min(max(log_nH, log_nH_grid[0]), log_nH_grid[log_nH_grid.shape[0] - 1])
        return _kwh_xe(10.0**ln, 10.0**lt, y, g1, g2, g3)
    return _bilinear(cie, CIE_XE, i, fi, k, fk) * (1.0 + 2.0 * y) / (1.0 + 2.0 * TABLE_HELIUM_RATIO)


@njit(cache=True, inline="always")
def _rates_body(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z, exposed, X):
    """(heating, cooling, x_e, n_H) of one particle (see :func:`cooling_rates_of`)."""
    lt = math.log10(T)
    i, fi = _locate(log_nH_grid, log_nH)
    k, fk = _locate(log_T_grid, lt)
    T_cmb = T_CMB0 * (1.0 + z)
    lt_cmb = math.log10(T_cmb)
    floor = Z_ratio > 0.0 and lt - lt_cmb < 2.0
    if exposed and z < z_grid[z_grid.shape[0] - 1]:
        j, fj = _locate(z_grid, z)
        cool = _pow10(_trilinear(uvb, PRIM_COOL, i, fi, j, fj, k, fk))
        heat = _pow10(_trilinear(uvb, PRIM_HEAT, i, fi, j, fj, k, fk))
        if Z_ratio > 0.0:
            cool += Z_ratio * _pow10(_trilinear(uvb, METAL_COOL, i, fi, j, fj, k, fk))
            heat += Z_ratio * _pow10(_trilinear(uvb, METAL_HEAT, i, fi, j, fj, k, fk))
        if floor:
            kc, fkc = _locate(log_T_grid, lt_cmb)
            heat += Z_ratio * _pow10(_trilinear(uvb, METAL_COOL, i, fi, j, fj, kc, fkc))
    else:
        cool = _pow10(_bilinear(cie, PRIM_COOL, i, fi, k, fk))
        heat = _pow10(_bilinear(cie, PRIM_HEAT, i, fi, k, fk))
        if Z_ratio > 0.0:
            cool += Z_ratio * _pow10(_bilinear(cie, METAL_COOL, i, fi, k, fk))
            heat += Z_ratio * _pow10(_bilinear(cie, METAL_HEAT, i, fi, k, fk))
        if floor:
            kc, fkc = _locate(log_T_grid, lt_cmb)
            heat += Z_ratio * _pow10(_bilinear(cie, METAL_COOL, i, fi, kc, fkc))
    xe = _xe_body(log_nH_grid, z_grid, log_T_grid, cie, photo, log_nH, T, z, exposed, X, i, fi, k, fk)
    n_H = 10.0 ** min(max(log_nH, log_nH_grid[0]), log_nH_grid[log_nH_grid.shape[0] - 1])
    compton = COMPTON_COEFFICIENT * (1.0 + z) ** 4 * (T - T_cmb) * xe / n_H
    if compton > 0.0:
        cool += compton
    else:
        heat -= compton
    return heat, cool, xe, n_H


@njit(cache=True)
def cooling_rates_of(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z, exposed, X):
    r"""(heating, cooling, x_e) of one particle: heating and cooling per n_H^2 [erg cm^3 s^-1] (tables
    + Compton + CMB floor of the metal cooling, see the module docstring and :meth:`CoolingTables.rates`) and
    n_e/n_H.  Arguments as :func:`net_du_dt`."""
    heat, cool, xe, _ = _rates_body(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z,
                                    exposed, X)
    return heat, cool, xe


@njit(cache=True)
def net_du_dt(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z, exposed, X):
    r"""Net radiative change of the specific internal energy of one gas particle [erg g^-1 s^-1] (physical cgs).

    .. math:: \frac{du}{dt} = \frac{n_H^2 (\Lambda_{\rm heat} - \Lambda_{\rm cool})}{\rho}
              = \frac{X n_H}{m_H} (\Lambda_{\rm heat} - \Lambda_{\rm cool}), \qquad n_H = X \rho / m_H,

    negative when the gas cools (the rates of :meth:`CoolingTables.rates`).

    Parameters
    ----------
    log_nH_grid, z_grid, log_T_grid, uvb, cie, photo : the six arrays of :meth:`CoolingTables.table_arrays`
        (:data:`TABLE_ARRAYS`), unpacked: ``net_du_dt(*arrays, log_nH, T, Z_ratio, z, exposed, X)``, which also
        works inside another njit function that received ``arrays`` (a tuple) as an argument.
    log_nH : float, log10 of the physical hydrogen number density [cm^-3] (:meth:`CoolingTables.
        hydrogen_number_density` of the physical density).
    T : float, temperature [K] (> 0).
    Z_ratio : float, metallicity in solar units Z / Z_sun (>= 0; Z_sun = ``CoolingTables.solar_metallicity``).
    z : float, redshift (>= 0; 0 in non-cosmological runs).
    exposed : bool, UV-exposed gas (:func:`uv_exposed`); at z >= z_max the no-UV table is used regardless.
    X : float, hydrogen mass fraction of the gas (``CoolingTables.hydrogen_mass_fraction``).

    Values off the table are clamped to its edges for the table look-ups and the ionisation state (no error,
    no extrapolation); the Compton term uses T itself.  The caller keeps n_H and T within the table if it
    cares.  Cost (measured): ~0.15 us for shielded gas, ~0.5-1 us for exposed gas (the
    photo-ionisation equilibrium for Compton's n_e, 5-15 iterations).
    """
    heat, cool, _, n_H = _rates_body(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z,
                                     exposed, X)
    return (heat - cool) * X * n_H / PROTON_MASS_G


@njit(cache=True)
def electron_abundance_of(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, z, exposed, X):
    """n_e / n_H of one particle (arguments as :func:`net_du_dt` without ``Z_ratio``): photo-ionisation
    equilibrium (KWH96) with the UV rates at z where ``exposed`` and z < z_max, else CLOUDY's CIE (MMW table),
    rescaled to the composition of X."""
    i, fi = _locate(log_nH_grid, log_nH)
    k, fk = _locate(log_T_grid, math.log10(T))
    return _xe_body(log_nH_grid, z_grid, log_T_grid, cie, photo, log_nH, T, z, exposed, X, i, fi, k, fk)


@njit(cache=True)
def mu_of(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, z, exposed, X):
    """Mean molecular weight mu = rho / (m_H n) = 1 / (X (1 + y + x_e)), y = (1 - X) / (4 X), of one particle
    (arguments as :func:`net_du_dt` without ``Z_ratio``)."""
    i, fi = _locate(log_nH_grid, log_nH)
    k, fk = _locate(log_T_grid, math.log10(T))
    xe = _xe_body(log_nH_grid, z_grid, log_T_grid, cie, photo, log_nH, T, z, exposed, X, i, fi, k, fk)
    return 1.0 / (X * (1.0 + (1.0 - X) / (4.0 * X) + xe))


@njit(cache=True)
def _rates_many(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, Z_ratio, z, exposed, X, heat, cool, xe):
    for p in range(log_nH.shape[0]):
        heat[p], cool[p], xe[p], _ = _rates_body(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH[p], T[p],
                                                 Z_ratio[p], z[p], exposed[p], X)


@njit(cache=True)
def _xe_many(log_nH_grid, z_grid, log_T_grid, uvb, cie, photo, log_nH, T, z, exposed, X, xe):
    for p in range(log_nH.shape[0]):
        i, fi = _locate(log_nH_grid, log_nH[p])
        k, fk = _locate(log_T_grid, math.log10(T[p]))
        xe[p] = _xe_body(log_nH_grid, z_grid, log_T_grid, cie, photo, log_nH[p], T[p], z[p], exposed[p], X,
                         i, fi, k, fk)


@njit(cache=True)
def _interp3_many(grid1, grid2, grid3, tab, q, x1, x2, x3, out):
    for p in range(x1.shape[0]):
        i, fi = _locate(grid1, x1[p])
        j, fj = _locate(grid2, x2[p])
        k, fk = _locate(grid3, x3[p])
        out[p] = _pow10(_trilinear(tab, q, i, fi, j, fj, k, fk))


@njit(cache=True)
def _interp2_many(grid1, grid3, tab, q, x1, x3, out, log):
    for p in range(x1.shape[0]):
        i, fi = _locate(grid1, x1[p])
        k, fk = _locate(grid3, x3[p])
        v = _bilinear(tab, q, i, fi, k, fk)
        out[p] = _pow10(v) if log else v


@njit(cache=True)
def _kwh_many(n_H, T, y, G_HI, G_HeI, G_HeII, out):
    for p in range(n_H.shape[0]):
        xe = _kwh_xe(n_H[p], T[p], y, G_HI[p], G_HeI[p], G_HeII[p])
        a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep = _kwh_coefficients(T[p])
        f = _kwh_fractions(max(xe, 1e-300), n_H[p], y, a_hp, a_hep, a_hepp, g_h0, g_he0, g_hep, G_HI[p], G_HeI[p],
                           G_HeII[p])
        out[p, 0] = xe
        for q in range(5):
            out[p, q + 1] = f[q]


def kwh_ionisation_state(n_H, T, gamma_HI=0.0, gamma_HeI=0.0, gamma_HeII=0.0,
                         hydrogen_mass_fraction=DEFAULT_HYDROGEN_MASS_FRACTION) -> dict[str, np.ndarray]:
    r"""Ionisation equilibrium of H and He with photo-ionisation (Katz, Weinberg & Hernquist 1996, section 3).

    With n_e = x_e n_H, y = n_He/n_H = (1 - X)/(4X) and the KWH96 Table 2 coefficients (recombination
    :math:`\alpha_{H^+}`, :math:`\alpha_{He^+} + \alpha_d`, :math:`\alpha_{He^{++}}`; collisional ionisation
    :math:`\Gamma_{eH^0}`, :math:`\Gamma_{eHe^0}`, :math:`\Gamma_{eHe^+}`, cm^3 s^-1) and the photo-ionisation
    rates :math:`\Gamma_{\gamma i}` [s^-1]:

    .. math::
        n_{H^0} &= n_H \alpha_{H^+} / (\alpha_{H^+} + \Gamma_{eH^0} + \Gamma_{\gamma H^0}/n_e),
        \qquad n_{H^+} = n_H - n_{H^0},\\
        n_{He^+} &= y n_H / \left[1 + (\alpha_{He^+} + \alpha_d)/(\Gamma_{eHe^0} + \Gamma_{\gamma He^0}/n_e)
                    + (\Gamma_{eHe^+} + \Gamma_{\gamma He^+}/n_e)/\alpha_{He^{++}}\right],\\
        n_{He^0} &= n_{He^+} (\alpha_{He^+} + \alpha_d)/(\Gamma_{eHe^0} + \Gamma_{\gamma He^0}/n_e),\qquad
        n_{He^{++}} = n_{He^+} (\Gamma_{eHe^+} + \Gamma_{\gamma He^+}/n_e)/\alpha_{He^{++}},\\
        n_e &= n_{H^+} + n_{He^+} + 2 n_{He^{++}},

    solved for n_e (the right side decreases with n_e, so the root is unique; Illinois false position in
    ln x_e, relative tolerance 1e-10).  Gammas = 0 give collisional ionisation equilibrium.

    Returns a dict of arrays: ``electron_abundance`` (n_e/n_H) and ``HI``, ``HII``, ``HeI``, ``HeII``,
    ``HeIII`` (number densities per H nucleus; He ones sum to y).
    """
    n_H, T, g1, g2, g3 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in
                                                (n_H, T, gamma_HI, gamma_HeI, gamma_HeII)))
    shape = n_H.shape
    out = np.empty((n_H.size, 6))
    y = (1.0 - hydrogen_mass_fraction) / (4.0 * hydrogen_mass_fraction)
    _kwh_many(*(np.array(v.ravel()) for v in (n_H, T)), y,
              *(np.array(v.ravel()) for v in (g1, g2, g3)), out)
    names = ("electron_abundance", "HI", "HII", "HeI", "HeII", "HeIII")
    return {n: out[:, q].reshape(shape) for q, n in enumerate(names)}


# --------------------------------------------------------------------------------------------- loading


def _log_rate(data):
    data = np.asarray(data, dtype=np.float64)
    out = np.full(data.shape, SMALL_LOG_VALUE)
    ok = data > 0  # False for NaN too
    out[ok] = np.log10(data[ok])
    return np.ascontiguousarray(out)


class _Reader:
    """Checked access to one HDF5 table file: every problem is a CoolingTableError naming file and dataset."""

    def __init__(self, path: Path):
        import h5py

        self.path = Path(path)
        try:
            self.f = h5py.File(self.path, "r")
        except OSError as exc:
            raise CoolingTableError(f"{self.path}: not a readable HDF5 cooling table ({exc})") from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()

    def dataset(self, name, shape=None, optional=False):
        import h5py

        obj = self.f.get(name)
        if obj is None or not isinstance(obj, h5py.Dataset):
            if optional:
                return None
            raise CoolingTableError(f"{self.path}: dataset {name} is missing")
        data = np.asarray(obj[()], dtype=np.float64)
        if shape is not None and data.shape != tuple(shape):
            raise CoolingTableError(f"{self.path}: dataset {name} has shape {data.shape}, expected {tuple(shape)}")
        return data

    def attr(self, name, attr):
        obj = self.f.get(name)
        if obj is None:
            raise CoolingTableError(f"{self.path}: dataset {name} is missing")
        if attr not in obj.attrs:
            raise CoolingTableError(f"{self.path}: dataset {name} has no attribute {attr}")
        a = np.asarray(obj.attrs[attr], dtype=np.float64).ravel()
        if a.size < 2 or not np.all(np.isfinite(a)):
            raise CoolingTableError(f"{self.path}: attribute {attr} of {name} is not a grid ({a.size} values)")
        return a

    def increasing(self, name, attr, values, allow_last_duplicate=False):
        d = np.diff(values)
        if allow_last_duplicate and d.size and d[-1] == 0:
            d = d[:-1]
        if not np.all(d > 0):
            raise CoolingTableError(f"{self.path}: attribute {attr} of {name} is not increasing")


_CACHE: dict = {}


class CoolingTables:
    r"""The CLOUDY tables in memory, with vectorised evaluation (numpy arrays in, arrays out; inputs broadcast).

    Build with :meth:`load`.  Attributes: ``uvb_path``, ``no_uvb_path``; ``hydrogen_mass_fraction`` (X),
    ``helium_ratio`` (y = (1-X)/(4X)), ``solar_metallicity``; the grids ``log_nH``, ``redshift`` (distinct
    redshifts of the UV table), ``log_T``; their limits ``nH_min``, ``nH_max`` [cm^-3], ``T_min``, ``T_max``
    [K], ``z_max`` (last redshift of the UV table: at z >= z_max exposed gas uses the no-UV table); the
    log10 rate arrays (float64, C-contiguous) as listed by :data:`TABLE_ARRAYS`.

    Arguments of the methods: ``n_H`` hydrogen number density [cm^-3] (physical), ``T`` [K], ``Z_over_Zsun``
    (Z / solar_metallicity, >= 0), ``redshift`` (>= 0), ``exposed`` (bool: UV-exposed, see :func:`uv_exposed`).
    """

    def __init__(self, uvb_path, no_uvb_path, hydrogen_mass_fraction=DEFAULT_HYDROGEN_MASS_FRACTION,
                 solar_metallicity=DEFAULT_SOLAR_METALLICITY):
        X = float(hydrogen_mass_fraction)
        if not 0.0 < X <= 1.0:
            raise ValueError(f"hydrogen_mass_fraction = {X} must be in (0, 1]")
        if not 0.0 < float(solar_metallicity) < 1.0:
            raise ValueError(f"solar_metallicity = {solar_metallicity} must be in (0, 1)")
        self.uvb_path = Path(uvb_path)
        self.no_uvb_path = Path(no_uvb_path)
        self.hydrogen_mass_fraction = X
        self.helium_ratio = (1.0 - X) / (4.0 * X)
        self.solar_metallicity = float(solar_metallicity)
        self._read_uvb()
        self._read_no_uvb()
        self.nH_min, self.nH_max = 10.0 ** self.log_nH[0], 10.0 ** self.log_nH[-1]
        self.T_min, self.T_max = 10.0 ** self.log_T[0], 10.0 ** self.log_T[-1]
        self.z_max = float(self.redshift[-1])
        self.uvb_rates = np.ascontiguousarray(np.stack([self.uvb_prim_cool, self.uvb_prim_heat, self.uvb_metal_cool,
                                                        self.uvb_metal_heat]))
        self.cie_rates = np.ascontiguousarray(np.stack([self.cie_prim_cool, self.cie_prim_heat, self.cie_metal_cool,
                                                        self.cie_metal_heat, self.cie_xe]))
        self.uvb_photo = np.ascontiguousarray(np.stack([self.uvb_log1pz, self.log_k24, self.log_k26, self.log_k25]))
        # the single-quantity attributes are views of the packed arrays the kernels take
        (self.uvb_prim_cool, self.uvb_prim_heat, self.uvb_metal_cool, self.uvb_metal_heat) = self.uvb_rates
        (self.cie_prim_cool, self.cie_prim_heat, self.cie_metal_cool, self.cie_metal_heat, self.cie_xe) = self.cie_rates
        (self.uvb_log1pz, self.log_k24, self.log_k26, self.log_k25) = self.uvb_photo
        self._arrays = tuple(np.ascontiguousarray(getattr(self, n), dtype=np.float64) for n in TABLE_ARRAYS)

    # -- reading

    def _read_uvb(self):
        with _Reader(self.uvb_path) as r:
            ref = "CoolingRates/Primordial/Cooling"
            log_nH = r.attr(ref, "Parameter1")
            z = r.attr(ref, "Parameter2")
            T = r.attr(ref, "Temperature")
            r.increasing(ref, "Parameter1", log_nH)
            r.increasing(ref, "Parameter2", z, allow_last_duplicate=True)
            r.increasing(ref, "Temperature", T)
            if T[0] <= 0:
                raise CoolingTableError(f"{r.path}: attribute Temperature of {ref} is not positive")
            shape = (log_nH.size, z.size, T.size)
            data = {}
            for grp in ("Primordial", "Metals"):
                for q in ("Cooling", "Heating"):
                    name = f"CoolingRates/{grp}/{q}"
                    for attr, ref_grid in (("Parameter1", log_nH), ("Parameter2", z), ("Temperature", T)):
                        if not np.array_equal(r.attr(name, attr), ref_grid):
                            raise CoolingTableError(f"{r.path}: attribute {attr} of {name} differs from {ref}'s")
                    data[grp, q] = r.dataset(name, shape)
            self.duplicate_last_redshift = bool(z[-1] == z[-2])
            keep = z.size - 1 if self.duplicate_last_redshift else z.size
            uz = r.dataset("UVBRates/z")
            if uz.ndim != 1 or uz.size < 2:
                raise CoolingTableError(f"{r.path}: dataset UVBRates/z is not a 1D grid")
            r.increasing("UVBRates/z", "values", uz)
            ks = {k: r.dataset(f"UVBRates/Chemistry/{k}", uz.shape) for k in ("k24", "k25", "k26")}
            for k, v in ks.items():
                if not np.all(np.isfinite(v)) or np.any(v < 0):
                    raise CoolingTableError(f"{r.path}: dataset UVBRates/Chemistry/{k} has negative or non-finite "
                                            f"values")
        self.log_nH = np.ascontiguousarray(log_nH)
        self.redshift = np.ascontiguousarray(z[:keep])
        self.log_T = np.ascontiguousarray(np.log10(T))
        self.uvb_prim_cool = _log_rate(data["Primordial", "Cooling"][:, :keep])
        self.uvb_prim_heat = _log_rate(data["Primordial", "Heating"][:, :keep])
        self.uvb_metal_cool = _log_rate(data["Metals", "Cooling"][:, :keep])
        self.uvb_metal_heat = _log_rate(data["Metals", "Heating"][:, :keep])
        self.uvb_redshift = np.ascontiguousarray(uz)
        self.uvb_log1pz = np.ascontiguousarray(np.log1p(uz))
        tiny = np.finfo(np.float64).tiny
        for k, v in ks.items():
            setattr(self, f"log_{k}", np.ascontiguousarray(np.log(np.maximum(v, tiny))))

    def _read_no_uvb(self):
        with _Reader(self.no_uvb_path) as r:
            ref = "CoolingRates/Primordial/Cooling"
            log_nH = r.attr(ref, "Parameter1")
            T = r.attr(ref, "Temperature")
            if not (np.array_equal(log_nH, self.log_nH) and np.allclose(np.log10(T), self.log_T, rtol=0,
                                                                         atol=_GRID_SLACK)):
                raise CoolingTableError(f"{r.path}: the (n_H, T) grid of {ref} differs from {self.uvb_path.name}'s")
            shape = (log_nH.size, T.size)
            pc = r.dataset(ref, shape)
            mc = r.dataset("CoolingRates/Metals/Cooling", shape)
            ph = r.dataset("CoolingRates/Primordial/Heating", shape, optional=True)
            mh = r.dataset("CoolingRates/Metals/Heating", shape, optional=True)
            mmw = r.dataset("CoolingRates/Primordial/MMW", shape)
            if not np.all(np.isfinite(mmw)) or np.any(mmw <= 0):
                raise CoolingTableError(f"{r.path}: dataset CoolingRates/Primordial/MMW has non-positive values")
        self.cie_prim_cool = _log_rate(pc)
        self.cie_metal_cool = _log_rate(mc)
        self.cie_prim_heat = _log_rate(ph if ph is not None else np.zeros(shape))
        self.cie_metal_heat = _log_rate(mh if mh is not None else np.zeros(shape))
        self.no_uvb_has_heating = ph is not None
        self.cie_mmw = np.ascontiguousarray(mmw)
        xe = TABLE_MASS_PER_H_AMU / mmw - (1.0 + TABLE_HELIUM_RATIO)
        self.cie_xe = np.ascontiguousarray(np.clip(xe, 0.0, 1.0 + 2.0 * TABLE_HELIUM_RATIO))

    @classmethod
    def load(cls, tables_dir=None, hydrogen_mass_fraction=DEFAULT_HYDROGEN_MASS_FRACTION,
             solar_metallicity=DEFAULT_SOLAR_METALLICITY) -> CoolingTables:
        """Find (:func:`find_table`) and read both tables; the result is cached per (files, their modification
        times, X, Z_sun), so repeated loads are free."""
        uvb = find_table(UVB_TABLE, tables_dir).resolve()
        no_uvb = find_table(NO_UVB_TABLE, tables_dir).resolve()
        key = (str(uvb), uvb.stat().st_mtime_ns, str(no_uvb), no_uvb.stat().st_mtime_ns,
               float(hydrogen_mass_fraction), float(solar_metallicity))
        if key not in _CACHE:
            _CACHE[key] = cls(uvb, no_uvb, hydrogen_mass_fraction, solar_metallicity)
        return _CACHE[key]

    def table_arrays(self) -> tuple:
        """The arrays the njit kernels take (:data:`TABLE_ARRAYS`, in that order; float64, C-contiguous)."""
        return self._arrays

    # -- helpers

    def hydrogen_number_density(self, rho_cgs):
        """n_H = X rho / m_H [cm^-3] of the physical gas density ``rho_cgs`` [g cm^-3] (m_H = proton mass)."""
        return self.hydrogen_mass_fraction * np.asarray(rho_cgs, dtype=np.float64) / PROTON_MASS_G

    def metallicity_ratio(self, Z):
        """Z / Z_sun of the metal mass fraction ``Z``."""
        return np.asarray(Z, dtype=np.float64) / self.solar_metallicity

    def uses_uvb_table(self, redshift, exposed):
        """Where the UV table is used: exposed gas below z_max (bool array); elsewhere the no-UV table."""
        z = np.asarray(redshift, dtype=np.float64)
        return np.asarray(exposed, dtype=bool) & (z < self.z_max)

    def table_name(self, redshift, exposed) -> str:
        """File name of the table a (scalar) point uses."""
        return self.uvb_path.name if bool(self.uses_uvb_table(redshift, exposed)) else self.no_uvb_path.name

    def _check(self, n_H=None, T=None, redshift=None, Z=None):
        names = f"{self.uvb_path.name}, {self.no_uvb_path.name}"

        def off(label, values, lo, hi, unit_hint):
            v = np.asarray(values, dtype=np.float64)
            bad_lo = ~(v >= lo - _GRID_SLACK)
            bad_hi = v > hi + _GRID_SLACK
            n_bad = int(np.count_nonzero(bad_lo | bad_hi))
            if n_bad:
                if np.any(bad_lo):
                    x = v[bad_lo].flat[0]
                    what = f"{label} = {x:.6g} is below the table's {lo:.6g}"
                else:
                    x = v[bad_hi].flat[0]
                    what = f"{label} = {x:.6g} is above the table's {hi:.6g}"
                many = f" ({n_bad} of {v.size} values off the table)" if v.size > 1 else ""
                raise CoolingTableRangeError(f"{what}{many}; {unit_hint} ({names})")

        if n_H is not None:
            n = np.asarray(n_H, dtype=np.float64)
            if np.any(~(n > 0)) or not np.all(np.isfinite(n)):
                raise CoolingTableRangeError(f"n_H must be positive and finite [cm^-3] ({names})")
            off("log n_H", np.log10(n), self.log_nH[0], self.log_nH[-1],
                f"the tables cover n_H = {self.nH_min:.3g} .. {self.nH_max:.3g} cm^-3")
        if T is not None:
            t = np.asarray(T, dtype=np.float64)
            if np.any(~(t > 0)) or not np.all(np.isfinite(t)):
                raise CoolingTableRangeError(f"T must be positive and finite [K] ({names})")
            off("log T", np.log10(t), self.log_T[0], self.log_T[-1],
                f"the tables cover T = {self.T_min:.3g} .. {self.T_max:.3g} K (clamp T)")
        if redshift is not None:
            z = np.asarray(redshift, dtype=np.float64)
            if not np.all(np.isfinite(z)):
                raise CoolingTableRangeError(f"redshift must be finite ({names})")
            off("redshift", z, self.redshift[0], np.inf, "redshifts start at 0")
        if Z is not None:
            zz = np.asarray(Z, dtype=np.float64)
            if np.any(~(zz >= 0)) or not np.all(np.isfinite(zz)):
                raise CoolingTableRangeError(f"Z/Z_sun must be >= 0 and finite ({names})")

    def _prepare(self, n_H, T, Z, redshift, exposed):
        self._check(n_H, T, redshift, Z)
        arrs = np.broadcast_arrays(np.asarray(n_H, dtype=np.float64), np.asarray(T, dtype=np.float64),
                                   np.asarray(Z, dtype=np.float64), np.asarray(redshift, dtype=np.float64),
                                   np.asarray(exposed, dtype=bool))
        shape = arrs[0].shape
        n, t, zz, z, e = (np.array(a.ravel()) for a in arrs)
        # clamp to the exact grid ends (inputs within _GRID_SLACK of them passed the check)
        log_nH = np.clip(np.log10(n), self.log_nH[0], self.log_nH[-1])
        t = np.clip(t, self.T_min, self.T_max)
        return shape, log_nH, t, zz, z, e

    # -- evaluation

    def interpolate(self, table: str, quantity: str, n_H, T, redshift=None):
        """One table's interpolated value (no Compton, no metallicity, no floor): ``table`` "uvb" or "no_uvb";
        ``quantity`` "primordial_cooling", "primordial_heating", "metal_cooling", "metal_heating" (per n_H^2,
        erg cm^3 s^-1, log10 interpolated linearly), or for "no_uvb" also "electron_abundance" (n_e/n_H of the
        tables' composition from the MMW table) and "mmw" (CLOUDY's mean molecular weight in u), both
        interpolated linearly.  ``redshift`` is needed for "uvb" and must be <= z_max."""
        index = TABLE_QUANTITY_INDEX
        if table not in ("uvb", "no_uvb"):
            raise ValueError(f"table {table!r} is not 'uvb' or 'no_uvb'")
        linear = ("electron_abundance", "mmw") if table == "no_uvb" else ()
        if quantity not in index and quantity not in linear:
            raise ValueError(f"quantity {quantity!r} is not one of {sorted(index) + list(linear)}")
        self._check(n_H, T, redshift if table == "uvb" else None)
        if table == "uvb":
            if redshift is None:
                raise ValueError("the UV table needs a redshift")
            z = np.asarray(redshift, dtype=np.float64)
            if np.any(z > self.z_max):
                raise CoolingTableRangeError(f"redshift = {float(np.max(z)):.6g} is above the UV table's "
                                             f"{self.z_max:.6g} ({self.uvb_path.name})")
            n, t, z = np.broadcast_arrays(np.asarray(n_H, dtype=np.float64), np.asarray(T, dtype=np.float64), z)
            out = np.empty(n.size)
            _interp3_many(self.log_nH, self.redshift, self.log_T, self.uvb_rates, index[quantity],
                          np.ascontiguousarray(np.log10(n).ravel()), np.ascontiguousarray(z.ravel()),
                          np.ascontiguousarray(np.log10(t).ravel()), out)
            return out.reshape(n.shape)
        n, t = np.broadcast_arrays(np.asarray(n_H, dtype=np.float64), np.asarray(T, dtype=np.float64))
        out = np.empty(n.size)
        if quantity == "mmw":
            tab, q = self.cie_mmw[np.newaxis], 0
        else:
            tab, q = self.cie_rates, CIE_XE if quantity == "electron_abundance" else index[quantity]
        _interp2_many(self.log_nH, self.log_T, tab, q, np.ascontiguousarray(np.log10(n).ravel()),
                      np.ascontiguousarray(np.log10(t).ravel()), out, quantity not in linear)
        return out.reshape(n.shape)

    def _evaluate(self, n_H, T, Z_over_Zsun, redshift, exposed):
        shape, log_nH, t, zz, z, e = self._prepare(n_H, T, Z_over_Zsun, redshift, exposed)
        heat, cool, xe = (np.empty(log_nH.size) for _ in range(3))
        _rates_many(*self._arrays, log_nH, t, zz, z, e, self.hydrogen_mass_fraction, heat, cool, xe)
        return heat.reshape(shape), cool.reshape(shape), xe.reshape(shape)

    def rates(self, n_H, T, Z_over_Zsun, redshift, exposed):
        r"""(heating, cooling) per n_H^2 [erg cm^3 s^-1], both >= 0:

        .. math:: \Lambda_{\rm cool} = \Lambda_{\rm prim} + (Z/Z_\odot)\Lambda_{\rm met} + \max(\Lambda_C, 0),
           \quad \Lambda_{\rm heat} = H_{\rm prim} + (Z/Z_\odot)[H_{\rm met} + \Lambda_{\rm met}(T_{\rm CMB})
           \,[T < 100\,T_{\rm CMB}]] + \max(-\Lambda_C, 0),

        from the UV table (trilinear in log n_H, z, log T) where ``exposed`` and z < z_max, else from the no-UV
        table (bilinear in log n_H, log T); Lambda_C the CMB Compton term (module docstring)."""
        heat, cool, _ = self._evaluate(n_H, T, Z_over_Zsun, redshift, exposed)
        return heat, cool

    def net_rate(self, n_H, T, Z_over_Zsun, redshift, exposed):
        """Net heating rate per n_H^2, heating - cooling [erg cm^3 s^-1] (negative: the gas cools)."""
        heat, cool, _ = self._evaluate(n_H, T, Z_over_Zsun, redshift, exposed)
        return heat - cool

    def du_dt(self, n_H, T, Z_over_Zsun, redshift, exposed):
        """Net du/dt = n_H^2 (heating - cooling) / rho = X n_H (heating - cooling) / m_H [erg g^-1 s^-1]
        (what :func:`net_du_dt` gives per particle)."""
        net = self.net_rate(n_H, T, Z_over_Zsun, redshift, exposed)
        return net * self.hydrogen_mass_fraction * np.asarray(n_H, dtype=np.float64) / PROTON_MASS_G

    def electron_abundance(self, n_H, T, redshift, exposed):
        """n_e / n_H: photo-ionisation equilibrium (KWH96, UV rates at z) for exposed gas below z_max, CLOUDY's
        CIE (MMW table) otherwise; for the composition of ``hydrogen_mass_fraction``."""
        shape, log_nH, t, _, z, e = self._prepare(n_H, T, 0.0, redshift, exposed)
        xe = np.empty(log_nH.size)
        _xe_many(*self._arrays, log_nH, t, z, e, self.hydrogen_mass_fraction, xe)
        return xe.reshape(shape)

    def mean_molecular_weight(self, n_H, T, redshift, exposed):
        """mu = rho / (m_H n) = 1 / (X (1 + y + n_e/n_H)), y = (1 - X) / (4 X) (module docstring)."""
        xe = self.electron_abundance(n_H, T, redshift, exposed)
        return 1.0 / (self.hydrogen_mass_fraction * (1.0 + self.helium_ratio + xe))

    def photoionisation_rates(self, redshift):
        """(Gamma_HI, Gamma_HeI, Gamma_HeII) [s^-1] of the UV background at ``redshift`` (k24, k26, k25; ln k
        linear in ln(1+z), clamped to UVBRates/z).  The rule switches them off above z_reionisation, not this."""
        z = np.atleast_1d(np.asarray(redshift, dtype=np.float64))
        self._check(redshift=z)
        shape = np.shape(redshift)
        out = []
        for lk in (self.log_k24, self.log_k26, self.log_k25):
            v = np.exp(np.interp(np.log1p(z), self.uvb_log1pz, lk))
            out.append(v.reshape(shape))
        return tuple(out)

    def ionisation_fractions(self, n_H, T, redshift, exposed) -> dict[str, np.ndarray]:
        """Abundances per H nucleus (``HI``, ``HII``, ``HeI``, ``HeII``, ``HeIII``, ``electron_abundance``) of the
        KWH96 network (:func:`kwh_ionisation_state`) with the UV rates where the UV table is used and without
        radiation (KWH96's CIE) elsewhere.  :meth:`electron_abundance` of shielded gas comes from CLOUDY's MMW
        table instead; the two CIE electron abundances agree in the neutral and ionised limits and differ by up to
        0.12 in n_e/n_H (at n_H = 1, T = 1.6e4 K: KWH96 0.41, CLOUDY 0.53) across the steep H ionisation
        transition, which KWH96's rates place at a slightly higher T."""
        self._check(n_H, T, redshift)
        n, t, z, e = np.broadcast_arrays(np.asarray(n_H, dtype=np.float64), np.asarray(T, dtype=np.float64),
                                         np.asarray(redshift, dtype=np.float64), np.asarray(exposed, dtype=bool))
        on = self.uses_uvb_table(z, e)
        g = self.photoionisation_rates(z)
        g = [np.where(on, gi, 0.0) for gi in g]
        return kwh_ionisation_state(n, t, *g, hydrogen_mass_fraction=self.hydrogen_mass_fraction)

    def cooling_time(self, n_H, T, Z_over_Zsun, redshift, exposed):
        r"""Cooling time [s], Grackle's definition with the sign dropped:

        .. math:: t_{\rm cool} = \frac{u \rho}{n_H^2 |\Lambda_{\rm heat} - \Lambda_{\rm cool}|}
                  = \frac{3 k_B T}{2 \mu X n_H |\Lambda_{\rm net}|},\qquad u = \frac{3 k_B T}{2 \mu m_H},
                  \ \rho = \frac{m_H n_H}{X}

        (gamma = 5/3; Grackle's ``calculate_cooling_time`` returns e / edot, negative for cooling gas; here it
        is positive either way, :meth:`net_rate` has the sign).  Infinite where the net rate is zero."""
        heat, cool, xe = self._evaluate(n_H, T, Z_over_Zsun, redshift, exposed)
        X = self.hydrogen_mass_fraction
        mu = 1.0 / (X * (1.0 + self.helium_ratio + xe))
        net = np.abs(heat - cool)
        u_rho = 1.5 * BOLTZMANN_ERG_PER_K * np.asarray(T, dtype=np.float64) * np.asarray(n_H, dtype=np.float64) / (
            mu * X)
        with np.errstate(divide="ignore"):
            return np.where(net > 0, u_rho / (np.asarray(n_H, dtype=np.float64) ** 2 * np.where(net > 0, net, 1.0)),
                            np.inf)

    def equilibrium_temperatures(self, n_H: float, Z_over_Zsun: float, redshift: float, exposed: bool) -> list:
        """Temperatures [K] where the net rate changes sign (heating = cooling) at one (n_H, Z, z): a scan of
        the table's T range on a 4x finer log grid, each sign change refined with Brent's method in log T
        (to 1e-10 dex).  Empty if there is none (the gas cools down to T_min, or heats up to T_max)."""
        from scipy.optimize import brentq

        lt = np.linspace(self.log_T[0], self.log_T[-1], 4 * (self.log_T.size - 1) + 1)
        net = self.net_rate(n_H, 10.0**lt, Z_over_Zsun, redshift, exposed)

        def f(x):
            return float(self.net_rate(n_H, 10.0**x, Z_over_Zsun, redshift, exposed))

        return [float(10.0 ** brentq(f, lt[i], lt[i + 1], xtol=1e-10))
                for i in np.nonzero(np.sign(net[:-1]) * np.sign(net[1:]) < 0)[0]]
