"""The seam for subgrid astrophysics: cooling, star formation and feedback as plug-in models.

Each family is a package (:mod:`eunha.cooling`, :mod:`eunha.star_formation`, :mod:`eunha.feedback`) with a
registry ``MODELS`` (name -> class), a ``none`` model that does nothing, and the interface below; the parameter
file selects one per family (``Cooling: {model: none}``).  The main loop calls every family once per step, after
the second half kick (GADGET-4's ``calculate_non_standard_physics_end_of_step``), in the order cooling, star
formation, feedback, with the active particles and the physical time each of them has just been integrated over.
The ``none`` models make the loop free of "is cooling on?" branches.

Rules for a model (docs/architecture.md):

* gas is touched only through the hydro scheme's accessors (``ctx.hydro.physical_internal_energy``,
  ``set_physical_internal_energy``, ``add_physical_internal_energy``, ``physical_density``,
  ``physical_smoothing_length``, ``internal_energy_rate``, ``last_neighbours``), never through the scheme's own
  variable, so any model works with any scheme (SWIFT's ``hydro_get_physical_internal_energy``);
* fields are declared once, by :meth:`SubgridModel.fields`; the run adds them to its particle sets, snapshots
  and restarts;
* energy a model adds to (or removes from) the gas is reported with :meth:`StepContext.add_energy`, so the
  run's energy check closes (``E_gained`` and ``E_lost`` in ``timesteps.txt``);
* a model may turn particles into another type (gas into stars) with :meth:`StepContext.convert`; the loop
  carries the conversions out after all models of the step, keeping IDs (:func:`convert_in_step`);
* a model sees the particles it is given (``ctx.particles`` and ``ctx.active``), never assumes they are all
  the particles of the run (a domain of an MPI run plus its imported neighbours), and keeps random streams that
  do not depend on the order it is given particles in;
* whatever it must remember between steps goes into :meth:`SubgridModel.state` (restarts are bit for bit).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .particles import FieldSpec, ParticleSet

__all__ = ["SubgridModel", "StepContext", "Conversion", "FAMILIES", "TALLIES", "make_models", "apply_models", "convert_particles", "convert_in_step"]

log = logging.getLogger(__name__)


@dataclass
class Conversion:
    """A request to turn particles ``index`` of ``source`` into ``target`` particles, with ``values`` set on them
    (field name -> array, one value per particle)."""

    source: str
    index: np.ndarray
    target: str
    values: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class StepContext:
    """What a model gets in each step.

    Attributes
    ----------
    particles : the particle sets the model may act on (kind -> ParticleSet).
    active : kind -> indices of the particles whose step ended now (their variables are full-step values).
    dt : kind -> physical time each active particle has just been integrated over (internal units).
    time : simulation time at the end of the step (the scale factor in cosmological runs).
    a : scale factor (1 in Newtonian runs); ``redshift`` = 1/a - 1 (0 in Newtonian runs).
    step : the step number.
    hydro : the hydro scheme (the gas accessors), or None without hydrodynamics.
    energy_gained, energy_lost : physical energy put into / taken out of the gas by models in this step
        (:meth:`add_energy`; both >= 0).
    conversions : requests queued with :meth:`convert`.
    models : the run's models by family (``ctx.models["cooling"].temperature(...)``).
    tallies : totals of this step by name (:meth:`tally`; ``sfr.txt`` and ``timesteps.txt`` sum them over the run).
    wake : kind -> list of (indices, time bin) of particles whose steps must end no later than a step of that bin
        from now (:meth:`wake_up`; the time-step limiter's wake-up, SWIFT's ``timestep_sync_part``).
    """

    particles: dict[str, ParticleSet]
    active: dict[str, np.ndarray]
    dt: dict[str, np.ndarray]
    time: float
    a: float
    redshift: float
    step: int
    hydro: Any = None
    energy_gained: float = 0.0
    energy_lost: float = 0.0
    conversions: list[Conversion] = field(default_factory=list)
    models: dict[str, Any] = field(default_factory=dict)
    tallies: dict[str, float] = field(default_factory=dict)
    wake: dict[str, list] = field(default_factory=dict)
    clock: Any = None

    def age(self, birth_time) -> np.ndarray:
        """Physical time (internal units) from ``birth_time`` (a time; the scale factor in cosmological runs) to
        now."""
        bt = np.asarray(birth_time, dtype=np.float64)
        if self.clock is None or not self.clock.comoving:
            return self.time - bt
        return np.asarray(self.clock.physical_time(np.log(bt), np.full(bt.shape, np.log(self.time))))

    def tally(self, name: str, value) -> None:
        """Add ``value`` (internal units) to this step's total ``name`` (see :data:`TALLIES`)."""
        if name not in TALLIES:
            raise KeyError(f"unknown tally {name!r}; known: {sorted(TALLIES)}")
        self.tallies[name] = self.tallies.get(name, 0.0) + float(value)

    def wake_up(self, kind: str, index, time_bin: int | str | None = None) -> None:
        """Cut the steps of particles ``index`` of ``kind`` so that they end within one step of bin ``time_bin``
        from now; None: within the shortest step active now, i.e. at once (a particle heated by feedback must
        not keep its long step: SWIFT's ``timestep_sync_part``); ``"neighbours"``: within 4 times the shortest
        step given to the particles of the earlier requests of this step (the limiter's factor, for the
        neighbours of heated particles).  Applied when the new steps are assigned."""
        index = np.asarray(index, dtype=np.int64)
        if index.size:
            tb = time_bin if time_bin in (None, "neighbours") else int(time_bin)
            self.wake.setdefault(kind, []).append((index, tb))

    def add_energy(self, energy) -> None:
        """Record ``energy`` put into the gas (physical, internal units; a number or one value per particle,
        negative for losses: radiated energy); gains and losses are summed separately."""
        e = np.asarray(energy, dtype=np.float64)
        self.energy_gained += float(np.sum(np.where(e > 0, e, 0.0)))
        self.energy_lost -= float(np.sum(np.where(e < 0, e, 0.0)))

    @property
    def energy_added(self) -> float:
        """Net energy put into the gas in this step."""
        return self.energy_gained - self.energy_lost

    def convert(self, source: str, index, target: str, values: dict[str, np.ndarray] | None = None) -> None:
        """Turn particles ``index`` of ``source`` into ``target`` particles at the end of the step."""
        index = np.asarray(index, dtype=np.int64)
        if index.size:
            self.conversions.append(Conversion(source, index, target, dict(values or {})))


