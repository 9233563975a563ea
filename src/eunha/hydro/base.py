"""The interface every hydro scheme implements (``Hydro: {scheme: ...}``, registry :data:`eunha.hydro.SCHEMES`).

A scheme owns its thermodynamics: which variable it integrates (entropy, internal energy, ...), the equation of
state, its auxiliary fields and how they appear in snapshots.  The main loop, the integrator, the time-step
criteria and the subgrid models only use what is declared here, so a second scheme is added by writing one
class (and registering it) without touching them (SWIFT keeps the same split: ``hydro_get_*`` /
``hydro_set_*`` accessors in every ``src/hydro/<Scheme>/hydro.h``).

Frames.  The loop gives positions in internal units, comoving in cosmological runs, and a :class:`Frame`
(scale factor a and Hubble rate H at the time of evaluation); the scheme converts to whatever frame its kernels
work in.  Accelerations it stores in ``acc_hydro`` are those the clock's ``hydrokick`` factor integrates.

Leapfrog.  :attr:`HydroScheme.INTEGRATED` lists (variable, rate) field pairs: the integrator kicks
``variable += rate * physical_time`` with the velocity kicks and predicts ``variable + rate * (t - t_mid)``, the
same way for every scheme.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from ..particles import FieldSpec, ParticleSet

__all__ = ["Frame", "HydroScheme", "list_rows"]


def list_rows(targets: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Rows of the particles ``idx`` in neighbour lists whose rows are ``targets`` (any order, no repeats):
    -1 where a particle has no row (:attr:`HydroScheme.last_neighbours`)."""
    idx = np.asarray(idx, dtype=np.int64)
    if targets.size == 0:
        return np.full(idx.shape, -1, dtype=np.int64)
    order = np.argsort(targets, kind="stable")
    srt = targets[order]
    pos = np.minimum(np.searchsorted(srt, idx), srt.size - 1)
    return np.where(srt[pos] == idx, order[pos], -1)


@dataclass(frozen=True)
class Frame:
    """Where and when a hydro evaluation happens: scale factor ``a`` and Hubble rate ``hubble`` (1 and 0 in a
    Newtonian run), in the run's internal units."""

    a: float = 1.0
    hubble: float = 0.0

    @property
    def comoving(self) -> bool:
        return self.a != 1.0 or self.hubble != 0.0


