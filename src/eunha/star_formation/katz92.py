"""``StarFormation: {model: katz92}``: the paper's star formation (section 5.2, eqs. 30-32; Katz 1992).

An active gas particle is eligible when all the enabled criteria hold (each a parameter, the paper's values by
default):

* n_H = X rho / m_H > ``density_threshold_nH_cm3`` (0.1 cm^-3; rho physical, X = ``Cooling.hydrogen_mass_fraction``);
* in cosmological runs rho > ``overdensity_threshold`` <rho_b>(z) (57.5 times the mean baryon density at that
  redshift, Omega_b 3 H0^2 / (8 pi G) a^-3);
* T < ``temperature_threshold_K`` (1e4 K; T from the cooling model's molecular weight);
* div v < 0 (``converging_flow``; the peculiar velocity divergence of the SPH density loop).

An eligible particle forms stars at the rate of eq. 30, d m_* / dt = c* m / t_dyn with t_dyn = (G rho)^(-1/2)
(eq. 31), and over the step dt it has just been integrated over it turns *as a whole* into a star particle with
probability (eq. 32)

    P = 1 - exp(-c* dt / t_dyn),           c* = ``efficiency`` (0.0333),

so that the expected stellar mass formed is that of eq. 30 integrated over the step.  The random number is a
function of the particle ID, the integer time of its step end and ``seed`` only (:mod:`eunha.rng`), so a run is
the same for any number of threads, particle order or restart.  The new star (``PartType4``) keeps the gas
particle's ID, mass, position, velocity, step and metallicity, and gets ``BirthTime`` (the scale factor in
cosmological runs, the time otherwise), ``BirthDensity`` (physical rho) and ``InitialMass``.  The gas field
``StarFormationRate`` holds c* m / t_dyn of eligible particles at their last step (0 otherwise); its sum is the
instantaneous SFR that ``sfr.txt`` reports.

Allowed combinations: star formation needs gas with hydrodynamics and a cooling model (``Cooling.model`` other
than none), because without radiative losses gas cannot reach the temperature criterion in a physical run; a
run breaking this stops before its first step.  Units: internal; densities physical; times physical.
"""

from __future__ import annotations

import numpy as np

from ..constants import PROTON_MASS_G, gravitational_constant, physical_unit_triplet
from ..hydro.base import list_rows
from ..particles import METALLICITY, FieldSpec
from ..rng import stream_key, uniforms
from .base import StarFormationModel

__all__ = ["Katz92StarFormation", "STAR_FIELDS", "SFR_FIELD"]

_RHO = (-3.0, 1.0, 0.0, 0.0)
_M = (0.0, 1.0, 0.0, 0.0)

#: the gas field with each particle's expected star formation rate (GADGET's ``StarFormationRate``)
SFR_FIELD = FieldSpec("sfr", np.float64, 1, "StarFormationRate", (0.0, 1.0, -1.0, 0.0), 0.0,
                      "Expected star formation rate c* m / t_dyn of the particle at its last step where it is "
                      "eligible (paper eq. 30), else 0; physical")
#: fields a star particle carries from its birth (besides BirthTime, a base field)
STAR_FIELDS = (
    METALLICITY,
    FieldSpec("birth_density", np.float64, 1, "BirthDensity", _RHO, 0.0,
              "Physical density of the gas particle the star formed from, at its formation"),
    FieldSpec("initial_mass", np.float64, 1, "InitialMass", _M, 0.0, "Mass of the star particle at its formation"),
)


