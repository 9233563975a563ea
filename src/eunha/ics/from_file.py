"""Initial conditions from HDF5 files in the eunha / GADGET layout (``/Header`` + ``/PartType*``).

Files written by eunha and by other tools (MUSIC, monofonIC, N-GenIC style) are read, in one file or several
(``ics.0.hdf5``, ``ics.1.hdf5`` ... with ``Header/NumFilesPerSnapshot``; give any of them or the base name
``ics.hdf5``), and the particles of all files concatenated in file order.

Read per particle type (0 gas, 1 dark matter, 4 stars): ``Coordinates`` (required), ``Masses`` (or the Header
``MassTable`` entry), ``Velocities`` (default 0), ``ParticleIDs`` (default 1..N, offset per type), and for gas
``InternalEnergy`` (specific, physical) or ``Entropy``; where present ``Metallicity`` (gas and stars) and the stars'
``BirthTime`` (or GADGET-4's ``StellarFormationTime``; the scale factor in cosmological runs), ``InitialMass`` and
``BirthDensity`` (:data:`OPTIONAL_DATASETS`).  Any float or integer width is accepted; a per-particle
scalar may be stored ``(N,)`` or ``(N, 1)`` (SWIFT's ``makeIC.py`` scripts write ``Masses``, ``InternalEnergy``
and ``ParticleIDs`` so), vectors ``(N, k)`` with ``Run.dimension <= k <= 3`` (missing components are 0).
``ParticleIDs`` of any signed or unsigned integer width must be non-negative and fit a signed 64-bit integer.
A ``Header/Dimension`` (SWIFT) must equal ``Run.dimension``.  An internal energy is turned into the entropic
function after the first density estimate (A = (gamma - 1) u / rho_phys**(gamma - 1)), as GADGET does; it is
handed on as ``ParticleSet.pending_internal_energy`` (physical, internal units).

Units (``InitialConditions.units``): the cgs factors of the file's length, mass and velocity units, with the
same h-scaling as the run's ``Units`` (e.g. kpc/h = 3.085678e21 for a run in Mpc/h = 3.085678e24).  With
``f_L, f_M, f_V`` the ratios file unit / internal unit, values are multiplied by::

    Coordinates, BoxSize  f_L          Masses, MassTable   f_M          Velocities   f_V (then below)
    InternalEnergy        f_V^2        Entropy A = P / rho^gamma   f_L^(3 gamma - 3) f_M^(1 - gamma) f_V^2

``null``: the file is in the run's internal units (factors 1).

Velocities (``InitialConditions.gadget_velocities``): the internal velocity of a cosmological run is the
canonical momentum p = a^2 dx/dt = a v_pec (``eunha.cosmology``), a = ``TimeIntegration.time_begin``.

* ``true``: the file stores GADGET's v_file = v_pec / sqrt(a) (MUSIC, monofonIC, N-GenIC, eunha's cosmological
  snapshots), so p = a^(3/2) v_file;
* ``false``: the file stores the run's own velocity variable (p in cosmological runs), taken as it is (after
  the unit factor);
* ``null`` (default): the file's ``Header/VelocityConvention`` decides where present (eunha writes
  ``"GADGET v_peculiar / sqrt(a) = p / a^(3/2)"`` or ``"eunha canonical momentum p = a^2 dx/dt"``, see
  :func:`eunha.ics.cosmological.write_initial_conditions`), otherwise ``true`` in cosmological runs (the
  convention of other codes' files) and ``false`` otherwise.  An explicit setting that contradicts the
  file's declaration is obeyed with a warning.

Non-cosmological runs take the velocities as they are (a = 1).

Checks: a Header ``BoxSize`` (> 0; a number, or a list of which the first ``Run.dimension`` lengths are used, so
the third entry of a 2D file, e.g. SWIFT's 0.1, is ignored in a 2D run) that differs from ``Run.box_size`` by
more than 1e-6 (relative, after unit conversion) is refused in periodic runs; a Header ``Time`` / ``Redshift``
whose scale factor differs from ``time_begin`` by more than 1e-3 (relative) is logged as a warning in
cosmological runs; ``NumPart_Total`` (with ``NumPart_Total_HighWord``) must match the particles found.  Every
problem (missing file or dataset, mismatched lengths or shapes, non-numeric data, NaN/inf, non-positive masses,
particles outside a periodic box, duplicate IDs) raises ``ValueError`` with the file and dataset named.
Positions that land within 1e-12 box lengths outside
[0, L) only through the unit conversion's rounding are wrapped into the box.
"""

