"""A swiftsimio-readable view of an eunha snapshot: ``swiftsimio.load(write_swift_view(snapshot))``.

Why a separate file.  swiftsimio builds its unit system from *every* attribute of ``/Units`` and accepts only
SWIFT's five names there (``Unit length in cgs (U_L)`` ...), as 1-element arrays; pynbody's GADGET reader
takes its units from ``/Units`` whenever that group exists and needs GADGET's ``UnitVelocity_in_cm_per_s``
there (without it, it silently falls back to its default units).  One ``/Units`` group cannot satisfy both,
and a ``/Policy`` group (which would make pynbody use its SWIFT reader instead) changes what pynbody reads
(no ``a``/``h`` properties for non-cosmological runs, SWIFT dataset names).  So the snapshot itself stays in
the GADGET layout that yt and pynbody read, and this module writes a small companion file with SWIFT's
metadata whose datasets are HDF5 *virtual datasets* mapping the snapshot's data (no copy; several files of a
multi-file snapshot appear as one, as in SWIFT's own virtual snapshot files).

Contents of the view (``<stem>.swift.hdf5`` next to the snapshot by default)::

    /Header             BoxSize (3-vector), NumPart_ThisFile / NumPart_Total (totals), NumFilesPerSnapshot [1],
                        Time, Redshift, Scale-factor, Dimension (1-element arrays), MassTable, RunName, Code ...
    /Units, /InternalCodeUnits   the five SWIFT unit attributes
    /Cosmology          the snapshot's, as 1-element arrays
    /Parameters         the snapshot's /Parameters
    /HydroScheme        Adiabatic index, Scheme, Kernel function, Dimension
    /Code               Code, Code Version
    /PartTypeN/<name>   virtual datasets; attributes: U_x exponents, a-scale exponent, h-scale exponent (0),
                        Conversion factor to CGS, Expression for physical CGS units, Description,
                        Lossy compression filter, Is Compressed (0), Value stored as physical (0),
                        Property can be converted to comoving (1)

h-scaled runs (``Units`` in Mpc/h ...): swiftsimio knows no h factors, so the view's units absorb them: U_L =
length_in_cm / h, U_M = mass_in_g / h, U_t = (length_in_cm / velocity_in_cm_per_s) / h; the stored numbers
are unchanged and every h-scale exponent is 0.  Velocities keep their a-scale exponent 1/2 (GADGET's
v_peculiar / sqrt(a)), so ``to_physical()`` gives peculiar velocities.

The view refers to the snapshot files by relative name: keep them in the same directory.  A missing snapshot
file reads as the fill value (NaN for floats, -1 for integers), HDF5's behaviour for virtual datasets.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import h5py
import numpy as np

from .snapshot import SnapshotError, atomic_h5_write, snapshot_files

__all__ = ["swift_view_name", "write_swift_view"]

log = logging.getLogger(__name__)

_UNIT_NAMES = ("Unit length in cgs (U_L)", "Unit mass in cgs (U_M)", "Unit time in cgs (U_t)",
               "Unit temperature in cgs (U_T)", "Unit current in cgs (U_I)")
_SYMBOLS = (("U_L", "cm"), ("U_M", "g"), ("U_t", "s"), ("U_T", "K"), ("U_I", "A"))


def swift_view_name(snapshot: str | os.PathLike) -> Path:
    """Default name of the view of ``snapshot``: ``snapshot_0003.swift.hdf5`` for ``snapshot_0003.hdf5`` (or
    its multi-file set)."""
    files = snapshot_files(snapshot)
    name = files[0].name
    stem = name[: -len(".0.hdf5")] if len(files) > 1 else name.removesuffix(".hdf5")
    return files[0].with_name(f"{stem}.swift.hdf5")


def _arr(v, dtype=np.float64):
    return np.atleast_1d(np.asarray(v, dtype=dtype))


def write_swift_view(snapshot: str | os.PathLike, path: str | os.PathLike | None = None) -> Path:
    """Write the swiftsimio view of ``snapshot`` (any file of a set, or its base name) to ``path`` (default
    :func:`swift_view_name`), atomically; returns its name.  Raises :class:`SnapshotError` naming the file if
    the snapshot cannot be read or the view not written."""
    files = snapshot_files(snapshot)
    out = Path(path) if path is not None else swift_view_name(snapshot)
    sources = []  # per file: {group: {dataset: (shape, dtype)}}
    try:
        with h5py.File(files[0], "r") as f0:
            header = dict(f0["Header"].attrs)
            units = dict(f0["Units"].attrs)
            cosmology = dict(f0["Cosmology"].attrs) if "Cosmology" in f0 else {}
            parameters = dict(f0["Parameters"].attrs) if "Parameters" in f0 else {}
            attrs = {g: {d: dict(f0[g][d].attrs) for d in f0[g]} for g in f0 if g.startswith("PartType")}
        for p in files:
            with h5py.File(p, "r") as f:
                sources.append({g: {d: (f[g][d].shape, f[g][d].dtype) for d in f[g]}
                                for g in f if g.startswith("PartType")})
    except (OSError, KeyError) as exc:
        raise SnapshotError(f"{files[0]}: cannot read the snapshot for its swiftsimio view ({exc})") from None

    cosmological = int(np.asarray(cosmology.get("Cosmological run", 0)).ravel()[0]) == 1
    h_scaled = int(np.asarray(units.get("h-scaled units", 0)).ravel()[0]) == 1
    h = float(np.asarray(cosmology.get("h", 1.0)).ravel()[0])
    hh = h if h_scaled else 1.0
    u_l = float(units["Unit length in cgs (U_L)"]) / hh
    u_m = float(units["Unit mass in cgs (U_M)"]) / hh
    u_t = float(units["Unit time in cgs (U_t)"]) / hh
    unit_values = (u_l, u_m, u_t, float(units.get("Unit temperature in cgs (U_T)", 1.0)),
                   float(units.get("Unit current in cgs (U_I)", 1.0)))
    time = float(np.asarray(header["Time"]).ravel()[0])
    z = float(np.asarray(header.get("Redshift", 0.0)).ravel()[0])
    a = time if cosmological else 1.0
    box = np.asarray(header.get("BoxSizeVector", np.full(3, np.asarray(header["BoxSize"]).ravel()[0])),
                     dtype=np.float64)
    low = np.asarray(header["NumPart_Total"], dtype=np.int64)
    high = np.asarray(header.get("NumPart_Total_HighWord", np.zeros_like(low)), dtype=np.int64)
    total = low + (high << 32)
    gamma = parameters.get("Hydro:gamma")

    def writer(f: h5py.File) -> None:
        hdr = f.create_group("Header")
        hdr.attrs["BoxSize"] = box
        hdr.attrs["NumPart_ThisFile"] = total
        hdr.attrs["NumPart_Total"] = low.astype(np.uint32)
        hdr.attrs["NumPart_Total_HighWord"] = high.astype(np.uint32)
        hdr.attrs["MassTable"] = np.asarray(header.get("MassTable", np.zeros(6)), dtype=np.float64)
        hdr.attrs["NumFilesPerSnapshot"] = _arr(1, np.int32)
        hdr.attrs["Time"] = _arr(time)
        hdr.attrs["Redshift"] = _arr(z)
        hdr.attrs["Scale-factor"] = _arr(a)
        hdr.attrs["Dimension"] = _arr(header.get("Dimension", 3), np.int32)
        hdr.attrs["OutputType"] = np.bytes_(b"FullVolume")
        for key in ("RunName", "Code", "CodeVersion", "SnapshotSetID", "Step"):
            if key in header:
                hdr.attrs[key] = header[key]
        hdr.attrs["ViewOf"] = np.bytes_(", ".join(p.name for p in files).encode())
        for group in ("Units", "InternalCodeUnits"):
            g = f.create_group(group)
            for name, value in zip(_UNIT_NAMES, unit_values):
                g.attrs[name] = _arr(value)
        cos = f.create_group("Cosmology")
        for k, v in cosmology.items():
            cos.attrs[k] = _arr(v) if np.ndim(v) == 0 and not isinstance(v, bytes) else v
        par = f.create_group("Parameters")
        for k, v in parameters.items():
            par.attrs[k] = v
        hydro = f.create_group("HydroScheme")
        if gamma is not None:
            hydro.attrs["Adiabatic index"] = _arr(float(np.asarray(gamma).ravel()[0]))
        hydro.attrs["Scheme"] = np.bytes_(b"Entropy-conserving SPH (Springel & Hernquist 2002)")
        hydro.attrs["Kernel function"] = np.bytes_(b"Cubic spline (M4), support = SmoothingLength")
        hydro.attrs["Dimension"] = _arr(header.get("Dimension", 3), np.int32)
        code = f.create_group("Code")
        code.attrs["Code"] = np.bytes_(b"eunha")
        code.attrs["Code Version"] = header.get("CodeVersion", np.bytes_(b""))

        for gname in sorted(attrs):
            g = f.create_group(gname)
            for dname, dattrs in attrs[gname].items():
                pieces = [(p, src[gname][dname]) for p, src in zip(files, sources)
                          if gname in src and dname in src[gname]]
                n = sum(shape[0] for _, (shape, _) in pieces)
                shape0, dtype = pieces[0][1]
                layout = h5py.VirtualLayout(shape=(n,) + tuple(shape0[1:]), dtype=dtype)
                offset = 0
                for p, (shape, _) in pieces:
                    if shape[0]:
                        rel = os.path.relpath(p, out.parent)
                        layout[offset: offset + shape[0]] = h5py.VirtualSource(rel, f"{gname}/{dname}", shape=shape)
                    offset += shape[0]
                fill = np.nan if np.dtype(dtype).kind == "f" else -1
                d = g.create_virtual_dataset(dname, layout, fillvalue=fill)
                _swift_dataset_attrs(d, dattrs, unit_values)

    atomic_h5_write(out, writer)
    log.info("wrote swiftsimio view %s of %s", out, ", ".join(str(p) for p in files))
    return out


def _swift_dataset_attrs(d, src: dict, unit_values) -> None:
    exps = [float(np.asarray(src.get(f"{sym} exponent", 0.0)).ravel()[0]) for sym, _ in _SYMBOLS]
    a_exp = float(np.asarray(src.get("a-scale exponent", 0.0)).ravel()[0])
    factor = 1.0
    for e, value in zip(exps, unit_values):
        factor *= value**e
    for (sym, _), e in zip(_SYMBOLS, exps):
        d.attrs[f"{sym} exponent"] = _arr(e)
    d.attrs["a-scale exponent"] = _arr(a_exp)
    d.attrs["h-scale exponent"] = _arr(0.0)
    d.attrs["Conversion factor to CGS (not including cosmological corrections)"] = _arr(factor)
    expr = " ".join(f"{cgs}^{e:g}" for (_, cgs), e in zip(_SYMBOLS, exps) if e != 0) or "[ - ] "
    d.attrs["Expression for physical CGS units"] = np.bytes_(
        (f"a^{a_exp:g} " if a_exp else "") .encode() + f"{factor:.6e} {expr}".encode())
    desc = src.get("Description", b"")
    d.attrs["Description"] = desc if isinstance(desc, (bytes, np.bytes_)) else np.bytes_(str(desc).encode())
    d.attrs["Lossy compression filter"] = np.bytes_(b"None")
    d.attrs["Is Compressed"] = _arr(0, np.int32)
    d.attrs["Value stored as physical"] = _arr(0, np.int32)
    d.attrs["Property can be converted to comoving"] = _arr(1, np.int32)
    for k, v in src.items():
        if k in ("Kernel support", "Kernel", "Hydrogen mass fraction"):
            d.attrs[k] = v
