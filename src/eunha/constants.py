"""Physical and astronomical constants in cgs units, with their sources.

Every value is a plain ``float`` in cgs (cm, g, s, erg, K).  Sources:

- **CODATA 2018** (Tiesinga et al. 2021, Rev. Mod. Phys. 93, 025010) for measured constants
  (``G``, particle masses, Thomson cross section).  Since the 2019 SI redefinition ``c``,
  ``h``, ``k_B`` and ``e`` (hence the electron volt) are exact.
- **IAU 2012 Resolution B2** for the astronomical unit (exact), and **IAU 2015 Resolution B2**
  for the parsec, defined as ``648000 / pi`` au (exact).
- **IAU 2015 Resolution B3** for the nominal solar mass parameter
  ``GM_sun = 1.3271244e20 m^3 s^-2``; the solar mass in grams is ``GM_sun / G`` with the
  CODATA 2018 ``G`` (1.98841e33 g; its uncertainty, 2e-5 relative, is that of ``G``).
- The Julian year (365.25 days of 86400 s, IAU) for ``YEAR``.

Unit conversion to a run's internal unit system (length, mass and velocity in cgs, the
GADGET convention of :class:`eunha.config.schema.UnitsSection`) is done by
:func:`time_unit_s`, :func:`gravitational_constant_internal` (and :func:`gravitational_constant`, the run's G
from its parameters) and :func:`specific_energy_from_temperature`.  ``units`` is any object with
attributes ``length_in_cm``, ``mass_in_g`` and ``velocity_in_cm_per_s`` (the ``Units`` section
of the parameter file), or a mapping with those keys.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = [
    "ASTRONOMICAL_UNIT_CM",
    "ATOMIC_MASS_UNIT_G",
    "BOLTZMANN_ERG_PER_K",
    "ELECTRON_MASS_G",
    "ELECTRON_VOLT_ERG",
    "GM_SUN_CGS",
    "GRAVITATIONAL_CONSTANT_CGS",
    "GYR_S",
    "HUBBLE_100_PER_S",
    "KM_CM",
    "KPC_CM",
    "MPC_CM",
    "MYR_S",
    "PARSEC_CM",
    "PLANCK_ERG_S",
    "PROTON_MASS_G",
    "RADIATION_CONSTANT_CGS",
    "SOLAR_MASS_G",
    "SPEED_OF_LIGHT_CM_PER_S",
    "STEFAN_BOLTZMANN_CGS",
    "THOMSON_CROSS_SECTION_CM2",
    "YEAR_S",
    "physical_unit_triplet",
    "critical_density_cgs",
    "gravitational_constant",
    "gravitational_constant_internal",
    "specific_energy_from_temperature",
    "time_unit_s",
    "unit_triplet",
]

# --- SI-exact constants (2019 redefinition) -------------------------------------------------
#: Speed of light in vacuum [cm s^-1] (exact).
SPEED_OF_LIGHT_CM_PER_S = 2.99792458e10
#: Planck constant [erg s] (exact).
PLANCK_ERG_S = 6.62607015e-27
#: Boltzmann constant [erg K^-1] (exact).
BOLTZMANN_ERG_PER_K = 1.380649e-16
#: Electron volt [erg] (exact: e = 1.602176634e-19 C).
ELECTRON_VOLT_ERG = 1.602176634e-12
#: Stefan-Boltzmann constant [erg cm^-2 s^-1 K^-4] (exact, from c, h, k_B).
STEFAN_BOLTZMANN_CGS = (
    2.0
    * math.pi**5
    * BOLTZMANN_ERG_PER_K**4
    / (15.0 * PLANCK_ERG_S**3 * SPEED_OF_LIGHT_CM_PER_S**2)
)
#: Radiation density constant ``a = 4 sigma / c`` [erg cm^-3 K^-4] (exact).
RADIATION_CONSTANT_CGS = 4.0 * STEFAN_BOLTZMANN_CGS / SPEED_OF_LIGHT_CM_PER_S

# --- CODATA 2018 measured constants ---------------------------------------------------------
#: Newtonian constant of gravitation [cm^3 g^-1 s^-2] (CODATA 2018, 2.2e-5 relative uncertainty).
GRAVITATIONAL_CONSTANT_CGS = 6.67430e-8
#: Proton mass [g] (CODATA 2018).
PROTON_MASS_G = 1.67262192369e-24
#: Electron mass [g] (CODATA 2018).
ELECTRON_MASS_G = 9.1093837015e-28
#: Atomic mass constant m_u = m(12C)/12 [g] (CODATA 2018).
ATOMIC_MASS_UNIT_G = 1.66053906660e-24
#: Thomson cross section [cm^2] (CODATA 2018).
THOMSON_CROSS_SECTION_CM2 = 6.6524587321e-25

# --- astronomical ---------------------------------------------------------------------------
#: Astronomical unit [cm] (IAU 2012 B2, exact).
ASTRONOMICAL_UNIT_CM = 1.495978707e13
#: Parsec [cm] = 648000/pi au (IAU 2015 B2, exact).
PARSEC_CM = ASTRONOMICAL_UNIT_CM * 648000.0 / math.pi
#: Kiloparsec [cm].
KPC_CM = 1.0e3 * PARSEC_CM
#: Megaparsec [cm].
MPC_CM = 1.0e6 * PARSEC_CM
#: Kilometre [cm].
KM_CM = 1.0e5
#: Nominal solar mass parameter GM_sun [cm^3 s^-2] (IAU 2015 B3).
GM_SUN_CGS = 1.3271244e26
#: Solar mass [g] = GM_sun / G (IAU 2015 B3 with CODATA 2018 G): 1.98841e33.
SOLAR_MASS_G = GM_SUN_CGS / GRAVITATIONAL_CONSTANT_CGS
#: Julian year [s] (365.25 d x 86400 s).
YEAR_S = 365.25 * 86400.0
#: Megayear [s] (Julian).
MYR_S = 1.0e6 * YEAR_S
#: Gigayear [s] (Julian).
GYR_S = 1.0e9 * YEAR_S

# --- cosmology ------------------------------------------------------------------------------
#: 100 km s^-1 Mpc^-1 in s^-1, i.e. ``H0 = h * HUBBLE_100_PER_S`` (about 3.2408e-18 h s^-1).
HUBBLE_100_PER_S = 100.0 * KM_CM / MPC_CM


def unit_triplet(units: Any) -> tuple[float, float, float]:
    """Return ``(length_in_cm, mass_in_g, velocity_in_cm_per_s)`` of a unit system.

    Parameters
    ----------
    units
        An object with attributes ``length_in_cm``, ``mass_in_g`` and
        ``velocity_in_cm_per_s`` (e.g. the parameter file's ``Units`` section), a mapping with
        those keys, or a 3-tuple in that order.
    """
    if isinstance(units, Mapping):
        vals = (units["length_in_cm"], units["mass_in_g"], units["velocity_in_cm_per_s"])
    elif isinstance(units, tuple | list):
        if len(units) != 3:
            raise ValueError("units tuple must be (length_in_cm, mass_in_g, velocity_in_cm_per_s)")
        vals = tuple(units)
    else:
        vals = (units.length_in_cm, units.mass_in_g, units.velocity_in_cm_per_s)
    out = tuple(float(v) for v in vals)
    if min(out) <= 0.0:
        raise ValueError(f"unit conversion factors must be positive, got {out}")
    return out  # type: ignore[return-value]


def time_unit_s(units: Any) -> float:
    """Internal time unit in seconds: ``length_in_cm / velocity_in_cm_per_s``."""
    length, _, velocity = unit_triplet(units)
    return length / velocity


def gravitational_constant_internal(units: Any) -> float:
    """Newton's G in internal units: ``G_cgs * mass_in_g / (length_in_cm * velocity_in_cm_per_s^2)``.

    From ``[G] = L^3 M^-1 T^-2`` with ``T = L / V``.  For the common GADGET units (kpc,
    1e10 Msun, km/s) this is 43009.1...
    """
    length, mass, velocity = unit_triplet(units)
    return GRAVITATIONAL_CONSTANT_CGS * mass / (length * velocity * velocity)


def gravitational_constant(params: Any) -> float:
    """G of a run: ``Gravity.G`` if set, else the physical value in the run's internal units (``Units``).

    ``params`` is the run's :class:`eunha.config.schema.Parameters` (anything with ``Gravity.G`` and
    ``Units``).
    """
    if params.Gravity.G is not None:
        return float(params.Gravity.G)
    return float(gravitational_constant_internal(params.Units))


def specific_energy_from_temperature(temperature_K: float, mu: float, gamma: float, units: Any) -> float:
    """u = k T / ((gamma - 1) mu m_p) in internal units (velocity unit squared)."""
    u_cgs = BOLTZMANN_ERG_PER_K * temperature_K / ((gamma - 1.0) * mu * PROTON_MASS_G)
    return u_cgs / units.velocity_in_cm_per_s**2


def critical_density_cgs(h: float) -> float:
    """Critical density today ``3 H0^2 / (8 pi G)`` [g cm^-3] for ``H0 = 100 h`` km/s/Mpc."""
    h0 = h * HUBBLE_100_PER_S
    return 3.0 * h0 * h0 / (8.0 * math.pi * GRAVITATIONAL_CONSTANT_CGS)


def physical_unit_triplet(params: Any) -> tuple[float, float, float]:
    """``(length_in_cm, mass_in_g, velocity_in_cm_per_s)`` of one internal unit of a run, with the 1/h of the
    h-scaled lengths and masses of cosmological runs (``Cosmology.h_scaled_units``) taken out."""
    length, mass, velocity = unit_triplet(params.Units)
    c = params.Cosmology
    if c.enabled and c.h_scaled_units:
        length, mass = length / c.h, mass / c.h
    return length, mass, velocity