from __future__ import annotations

import logging
from pathlib import Path

import h5py
import numpy as np

from ..config.schema import Parameters
from ..io.snapshot import file_set
from ..particles import ParticleSet

__all__ = ["BOX_RTOL", "SCALE_FACTOR_RTOL", "ic_files", "read_initial_conditions"]

log = logging.getLogger(__name__)

_KINDS = {0: "gas", 1: "dm", 4: "stars"}
#: optional per-particle scalars read where a file has them: dataset -> field, per kind (written by `eunha ics`
#: for the built-in problems, eunha.ics.problem_file, and by eunha's snapshots); GADGET-4's StellarFormationTime is
#: read as BirthTime where that is absent
OPTIONAL_DATASETS = {
    "gas": {"Metallicity": "metallicity"},
    "stars": {"BirthTime": "birth_time", "InitialMass": "initial_mass", "BirthDensity": "birth_density",
              "Metallicity": "metallicity"},
}
_OPTIONAL_ALIASES = {"BirthTime": "StellarFormationTime"}
#: largest relative difference between the file's BoxSize and Run.box_size (rounding of unit conversions only)
BOX_RTOL = 1e-6
#: relative difference between the file's scale factor and time_begin above which a warning is logged
SCALE_FACTOR_RTOL = 1e-3
#: positions this far (in box lengths) outside [0, L) after a unit conversion are rounding, and wrapped
_WRAP_TOL = 1e-12


def ic_files(path: str | Path) -> list[Path]:
    """The files of the IC ``path``: ``[path]``, or all files of a multi-file set given any of its files
    (``ics.0.hdf5``) or its base name (``ics.hdf5`` / ``ics``), every one of which must exist
    (:func:`eunha.io.snapshot.file_set`).  Raises ValueError if one is missing or unreadable."""
    return file_set(path, error=ValueError, what="initial-condition file", require_all=True)


def _header(f: h5py.File) -> dict:
    if "Header" not in f:
        return {}
    return {k: v for k, v in f["Header"].attrs.items()}


def _scalar(v) -> float:
    return float(np.asarray(v, dtype=np.float64).ravel()[0])


