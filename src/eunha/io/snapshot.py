"""HDF5 snapshots in the GADGET-4 / SWIFT layout, written atomically, in one file or several.

Layout (DESIGN.md)::

    /Header       BoxSize, Time, Redshift, NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord,
                  MassTable, NumFilesPerSnapshot, Omega0, OmegaLambda, OmegaBaryon, HubbleParam,
                  Dimension, Flag_*, SnapshotSetID ...
    /Units        SWIFT-style "Unit length in cgs (U_L)", ... and GADGET-style UnitLength_in_cm ...
    /Parameters   the resolved parameter file, one attribute per "Section:key"; also GADGET's
                  UnitLength_in_cm, UnitMass_in_g, UnitVelocity_in_cm_per_s (pynbody reads them here)
    /Cosmology    Cosmological run (0/1), Omega_m, Omega_lambda, Omega_b, h, Scale-factor, Redshift, ...
    /PartType0    gas:  Coordinates, Velocities, Masses, ParticleIDs, InternalEnergy, Density,
                        SmoothingLength, Pressure, Entropy
    /PartType1    dark matter,  /PartType4 stars

Every dataset carries SWIFT's unit attributes ("U_L exponent", ..., "a-scale exponent", "h-scale exponent",
"Conversion factor to CGS (not including cosmological corrections)", "Description") and the a and h exponents
again under EAGLE's names ("aexp-scale-exponent", "h-scale-exponent"), which pynbody reads.
``SmoothingLength`` additionally states ``Kernel support = "h"``: the kernel reaches exactly one
SmoothingLength (GADGET's convention).

Cosmological snapshots (``cosmology={..., "cosmological": True}``): ``Time`` is the scale factor ``a``,
``Redshift = 1/a - 1``; ``Coordinates``, ``SmoothingLength`` and ``Density`` are comoving (a-scale exponents
1, 1, -3); ``Velocities`` must be given in GADGET's snapshot convention ``v_peculiar / sqrt(a)`` and get
a-scale exponent 1/2 (physical peculiar velocity = a^(1/2) x stored value; yt and pynbody apply it).  With
``h_scaled_units`` (lengths and masses in units that contain 1/h, e.g. Mpc/h and 1e10 Msun/h, and hence times
in units of (unit length / unit velocity) / h) each dataset's h-scale exponent is ``-(e_L + e_M + e_t)`` for
its (length, mass, time) exponents ``e``: physical value = stored x h^(h-scale exponent).

Multi-file snapshots (``files_per_snapshot = n > 1``): ``snapshot_0003.0.hdf5 ... snapshot_0003.<n-1>.hdf5``
(GADGET / SWIFT naming), each with the full header (``NumPart_ThisFile`` its own counts, ``NumPart_Total``
the totals, ``NumFilesPerSnapshot = n``) and a contiguous share of the particles of each type (a type with
fewer particles than files has empty datasets in the last files).

Atomicity (:mod:`eunha.io.atomic`): each file is written to a hidden temporary name in the same directory,
flushed, fsync'ed and renamed onto its final name, so a crash never leaves a half-written file under a final
name and an earlier file of the same name stays intact until the new one is complete.  A multi-file set is
written entirely to temporaries first and then renamed, file 0 last; every file of a set carries the same
``Header/SnapshotSetID``.  When the set replaces an older set of the same name (a run continued from a restart
re-writing an output), the older files are first hard-linked to hidden backups ``.<name>.prev-<pid>`` (removed
after the commit), so that the renames free no data and take microseconds; a crash between them leaves file 0
and the backups of the older set, from which :func:`read_snapshot` reads the complete older set (with a
warning) and the next write restores it.  Other readers (yt, pynbody) could see a mixed set only in that
microsecond window.  :func:`read_snapshot` refuses a set whose files disagree and cannot be completed.
"""

from __future__ import annotations

import logging
import os
import re
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ..constants import HUBBLE_100_PER_S
from .atomic import (
    OutputError,
    commit_temporaries,
    fsync_directory,
    remove_stale_temporaries,
    write_h5_temporary,
)
from .atomic import atomic_h5_write as _atomic_h5_write

