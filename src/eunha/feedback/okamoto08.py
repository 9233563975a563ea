"""``Feedback: {model: okamoto08}``: the paper's stochastic SN II feedback with metal enrichment (section 5.3,
eq. 33; Okamoto et al. 2008).

Each star particle is a simple stellar population (:mod:`eunha.feedback.population`: Kroupa IMF, Hurley, Pols &
Tout 2000 lifetimes, Woosley & Weaver 1995 ejecta) of its ``InitialMass`` and ``Metallicity``.  At the end of each
of its steps, from age t to t + dt, it explodes with the probability of eq. 33,

    P_SN = N(t, t + dt) / N(t, t_max),

where N(t1, t2) is the number of its SN II whose progenitors die between ages t1 and t2 (t_max: the lifetime of
the least massive progenitor, 37 Myr for 8 Msun at Z = 0.02 with HPT00 rather than the paper's "typically under
10 Myr").  When it explodes it releases at once the energy of *all* its remaining SN II (``energy_per_sn_erg``
each), their ejected metals and, with ``return_mass``, their ejected mass; after that it has nothing left.  So
the energy, metals and mass a population delivers are exactly its budget (the draw decides when, not how much),
and their expectation in time follows the SN II rate.  The random number is a function of the star's ID, the
integer time of its step end and ``seed`` (:mod:`eunha.rng`).

Distribution (the paper's "SPH-like scheme"): the ``n_ngb`` nearest gas particles of the star (and any tied with
the n_ngb-th; the kernel's support h_s lies just beyond the n_ngb-th distance) receive the fractions w_j = m_j W(r_j, h_s) / sum_k
m_k W(r_k, h_s) of the energy, metals and ejecta.  A gas particle of mass m, velocity v, specific energy u and
metallicity Z that receives energy dE, ejecta dm (moving with the star's velocity v_s) and metals dm_Z becomes

    m' = m + dm,   v' = (m v + dm v_s) / m',   Z' = (Z m + dm_Z) / m',   u' = (m u + dE + dK) / m',

with dK = m dm |v - v_s|^2 / (2 m') the kinetic energy the merger of the ejecta dissipates, so that mass,
momentum, metal mass and total energy are conserved (the energy through the hydro scheme's accessors).  Gas
particles that turn into stars in the same step are skipped.  The heated particles are woken up at once (their
steps cut to the shortest step of this sync point; SWIFT's ``timestep_sync_part``); star particles that still
have SN II to come keep steps of at most ``max_star_timestep_Myr``.

Star particles of the initial conditions need ``BirthTime`` (and ``InitialMass``, else their mass is taken);
``Metallicity`` of stars and gas is a mass fraction.  Allowed combinations: feedback needs gas with
hydrodynamics and star particles, from the initial conditions or from a star formation model; it does not need
cooling (an adiabatic blast is the test of ``examples/star_formation/single_population.yml``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..constants import SOLAR_MASS_G, YEAR_S, physical_unit_triplet
from ..data_files import find_data_file
from ..hydro.kernels import kernel_w
from ..particles import METALLICITY, FieldSpec
from ..rng import stream_key, uniforms
from ..star_formation.katz92 import STAR_FIELDS
from .base import FeedbackModel
from .population import LIFETIMES_FILE, LIFETIMES_SUBDIR, YIELDS_FILE, YIELDS_SUBDIR, SNIIPopulation

__all__ = ["Okamoto08Feedback", "SN_STATE"]

#: 1 once a star particle has released all its SN II (its feedback state; restarts keep it)
SN_STATE = FieldSpec("sn_done", np.int8, 1, "SNIIDone", (0.0, 0.0, 0.0, 0.0), 0.0,
                     "1 once the star particle has released the energy, metals and ejecta of all its SN II")
#: extra gas neighbours searched beyond 2 n_ngb (tied shells, particles converted into stars in the same step)
_SPARE = 16
_LIFETIME_COLUMNS = {"hpt2000": "t_MS_HPT00_Myr", "raiteri1996": "t_RVN96_Myr"}


@njit(cache=True)
def _kernel_weights(dist, nb, skip, mass, n_ngb, ndim):
    """Per star (row, neighbours sorted by distance): normalised weights m_j W(r_j, h) / sum_k m_k W(r_k, h)
    over the usable gas neighbours (0 for skipped ones).  The support h lies halfway between the distance d_N of
    the n_ngb-th nearest usable particle and the next larger distance, so that every particle at d_N gets a
    share (on a lattice whole shells are tied; with h = d_N they would all get W = 0); if the search holds no
    larger distance, h = 1.1 d_N."""
    ns, k = dist.shape
    w = np.zeros((ns, k))
    for s in range(ns):
        used = 0
        d_n = -1.0
        h = 0.0
        for q in range(k):
            if skip[nb[s, q]]:
                continue
            if d_n < 0.0:
                used += 1
                if used == n_ngb:
                    d_n = dist[s, q]
            elif dist[s, q] > d_n:
                h = 0.5 * (d_n + dist[s, q])
                break
        if d_n < 0.0:  # fewer usable neighbours than n_ngb: all of them
            for q in range(k):
                if not skip[nb[s, q]]:
                    d_n = dist[s, q]
        if h <= 0.0:
            h = 1.1 * d_n if d_n > 0.0 else 1.0
        total = 0.0
        for q in range(k):
            j = nb[s, q]
            if skip[j] or dist[s, q] > d_n:
                continue
            w[s, q] = mass[j] * kernel_w(dist[s, q], h, ndim)
            total += w[s, q]
        for q in range(k):
            w[s, q] = w[s, q] / total if total > 0 else 0.0
    return w


class Okamoto08Feedback(FeedbackModel):
    """The paper's stochastic SN II feedback (module docstring)."""

    name = "okamoto08"

    def __init__(self, section, params):
        super().__init__(section, params)
        length, mass, velocity = physical_unit_triplet(params)
        self.msun = SOLAR_MASS_G / mass  # one Msun in internal mass units
        self.erg = 1.0 / (mass * velocity**2)  # one erg in internal energy units
        self.myr = 1.0e6 * YEAR_S * velocity / length  # one Myr in internal time units
        self.key = stream_key("feedback", section.seed)
        self.population = None

    def fields(self):
        return {"gas": (METALLICITY,), "stars": STAR_FIELDS + (SN_STATE,)}

    def check(self, particles, hydro):
        s = self.section
        if "gas" not in particles or hydro is None:
            raise ValueError("Feedback.model okamoto08 needs gas particles with hydrodynamics (Hydro.enabled)")
        if "stars" not in particles and self.params.StarFormation.model == "none":
            raise ValueError("Feedback.model okamoto08 needs star particles: from a star formation model "
                             "(StarFormation.model) or in the initial conditions")
        if not s.imf_min_mass < s.imf_max_mass:
            raise ValueError(f"Feedback.imf_min_mass = {s.imf_min_mass} must be below Feedback.imf_max_mass = "
                             f"{s.imf_max_mass}")
        if not s.sn_min_mass < s.sn_max_mass:
            raise ValueError(f"Feedback.sn_min_mass = {s.sn_min_mass} must be below Feedback.sn_max_mass = "
                             f"{s.sn_max_mass}")
        yields = find_data_file(YIELDS_FILE, YIELDS_SUBDIR, s.data_dir)
        lifetimes = find_data_file(LIFETIMES_FILE, LIFETIMES_SUBDIR, s.data_dir)
        try:
            self.population = SNIIPopulation.from_files(
                yields, lifetimes, m_min=s.imf_min_mass, m_max=s.imf_max_mass, m_lo=s.sn_min_mass,
                m_hi=s.sn_max_mass, lifetime_column=_LIFETIME_COLUMNS[s.lifetimes],
                energy_per_sn_erg=s.energy_per_sn_erg)
        except ValueError as exc:
            names = (" (set by Feedback.sn_min_mass, sn_max_mass, imf_min_mass, imf_max_mass, lifetimes)"
                     if str(exc).startswith("SN II mass limits") else "")
            raise ValueError(f"Feedback: {exc}{names}") from None
        stars = particles.get("stars")
        if stars is not None and stars.n:
            unset = stars.initial_mass <= 0
            stars.initial_mass[unset] = stars.mass[unset]
        self.ndim = int(self.params.Run.dimension)
        self.box = np.asarray(self.params.Run.box_vector(), dtype=np.float64)
        self.periodic = bool(self.params.Run.periodic)

    # -- the population's budget ---------------------------------------------------------------------------
    def budget(self, age, metallicity, initial_mass):
        """SN II number, energy, ejected mass and ejected metal mass still to come (internal units) of star
        particles of physical ``age`` (internal time), ``metallicity`` (mass fraction) and ``initial_mass``."""
        pop = self.population
        age_myr = np.maximum(np.asarray(age, dtype=np.float64), 0.0) / self.myr
        m_msun = np.asarray(initial_mass, dtype=np.float64) / self.msun
        n_sn = pop.n_sn_remaining(age_myr, metallicity) * m_msun
        ejecta, metals = pop.ejecta_remaining(age_myr, metallicity)
        return (n_sn, n_sn * self.section.energy_per_sn_erg * self.erg, ejecta * m_msun * self.msun,
                metals * m_msun * self.msun)

    def timestep(self, ps, idx, a):
        limit = self.section.max_star_timestep_Myr
        if ps.kind != "stars" or limit is None or idx.size == 0:
            return None
        return np.where(ps.sn_done[idx] == 0, limit * self.myr, np.inf)

    # -- the step -----------------------------------------------------------------------------------------------
    def apply(self, ctx):
        stars, gas = ctx.particles.get("stars"), ctx.particles.get("gas")
        if stars is None or gas is None or gas.n == 0 or ctx.active["stars"].size == 0:
            return
        act = ctx.active["stars"]
        live = np.flatnonzero(stars.sn_done[act] == 0)
        if live.size == 0:
            return
        idx = act[live]
        age_end = ctx.age(stars.birth_time[idx])
        age_begin = np.maximum(age_end - ctx.dt["stars"][live], 0.0)
        Z, m0 = stars.metallicity[idx], stars.initial_mass[idx]
        n_begin = self.budget(age_begin, Z, m0)[0]
        n_end = self.budget(age_end, Z, m0)[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            # eq. 33; a star with nothing left to explode at the start of its step (an initial star older than
            # its last SN II progenitor) has P = 0: stars born in the run reach n = 0 only by exploding
            p = np.where(n_begin > 0, (n_begin - n_end) / n_begin, 0.0)
        draw = uniforms(stars.ids[idx], stars.ti_end[idx], self.key)
        boom = draw < p
        stars.sn_done[idx[n_begin <= 0]] = 1
        if not boom.any():
            return
        sel = idx[boom]
        n_sn, energy, ejecta, metals = self.budget(np.zeros(sel.size), Z[boom], m0[boom])
        if not self.section.return_mass:
            ejecta = np.zeros_like(ejecta)
        self._distribute(ctx, stars, gas, sel, energy, ejecta, metals)
        stars.sn_done[sel] = 1
        ctx.tally("supernovae", float(n_sn.sum()))

    def _distribute(self, ctx, stars, gas, sel, energy, ejecta, metals):
        from ..tree import build_tree, knn_points

        skip = np.zeros(gas.n, dtype=np.bool_)
        for conv in ctx.conversions:
            if conv.source == "gas":
                skip[conv.index] = True
        n_ngb = min(self.section.n_ngb, int(gas.n - skip.sum()))
        if n_ngb <= 0:
            return
        k = min(gas.n, 2 * self.section.n_ngb + _SPARE)  # room for tied shells and skipped particles
        tree = build_tree(gas.pos, ndim=self.ndim, box=self.box, periodic=self.periodic, leaf_size=8)
        dist, nb = knn_points(tree, stars.pos[sel], k)
        w = _kernel_weights(dist, nb, skip, gas.mass, n_ngb, self.ndim)
        rows, cols = np.nonzero(w > 0)
        j = nb[rows, cols]
        wj = w[rows, cols]
        heated = np.unique(j)
        a, hydro = ctx.a, ctx.hydro
        # what every heated gas particle receives (several stars may share one)
        dm = np.zeros(gas.n)
        dmz = np.zeros(gas.n)
        de = np.zeros(gas.n)
        dp = np.zeros((gas.n, 3))
        dk = np.zeros(gas.n)  # sum of dm_s |v_s|^2 / 2 of the incoming ejecta (stored velocities)
        vs = stars.vel[sel][rows]
        np.add.at(dm, j, wj * ejecta[rows])
        np.add.at(dmz, j, wj * metals[rows])
        np.add.at(de, j, wj * energy[rows])
        np.add.at(dp, j, (wj * ejecta[rows])[:, None] * vs)
        np.add.at(dk, j, 0.5 * wj * ejecta[rows] * np.sum(vs**2, axis=1))
        m, v = gas.mass[heated], gas.vel[heated]
        m_new = m + dm[heated]
        v_new = (m[:, None] * v + dp[heated]) / m_new[:, None]
        # kinetic energy the merger of ejecta and gas dissipates (>= 0), physical: stored velocities / a
        dkin = (0.5 * m * np.sum(v**2, axis=1) + dk[heated] - 0.5 * m_new * np.sum(v_new**2, axis=1)) / a**2
        u = hydro.physical_internal_energy(gas, heated, a)
        u_new = (m * u + de[heated] + dkin) / m_new
        gas.metallicity[heated] = (gas.metallicity[heated] * m + dmz[heated]) / m_new
        gas.vel[heated] = v_new
        hydro.set_mass_and_internal_energy(gas, heated, m_new, u_new, a)
        stars.mass[sel] -= ejecta
        ctx.add_energy(de[heated])
        ctx.tally("feedback_energy", float(de[heated].sum()))
        ctx.tally("metals_released", float(dmz[heated].sum()))
        ctx.tally("mass_returned", float(dm[heated].sum()))
        ctx.wake_up("gas", heated)
        # their neighbours too, within the searched set: the blast reaches them within the heated particles'
        # first steps, and a sleeping neighbour would feel its force only from its own next step
        near = np.unique(nb[~skip[nb]])
        ctx.wake_up("gas", near[~np.isin(near, heated)], "neighbours")
        self.last_heated = heated