class Katz92StarFormation(StarFormationModel):
    """The paper's star formation (module docstring)."""

    name = "katz92"

    def __init__(self, section, params):
        super().__init__(section, params)
        length, mass, _ = physical_unit_triplet(params)
        self.rho_cgs = mass / length**3
        self.G = gravitational_constant(params)
        self.X = float(params.Cooling.hydrogen_mass_fraction)
        self.key = stream_key("star_formation", section.seed)
        c = params.Cosmology
        self.mean_baryon_density = None  # comoving, internal units
        if c.enabled and section.overdensity_threshold is not None:
            H0 = c.model().H0_internal(params.Units, c.h_scaled_units)
            self.mean_baryon_density = c.Omega_b * 3.0 * H0**2 / (8.0 * np.pi * self.G)

    def fields(self):
        return {"gas": (METALLICITY, SFR_FIELD), "stars": STAR_FIELDS}

    def check(self, particles, hydro):
        if "gas" not in particles:
            raise ValueError("StarFormation.model katz92 needs gas particles; the initial conditions have none")
        if hydro is None:
            raise ValueError("StarFormation.model katz92 needs hydrodynamics (Hydro.enabled: true)")
        if self.params.Cooling.model == "none":
            raise ValueError("StarFormation.model katz92 needs a cooling model (Cooling.model is none): gas must be "
                             "able to cool to the star formation criteria")
        if self.params.Cosmology.enabled and self.mean_baryon_density is not None and self.params.Cosmology.Omega_b <= 0:
            raise ValueError("StarFormation.overdensity_threshold needs Cosmology.Omega_b > 0")

    def eligible(self, ctx, gas, idx, rho):
        """Boolean mask of the particles ``idx`` that meet every enabled criterion (physical density ``rho``)."""
        s = self.section
        ok = np.ones(idx.size, dtype=np.bool_)
        if s.density_threshold_nH_cm3 is not None:
            ok &= self.X * rho * self.rho_cgs / PROTON_MASS_G > s.density_threshold_nH_cm3
        if self.mean_baryon_density is not None:
            ok &= rho * ctx.a**3 > s.overdensity_threshold * self.mean_baryon_density
        if s.converging_flow:
            ok &= ctx.hydro.velocity_divergence(gas, idx, ctx.a) < 0.0
        if s.temperature_threshold_K is not None and ok.any():
            sel = idx[ok]
            T = ctx.models["cooling"].temperature(gas, sel, ctx.hydro, ctx.a, ctx.redshift)
            ok[np.flatnonzero(ok)] = T < s.temperature_threshold_K
        return ok

    def apply(self, ctx):
        gas = ctx.particles.get("gas")
        if gas is None or ctx.active["gas"].size == 0:
            return
        idx = ctx.active["gas"]
        rho = ctx.hydro.physical_density(gas, idx, ctx.a)
        ok = self.eligible(ctx, gas, idx, rho)
        c_star = self.section.efficiency
        t_dyn = 1.0 / np.sqrt(self.G * rho)
        gas.sfr[idx] = np.where(ok, c_star * gas.mass[idx] / t_dyn, 0.0)
        if not ok.any():
            return
        cand = np.flatnonzero(ok)
        p = -np.expm1(-c_star * ctx.dt["gas"][cand] / t_dyn[cand])  # eq. 32
        draw = uniforms(gas.ids[idx[cand]], gas.ti_end[idx[cand]], self.key)
        form = cand[draw < p]
        if form.size == 0:
            return
        new = idx[form]
        gas.sfr[new] = 0.0
        # the gas's thermal energy leaves the gas with it (locked into the star): a loss in the energy check
        ctx.add_energy(-gas.mass[new] * ctx.hydro.physical_internal_energy(gas, new, ctx.a))
        # its gas neighbours keep their u through the density drop its departure causes (at fixed entropy u
        # would fall with their SPH density, an energy loss no process accounts for)
        self._hold_neighbours(ctx, gas, new)
        ctx.tally("stellar_mass_formed", gas.mass[new].sum())
        ctx.tally("stars_formed", new.size)
        ctx.convert("gas", new, "stars", {"birth_time": np.full(new.size, ctx.time),
                                          "birth_density": rho[form], "initial_mass": gas.mass[new]})

    @staticmethod
    def _hold_neighbours(ctx, gas, new):
        lists = ctx.hydro.last_neighbours
        if lists is None:
            return
        targets, offsets, nb = lists
        rows = list_rows(targets, new)
        rows = rows[rows >= 0]
        if rows.size == 0:
            return
        counts = offsets[rows + 1] - offsets[rows]
        flat = np.repeat(offsets[rows], counts) + (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts,
                                                                                        counts))
        ctx.hydro.hold_internal_energy(gas, np.unique(nb[flat]), ctx.a)
