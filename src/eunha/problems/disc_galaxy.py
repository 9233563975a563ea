"""Built-in problem ``disc_galaxy``: the isolated Milky-Way disc of the paper's section 6.4 (Hernquist 1993).

Exponential stellar and gas discs (star and gas particles) in the run's fixed external potentials
(``Gravity.external``: the paper's Hernquist bulge and halo), in equilibrium: the model and its sampling are in
:mod:`eunha.ics.disc_galaxy`.  Masses and lengths are given in Msun and kpc and converted with ``Units``; the
disc lies in the x-y plane about the origin, where the external potentials must be centred.

The initial stars are an old population (``star_age_Myr`` before the start, 5 Gyr by default: beyond the
lifetimes of SN II progenitors, so they do not explode) of metallicity ``star_metallicity``.  The gas is at
``gas_temperature_K`` with ``mean_molecular_weight`` and carries a ``Metallicity`` field when
``gas_metallicity`` is set.  Particle masses are equal for gas and stars unless ``gas_particles`` is given.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field, model_validator

from ..config.section import _Section
from .base import Problem

if TYPE_CHECKING:  # pragma: no cover
    from ..config.schema import Parameters
    from ..particles import ParticleSet

__all__ = ["DiscGalaxyICs", "make_disc_galaxy", "PROBLEM"]

log = logging.getLogger(__name__)


class DiscGalaxyICs(_Section):
    """Isolated disc galaxy (paper section 6.4; Hernquist 1993): exponential stellar and gas discs in
    equilibrium in the run's external potentials (Gravity.external)."""

    type: Literal["disc_galaxy"] = "disc_galaxy"
    star_mass_msun: float = Field(3.715e10, ge=0, description="Stellar disc mass (Msun).")
    gas_mass_msun: float = Field(4.125e9, ge=0, description="Gas disc mass (Msun).")
    scale_length_kpc: float = Field(3.33, gt=0, description="Exponential scale length of both discs (kpc).")
    scale_height_kpc: float = Field(0.3, gt=0, description="sech^2 scale height z_0 of the stellar disc (kpc).")
    max_radius_kpc: float = Field(33.3, gt=0, description="Truncation radius of both discs (kpc); the mass "
                                  "inside is the disc mass.")
    particles: int = Field(983_040, ge=2, le=200_000_000,
                           description="Disc particles, gas and stars together (the paper: 983,040).")
    gas_particles: int | None = Field(None, ge=0, description="Gas particles; null: the share that gives gas and "
                                      "star particles equal masses.")
    toomre_q: float = Field(1.5, gt=0, description="Toomre Q of the stellar disc at toomre_radius_kpc.")
    toomre_radius_kpc: float = Field(8.5, gt=0, description="Radius at which the stellar Q is toomre_q (kpc).")
    gas_temperature_K: float = Field(1.0e4, gt=0, description="Temperature of the gas (K).")
    mean_molecular_weight: float = Field(0.59, gt=0, description="mu of the gas for its temperature (0.59: "
                                         "ionised primordial gas).")
    gas_metallicity: float | None = Field(None, ge=0, lt=1, description="Metal mass fraction of the gas; null: no "
                                          "Metallicity field from the ICs.")
    star_metallicity: float = Field(0.02, ge=0, lt=1, description="Metal mass fraction of the initial stars.")
    star_age_Myr: float = Field(5000.0, ge=0, description="Age of the initial stars at the start (Myr).")
    sampling: Literal["quasi_random", "random"] = Field(
        "quasi_random", description="quasi_random: scrambled Halton points (less shot noise); random: independent "
        "random numbers.")

    @model_validator(mode="after")
    def _counts(self):
        if self.gas_particles is not None and self.gas_particles > self.particles:
            raise ValueError(f"gas_particles = {self.gas_particles} exceeds particles = {self.particles}")
        if self.max_radius_kpc <= self.scale_length_kpc:
            raise ValueError(f"max_radius_kpc = {self.max_radius_kpc:g} must exceed scale_length_kpc = "
                             f"{self.scale_length_kpc:g}")
        if self.star_mass_msun + self.gas_mass_msun <= 0:
            raise ValueError("star_mass_msun and gas_mass_msun are both 0: no disc")
        return self


def particle_numbers(ic: DiscGalaxyICs) -> tuple[int, int]:
    """(gas, star) particle numbers: equal masses by default (each component gets at least one particle when its
    mass is positive), or ``gas_particles`` and the rest."""
    n = ic.particles
    if ic.gas_particles is not None:
        n_gas = ic.gas_particles
    else:
        total = ic.star_mass_msun + ic.gas_mass_msun
        n_gas = int(round(n * ic.gas_mass_msun / total))
        if ic.gas_mass_msun > 0:
            n_gas = max(n_gas, 1)
        if ic.star_mass_msun > 0:
            n_gas = min(n_gas, n - 1)
    n_star = n - n_gas
    if (n_gas == 0) != (ic.gas_mass_msun == 0) or (n_star == 0) != (ic.star_mass_msun == 0):
        raise ValueError(f"InitialConditions: {n_gas} gas and {n_star} star particles for gas_mass_msun = "
                         f"{ic.gas_mass_msun:g} and star_mass_msun = {ic.star_mass_msun:g}: a component with mass "
                         f"needs particles and one without mass none")
    return n_gas, n_star