def read_initial_conditions(path: str, params: Parameters) -> dict[str, ParticleSet]:
    """Read the IC file(s) ``path`` for the run ``params`` (module docstring: units, velocities, checks).

    Returns ``{"gas": ParticleSet, "dm": ..., "stars": ...}`` with the types present, in internal units.
    """
    files = ic_files(path)
    ic = params.InitialConditions
    file_units = getattr(ic, "units", None)
    run_units = params.Units
    if file_units is not None:
        f_l = file_units.length_in_cm / run_units.length_in_cm
        f_m = file_units.mass_in_g / run_units.mass_in_g
        f_v = file_units.velocity_in_cm_per_s / run_units.velocity_in_cm_per_s
    else:
        f_l = f_m = f_v = 1.0
    gamma = params.Hydro.gamma
    f_entropy = f_l ** (3.0 * gamma - 3.0) * f_m ** (1.0 - gamma) * f_v**2
    cosmological = params.Cosmology.enabled
    gadget_v = _velocity_convention(files[0], getattr(ic, "gadget_velocities", None), cosmological)
    a_begin = params.TimeIntegration.time_begin
    v_factor = f_v * a_begin**1.5 if (cosmological and gadget_v) else f_v
    box = np.asarray(params.Run.box_vector())
    ndim = params.Run.dimension

    pieces: dict[int, list[dict[str, np.ndarray]]] = {ptype: [] for ptype in _KINDS}
    totals = None
    for ifile, fpath in enumerate(files):
        try:
            f = h5py.File(fpath, "r")
        except OSError:
            raise ValueError(f"{fpath}: not a readable HDF5 file") from None
        with f:
            hdr = _header(f)
            if ifile == 0:
                _check_header(fpath, hdr, f_l, box, params)
                if "NumPart_Total" in hdr:
                    low = np.asarray(hdr["NumPart_Total"], dtype=np.int64)
                    high = np.asarray(hdr.get("NumPart_Total_HighWord", np.zeros_like(low)), dtype=np.int64)
                    totals = low + (high << 32)
            mass_table = np.zeros(6)
            if "MassTable" in hdr:
                mt = np.asarray(hdr["MassTable"], dtype=np.float64).ravel()
                mass_table[: min(6, mt.size)] = mt[:6]
            for ptype in _KINDS:
                gname = f"PartType{ptype}"
                if gname not in f:
                    continue
                arrays = _read_group(f[gname], f"{fpath}: {gname}", ptype, mass_table[ptype], ndim)
                if arrays is not None:
                    pieces[ptype].append(arrays)

    out: dict[str, ParticleSet] = {}
    all_ids = []
    n_before = 0
    where0 = str(files[0]) if len(files) == 1 else f"{files[0]} (+{len(files) - 1} files)"
    for ptype, kind in _KINDS.items():
        plist = pieces[ptype]
        n = sum(len(p["Coordinates"]) for p in plist)
        if totals is not None and ptype < len(totals) and totals[ptype] != n and (n > 0 or totals[ptype] > 0):
            raise ValueError(f"{where0}: Header NumPart_Total[{ptype}] = {totals[ptype]} but the file"
                             f"{'s hold' if len(files) > 1 else ' holds'} {n} PartType{ptype} particles")
        if n == 0:
            continue
        where = f"{where0}: PartType{ptype}"
        for name in ("Velocities", "ParticleIDs", "InternalEnergy", "Entropy", *OPTIONAL_DATASETS.get(kind, {})):
            have = [name in p for p in plist]
            if any(have) and not all(have):
                raise ValueError(f"{where}/{name}: present in some files of the set but not in others")
        cat = {k: np.concatenate([p[k] for p in plist]) for k in plist[0]}
        pos = cat["Coordinates"] * f_l if f_l != 1.0 else cat["Coordinates"]
        vel = cat["Velocities"] * v_factor if "Velocities" in cat else np.zeros((n, 3))
        mass = cat["Masses"] * f_m if f_m != 1.0 else cat["Masses"]
        ids = cat.get("ParticleIDs")
        if ids is None:
            ids = np.arange(1, n + 1, dtype=np.int64) + n_before
        pos[:, ndim:] = 0.0
        vel[:, ndim:] = 0.0
        for name, arr in (("Coordinates", pos), ("Velocities", vel), ("Masses", mass)):
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr.reshape(n, -1)).all(axis=1))[0])
                raise ValueError(f"{where}/{name}: NaN or inf for particle ID {ids[bad]}")
        if np.any(mass <= 0):
            bad = int(np.flatnonzero(mass <= 0)[0])
            raise ValueError(f"{where}/Masses: non-positive mass {mass[bad]} for particle ID {ids[bad]}")
        if params.Run.periodic:
            if f_l != 1.0:
                _wrap_rounding(pos, box, ndim)
            outside = np.any((pos[:, :ndim] < 0) | (pos[:, :ndim] >= box[:ndim]), axis=1)
            if np.any(outside):
                bad = int(np.flatnonzero(outside)[0])
                raise ValueError(
                    f"{where}/Coordinates: particle ID {ids[bad]} at {pos[bad, :ndim].tolist()} lies "
                    f"outside the periodic box [0, {box[:ndim].tolist()})"
                )
        ps = ParticleSet.from_arrays(kind, pos=pos, vel=vel, mass=mass, ids=ids)
        if kind == "gas":
            u = cat.get("InternalEnergy")
            entropy = cat.get("Entropy")
            if u is None and entropy is None:
                raise ValueError(f"{where}: needs InternalEnergy or Entropy for gas")
            src, arr = ("InternalEnergy", u) if u is not None else ("Entropy", entropy)
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                bad = int(np.flatnonzero(~np.isfinite(arr) | (arr < 0))[0])
                raise ValueError(f"{where}/{src}: invalid value {arr[bad]} for particle ID {ids[bad]}")
            if u is not None:
                ps.pending_internal_energy = u * f_v**2 if f_v != 1.0 else u
            else:
                ps.set("entropy", entropy * f_entropy if f_entropy != 1.0 else entropy)
        _set_optional(ps, kind, cat, where, ids, {"Metallicity": 1.0, "InitialMass": f_m, "BirthDensity": f_m / f_l**3,
                                                  "BirthTime": 1.0 if cosmological else f_l / f_v})
        out[kind] = ps
        all_ids.append(ids)
        n_before += n
    if not out:
        raise ValueError(f"{where0}: contains no particles (no non-empty /PartType0, 1 or 4 group)")
    ids = np.concatenate(all_ids)
    uniq, counts = np.unique(ids, return_counts=True)
    if np.any(counts > 1):
        raise ValueError(f"{where0}: duplicate ParticleIDs, e.g. {int(uniq[counts > 1][0])}")
    log.info("read initial conditions from %s: %s (units x%.6g length, x%.6g mass, velocity factor %.6g)",
             where0, {k: v.n for k, v in out.items()}, f_l, f_m, v_factor)
    return out