__all__ = [
    "SnapshotDataset",
    "SnapshotError",
    "atomic_h5_write",
    "file_set",
    "multi_file_names",
    "read_snapshot",
    "snapshot_files",
    "write_snapshot",
]

log = logging.getLogger(__name__)

#: one gigayear in seconds (Julian years), for the Header's ``Time_GYR``
_GYR_IN_S = 1e9 * 365.25 * 86400.0
#: a cosmological snapshot's ``redshift`` argument may differ from 1/a - 1 by this (relative to 1 + z)
_REDSHIFT_RTOL = 1e-9

_MULTI_RE = re.compile(r"^(?P<stem>.+)\.(?P<index>\d+)\.hdf5$")


class SnapshotError(OutputError):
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

    Raises :class:`SnapshotError` (with the temporary file removed) on an OS error; any other exception of
    ``writer`` propagates, also with the temporary removed and ``path`` untouched.
    """
    _atomic_h5_write(path, writer, error=SnapshotError, what="snapshot")


def multi_file_names(path: str | os.PathLike, n: int) -> list[Path]:
    """The file names of a snapshot ``path`` (``.../snapshot_0003.hdf5``) split into ``n`` files:
    ``[snapshot_0003.0.hdf5, ...]``; ``[path]`` for ``n == 1``."""
    path = Path(path)
    if n == 1:
        return [path]
    stem = path.name.removesuffix(".hdf5")
    return [path.with_name(f"{stem}.{i}.hdf5") for i in range(n)]


def _split_counts(n: int, nfiles: int) -> np.ndarray:
    """Particles per file: contiguous shares differing by at most one, the larger ones first."""
    base, extra = divmod(n, nfiles)
    return np.array([base + (1 if i < extra else 0) for i in range(nfiles)], dtype=np.int64)


#: other names of a dataset, written as copies: GADGET-4's StellarFormationTime (the scale factor in cosmological
#: runs, the time otherwise), which pynbody reads as ``aform`` (and derives ``tform`` and ``age`` from)
DATASET_ALIASES: dict[str, tuple[str, ...]] = {"BirthTime": ("StellarFormationTime",)}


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
    cosmology: dict[str, Any] | None = None,
    run_name: str = "eunha",
    code_version: str = "",
    extra_header: dict[str, Any] | None = None,
    files_per_snapshot: int = 1,
    h_scaled_units: bool = False,
) -> list[Path]:
    """Write one snapshot atomically, as one file or as ``files_per_snapshot`` files.

    Parameters
    ----------
    path : the snapshot's name, ``.../snapshot_0003.hdf5``; with ``files_per_snapshot = n > 1`` the files are
        ``.../snapshot_0003.0.hdf5 ... .<n-1>.hdf5``.
    groups : {part_type: {dataset name: SnapshotDataset}}; every group must contain ``ParticleIDs`` and
        ``Masses`` (pynbody needs both), all datasets of a group the same length.
    time : simulation time in internal units, or the scale factor ``a`` in cosmological runs.
    box : (3,) box lengths in internal units (``BoxSize`` is written as the x length when the box is a cube,
        otherwise as the 3-vector, as SWIFT does); comoving in cosmological runs.
    unit_system : ``{"length_in_cm", "mass_in_g", "velocity_in_cm_per_s"}``.
    parameters : flattened resolved parameters ``{"Section:key": value}``.
    redshift : ignored unless cosmological, where it must agree with ``1/a - 1`` (it is computed from ``time``).
    cosmology : ``{"Omega_m", "Omega_lambda", "Omega_b", "h", "cosmological": bool}`` (optional keys
        ``"Omega_r"``, ``"h_scaled_units"``); with ``cosmological`` true (the default when the dictionary is
        given) the snapshot is cosmological (module docstring): ``Velocities`` must be ``v_peculiar / sqrt(a)``.
    files_per_snapshot : number of files (``NumFilesPerSnapshot``).
    h_scaled_units : the unit system's lengths and masses carry 1/h (cosmological runs only); also taken from
        ``cosmology["h_scaled_units"]``.

    Returns
    -------
    The file names written, in order.
    """
    cosmo = dict(cosmology or {})
    h_scaled_units = bool(h_scaled_units or cosmo.pop("h_scaled_units", False))
    cosmological = bool(cosmo.pop("cosmological", bool(cosmo)))
    nfiles = int(files_per_snapshot)
    if nfiles < 1:
        raise ValueError(f"files_per_snapshot must be >= 1, got {files_per_snapshot}")
    npart = np.zeros(6, dtype=np.int64)
    for ptype, datasets in groups.items():
        if "ParticleIDs" not in datasets or "Masses" not in datasets:
            raise ValueError(f"PartType{ptype} needs ParticleIDs and Masses")
        npart[ptype] = len(datasets["ParticleIDs"].data)
        for name, ds in datasets.items():
            if len(ds.data) != npart[ptype]:
                raise ValueError(f"PartType{ptype}/{name} has {len(ds.data)} entries, ParticleIDs {npart[ptype]}")
    box = np.asarray(box, dtype=np.float64)
    if cosmological:
        a = float(time)
        if not a > 0:
            raise ValueError(f"a cosmological snapshot needs the scale factor a > 0 as time, got {time}")
        z = 1.0 / a - 1.0
        if redshift and abs(redshift - z) > _REDSHIFT_RTOL * (1.0 + z):
            raise ValueError(f"redshift {redshift} disagrees with 1/a - 1 = {z} for a = {a}")
    else:
        z = 0.0
    t_unit = unit_system["length_in_cm"] / unit_system["velocity_in_cm_per_s"]
    set_id = uuid.uuid4().hex
    names = multi_file_names(path, nfiles)
    counts = {ptype: _split_counts(int(npart[ptype]), nfiles) for ptype in groups}
    offsets = {ptype: np.concatenate([[0], np.cumsum(c)]) for ptype, c in counts.items()}

    def header(f: h5py.File, ifile: int) -> None:
        this = np.zeros(6, dtype=np.int64)
        for ptype in groups:
            this[ptype] = counts[ptype][ifile]
        hdr = f.create_group("Header")
        cubic = bool(np.all(box == box[0]))
        hdr.attrs["BoxSize"] = float(box[0]) if cubic else box
        hdr.attrs["BoxSizeVector"] = box
        hdr.attrs["Time"] = float(time)
        hdr.attrs["Redshift"] = float(z)
        hdr.attrs["NumPart_ThisFile"] = this.astype(np.int32) if npart.max() < 2**31 else this
        hdr.attrs["NumPart_Total"] = (npart & 0xFFFFFFFF).astype(np.uint32)
        hdr.attrs["NumPart_Total_HighWord"] = (npart >> 32).astype(np.uint32)
        hdr.attrs["MassTable"] = np.zeros(6, dtype=np.float64)
        hdr.attrs["NumFilesPerSnapshot"] = np.int32(nfiles)
        hdr.attrs["ThisFile"] = np.int32(ifile)
        hdr.attrs["SnapshotSetID"] = _attr_value(set_id)
        hdr.attrs["Omega0"] = float(cosmo.get("Omega_m", 0.0)) if cosmological else 0.0
        # yt treats OmegaLambda != 0 as "cosmological": zero in non-cosmological runs
        hdr.attrs["OmegaLambda"] = float(cosmo.get("Omega_lambda", 0.0)) if cosmological else 0.0
        hdr.attrs["OmegaBaryon"] = float(cosmo.get("Omega_b", 0.0)) if cosmological else 0.0
        hdr.attrs["HubbleParam"] = float(cosmo.get("h", 1.0)) if cosmological else 1.0
        hdr.attrs["Dimension"] = np.int32(dimension)
        present = {name for g in groups.values() for name in g}
        flags = {"Flag_Sfr": str(parameters.get("StarFormation:model", "none")) != "none",
                 "Flag_Cooling": str(parameters.get("Cooling:model", "none")) != "none",
                 "Flag_StellarAge": "BirthTime" in groups.get(4, {}),
                 "Flag_Metals": "Metallicity" in present,
                 "Flag_Feedback": str(parameters.get("Feedback:model", "none")) != "none"}
        for flag, on in flags.items():
            hdr.attrs[flag] = np.int32(1 if on else 0)
        hdr.attrs["Flag_DoublePrecision"] = np.int32(1)
        hdr.attrs["RunName"] = _attr_value(run_name)
        hdr.attrs["Code"] = _attr_value("eunha")
        hdr.attrs["CodeVersion"] = _attr_value(code_version)
        if cosmological:
            # read back by eunha.ics.from_file (eunha.ics.cosmological writes the same declaration)
            hdr.attrs["VelocityConvention"] = _attr_value("GADGET v_peculiar / sqrt(a) = p / a^(3/2)")
        else:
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
        units.attrs["UnitEnergy_in_cgs"] = unit_system["mass_in_g"] * unit_system["velocity_in_cm_per_s"] ** 2
        units.attrs["h-scaled units"] = np.int32(1 if (h_scaled_units and cosmological) else 0)

        par = f.create_group("Parameters")
        for key, value in parameters.items():
            par.attrs[key] = _attr_value(value)
        par.attrs["UnitLength_in_cm"] = unit_system["length_in_cm"]
        par.attrs["UnitMass_in_g"] = unit_system["mass_in_g"]
        par.attrs["UnitVelocity_in_cm_per_s"] = unit_system["velocity_in_cm_per_s"]
        par.attrs["UnitEnergy_in_cgs"] = units.attrs["UnitEnergy_in_cgs"]
        # GADGET-4 keeps these in /Parameters, where pynbody looks for them when the group exists
        # (Time_GYR too: pynbody reads it from there)
        for key in ("BoxSize", "Omega0", "OmegaLambda", "OmegaBaryon", "HubbleParam", "Time_GYR"):
            if key in hdr.attrs:
                par.attrs[key] = hdr.attrs[key]
        par.attrs["ComovingIntegrationOn"] = np.int32(1 if cosmological else 0)

        cos = f.create_group("Cosmology")
        _cosmology_attrs(cos, cosmo, cosmological, float(time), z, unit_system, h_scaled_units)

    def particles(f: h5py.File, ifile: int) -> None:
        for ptype in sorted(groups):
            g = f.create_group(f"PartType{ptype}")
            lo, hi = int(offsets[ptype][ifile]), int(offsets[ptype][ifile + 1])
            for name, ds in groups[ptype].items():
                data = np.asarray(ds.data)
                d = g.create_dataset(name, data=data[lo:hi] if nfiles > 1 else data)
                u = ds.units
                a_exp = ds.a_exponent
                description = ds.description
                if cosmological and name == "Velocities":
                    a_exp = 0.5
                    description = (f"{description}. GADGET convention: stored value = peculiar velocity / "
                                   "sqrt(a)")
                h_exp = -(u[0] + u[1] + u[2]) if (h_scaled_units and cosmological) else 0.0
                h_exp = h_exp + 0.0  # no negative zero
                d.attrs["U_L exponent"] = u[0]
                d.attrs["U_M exponent"] = u[1]
                d.attrs["U_t exponent"] = u[2]
                d.attrs["U_T exponent"] = u[3]
                d.attrs["U_I exponent"] = 0.0
                d.attrs["a-scale exponent"] = a_exp
                d.attrs["h-scale exponent"] = h_exp
                # the same two factors under EAGLE's names, which pynbody reads
                d.attrs["aexp-scale-exponent"] = a_exp
                d.attrs["h-scale-exponent"] = h_exp
                d.attrs["Conversion factor to CGS (not including cosmological corrections)"] = _cgs_factor(
                    u, unit_system
                )
                d.attrs["Description"] = _attr_value(description)
                for k, v in ds.extra_attrs.items():
                    d.attrs[k] = _attr_value(v)
                for alias in DATASET_ALIASES.get(name, ()):
                    if alias not in groups[ptype]:
                        # a copy, not a hard link: readers that walk the file (pynbody) visit a linked object once
                        a = g.create_dataset(alias, data=d[...])
                        for k, v in d.attrs.items():
                            a.attrs[k] = v

    stem = names[0].name[: -len(".0.hdf5")] if nfiles > 1 else names[0].name.removesuffix(".hdf5")
    remove_stale_temporaries(names[0].parent, re.escape(stem) + r"(\.\d+)?\.hdf5")
    temporaries: list[tuple[Path, Path]] = []
    try:
        for ifile, name in enumerate(names):
            def writer(f: h5py.File, ifile=ifile) -> None:
                header(f, ifile)
                particles(f, ifile)

            tmp = write_h5_temporary(name, writer, SnapshotError, "snapshot")
            temporaries.append((tmp, name))
    except BaseException:
        for tmp, _ in temporaries:
            tmp.unlink(missing_ok=True)
        raise
    backups = _backup_set(names) if nfiles > 1 else []
    # file 0 last: it names the set (readers start from it)
    commit_temporaries(temporaries[1:] + temporaries[:1], SnapshotError, "snapshot")
    for b in backups:
        b.unlink(missing_ok=True)
    if nfiles > 1:
        _remove_surplus_files(names[0], nfiles)
    log.info("wrote snapshot %s (%d file%s, t = %.6g)", path, nfiles, "s" if nfiles > 1 else "", time)
    return names


def _set_id(path: Path) -> str | None:
    """``Header/SnapshotSetID`` of a snapshot file, None if it has none or cannot be read."""
    try:
        with h5py.File(path, "r") as f:
            v = f["Header"].attrs.get("SnapshotSetID")
    except (OSError, KeyError):
        return None
    return v.decode() if isinstance(v, bytes) else (None if v is None else str(v))


def _backups_of(final: Path) -> list[Path]:
    """Hard-link backups ``.<name>.prev-<pid>`` of a file of a multi-file set (see :func:`_backup_set`)."""
    return sorted(final.parent.glob(f".{_glob_escape(final.name)}.prev-*"))


def _member_files(files: list[Path]) -> tuple[list[Path], list[Path]]:
    """The files that make up file 0's set: ``files[i]`` where its SnapshotSetID matches file 0's, else a
    backup that does.  Returns (members, indices-without-match as paths)."""
    id0 = _set_id(files[0])
    members, missing = [files[0]], []
    for f in files[1:]:
        if f.exists() and _set_id(f) == id0:
            members.append(f)
            continue
        for b in _backups_of(f):
            if _set_id(b) == id0:
                members.append(b)
                break
        else:
            members.append(f)
            missing.append(f)
    return members, missing


def _backup_set(names: list[Path]) -> list[Path]:
    """Before a multi-file set is renamed over an older set of the same name: restore the older set from its
    backups if an earlier commit was interrupted, then hard-link every existing file to a hidden backup
    ``.<name>.prev-<pid>``.  The renames then free no data (each is microseconds instead of the milliseconds
    of unlinking a large file), and a crash between them leaves the older set recoverable: file 0 is renamed
    last, so it is the older one and :func:`read_snapshot` takes the other files from the backups.  Returns
    the backups, removed after the commit.  Without hard links (some file systems) no backups are made."""
    if names[0].exists():
        members, _ = _member_files(names)
        for f, m in zip(names, members):
            if m != f:
                os.replace(m, f)
                log.info("restored %s from %s (interrupted snapshot write)", f, m)
    for f in names:
        for b in _backups_of(f):
            b.unlink(missing_ok=True)
    backups = []
    for f in names:
        if not f.exists():
            continue
        b = f.with_name(f".{f.name}.prev-{os.getpid()}")
        try:
            os.link(f, b)
        except OSError as exc:
            log.debug("no hard-link backup of %s (%s): plain renames", f, exc)
            for made in backups:
                made.unlink(missing_ok=True)
            return []
        backups.append(b)
    if backups:
        fsync_directory(names[0].parent)
    return backups


def _remove_surplus_files(file0: Path, nfiles: int) -> None:
    """Remove ``<stem>.<k>.hdf5`` for k >= nfiles, left by an older set of the same name with more files."""
    stem = file0.name[: -len(".0.hdf5")]
    for p in file0.parent.glob(f"{_glob_escape(stem)}.*.hdf5"):
        m = _MULTI_RE.match(p.name)
        if m and m["stem"] == stem and int(m["index"]) >= nfiles:
            p.unlink(missing_ok=True)
            log.info("removed %s (left by an older snapshot set of the same name)", p)


def _glob_escape(text: str) -> str:
    return re.sub(r"([*?\[])", r"[\1]", text)


def _cosmology_attrs(cos, cosmo, cosmological, time, z, unit_system, h_scaled_units) -> None:
    """SWIFT's /Cosmology group (scalars here; swiftsimio's view copies them as 1-element arrays)."""
    h = float(cosmo.get("h", 1.0))
    omega_m = float(cosmo.get("Omega_m", 0.0))
    omega_b = float(cosmo.get("Omega_b", 0.0))
    omega_r = float(cosmo.get("Omega_r", 0.0))
    omega_l = float(cosmo.get("Omega_lambda", 0.0))
    cos.attrs["Cosmological run"] = np.int32(1 if cosmological else 0)
    cos.attrs["Omega_m"] = omega_m
    cos.attrs["Omega_lambda"] = omega_l
    cos.attrs["Omega_b"] = omega_b
    cos.attrs["Omega_cdm"] = omega_m - omega_b
    cos.attrs["Omega_r"] = omega_r
    cos.attrs["Omega_k"] = 1.0 - omega_m - omega_r - omega_l if cosmological else 0.0
    cos.attrs["Omega_nu_0"] = 0.0
    cos.attrs["w_0"] = -1.0
    cos.attrs["w_a"] = 0.0
    cos.attrs["h"] = h
    if cosmological:
        h0_s = (1.0 if h_scaled_units else h) * HUBBLE_100_PER_S
        cos.attrs["H0 [internal units]"] = h0_s * unit_system["length_in_cm"] / unit_system["velocity_in_cm_per_s"]
        cos.attrs["Scale-factor"] = time
        cos.attrs["Redshift"] = z
    else:
        cos.attrs["Scale-factor"] = 1.0
        cos.attrs["Redshift"] = 0.0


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


def file_set(
    path: str | os.PathLike,
    *,
    error: type[Exception] = SnapshotError,
    what: str = "file",
    require_all: bool = False,
) -> list[Path]:
    """The files of the (snapshot or IC) set ``path``, in order.

    ``[path]`` for a single file (no ``Header/NumFilesPerSnapshot``, or 1); for a multi-file set
    ``<base>.0.hdf5 ... <base>.<n-1>.hdf5``, given either one of its files or its base name
    (``<base>.hdf5`` or ``<base>``).  The one lookup behind :func:`snapshot_files` and
    :func:`eunha.ics.from_file.ic_files`.

    Parameters
    ----------
    path : a file of the set or its base name.
    error : the exception raised (its message names the file and the problem).
    what : the name of a file in the messages (``"{path}: {what} not found"``).
    require_all : also check that every file of a multi-file set exists
        (``"{file}: {what} {i} of {n} not found"``).

    Raises
    ------
    error
        If no file is found, the file is not HDF5, its ``NumFilesPerSnapshot`` > 1 does not go with a
        ``<base>.<i>.hdf5`` name, or (``require_all``) a file of the set is missing.
    """
    path = Path(path)
    if not path.exists():
        name = path.name
        stem = name.removesuffix(".hdf5")
        for cand in (path.with_name(f"{stem}.0.hdf5"), path.with_name(f"{name}.hdf5")):
            if cand.exists():
                return file_set(cand, error=error, what=what, require_all=require_all)
        raise error(f"{path}: {what} not found")
    try:
        with h5py.File(path, "r") as f:
            nfiles = int(np.asarray(f["Header"].attrs.get("NumFilesPerSnapshot", 1)).ravel()[0]) \
                if "Header" in f else 1
    except OSError as exc:
        raise error(f"{path}: not a readable HDF5 file ({exc})") from None
    if nfiles <= 1:
        return [path]
    m = _MULTI_RE.match(path.name)
    if m is None:
        raise error(f"{path}: Header NumFilesPerSnapshot = {nfiles} but the name is not <base>.<i>.hdf5")
    files = multi_file_names(path.with_name(f"{m['stem']}.hdf5"), nfiles)
    if require_all:
        for i, q in enumerate(files):
            if not q.exists():
                raise error(f"{q}: {what} {i} of {nfiles} not found")
    return files


def snapshot_files(path: str | os.PathLike) -> list[Path]:
    """The files of the snapshot ``path``: ``[path]`` for a single file; for a multi-file snapshot, given
    either one of its files (``snapshot_0003.0.hdf5``) or its base name (``snapshot_0003.hdf5`` or
    ``snapshot_0003``), all of them in order.  Raises :class:`SnapshotError` if none is found
    (:func:`file_set`; a missing later file is reported when it is read)."""
    return file_set(path)


def _read_one(path: Path) -> dict[str, Any]:
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise SnapshotError(f"{path}: file not found") from None
    except OSError as exc:
        raise SnapshotError(f"{path}: not a readable HDF5 file ({exc})") from None
    out: dict[str, Any] = {}
    try:
        with f:
            for group in ("Header", "Parameters", "Units", "Cosmology"):
                if group in f:
                    out[group.lower()] = {k: _py(v) for k, v in f[group].attrs.items()}
            for name in f:
                if name.startswith("PartType"):
                    out[name] = {k: f[name][k][...] for k in f[name] if isinstance(f[name][k], h5py.Dataset)}
    except (OSError, KeyError, ValueError) as exc:
        raise SnapshotError(f"{path}: corrupt or truncated snapshot ({exc})") from None
    return out


def read_snapshot(path: str | os.PathLike) -> dict[str, Any]:
    """Read a snapshot (or an IC file in the same layout), single- or multi-file, into plain dictionaries.

    Returns ``{"header": {...}, "parameters": {...}, "units": {...}, "cosmology": {...}, "PartType0": {name:
    array}, ..., "files": [paths]}``.  For a multi-file snapshot (``path`` any of its files or its base name,
    see :func:`snapshot_files`) the particle arrays of all files are concatenated in file order and the header
    is file 0's with ``NumPart_ThisFile`` replaced by the totals (as if it were one file).
    Raises :class:`SnapshotError` naming the file if it is missing, not HDF5, truncated, or a file of a
    multi-file set is missing or belongs to another set.
    """
    files = snapshot_files(path)
    if len(files) > 1:
        members, _ = _member_files(files)
        for f, m in zip(files, members):
            if m != f:
                log.warning("%s: belongs to a newer, incompletely written set; reading the complete older set "
                            "(%s)", f, m.name)
        files = members
    parts = [_read_one(p) for p in files]
    out = parts[0]
    out["files"] = [str(p) for p in files]
    if len(files) == 1:
        return out
    hdr0 = out.get("header", {})
    set_id = hdr0.get("SnapshotSetID")
    for p, part in zip(files[1:], parts[1:]):
        hdr = part.get("header", {})
        if hdr.get("SnapshotSetID") != set_id or int(hdr.get("NumFilesPerSnapshot", 0)) != len(files):
            raise SnapshotError(
                f"{p}: belongs to another snapshot set than {files[0]} (SnapshotSetID or NumFilesPerSnapshot "
                "differ): the set is incomplete, e.g. a write was interrupted"
            )
    total = _total_counts(hdr0)
    names = sorted({k for part in parts for k in part if k.startswith("PartType")})
    for name in names:
        pieces = [part[name] for part in parts if name in part]
        keys = list(pieces[0])
        merged = {}
        for k in keys:
            try:
                merged[k] = np.concatenate([piece[k] for piece in pieces])
            except (KeyError, ValueError):
                raise SnapshotError(f"{files[0]}: dataset {name}/{k} is missing or has another shape in "
                                    "some files of the set") from None
        out[name] = merged
        ptype = int(name[len("PartType"):])
        n = len(merged.get("ParticleIDs", next(iter(merged.values()), [])))
        if total is not None and ptype < len(total) and n != total[ptype]:
            raise SnapshotError(f"{files[0]}: {name} has {n} particles in the set's files but NumPart_Total "
                                f"says {total[ptype]}")
    if total is not None:
        out["header"]["NumPart_ThisFile"] = np.asarray(total, dtype=np.int64)
    return out


def _total_counts(hdr: dict[str, Any]) -> np.ndarray | None:
    if "NumPart_Total" not in hdr:
        return None
    low = np.asarray(hdr["NumPart_Total"], dtype=np.int64)
    high = np.asarray(hdr.get("NumPart_Total_HighWord", np.zeros_like(low)), dtype=np.int64)
    return low + (high << 32)


def _py(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v
