"""Initial conditions from HDF5 files in the eunha / GADGET layout (``/Header`` + ``/PartType*``).

Read: ``Coordinates`` (required), ``Masses`` (or the Header ``MassTable`` entry), ``Velocities`` (default 0),
``ParticleIDs`` (default 1..N, offset per type), and for gas ``InternalEnergy`` (specific, internal units) or
``Entropy``.  An internal energy is turned into the entropic function after the first density estimate
(A = (gamma - 1) u / rho**(gamma - 1)), as GADGET does.  Values are taken to be in the run's internal units.

Every problem (missing file or dataset, mismatched lengths, NaN/inf, non-positive masses, particles outside
a periodic box, duplicate IDs) raises ``ValueError`` with the file and dataset named.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from ..config.schema import Parameters
from ..particles import ParticleSet

__all__ = ["read_initial_conditions"]

_KINDS = {0: "gas", 1: "dm", 4: "stars"}


def read_initial_conditions(path: str, params: Parameters) -> dict[str, ParticleSet]:
    path_obj = Path(path)
    if not path_obj.exists():
        raise ValueError(f"{path}: initial-condition file not found")
    try:
        f = h5py.File(path_obj, "r")
    except OSError:
        raise ValueError(f"{path}: not a readable HDF5 file") from None
    box = np.asarray(params.Run.box_vector())
    ndim = params.Run.dimension
    out: dict[str, ParticleSet] = {}
    all_ids = []
    with f:
        mass_table = np.zeros(6)
        if "Header" in f and "MassTable" in f["Header"].attrs:
            mass_table = np.asarray(f["Header"].attrs["MassTable"], dtype=np.float64)
        for ptype, kind in _KINDS.items():
            gname = f"PartType{ptype}"
            if gname not in f:
                continue
            g = f[gname]
            where = f"{path}: {gname}"
            if "Coordinates" not in g:
                raise ValueError(f"{where}/Coordinates: dataset missing")
            pos = np.asarray(g["Coordinates"][...], dtype=np.float64)
            if pos.ndim == 1:
                pos = pos[:, None]
            if pos.ndim != 2 or pos.shape[1] < ndim or pos.shape[1] > 3:
                raise ValueError(f"{where}/Coordinates: expected shape (N, 3), got {pos.shape}")
            n = pos.shape[0]
            if n == 0:
                continue
            full = np.zeros((n, 3))
            full[:, : pos.shape[1]] = pos
            pos = full
            pos[:, ndim:] = 0.0

            def get(name, shape_tail=(), default=None):
                if name not in g:
                    return default
                arr = np.asarray(g[name][...], dtype=np.float64 if name != "ParticleIDs" else np.int64)
                if arr.shape[0] != n:
                    raise ValueError(
                        f"{where}/{name}: has {arr.shape[0]} entries but Coordinates has {n}"
                    )
                return arr

            vel = get("Velocities", default=np.zeros((n, 3)))
            if vel.ndim == 1:
                vel = vel[:, None]
            v3 = np.zeros((n, 3))
            v3[:, : vel.shape[1]] = vel
            vel = v3
            mass = get("Masses")
            if mass is None:
                if mass_table[ptype] > 0:
                    mass = np.full(n, mass_table[ptype])
                else:
                    raise ValueError(f"{where}/Masses: dataset missing and MassTable[{ptype}] is 0")
            ids = get("ParticleIDs")
            if ids is None:
                ids = np.arange(1, n + 1, dtype=np.int64) + sum(len(x) for x in all_ids)
            for name, arr in (("Coordinates", pos), ("Velocities", vel), ("Masses", mass)):
                if not np.all(np.isfinite(arr)):
                    bad = int(np.flatnonzero(~np.isfinite(arr.reshape(n, -1)).all(axis=1))[0])
                    raise ValueError(f"{where}/{name}: NaN or inf for particle ID {ids[bad]}")
            if np.any(mass <= 0):
                bad = int(np.flatnonzero(mass <= 0)[0])
                raise ValueError(f"{where}/Masses: non-positive mass {mass[bad]} for particle ID {ids[bad]}")
            if params.Run.periodic:
                outside = np.any((pos[:, :ndim] < 0) | (pos[:, :ndim] >= box[:ndim]), axis=1)
                if np.any(outside):
                    bad = int(np.flatnonzero(outside)[0])
                    raise ValueError(
                        f"{where}/Coordinates: particle ID {ids[bad]} at {pos[bad, :ndim].tolist()} lies "
                        f"outside the periodic box [0, {box[:ndim].tolist()})"
                    )
            ps = ParticleSet.from_arrays(kind, pos=pos, vel=vel, mass=mass, ids=ids)
            if kind == "gas":
                u = get("InternalEnergy")
                entropy = get("Entropy")
                if u is None and entropy is None:
                    raise ValueError(f"{where}: needs InternalEnergy or Entropy for gas")
                src, arr = ("InternalEnergy", u) if u is not None else ("Entropy", entropy)
                if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                    bad = int(np.flatnonzero(~np.isfinite(arr) | (arr < 0))[0])
                    raise ValueError(f"{where}/{src}: invalid value {arr[bad]} for particle ID {ids[bad]}")
                if u is not None:
                    ps.pending_internal_energy = u
                else:
                    ps.set("entropy", entropy)
            out[kind] = ps
            all_ids.append(ids)
    if not out:
        raise ValueError(f"{path}: contains no particles (no non-empty /PartType0, 1 or 4 group)")
    ids = np.concatenate(all_ids)
    uniq, counts = np.unique(ids, return_counts=True)
    if np.any(counts > 1):
        raise ValueError(f"{path}: duplicate ParticleIDs, e.g. {int(uniq[counts > 1][0])}")
    return out