def _velocity_convention(fpath: Path, setting: bool | None, cosmological: bool) -> bool:
    """True if the file's velocities are GADGET's v_pec / sqrt(a) (module docstring)."""
    declared = None
    try:
        with h5py.File(fpath, "r") as f:
            if "Header" in f and "VelocityConvention" in f["Header"].attrs:
                text = f["Header"].attrs["VelocityConvention"]
                text = text.decode() if isinstance(text, bytes) else str(text)
                if text.startswith("GADGET"):
                    declared = True
                elif text.startswith("eunha canonical momentum"):
                    declared = False
                else:
                    log.warning("%s: unknown Header/VelocityConvention %r ignored", fpath, text)
    except OSError:
        raise ValueError(f"{fpath}: not a readable HDF5 file") from None
    if setting is None:
        return declared if declared is not None else cosmological
    if declared is not None and declared != setting and cosmological:
        log.warning("%s: InitialConditions.gadget_velocities is %s but the file declares %s velocities; "
                    "following the parameter file", fpath, setting, "GADGET" if declared else "canonical-momentum")
    return setting


def _check_header(fpath: Path, hdr: dict, f_l: float, box: np.ndarray, params: Parameters) -> None:
    ndim = params.Run.dimension
    if "Dimension" in hdr:
        dim = np.asarray(hdr["Dimension"]).ravel()
        if dim.size != 1 or dim.dtype.kind not in "iuf" or dim[0] != int(dim[0]):
            raise ValueError(f"{fpath}: Header Dimension {hdr['Dimension']!r} is not one integer")
        if int(dim[0]) != ndim:
            raise ValueError(f"{fpath}: Header Dimension = {int(dim[0])} (a {int(dim[0])}D file) but "
                             f"Run.dimension = {ndim}; set Run.dimension: {int(dim[0])} to run this file")
    if params.Run.periodic and "BoxSize" in hdr:
        raw = np.asarray(hdr["BoxSize"])
        if raw.dtype.kind not in "iuf" or raw.size not in (1,) and not ndim <= raw.size <= 3:
            raise ValueError(f"{fpath}: Header BoxSize {hdr['BoxSize']!r} (shape {raw.shape}): expected a number "
                             f"or {ndim}" + (" to 3" if ndim < 3 else "") + " lengths")
        raw = raw.astype(np.float64).ravel()
        if np.all(raw[: max(1, min(raw.size, ndim))] > 0):
            file_box = np.full(3, raw[0]) if raw.size == 1 else np.concatenate([raw, np.full(3 - raw.size, raw[0])])
            file_box = file_box * f_l
            # only the used components count: a 2D file's third BoxSize entry (SWIFT writes e.g. 0.1) is ignored
            rel = np.abs(file_box[:ndim] - box[:ndim]) / box[:ndim]
            if np.any(rel > BOX_RTOL):
                raise ValueError(
                    f"{fpath}: Header BoxSize {raw.tolist()} (= {file_box[:ndim].tolist()} in internal units) "
                    f"differs from Run.box_size {box[:ndim].tolist()}"
                )
    if params.Cosmology.enabled:
        a = params.TimeIntegration.time_begin
        for key, a_file in (("Time", _scalar(hdr["Time"]) if "Time" in hdr else None),
                            ("Redshift", 1.0 / (1.0 + _scalar(hdr["Redshift"])) if "Redshift" in hdr else None)):
            if a_file is not None and abs(a_file - a) > SCALE_FACTOR_RTOL * a:
                log.warning("%s: Header %s gives the scale factor %.6g, but TimeIntegration.time_begin is %.6g; "
                            "the run starts at time_begin", fpath, key, a_file, a)