class SubgridModel:
    """Base class of the subgrid models; every method has a do-nothing default.

    Parameters
    ----------
    section : the model's parameter section (``params.Cooling`` ...).
    params : the whole run description (units, cosmology, hydro).
    """

    #: family ("cooling", "star_formation", "feedback") and name in the family's registry
    family: ClassVar[str] = ""
    name: ClassVar[str] = ""

    def __init__(self, section, params):
        self.section = section
        self.params = params

    def fields(self) -> dict[str, tuple[FieldSpec, ...]]:
        """Particle fields the model adds, by particle kind."""
        return {}

    def check(self, particles: dict[str, ParticleSet], hydro) -> None:
        """Refuse a run the model cannot do (raise ValueError naming the culprit), before the first step."""

    def timestep(self, ps: ParticleSet, idx: np.ndarray, a: float) -> np.ndarray | None:
        """Largest physical step of particles ``idx`` of ``ps`` the model allows; None: no limit."""
        return None

    def apply(self, ctx: StepContext) -> None:
        """Act on the active particles over their step (see :class:`StepContext`)."""

    def snapshot_outputs(self, ps: ParticleSet, state: dict[str, np.ndarray], a: float) -> dict:
        """Derived datasets of particles ``ps`` at a snapshot (``{name: SnapshotDataset}``)."""
        return {}

    def state(self) -> dict:
        """What the model must remember across a restart (JSON-friendly, numpy arrays allowed)."""
        return {}

    def restore(self, state: dict) -> None:
        """Take back :meth:`state` after a restart."""


#: totals models report per step (:meth:`StepContext.tally`), internal units; name -> description
TALLIES = {
    "stellar_mass_formed": "mass of gas turned into stars",
    "stars_formed": "number of star particles formed",
    "feedback_energy": "energy injected into the gas by stellar feedback (also in E_gained)",
    "metals_released": "metal mass given to the gas by stellar feedback",
    "mass_returned": "mass returned from stars to the gas by stellar feedback",
    "supernovae": "number of SN II exploded",
}

#: the families in the order the loop calls them
FAMILIES = ("cooling", "star_formation", "feedback")
#: parameter-file section of each family
SECTIONS = {"cooling": "Cooling", "star_formation": "StarFormation", "feedback": "Feedback"}


def make_models(params) -> list[SubgridModel]:
    """One model per family, as the parameter file selects (``<Section>.model``)."""
    from . import cooling, feedback, star_formation

    registries = {"cooling": cooling.MODELS, "star_formation": star_formation.MODELS, "feedback": feedback.MODELS}
    out = []
    for family in FAMILIES:
        section = getattr(params, SECTIONS[family])
        registry = registries[family]
        if section.model not in registry:
            raise ValueError(f"{SECTIONS[family]}.model {section.model!r} is not one of {sorted(registry)}")
        out.append(registry[section.model](section, params))
    return out


