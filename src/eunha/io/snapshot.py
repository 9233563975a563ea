"""HDF5 snapshots in the GADGET-4 / SWIFT layout, written atomically.

Layout (DESIGN.md)::

    /Header       BoxSize, Time, Redshift, NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord,
                  MassTable, NumFilesPerSnapshot, Omega0, OmegaLambda, OmegaBaryon, HubbleParam,
                  Dimension, Flag_* ...
    /Units        SWIFT-style "Unit length in cgs (U_L)", ... and GADGET-style UnitLength_in_cm ...
    /Parameters   the resolved parameter file, one attribute per "Section:key"; also GADGET's
                  UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s (pynbody reads them here)
    /Cosmology    Omega_m, Omega_lambda, Omega_b, h, Cosmological run (0/1)
    /PartType0    gas:  Coordinates, Velocities, Masses, ParticleIDs, InternalEnergy, Density,
                        SmoothingLength, Pressure, Entropy
    /PartType1    dark matter,  /PartType4 stars

Every dataset carries SWIFT's unit attributes ("U_L exponent", ..., "a-scale exponent",
"Conversion factor to CGS (not including cosmological corrections)", "Description").
``SmoothingLength`` additionally states ``Kernel support = "h"``: the kernel reaches exactly one
SmoothingLength (GADGET's convention).

Atomicity: the file is written to ``.<name>.tmp-<pid>`` in the same directory, flushed, fsync'ed and renamed
onto the final name, so a crash never leaves a half-written file under the final name and an earlier file of
the same name stays intact until the new one is complete.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

__all__ = ["SnapshotDataset", "write_snapshot", "read_snapshot", "atomic_h5_write", "SnapshotError"]

log = logging.getLogger(__name__)

#: one gigayear in seconds (Julian years), for the Header's ``Time_GYR``
_GYR_IN_S = 1e9 * 365.25 * 86400.0


class SnapshotError(Exception):
    """A snapshot or IC file cannot be written or read; the message names the file and the problem."""


@dataclass
class SnapshotDataset:
    """One dataset of a particle group with its unit metadata."""

    data: np.ndarray
    units: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # (L, M, t, T) exponents
    a_exponent: float = 0.0
    description: str = ""
    extra_attrs: dict[str, Any] = field(default_factory=dict)


def _cgs_factor(units: tuple[float, float, float, float], unit_system: dict[str, float]) -> float:
    length = unit_system["length_in_cm"]
    mass = unit_system["mass_in_g"]
    time = unit_system["length_in_cm"] / unit_system["velocity_in_cm_per_s"]
    return float(length ** units[0] * mass ** units[1] * time ** units[2])


def atomic_h5_write(path: str | os.PathLike, writer) -> None:
    """Call ``writer(h5file)`` on a temporary file next to ``path`` and rename it onto ``path``.

    Raises :class:`SnapshotError` (with the temporary file removed) if anything fails.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            writer(f)
            f.flush()
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        if tmp.exists():
            tmp.unlink()
        raise SnapshotError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        if tmp.exists():
            tmp.unlink()
        raise