def _read_dataset(g: h5py.Group, name: str, where: str) -> np.ndarray:
    """The dataset ``name`` of ``g`` as an array; any integer or float width, anything else refused."""
    try:
        arr = np.asarray(g[name][...])
    except (OSError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}/{name}: unreadable dataset ({exc})") from None
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{where}/{name}: non-numeric dataset (dtype {arr.dtype}, shape {arr.shape})")
    return arr


def _per_particle(arr: np.ndarray, name: str, where: str, n: int, width: tuple[int, int] | None) -> np.ndarray:
    """``arr`` as ``(n,)`` (``width`` None: a scalar per particle, stored ``(n,)`` or ``(n, 1)`` as SWIFT does) or
    ``(n, k)`` with ``width[0] <= k <= width[1]`` (a ``(n,)`` dataset is ``(n, 1)``).  Wrong shapes and lengths
    raise ValueError naming the dataset and its shape."""
    shape = arr.shape
    if width is None:
        if arr.ndim == 2 and shape[1] == 1:
            arr = arr[:, 0]
        if arr.ndim != 1:
            raise ValueError(f"{where}/{name}: expected shape ({n},) or ({n}, 1) (one value per particle), "
                             f"got {shape}")
    else:
        if arr.ndim == 1:
            arr = arr[:, None]
        lo, hi = width
        want = f"({n}, {lo})" if lo == hi else f"({n}, k) with {lo} <= k <= {hi}"
        if arr.ndim != 2 or not lo <= arr.shape[1] <= hi:
            raise ValueError(f"{where}/{name}: expected shape {want}, got {shape}")
    if arr.shape[0] != n:
        raise ValueError(f"{where}/{name}: shape {shape} has {arr.shape[0]} entries but Coordinates has {n}")
    return arr


def _ids(arr: np.ndarray, where: str) -> np.ndarray:
    """ParticleIDs of any integer width (or integral floats) as int64; non-negative and within int64."""
    name = f"{where}/ParticleIDs"
    if arr.size == 0:
        return arr.astype(np.int64)
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(f"{name}: non-integer IDs (dtype {arr.dtype}, shape {arr.shape})")
        if np.any(arr < 0) or np.any(arr >= 2.0**63):
            raise ValueError(f"{name}: IDs must lie in [0, 2^63); got min {arr.min()}, max {arr.max()}")
        return arr.astype(np.int64)
    if arr.dtype.kind == "u":
        top = arr.max()
        if int(top) > np.iinfo(np.int64).max:
            raise ValueError(f"{name}: ID {int(top)} does not fit a signed 64-bit integer (dtype {arr.dtype})")
        return arr.astype(np.int64)
    low = arr.min()
    if low < 0:
        raise ValueError(f"{name}: negative ID {int(low)} (IDs must be non-negative)")
    return arr.astype(np.int64)