class _OnDemand(dict):
    """A dict whose missing values are computed (and kept) by ``fn(key)`` when first asked for."""

    def __init__(self, fn):
        super().__init__()
        self._fn = fn

    def __missing__(self, key):
        value = self[key] = self._fn(key)
        return value


def apply_models(models, particles, active, integrator, t: float, step: int, hydro) -> StepContext:
    """Call every model over the step the active particles just completed (timeline time ``t``): each active
    particle's physical step length is ``clock.physical_time(tau(ti_begin), tau(ti_end))``, computed when a model
    first asks for ``ctx.dt[kind]``."""
    clock = integrator.clock

    def step_lengths(k):
        ps, act = particles[k], active[k]
        return clock.physical_time(integrator.tau(ps.ti_begin[act]), integrator.tau(ps.ti_end[act]))

    dt = _OnDemand(step_lengths)  # computed only for the kinds a model asks for (none: nothing)
    a = clock.a(t)
    ctx = StepContext(particles, active, dt, clock.time_of(t), a, (1.0 / a - 1.0) if clock.comoving else 0.0, step,
                      hydro, models={m.family: m for m in models}, clock=clock)
    for model in models:
        model.apply(ctx)
    return ctx


def _remap_csr(targets, offsets, nb, keep, new_index):
    """A CSR neighbour list (rows ``targets``) without the removed particles (``keep`` False), renumbered."""
    counts = np.diff(offsets)
    row_of = np.repeat(np.arange(targets.size), counts)
    ok = keep[nb] & keep[targets][row_of]
    rows_kept = keep[targets]
    new_counts = np.bincount(row_of[ok], minlength=targets.size)[rows_kept]
    new_offsets = np.zeros(new_counts.size + 1, dtype=offsets.dtype)
    np.cumsum(new_counts, out=new_offsets[1:])
    return new_index[targets[rows_kept]], new_offsets, new_index[nb[ok]].astype(nb.dtype)


def convert_in_step(particles: dict[str, ParticleSet], ctx: StepContext, active: dict[str, np.ndarray], hydro,
                    fields_of, kinds):
    """Carry out the conversions of a step right after the models, so that the energies, snapshots, new steps
    and kicks of this sync point see the particles as they are now; the step's index sets are renumbered: the
    active sets (a converted particle is active in its new type: its step ended now), the wake-up requests and
    the hydro scheme's force neighbour lists (the limiter's).  Returns (particles, active)."""
    if not ctx.conversions:
        return particles, active
    removed = {}
    for conv in ctx.conversions:
        mask = removed.setdefault(conv.source, np.zeros(particles[conv.source].n, dtype=np.bool_))
        mask[conv.index] = True
    before = {k: ps.n for k, ps in particles.items()}
    particles = convert_particles(particles, ctx.conversions, fields_of, kinds)
    active = dict(active)
    for kind, ps in particles.items():
        if kind in removed:
            keep = ~removed[kind]
            new_index = np.cumsum(keep) - 1
            act = active[kind]
            active[kind] = new_index[act[keep[act]]]
            reqs = ctx.wake.get(kind, [])
            ctx.wake[kind] = [(new_index[i[keep[i]]], b) for i, b in reqs]
            if kind == "gas" and hydro is not None:
                hydro.invalidate_tree()
            if kind == "gas" and hydro is not None and hydro.last_neighbours is not None:
                hydro.last_neighbours = _remap_csr(*hydro.last_neighbours, keep, new_index)
        else:
            old_n = before.get(kind, 0)
            act = active.get(kind, np.zeros(0, dtype=np.int64))
            active[kind] = np.concatenate([act, np.arange(old_n, ps.n, dtype=np.int64)])
    ctx.conversions = []
    return particles, active


def convert_particles(particles: dict[str, ParticleSet], conversions, fields_of, kinds) -> dict[str, ParticleSet]:
    """Carry out the conversions (gas -> stars ...), keeping IDs; a target type the run did not have yet is
    created with the run's fields ``fields_of(kind)``.  Returns the particle dict in ``kinds`` order."""
    for conv in conversions:
        moved = particles[conv.source].take(conv.index)
        if conv.target not in particles:
            particles[conv.target] = ParticleSet.empty(conv.target, 0, fields_of(conv.target))
        dest = particles[conv.target]
        first = dest.n
        dest.extend(moved)
        for name, values in conv.values.items():
            dest.data[name][first:] = values
        log.debug("%d %s particles became %s", moved.n, conv.source, conv.target)
    return {k: particles[k] for k in kinds if k in particles}
