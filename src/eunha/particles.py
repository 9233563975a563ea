"""Particle data: a struct of numpy arrays per particle type, described by a field registry.

Every field a particle type carries is declared once in a :class:`FieldSpec` (name, dtype, number of
components, snapshot dataset name, unit exponents, scale-factor exponent, one doc line, restart flag).
Allocation, reordering, selection, snapshot I/O and (later) MPI exchange loop over the registry, so adding
a field in one place makes it travel everywhere.

Conventions
-----------
* Coordinates are always (N, 3) float64; 1D and 2D runs leave unused components zero (SWIFT's convention).
* ``vel`` and ``entropy`` hold the *half-step* values of the kick-drift-kick leapfrog between a particle's
  kicks (see :mod:`eunha.integrator`), which predicts their values at any time.
* Units: internal units of the run (``Units`` section).  ``units`` below gives the exponents of
  (length, mass, time, temperature) of each field in those units; ``a_exponent`` is the power of the scale
  factor that converts a comoving value to a physical one (0 for non-cosmological runs' quantities).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

__all__ = ["FieldSpec", "ParticleSet", "GAS_FIELDS", "DM_FIELDS", "STAR_FIELDS", "REGISTRY", "PART_TYPE"]


@dataclass(frozen=True)
class FieldSpec:
    """One particle field.

    Attributes
    ----------
    name : attribute name on the :class:`ParticleSet` (``pos``, ``rho``...).
    dtype : numpy dtype.
    ncomp : number of components (3 for vectors, 1 for scalars).
    snapshot_name : HDF5 dataset name (GADGET/SWIFT), or ``None`` if never written to snapshots.
    units : exponents of (length, mass, time, temperature) in internal units; ``None`` where they depend
        on gamma (the entropic function A = P / rho**gamma), which the snapshot writer works out.
    a_exponent : power of the scale factor in physical = a**a_exponent * comoving.
    doc : one-line description.
    restart : kept in restart files.
    """

    name: str
    dtype: type
    ncomp: int
    snapshot_name: str | None
    units: tuple[float, float, float, float] | None
    a_exponent: float
    doc: str
    restart: bool = True


_L = (1.0, 0.0, 0.0, 0.0)
_V = (1.0, 0.0, -1.0, 0.0)
_ACC = (1.0, 0.0, -2.0, 0.0)
_M = (0.0, 1.0, 0.0, 0.0)
_NONE = (0.0, 0.0, 0.0, 0.0)
_RHO = (-3.0, 1.0, 0.0, 0.0)
_T = (0.0, 0.0, 1.0, 0.0)
_INVT = (0.0, 0.0, -1.0, 0.0)
_U = (2.0, 0.0, -2.0, 0.0)
_P = (-1.0, 1.0, -2.0, 0.0)

_COMMON = (
    FieldSpec("pos", np.float64, 3, "Coordinates", _L, 1.0, "Position (comoving in cosmological runs)"),
    FieldSpec("vel", np.float64, 3, "Velocities", _V, 0.0,
              "Velocity (half-step value of the leapfrog); canonical momentum p = a^2 dx/dt in cosmological runs"),
    FieldSpec("mass", np.float64, 1, "Masses", _M, 0.0, "Particle mass"),
    FieldSpec("ids", np.int64, 1, "ParticleIDs", _NONE, 0.0, "Unique particle identifier"),
    FieldSpec("acc", np.float64, 3, None, _ACC, 0.0,
              "Gravitational (+ external) acceleration at the last force computation; comoving -grad_x phi_c in "
              "cosmological runs"),
    FieldSpec("acc_pm", np.float64, 3, None, _ACC, 0.0,
              "Long-range (PM) gravitational acceleration of TreePM runs with a long-range step (else 0)"),
    FieldSpec("time_bin", np.int8, 1, None, _NONE, 0.0, "Step length in ticks is 2**time_bin (timeline.py)"),
    FieldSpec("ti_begin", np.int64, 1, None, _NONE, 0.0, "Integer time of the start of the current step"),
    FieldSpec("ti_end", np.int64, 1, None, _NONE, 0.0,
              "Integer time of the end of the current step (ti_begin + 2**time_bin unless cut by the limiter)"),
)

GAS_FIELDS: tuple[FieldSpec, ...] = _COMMON + (
    FieldSpec("h", np.float64, 1, "SmoothingLength", _L, 1.0,
              "Kernel support radius: distance to the N_ngb-th nearest gas particle, self included"),
    FieldSpec("rho", np.float64, 1, "Density", _RHO, -3.0, "SPH density (paper eq. 14)"),
    FieldSpec("entropy", np.float64, 1, "Entropy", None, 0.0,
              "Entropic function A = P / rho**gamma (half-step value); units depend on gamma"),
    FieldSpec("acc_hydro", np.float64, 3, None, _ACC, 0.0,
              "SPH acceleration (``acc`` holds gravity); comoving -grad_x P_c / rho_c in cosmological runs"),
    FieldSpec("dentropy_dt", np.float64, 1, None, _INVT, 0.0, "Rate of change of A from viscosity"),
    FieldSpec("f_gradh", np.float64, 1, None, _NONE, 0.0, "grad-h correction factor f_i (paper eq. 19)"),
    FieldSpec("div_v", np.float64, 1, None, _INVT, 0.0, "SPH velocity divergence"),
    FieldSpec("curl_v", np.float64, 1, None, _INVT, 0.0, "Magnitude of the SPH velocity curl"),
    FieldSpec("balsara", np.float64, 1, None, _NONE, 0.0, "Balsara shear-limiter factor (1 if off)", False),
    FieldSpec("vsig", np.float64, 1, None, _V, 0.0, "Maximum signal velocity over neighbours (eq. 28)"),
)

DM_FIELDS: tuple[FieldSpec, ...] = _COMMON

STAR_FIELDS: tuple[FieldSpec, ...] = _COMMON + (
    FieldSpec("birth_time", np.float64, 1, "BirthTime", _T, 0.0, "Time (or scale factor) of formation"),
)

REGISTRY: dict[str, tuple[FieldSpec, ...]] = {"gas": GAS_FIELDS, "dm": DM_FIELDS, "stars": STAR_FIELDS}

#: GADGET particle type numbers.
PART_TYPE: dict[str, int] = {"gas": 0, "dm": 1, "stars": 4}


@dataclass
class ParticleSet:
    """All particles of one type: one numpy array per registered field.

    Create with :meth:`empty` (zeroed arrays) and fill the fields, or with :meth:`from_arrays`.
    """

    kind: str
    n: int
    data: dict[str, np.ndarray] = field(default_factory=dict)
    #: specific internal energy read from an IC file, turned into the entropy once densities are known
    pending_internal_energy: np.ndarray | None = None

    @property
    def fields(self) -> tuple[FieldSpec, ...]:
        return REGISTRY[self.kind]

    @classmethod
    def empty(cls, kind: str, n: int) -> "ParticleSet":
        if kind not in REGISTRY:
            raise ValueError(f"unknown particle kind {kind!r}; known: {sorted(REGISTRY)}")
        if n < 0:
            raise ValueError("particle count must be >= 0")
        data = {}
        for spec in REGISTRY[kind]:
            shape = (n, spec.ncomp) if spec.ncomp > 1 else (n,)
            data[spec.name] = np.zeros(shape, dtype=spec.dtype)
        if "balsara" in data:
            data["balsara"][:] = 1.0
        if "f_gradh" in data:
            data["f_gradh"][:] = 1.0
        return cls(kind, n, data)

    @classmethod
    def from_arrays(cls, kind: str, **arrays: np.ndarray) -> "ParticleSet":
        n = len(arrays["pos"])
        ps = cls.empty(kind, n)
        for name, arr in arrays.items():
            ps.set(name, arr)
        return ps

    def set(self, name: str, values) -> None:
        if name not in self.data:
            raise KeyError(f"{self.kind} particles have no field {name!r}")
        target = self.data[name]
        arr = np.asarray(values, dtype=target.dtype)
        target[...] = np.broadcast_to(arr, target.shape)

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return self.n

    def __iter__(self) -> Iterator[tuple[FieldSpec, np.ndarray]]:
        for spec in self.fields:
            yield spec, self.data[spec.name]

    def select(self, index: np.ndarray) -> "ParticleSet":
        """A new set holding the particles ``index`` (boolean mask or integer indices), every field copied."""
        idx = np.asarray(index)
        data = {name: arr[idx].copy() for name, arr in self.data.items()}
        n = len(data["pos"])
        return ParticleSet(self.kind, n, data)

    def reorder(self, order: np.ndarray) -> None:
        """Permute every field in place so that new[k] = old[order[k]]."""
        for name in self.data:
            self.data[name] = self.data[name][order]

    def copy(self) -> "ParticleSet":
        return ParticleSet(self.kind, self.n, {k: v.copy() for k, v in self.data.items()})