def disc_model(params: Parameters):
    """The :class:`eunha.ics.disc_galaxy.DiscModel` of a parameter set, in internal units."""
    from ..constants import (BOLTZMANN_ERG_PER_K, KPC_CM, PROTON_MASS_G, SOLAR_MASS_G, gravitational_constant,
                             physical_unit_triplet)
    from ..ics.disc_galaxy import DiscModel

    ic: DiscGalaxyICs = params.InitialConditions
    length, mass, velocity = physical_unit_triplet(params)
    kpc = KPC_CM / length
    msun = SOLAR_MASS_G / mass
    cs2 = BOLTZMANN_ERG_PER_K * ic.gas_temperature_K / (ic.mean_molecular_weight * PROTON_MASS_G) / velocity**2
    potentials = [{"type": e.type, "mass": e.mass, "scale_length": e.scale_length, "center": tuple(e.centre)}
                  for e in params.Gravity.external]
    return DiscModel(m_star=ic.star_mass_msun * msun, m_gas=ic.gas_mass_msun * msun, r_d=ic.scale_length_kpc * kpc,
                     z0=ic.scale_height_kpc * kpc, r_max=ic.max_radius_kpc * kpc, q_ref=ic.toomre_q,
                     r_ref=ic.toomre_radius_kpc * kpc, cs2=cs2, potentials=potentials,
                     G=gravitational_constant(params))


def make_disc_galaxy(params: Parameters) -> dict[str, ParticleSet]:
    from ..constants import YEAR_S, physical_unit_triplet
    from ..ics.disc_galaxy import realise_disc
    from ..particles import METALLICITY, ParticleSet, merge_fields
    from ..star_formation.katz92 import STAR_FIELDS

    ic: DiscGalaxyICs = params.InitialConditions
    model = disc_model(params)
    n_gas, n_star = particle_numbers(ic)
    parts = realise_disc(model, n_star, n_gas, int(params.Run.seed), ic.sampling)
    m_gas = model.m_gas / n_gas if n_gas else 0.0
    m_star = model.m_star / n_star if n_star else 0.0
    # the disc's centre of mass at rest at the origin (the external potentials' centre)
    m_tot = model.m_gas + model.m_star
    com = (m_gas * parts["gas"][0].sum(axis=0) + m_star * parts["stars"][0].sum(axis=0)) / m_tot
    cov = (m_gas * parts["gas"][1].sum(axis=0) + m_star * parts["stars"][1].sum(axis=0)) / m_tot
    out = {}
    if n_gas:
        from ..constants import specific_energy_from_temperature

        pos, vel = parts["gas"]
        gas = ParticleSet.from_arrays("gas", pos=pos - com, vel=vel - cov, mass=np.full(n_gas, m_gas),
                                      ids=np.arange(1, n_gas + 1, dtype=np.int64))
        u = specific_energy_from_temperature(ic.gas_temperature_K, ic.mean_molecular_weight, params.Hydro.gamma,
                                             params.Units)
        gas.pending_internal_energy = np.full(n_gas, u)
        if ic.gas_metallicity is not None:
            gas.add_fields((METALLICITY,))
            gas.set("metallicity", ic.gas_metallicity)
        out["gas"] = gas
    if n_star:
        length, _, velocity = physical_unit_triplet(params)
        pos, vel = parts["stars"]
        stars = ParticleSet.empty("stars", n_star, merge_fields(ParticleSet.empty("stars", 0).fields, STAR_FIELDS))
        stars.set("pos", pos - com)
        stars.set("vel", vel - cov)
        stars.set("mass", m_star)
        stars.set("initial_mass", m_star)
        stars.set("metallicity", ic.star_metallicity)
        stars.set("ids", np.arange(n_gas + 1, n_gas + n_star + 1, dtype=np.int64))
        myr = 1.0e6 * YEAR_S * velocity / length
        stars.set("birth_time", params.TimeIntegration.time_begin - ic.star_age_Myr * myr)
        out["stars"] = stars
    log.info("disc_galaxy: %d gas particles of %.4g and %d star particles of %.4g (internal mass units)", n_gas,
             m_gas, n_star, m_star)
    return out


def particle_counts(params: Parameters) -> dict[str, int]:
    n_gas, n_star = particle_numbers(params.InitialConditions)
    return {"gas": n_gas, "stars": n_star}


def check_parameters(params: Parameters) -> None:
    if params.Run.dimension != 3 or params.Run.periodic:
        raise ValueError("InitialConditions.type disc_galaxy is an isolated 3D system: it needs Run.dimension = 3 "
                         "and Run.periodic = false")
    if params.Cosmology.enabled:
        raise ValueError("InitialConditions.type disc_galaxy is a non-cosmological test (Cosmology.enabled)")
    if not params.Gravity.enabled:
        raise ValueError("InitialConditions.type disc_galaxy needs Gravity.enabled = true (the disc's self-gravity)")
    for k, e in enumerate(params.Gravity.external):
        if any(c != 0.0 for c in e.centre):
            raise ValueError(f"InitialConditions.type disc_galaxy centres the disc at the origin: Gravity.external[{k}]"
                             f" is centred at {list(e.centre)}")
    particle_numbers(params.InitialConditions)
    from ..ics.disc_galaxy import radial_grid, stellar_kinematics

    model = disc_model(params)
    stellar_kinematics(model, radial_grid(model))  # no epicyclic equilibrium: refused before any work


PROBLEM = Problem(
    name="disc_galaxy",
    parameters=DiscGalaxyICs,
    build=make_disc_galaxy,
    particle_counts=particle_counts,
    check_parameters=check_parameters,
)
