"""Built-in problem ``single_population``: one star particle at rest at the centre of a uniform gas box.

The test of SN II feedback (examples/star_formation/single_population.yml): the star is a simple stellar
population of ``star_mass`` (Msun) and ``star_metallicity`` born ``star_age_Myr`` before the start of the run,
in the uniform gas of :mod:`eunha.problems.uniform_box` (same parameters: lattice, density, temperature,
metallicity).  With the box's lattice of an even number of particles per side the star sits at the centre of a
lattice cell, equidistant from its 8 nearest gas particles.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from pydantic import Field

from .base import Problem
from .uniform_box import UniformBoxICs, check_parameters, make_uniform_box

if TYPE_CHECKING:  # pragma: no cover
    from ..config.schema import Parameters
    from ..particles import ParticleSet

__all__ = ["SinglePopulationICs", "make_single_population", "PROBLEM"]


class SinglePopulationICs(UniformBoxICs):
    """One star particle at rest at the box centre in a uniform gas box (the uniform_box parameters)."""

    type: Literal["single_population"] = "single_population"
    star_mass: float = Field(1.0e6, gt=0, description="Mass of the star particle (Msun).")
    star_metallicity: float = Field(0.02, ge=0, lt=1, description="Metal mass fraction of the star particle.")
    star_age_Myr: float = Field(0.0, ge=0, description="Age of the star at the start of the run (Myr).")


def make_single_population(params: Parameters) -> dict[str, ParticleSet]:
    from ..constants import SOLAR_MASS_G, YEAR_S, physical_unit_triplet
    from ..particles import ParticleSet, merge_fields
    from ..star_formation.katz92 import STAR_FIELDS

    ic: SinglePopulationICs = params.InitialConditions
    out = make_uniform_box(params)
    length, mass, velocity = physical_unit_triplet(params)
    box = np.asarray(params.Run.box_vector())
    ndim = params.Run.dimension
    pos = np.zeros((1, 3))
    pos[0, :ndim] = 0.5 * box[:ndim]
    fields = merge_fields(ParticleSet.empty("stars", 0).fields, STAR_FIELDS)
    stars = ParticleSet.empty("stars", 1, fields)
    stars.set("pos", pos)
    stars.set("mass", ic.star_mass * SOLAR_MASS_G / mass)
    stars.set("initial_mass", ic.star_mass * SOLAR_MASS_G / mass)
    stars.set("metallicity", ic.star_metallicity)
    stars.set("ids", out["gas"].n + 1)
    myr = 1.0e6 * YEAR_S * velocity / length
    stars.set("birth_time", params.TimeIntegration.time_begin - ic.star_age_Myr * myr)
    out["stars"] = stars
    return out


def particle_counts(params: Parameters) -> dict[str, int]:
    return {"gas": params.InitialConditions.particles_per_side ** params.Run.dimension, "stars": 1}


def _check(params: Parameters) -> None:
    check_parameters(params)
    if params.Cosmology.enabled:
        raise ValueError("InitialConditions.type single_population is a non-cosmological test (Cosmology.enabled)")


PROBLEM = Problem(
    name="single_population",
    parameters=SinglePopulationICs,
    build=make_single_population,
    particle_counts=particle_counts,
    check_parameters=_check,
)
