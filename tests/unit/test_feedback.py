"""Stochastic SN II feedback (eunha.feedback.okamoto08, paper eq. 33) through the real main loop, on the
single_population problem (one star in uniform gas, 12^3 gas particles, 3 kpc box, cooling off).

To keep the runs short the star starts at age 36 Myr and the run lasts 2 Myr: it ends at age 38 Myr, past the last
SN II (HPT00 t_MS(8 Msun, Z = 0.02) = 37.15 Myr), so the star explodes with certainty during the run, and only
~2 Myr of blast (~40 steps) are integrated.  The explosion releases the whole population's budget whatever the
star's age (okamoto08: ``budget(0, ...)``), so the budget checks are those of a run from age 0 to 45 Myr.

* budget: energy, metals and ejecta delivered = the population's (SNIIPopulation) to round-off; mass
  conserved; the star loses exactly its ejecta; the gas holds exactly the released metals; N_SN / M = 0.011132
  against an independent quadrature of the Kroupa IMF;
* time steps after the explosion: every heated particle is cut at once to the shortest step of that sync point,
  and for 20 steps none has a step longer than 4x (2 bins) the shortest among its neighbours within its h;
* momentum (a star moving through the gas): the explosion conserves the total momentum to round-off, and the
  run's energy check (E_tot - E_gained + E_lost) closes to a fraction of the injected energy;
* the explosion time: the probability of not having exploded by age t is n_sn_remaining(t) / n_sn_total
  (eq. 33 telescopes), for 4000 synthetic stars (the model's ``apply`` on synthetic StepContexts).
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from eunha.config import load_parameters
from eunha.constants import SOLAR_MASS_G, physical_unit_triplet
from eunha.feedback.okamoto08 import SN_STATE
from eunha.particles import ParticleSet, merge_fields
from eunha.simulation import Simulation
from eunha.star_formation.katz92 import STAR_FIELDS
from eunha.subgrid import StepContext

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "star_formation" / "single_population.yml"
DATA = ROOT.parent / "shared" / "data"

#: one Myr in the run's time unit (kpc / (km/s) = 977.79 Myr)
MYR = 1.0 / 977.792221
STAR_AGE_MYR, RUN_MYR = 36.0, 2.0
#: exact in-memory totals (internal units) against the population's budget: sums of <= 32 terms
BUDGET_RTOL = 1e-10
#: the logs print 10 significant digits (%.10g): up to 5e-10 relative rounding
PRINTED_RTOL = 6e-10
#: conserved masses: sums of 1729 float64 values
MASS_RTOL = 1e-12
#: momentum before / after the explosion: the merger of ejecta and gas in float64
MOMENTUM_RTOL = 1e-12
#: energy check of the blast run, as a fraction of the injected SN energy (5.6e11 internal units against an
#: initial thermal energy of 9.4e9).  Measured ~0.7-0.9%: a point blast of 1.1e55 erg in ~8-32 particles of a
#: 12^3 lattice, integrated with individual steps for 2 Myr; the explosion step itself closes to 1e-12 (the
#: thermal energy is m' u' at once: entropy SPH's set_mass_and_internal_energy holds u until the next density
#: estimate, when A is recomputed from it), the rest is the SPH time integration of the unresolved blast.
ENERGY_TOL = 2e-2
#: Kroupa (2001) 0.1-100 Msun, SN II 8-100 Msun: number of SN II per Msun formed
N_SN_PER_MSUN = 0.011132


@pytest.fixture(autouse=True)
def _data(monkeypatch):
    if not (DATA / "yields").is_dir() and not __import__("os").environ.get("EUNHA_DATA_DIR"):
        pytest.skip("no yields/lifetimes data (EUNHA_DATA_DIR)")
    if not __import__("os").environ.get("EUNHA_DATA_DIR"):
        monkeypatch.setenv("EUNHA_DATA_DIR", str(DATA))


def _params(*extra):
    return load_parameters(EXAMPLE, [
        "InitialConditions:particles_per_side=12", "Run:box_size=3.0", "InitialConditions:star_mass=1.0e6",
        f"InitialConditions:star_age_Myr={STAR_AGE_MYR}", f"TimeIntegration:time_end={RUN_MYR * MYR}",
        "Feedback:max_star_timestep_Myr=0.25", "Output:times=[]", "Output:initial_snapshot=false",
        "Output:check_after_run=false", "Restarts:enabled=false", *extra])


def _feedback(sim):
    return next(m for m in sim.models if m.family == "feedback")


def _totals(sim):
    gas, stars = sim.particles["gas"], sim.particles["stars"]
    mass = float(np.sum(gas.mass)) + float(np.sum(stars.mass))
    metals_gas = float(np.sum(gas.mass * gas.metallicity))
    metals_star = float(np.sum(stars.mass * stars.metallicity))
    return mass, metals_gas, metals_star


def _momentum(sim):
    return sum(np.sum(ps.mass[:, None] * ps.vel, axis=0) for ps in sim.particles.values())


def _log(path):
    return np.loadtxt(path, comments="#", ndmin=2)


def _kroupa_n_sn_per_msun():
    """Independent: phi ~ m^-1.3 below 0.5 Msun, 0.5 m^-2.3 above (continuous), N(8-100) / M(0.1-100)."""
    phi = lambda m: m ** -1.3 if m < 0.5 else 0.5 * m ** -2.3  # noqa: E731
    mass = quad(lambda m: m * phi(m), 0.1, 0.5, epsrel=1e-13)[0] + quad(lambda m: m * phi(m), 0.5, 100,
                                                                          epsrel=1e-13)[0]
    return quad(phi, 8.0, 100.0, epsrel=1e-13)[0] / mass


def test_the_population_budget_is_delivered_to_round_off(tmp_path):
    sim = Simulation(_params(), tmp_path)
    model = _feedback(sim)
    pop = model.population
    stars = sim.particles["stars"]
    _, mass_unit, velocity = physical_unit_triplet(sim.params)
    msun = SOLAR_MASS_G / mass_unit  # one Msun, internal
    m0, z_star = float(stars.initial_mass[0]), float(stars.metallicity[0])
    assert float(np.max(sim.particles["gas"].metallicity)) == 0.0
    mass0, metals_gas0, metals_star0 = _totals(sim)
    summary = sim.run()
    assert summary.steps > 10 and stars is sim.particles["stars"] and stars.sn_done[0] == 1

    # the budget, from the population alone (per Msun formed, times the star's mass)
    m_star_msun = m0 / msun
    n_sn = pop.n_sn_total * m_star_msun
    energy_erg = n_sn * 1e51
    ejecta_msun, metals_msun = (x * m_star_msun for x in pop.ejecta_remaining(0.0, z_star))
    assert pop.n_sn_total == pytest.approx(_kroupa_n_sn_per_msun(), rel=1e-10)
    assert round(pop.n_sn_total, 6) == N_SN_PER_MSUN

    tallies = sim.diagnostics.tallies  # exact totals, internal units
    erg = mass_unit * velocity**2
    assert tallies["feedback_energy"] * erg == pytest.approx(energy_erg, rel=BUDGET_RTOL)
    assert summary.extra["subgrid_energy"] * erg == pytest.approx(energy_erg, rel=BUDGET_RTOL)
    assert tallies["metals_released"] / msun == pytest.approx(metals_msun, rel=BUDGET_RTOL)
    assert tallies["mass_returned"] / msun == pytest.approx(ejecta_msun, rel=BUDGET_RTOL)
    assert tallies["supernovae"] == pytest.approx(n_sn, rel=BUDGET_RTOL)

    # the logs (10 printed digits): sfr.txt in erg and Msun, timesteps.txt in internal units
    sfr = _log(tmp_path / "sfr.txt")[-1]
    e_sn, m_metals, m_returned, n_printed = sfr[8], sfr[9], sfr[10], sfr[11]
    assert e_sn == pytest.approx(energy_erg, rel=PRINTED_RTOL)
    assert m_metals == pytest.approx(metals_msun, rel=PRINTED_RTOL)
    assert m_returned == pytest.approx(ejecta_msun, rel=PRINTED_RTOL)
    assert n_printed == pytest.approx(n_sn, rel=PRINTED_RTOL)  # logged with 10 digits
    steps = _log(tmp_path / "timesteps.txt")[-1]
    e_feedback, m_metals_log, e_gained, e_lost = steps[-4], steps[-3], steps[-2], steps[-1]
    assert e_feedback * erg == pytest.approx(energy_erg, rel=PRINTED_RTOL)
    assert e_gained * erg == pytest.approx(energy_erg, rel=PRINTED_RTOL) and e_lost == 0.0
    assert m_metals_log / msun == pytest.approx(metals_msun, rel=PRINTED_RTOL)

    # conservation: mass exactly; the star loses its ejecta and keeps its Z; the gas (Z = 0 at the start) holds
    # exactly the released metals, so the total metal mass grows by the net yield metals - Z_star ejecta
    mass1, metals_gas1, metals_star1 = _totals(sim)
    assert mass1 == pytest.approx(mass0, rel=MASS_RTOL)
    assert float(stars.mass[0]) == pytest.approx(m0 - ejecta_msun * msun, rel=MASS_RTOL)
    assert float(stars.metallicity[0]) == z_star
    assert metals_gas0 == 0.0
    assert metals_gas1 == pytest.approx(metals_msun * msun, rel=MASS_RTOL)
    assert metals_star1 == pytest.approx(metals_star0 - z_star * ejecta_msun * msun, rel=MASS_RTOL)
    assert metals_gas1 + metals_star1 == pytest.approx(
        metals_gas0 + metals_star0 + (metals_msun - z_star * ejecta_msun) * msun, rel=MASS_RTOL)


def _neighbour_min_bins(gas, idx, box):
    """Smallest time bin among the gas particles within h_i of each particle idx (brute force, periodic)."""
    out = np.empty(idx.size, dtype=np.int64)
    for k, i in enumerate(idx):
        d = gas.pos - gas.pos[i]
        d -= box * np.round(d / box)
        near = np.flatnonzero(np.sum(d**2, axis=1) < gas.h[i] ** 2)
        near = near[near != i]
        out[k] = int(gas.time_bin[near].min())
    return out


def test_heated_particles_are_woken_and_limited(tmp_path, monkeypatch):
    sim = Simulation(_params(), tmp_path)
    model = _feedback(sim)
    stepper = sim.stepper
    seen = {}
    original = type(stepper)._wake

    def spy(self, particles, active, ti_now, wake):  # the shortest step assigned at this sync point
        seen["shortest"] = int(min(ps.time_bin[active[k]].min() for k, ps in particles.items() if active[k].size))
        seen["ti_now"] = int(ti_now)
        return original(self, particles, active, ti_now, wake)

    monkeypatch.setattr(type(stepper), "_wake", spy)
    sim._prepare_output_dir()
    sim.diagnostics.start_clock()
    sim._start()
    stars = sim.particles["stars"]
    box = sim.box
    heated, checked = None, 0
    try:
        while not sim.timeline.done() and checked < 20:
            seen.clear()
            sim.step()
            gas = sim.particles["gas"]
            if heated is None and stars.sn_done[0] == 1:
                heated = model.last_heated
                assert heated.size >= 8
                assert seen, "the explosion requested no wake-up"
                ti_now = int(sim.timeline.ti_current)
                assert seen["ti_now"] == ti_now
                # every heated particle's step ends no later than the shortest step of this sync point
                assert np.all(gas.ti_end[heated] <= ti_now + (1 << seen["shortest"])), (
                    gas.time_bin[heated], seen["shortest"])
                assert np.all(gas.ti_begin[heated] <= ti_now)
                continue
            if heated is not None:
                checked += 1
                nb_min = _neighbour_min_bins(gas, heated, box)
                # step <= 4x the shortest neighbour step: bin <= neighbours' + 2
                bad = gas.time_bin[heated].astype(np.int64) > nb_min + 2
                assert not bad.any(), (sim.step_count, gas.time_bin[heated][bad], nb_min[bad])
    finally:
        sim.diagnostics.close()
    assert heated is not None, "the star did not explode"
    assert checked == 20


def test_momentum_and_energy_with_a_moving_star(tmp_path, monkeypatch):
    sim = Simulation(_params(), tmp_path)
    model = _feedback(sim)
    stars = sim.particles["stars"]
    stars.vel[0] = (30.0, -20.0, 10.0)  # km/s relative to the gas at rest
    ejecta_v = stars.vel[0].copy()
    records = []
    original = model.apply

    def spy(ctx):
        before = _momentum(sim)
        done = int(stars.sn_done[0])
        original(ctx)
        if stars.sn_done[0] and not done:
            records.append((before, _momentum(sim), float(stars.mass[0])))

    monkeypatch.setattr(model, "apply", spy)
    p0 = _momentum(sim)
    summary = sim.run()
    assert len(records) == 1, "the star must explode once"
    before, after, m_after = records[0]
    scale = float(np.linalg.norm(p0))
    assert scale > 0
    np.testing.assert_allclose(after, before, rtol=0, atol=MOMENTUM_RTOL * scale)
    np.testing.assert_array_equal(stars.vel[0], ejecta_v)  # the star keeps its velocity, loses mass
    # (not asserted: the total momentum at the full sync points after the blast differs from the initial one by
    # ~17% of the star's momentum, ~3e-3 of sum |m v| of the blast: the one-sided kicks of individual steps, the
    # heated particles being woken to steps 4-16x shorter than their neighbours')
    gained = summary.extra["subgrid_energy"]
    assert gained > 10 * abs(summary.energy_initial)
    # timesteps.txt: E_tot - (E_gained - E_lost) at the first and last full sync points
    log = _log(tmp_path / "timesteps.txt")
    full = log[np.isfinite(log[:, 7])]
    corrected = full[:, 7] - (full[:, -2] - full[:, -1])
    drift = (corrected[-1] - corrected[0]) / full[-1, -2]
    assert abs(drift) < ENERGY_TOL, drift
    assert (summary.energy_final - summary.energy_initial) / gained == pytest.approx(drift, abs=1e-8)


def test_with_cooling_the_radiated_energy_is_recorded_and_the_check_closes(tmp_path):
    """The same blast with the CLOUDY cooling on (z = 0, n_H = 0.1 cm^-3: shielded; solar-metallicity ejecta):
    the energy radiated is recorded as E_lost and E_tot - (E_gained - E_lost) still closes to ENERGY_TOL of E_SN."""
    tables = DATA / "cooling"
    if not (tables / "CloudyData_noUVB.h5").is_file():
        pytest.skip(f"cooling tables not found in {tables}")
    summary = Simulation(_params("Cooling:model=cloudy_tables", f"Cooling:tables_dir={tables}"), tmp_path).run()
    log = _log(tmp_path / "timesteps.txt")
    full = log[np.isfinite(log[:, 7])]
    e_sn = float(log[-1, -4])  # E_feedback (then M_metals, E_gained, E_lost)
    lost = float(log[-1, -1])
    assert e_sn > 0
    assert lost > 1e-3 * e_sn, (lost, e_sn)  # the blast radiates; measured 0.3% of E_SN in its first 2 Myr
    corrected = full[:, 7] - (full[:, -2] - full[:, -1])
    drift = (corrected[-1] - corrected[0]) / e_sn
    assert abs(drift) < ENERGY_TOL, drift
    assert summary.energy_final == pytest.approx(corrected[-1], rel=1e-8)  # the log prints 10 digits


# ------------------------------------------------------------------------------------- explosion times

#: two groups of 2000; KS: sup |F_emp - F| over the step ends, P(D > 1.63 / sqrt(2000) = 0.036) ~ 1% for a
#: continuous F (conservative for the step function here); measured D = 0.017 and 0.013
N_STARS = 4000


def test_explosion_ages_follow_the_remaining_sn_fraction(tmp_path, monkeypatch):
    """P(not exploded by age t) = n_sn_remaining(t) / n_sn_total for steps of any length: half the stars take
    steps of 0.5 Myr, half of 0.3 Myr (eq. 33 telescopes over the steps)."""
    sim = Simulation(_params(), tmp_path)
    model = _feedback(sim)
    pop = model.population
    z = 0.02
    fields = merge_fields(ParticleSet.empty("stars", 0).fields, STAR_FIELDS + (SN_STATE,))
    stars = ParticleSet.empty("stars", N_STARS, fields)
    stars.set("ids", np.arange(1, N_STARS + 1) * 7919)
    stars.set("metallicity", z)
    stars.set("initial_mass", 1.0e-4)
    stars.set("mass", 1.0e-4)
    stars.set("birth_time", 0.0)
    gas = sim.particles["gas"]
    exploded_at = np.full(N_STARS, np.nan)

    def record(ctx, stars_, gas_, sel, energy, ejecta, metals):
        assert np.all(np.isnan(exploded_at[sel]))
        exploded_at[sel] = ctx.time
        # the whole budget of each exploding star, whatever its age
        np.testing.assert_allclose(energy, model.budget(np.zeros(sel.size), z, 1.0e-4)[1], rtol=1e-14)

    monkeypatch.setattr(model, "_distribute", record)
    groups = {0.5: np.arange(0, N_STARS, 2), 0.3: np.arange(1, N_STARS, 2)}
    t_last = pop.t_last_Myr(z)
    ages = {}
    for dt_myr, members in groups.items():
        n_steps = int(np.ceil((t_last + 1.0) / dt_myr))
        ends = np.arange(1, n_steps + 1) * dt_myr
        ages[dt_myr] = ends
        for k, t_end in enumerate(ends, start=1):
            act = members[stars.sn_done[members] == 0]
            stars.ti_end[act] = k * 1000 + int(dt_myr * 10)
            ctx = StepContext({"stars": stars, "gas": gas}, {"stars": act, "gas": np.zeros(0, np.int64)},
                              {"stars": np.full(act.size, dt_myr * model.myr)}, t_end * model.myr, 1.0, 0.0, k)
            model.apply(ctx)
        assert np.all(stars.sn_done[members] == 1) and np.all(np.isfinite(exploded_at[members]))
    for dt_myr, members in groups.items():
        ends = ages[dt_myr]
        age = exploded_at[members] / model.myr
        survived = np.array([np.mean(age > t + 1e-9) for t in ends])
        expected = pop.n_sn_remaining(ends, z) / pop.n_sn_total
        d = float(np.max(np.abs(survived - expected)))
        assert d < 1.63 / np.sqrt(members.size), (dt_myr, d)
        # no explosion before the first SN II, all by the last
        assert age.min() >= pop.t_first_Myr(z) - 1e-9 and age.max() <= t_last + dt_myr + 1e-9


def test_stars_older_than_their_last_sn_never_explode(tmp_path, monkeypatch):
    """An initial star older than its last SN II progenitor (the disc_galaxy problem's 5 Gyr old disc) has nothing
    left: P_SN = 0 at its first step, no energy is released, and it is marked done (no more 1 Myr step limit)."""
    sim = Simulation(_params(), tmp_path)
    model = _feedback(sim)
    n = 64
    fields = merge_fields(ParticleSet.empty("stars", 0).fields, STAR_FIELDS + (SN_STATE,))
    stars = ParticleSet.empty("stars", n, fields)
    stars.set("ids", np.arange(1, n + 1))
    stars.set("metallicity", 0.02)
    stars.set("initial_mass", 1.0e-4)
    stars.set("mass", 1.0e-4)
    stars.set("birth_time", -5000.0 * model.myr)
    stars.ti_end[:] = 1000
    calls = []
    monkeypatch.setattr(model, "_distribute", lambda *a: calls.append(a))
    ctx = StepContext({"stars": stars, "gas": sim.particles["gas"]},
                      {"stars": np.arange(n), "gas": np.zeros(0, np.int64)},
                      {"stars": np.full(n, 0.5 * model.myr)}, 0.5 * model.myr, 1.0, 0.0, 1)
    model.apply(ctx)
    assert not calls
    assert np.all(stars.sn_done == 1)
    assert np.all(np.isinf(model.timestep(stars, np.arange(n), 1.0)))