class HydroScheme:
    """Base class of the hydro schemes.  Methods raise NotImplementedError unless a default is sensible.

    Class attributes
    ----------------
    FIELDS : gas fields the scheme adds to :data:`eunha.particles.REGISTRY` (its variable, rates, auxiliaries).
    INTEGRATED : (variable, rate) pairs the integrator kicks and predicts with physical time.
    POSITIVE : the INTEGRATED variables that a kick or a prediction may lower by at most half.
    FINITE : fields checked for NaN / inf on the active gas after each force computation.
    """

    FIELDS: ClassVar[tuple[FieldSpec, ...]] = ()
    INTEGRATED: ClassVar[tuple[tuple[str, str], ...]] = ()
    #: INTEGRATED variables that must stay positive (entropy, energy): a half kick lowers one by at most half
    #: (its rate is clamped, :func:`eunha.integrator._limit_decrease`) and a prediction by at most half
    POSITIVE: ClassVar[tuple[str, ...]] = ()
    FINITE: ClassVar[tuple[str, ...]] = ("acc_hydro", "rho", "h")

    #: the force neighbour lists of the last :meth:`update` (targets, offsets, flat indices): the time-step
    #: limiter and subgrid models use them.  ``targets`` are the active gas of the step in the scheme's order (not
    #: necessarily ascending; the SPH schemes use the tree order): look rows up with :func:`list_rows`
    last_neighbours: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    # -- the step ---------------------------------------------------------------------------------------
    def update(self, gas: ParticleSet, vel: np.ndarray, predicted: dict[str, np.ndarray], active: np.ndarray,
               frame: Frame, elapsed: Callable[[], np.ndarray], timers: dict[str, float]) -> None:
        """Densities and hydro forces of the ``active`` gas at the current time, into the gas fields.

        ``vel`` are velocities of every gas particle predicted to now, ``predicted`` the scheme's INTEGRATED
        variables predicted to now; ``elapsed()`` the physical time since each particle's last density
        estimate (for predicting inactive neighbours).  Adds wall seconds to ``timers`` ("tree", "density",
        "force")."""
        raise NotImplementedError

    def invalidate_tree(self) -> None:
        """Build the neighbour tree afresh at the next :meth:`update` (after a restart file is written, so that a
        run resumed from it, which starts with a fresh tree, continues bit for bit; after particles are removed or
        converted).  Schemes without a persistent tree ignore it."""

    def densities(self, gas: ParticleSet, pos: np.ndarray, vel: np.ndarray, frame: Frame) -> dict[str, np.ndarray]:
        """Smoothing lengths and densities of every gas particle at positions ``pos`` (for snapshots between
        sync points): ``{"h": ..., "rho": ...}``, comoving."""
        raise NotImplementedError

    # -- thermodynamics (the accessors subgrid models use) ---------------------------------------------------
    def physical_internal_energy(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0,
                                 values: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """Specific internal energy u of particles ``idx``, physical (``values``: use these arrays of the
        scheme's variable and the density, e.g. predicted ones, instead of the stored ones)."""
        raise NotImplementedError

    def set_physical_internal_energy(self, gas: ParticleSet, idx: np.ndarray, u: np.ndarray, a: float = 1.0) -> None:
        """Set u of the *active* particles ``idx`` (whose variables are at the end of their step)."""
        raise NotImplementedError

    def add_physical_internal_energy(self, gas: ParticleSet, idx: np.ndarray, du: np.ndarray, a: float = 1.0) -> None:
        """Add ``du`` to u of particles ``idx`` at their current density (active or not: the predicted value
        moves by the same amount)."""
        raise NotImplementedError

    def physical_density(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> np.ndarray:
        """SPH density of particles ``idx`` (last estimate), physical."""
        return gas.rho[idx] / a**3

    def physical_smoothing_length(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> np.ndarray:
        """Kernel support radius of particles ``idx``, physical."""
        return gas.h[idx] * a

    def set_mass_and_internal_energy(self, gas: ParticleSet, idx: np.ndarray, mass: np.ndarray, u: np.ndarray,
                                     a: float = 1.0) -> None:
        """Set new masses and physical u of particles ``idx`` (mass return from stars): the scheme keeps u
        through the density change the new masses cause."""
        raise NotImplementedError

    def hold_internal_energy(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> None:
        """Keep the present physical u of particles ``idx`` through the density change at their next density
        estimate (their neighbours' masses changed: a neighbour became a star)."""
        raise NotImplementedError

    def sound_speed(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> np.ndarray:
        """Physical sound speed of particles ``idx`` from their present state (stored density)."""
        raise NotImplementedError

    def velocity_divergence(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> np.ndarray:
        """Divergence of the peculiar velocity, physical (per unit physical time), of particles ``idx`` at their
        last density estimate."""
        raise NotImplementedError

    def internal_energy_rate(self, gas: ParticleSet, idx: np.ndarray, a: float = 1.0) -> np.ndarray:
        """du/dt of the hydrodynamics at the last force computation (physical, per unit physical time):
        compression and dissipation; cooling models add their rate to it (GADGET, SWIFT)."""
        raise NotImplementedError

    def thermal_energy(self, gas: ParticleSet, a: float = 1.0) -> float:
        """Total thermal energy sum m u (physical) of the stored state."""
        return float(np.sum(gas.mass * self.physical_internal_energy(gas, slice(None), a)))

    # -- what the loop needs besides ----------------------------------------------------------------------
    def expansion_work_coefficient(self) -> float:
        """c in dE_int/dt = -c H E_int for adiabatic gas in an expanding background (3 (gamma - 1) for an
        ideal gas): the thermal term of the Layzer-Irvine equation."""
        raise NotImplementedError

    def physical_acceleration(self, acc_hydro: np.ndarray, a: float) -> np.ndarray:
        """The stored hydro acceleration as a physical peculiar acceleration (for step criteria)."""
        return acc_hydro

    def courant_steps(self, h: np.ndarray, vsig: np.ndarray, courant: float) -> np.ndarray:
        """Paper eq. 27: dt_i = C h_i / v_sig,i (h = support radius, v_sig from eq. 28), physical."""
        with np.errstate(divide="ignore"):
            return np.where(vsig > 0, courant * h / vsig, np.inf)

    def snapshot_units(self) -> dict[str, tuple[float, float, float, float]]:
        """Unit exponents of the scheme's fields whose :attr:`FieldSpec.units` is ``None``."""
        return {}

    def snapshot_outputs(self, gas: ParticleSet, state: dict[str, np.ndarray], a: float) -> dict:
        """Derived gas datasets at the snapshot time (``state``: the predicted arrays), as
        ``{dataset name: eunha.io.snapshot.SnapshotDataset}`` (e.g. InternalEnergy, Pressure)."""
        return {}