def _read_group(g: h5py.Group, where: str, ptype: int, table_mass: float, ndim: int) -> dict | None:
    """The raw (file-unit) arrays of one particle group of one file; None if it holds no particles."""
    if "Coordinates" not in g:
        raise ValueError(f"{where}/Coordinates: dataset missing")
    raw = _read_dataset(g, "Coordinates", where)
    if raw.ndim == 0:
        raise ValueError(f"{where}/Coordinates: expected shape (N, 3), got {raw.shape}")
    n = raw.shape[0]
    if n == 0:
        return None
    pos = _per_particle(raw, "Coordinates", where, n, (ndim, 3)).astype(np.float64)
    full = np.zeros((n, 3))
    full[:, : pos.shape[1]] = pos
    out = {"Coordinates": full}

    def get(name, width=None):
        if name not in g:
            return None
        return _per_particle(_read_dataset(g, name, where), name, where, n, width)

    vel = get("Velocities", (ndim, 3))
    if vel is not None:
        v3 = np.zeros((n, 3))
        v3[:, : vel.shape[1]] = vel
        out["Velocities"] = v3
    mass = get("Masses")
    if mass is None:
        if table_mass > 0:
            mass = np.full(n, table_mass)
        else:
            raise ValueError(f"{where}/Masses: dataset missing and MassTable[{ptype}] is 0")
    out["Masses"] = mass.astype(np.float64)
    ids = get("ParticleIDs")
    if ids is not None:
        out["ParticleIDs"] = _ids(ids, where)
    if ptype == 0:
        for name in ("InternalEnergy", "Entropy"):
            arr = get(name)
            if arr is not None:
                out[name] = arr.astype(np.float64)
    for name in OPTIONAL_DATASETS.get(_KINDS[ptype], {}):
        arr = get(name)
        if arr is None and name in _OPTIONAL_ALIASES:
            arr = get(_OPTIONAL_ALIASES[name])
        if arr is not None:
            out[name] = arr.astype(np.float64)
    return out


def _set_optional(ps: ParticleSet, kind: str, cat: dict, where: str, ids, factors: dict) -> None:
    """Fields of :data:`OPTIONAL_DATASETS` present in the file, in internal units (BirthTime: time, or the scale
    factor in cosmological runs, which needs no conversion); metallicities in [0, 1), masses and densities > 0."""
    from ..particles import METALLICITY
    from ..star_formation.katz92 import STAR_FIELDS

    specs = {f.name: f for f in (METALLICITY, *STAR_FIELDS)}
    for name, field in OPTIONAL_DATASETS.get(kind, {}).items():
        arr = cat.get(name)
        if arr is None:
            continue
        bad = ~np.isfinite(arr)
        if name == "Metallicity":
            bad |= (arr < 0) | (arr >= 1)
        elif name in ("InitialMass", "BirthDensity"):
            bad |= arr < 0
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{where}/{name}: invalid value {arr[i]} for particle ID {ids[i]}")
        if field not in ps.data:
            ps.add_fields((specs[field],))
        ps.set(field, arr * factors[name] if factors[name] != 1.0 else arr)


def _wrap_rounding(pos: np.ndarray, box: np.ndarray, ndim: int) -> None:
    """Wrap coordinates that a unit conversion's rounding pushed just outside [0, L)."""
    for d in range(ndim):
        x = pos[:, d]
        tol = _WRAP_TOL * box[d]
        hi = (x >= box[d]) & (x < box[d] + tol)
        lo = (x < 0) & (x >= -tol)
        x[hi] -= box[d]
        x[lo] += box[d]
        x[lo & (x >= box[d])] = 0.0