def write_snapshot(
    path: str | os.PathLike,
    groups: dict[int, dict[str, SnapshotDataset]],
    *,
    time: float,
    box: np.ndarray,
    dimension: int,
    unit_system: dict[str, float],
    parameters: dict[str, Any],
    redshift: float = 0.0,
    cosmology: dict[str, float] | None = None,
    run_name: str = "eunha",
    code_version: str = "",
    extra_header: dict[str, Any] | None = None,
) -> None:
    """Write one snapshot file atomically.

    Parameters
    ----------
    groups : {part_type: {dataset name: SnapshotDataset}}; every group must contain ``ParticleIDs`` and
        ``Masses`` (pynbody needs both).
    time : simulation time (scale factor in cosmological runs, GADGET convention).
    box : (3,) box lengths in internal units (``BoxSize`` is written as the x length when the box is a cube,
        otherwise as the 3-vector, as SWIFT does).
    unit_system : ``{"length_in_cm", "mass_in_g", "velocity_in_cm_per_s"}``.
    parameters : flattened resolved parameters ``{"Section:key": value}``.
    """
    cosmo = cosmology or {}
    npart = np.zeros(6, dtype=np.int64)
    for ptype, datasets in groups.items():
        if "ParticleIDs" not in datasets or "Masses" not in datasets:
            raise ValueError(f"PartType{ptype} needs ParticleIDs and Masses")
        npart[ptype] = len(datasets["ParticleIDs"].data)
    box = np.asarray(box, dtype=np.float64)

    t_unit = unit_system["length_in_cm"] / unit_system["velocity_in_cm_per_s"]

    def writer(f: h5py.File) -> None:
        hdr = f.create_group("Header")
        cubic = bool(np.all(box == box[0]))
        hdr.attrs["BoxSize"] = float(box[0]) if cubic else box
        hdr.attrs["BoxSizeVector"] = box
        hdr.attrs["Time"] = float(time)
        hdr.attrs["Redshift"] = float(redshift)
        hdr.attrs["NumPart_ThisFile"] = npart.astype(np.int32) if npart.max() < 2**31 else npart
        hdr.attrs["NumPart_Total"] = (npart & 0xFFFFFFFF).astype(np.uint32)
        hdr.attrs["NumPart_Total_HighWord"] = (npart >> 32).astype(np.uint32)
        hdr.attrs["MassTable"] = np.zeros(6, dtype=np.float64)
        hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)
        hdr.attrs["Omega0"] = float(cosmo.get("Omega_m", 0.0))
        hdr.attrs["OmegaLambda"] = float(cosmo.get("Omega_lambda", 0.0))
        hdr.attrs["OmegaBaryon"] = float(cosmo.get("Omega_b", 0.0))
        hdr.attrs["HubbleParam"] = float(cosmo.get("h", 1.0))
        hdr.attrs["Dimension"] = np.int32(dimension)
        for flag in ("Flag_Sfr", "Flag_Cooling", "Flag_StellarAge", "Flag_Metals", "Flag_Feedback"):
            hdr.attrs[flag] = np.int32(0)
        hdr.attrs["Flag_DoublePrecision"] = np.int32(1)
        hdr.attrs["RunName"] = _attr_value(run_name)
        hdr.attrs["Code"] = _attr_value("eunha")
        hdr.attrs["CodeVersion"] = _attr_value(code_version)
        if not cosmo:
            # pynbody takes the age from Time_GYR (EAGLE's name) when present, else from a cosmology
            hdr.attrs["Time_GYR"] = float(time) * t_unit / _GYR_IN_S
        for k, v in (extra_header or {}).items():
            hdr.attrs[k] = _attr_value(v)

        units = f.create_group("Units")
        units.attrs["Unit length in cgs (U_L)"] = unit_system["length_in_cm"]
        units.attrs["Unit mass in cgs (U_M)"] = unit_system["mass_in_g"]
        units.attrs["Unit time in cgs (U_t)"] = t_unit
        units.attrs["Unit temperature in cgs (U_T)"] = 1.0
        units.attrs["Unit current in cgs (U_I)"] = 1.0
        units.attrs["UnitLength_in_cm"] = unit_system["length_in_cm"]
        units.attrs["UnitMass_in_g"] = unit_system["mass_in_g"]
        units.attrs["UnitVelocity_in_cm_per_s"] = unit_system["velocity_in_cm_per_s"]
        units.attrs["UnitTime_in_s"] = t_unit

        par = f.create_group("Parameters")
        for key, value in parameters.items():
            par.attrs[key] = _attr_value(value)
        par.attrs["UnitLength_in_cm"] = unit_system["length_in_cm"]
        par.attrs["UnitMass_in_g"] = unit_system["mass_in_g"]
        par.attrs["UnitVelocity_in_cm_per_s"] = unit_system["velocity_in_cm_per_s"]
        # GADGET-4 keeps these in /Parameters, where pynbody looks for them when the group exists
        # (Time_GYR too: pynbody reads it from there)
        for key in ("BoxSize", "Omega0", "OmegaLambda", "OmegaBaryon", "HubbleParam", "Time_GYR"):
            if key in hdr.attrs:
                par.attrs[key] = hdr.attrs[key]

        cos = f.create_group("Cosmology")
        cos.attrs["Cosmological run"] = np.int32(1 if cosmo else 0)
        for key in ("Omega_m", "Omega_lambda", "Omega_b", "h"):
            cos.attrs[key] = float(cosmo.get(key, 0.0 if key != "h" else 1.0))

        for ptype in sorted(groups):
            g = f.create_group(f"PartType{ptype}")
            for name, ds in groups[ptype].items():
                d = g.create_dataset(name, data=ds.data)
                u = ds.units
                d.attrs["U_L exponent"] = u[0]
                d.attrs["U_M exponent"] = u[1]
                d.attrs["U_t exponent"] = u[2]
                d.attrs["U_T exponent"] = u[3]
                d.attrs["U_I exponent"] = 0.0
                d.attrs["a-scale exponent"] = ds.a_exponent
                d.attrs["h-scale exponent"] = 0.0
                # the same two factors under EAGLE's names, which pynbody reads
                d.attrs["aexp-scale-exponent"] = ds.a_exponent
                d.attrs["h-scale-exponent"] = 0.0
                d.attrs["Conversion factor to CGS (not including cosmological corrections)"] = _cgs_factor(
                    u, unit_system
                )
                d.attrs["Description"] = _attr_value(ds.description)
                for k, v in ds.extra_attrs.items():
                    d.attrs[k] = _attr_value(v)

    atomic_h5_write(path, writer)
    log.info("wrote snapshot %s (t = %.6g)", path, time)


def _attr_value(value):
    """An HDF5 attribute value; text is stored as fixed-length ASCII bytes (SWIFT and GADGET do; yt calls
    ``.decode()`` on ``Header/Code``, which fails on h5py's variable-length strings)."""
    if value is None:
        value = "None"
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value) and value:
            return np.asarray(value, dtype=np.float64)
        value = str(value)
    if isinstance(value, dict):
        value = str(value)
    if isinstance(value, str):
        return np.bytes_(value.encode("utf-8"))
    return value


def read_snapshot(path: str | os.PathLike) -> dict[str, Any]:
    """Read a snapshot (or an IC file in the same layout) into plain dictionaries.

    Returns ``{"header": {...}, "parameters": {...}, "units": {...}, "PartType0": {name: array}, ...}``.
    Raises :class:`SnapshotError` naming the file if it is missing or not HDF5.
    """
    path = Path(path)
    if not path.exists():
        raise SnapshotError(f"{path}: file not found")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise SnapshotError(f"{path}: not a readable HDF5 file ({exc})") from None
    out: dict[str, Any] = {}
    with f:
        for group in ("Header", "Parameters", "Units", "Cosmology"):
            if group in f:
                out[group.lower()] = {k: _py(v) for k, v in f[group].attrs.items()}
        for name in f:
            if name.startswith("PartType"):
                out[name] = {k: f[name][k][...] for k in f[name] if isinstance(f[name][k], h5py.Dataset)}
    return out


def _py(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v
