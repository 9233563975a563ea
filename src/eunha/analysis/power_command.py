r"""``eunha analyse power SNAPSHOT``: matter power spectra of a snapshot, all matter and per species.

    eunha analyse power SNAPSHOT [--grid N] [--assignment cic|tsc] [--no-interlace]
                                 [--species all,dm,gas] [--plot PNG] [--output TXT]

Species: ``all`` (every ``PartType*`` group with coordinates, mass-weighted), ``gas`` (PartType0),
``dm`` (PartType1), ``stars`` (PartType4); by default ``all`` and each of the others the snapshot holds
(a species asked for explicitly must be present).  Each spectrum is
:func:`eunha.analysis.power_spectrum.power_spectrum` (``P(k) = V <|delta_k|^2>``, interlaced and
window-deconvolved, linear bins of width ``k_f = 2 pi / L`` up to ``k_Ny = pi n_grid / L``), with masses as
weights; the shot noise ``P_shot = V sum m^2 / (sum m)^2`` is reported, not subtracted.

Units: ``k`` in radians per internal length unit and ``P`` in internal length units cubed (comoving: the
snapshot's ``Coordinates`` and ``BoxSize``).  In cosmological runs whose length unit is Mpc/h this is
h/Mpc and (Mpc/h)^3.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import re
import sys
from pathlib import Path

import h5py
import numpy as np

from .power_spectrum import ASSIGNMENT_ORDER, power_spectrum

__all__ = ["SPECIES", "add_power_arguments", "format_power_table", "power_command", "snapshot_power_spectra"]

log = logging.getLogger(__name__)

#: Species name -> GADGET particle types (``all``: every type present), in the order they are reported.
SPECIES = {"all": (0, 1, 2, 3, 4, 5), "dm": (1,), "gas": (0,), "stars": (4,)}
#: Largest automatic mesh.
AUTO_GRID_MAX = 512


_MULTI_FILE = re.compile(r"^(?P<stem>.+)\.(?P<index>\d+)\.hdf5$")


def _read_file(path: Path) -> tuple[float, dict[int, tuple[np.ndarray, np.ndarray]], dict]:
    """Box side, ``{ptype: (pos, mass)}`` of every non-empty group with Coordinates, and the header of one file."""
    if not path.exists():
        raise ValueError(f"{path}: snapshot not found")
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, not a snapshot")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ValueError(f"{path}: not a readable HDF5 snapshot ({exc})") from None
    try:
        with f:
            if "Header" not in f or "BoxSize" not in f["Header"].attrs:
                raise ValueError(f"{path}: not a snapshot (no /Header with a BoxSize attribute)")
            hdr = dict(f["Header"].attrs)
            box = np.atleast_1d(np.asarray(hdr["BoxSize"], dtype=np.float64))
            if box.size == 3 and not np.allclose(box, box[0], rtol=1e-12, atol=0.0):
                raise ValueError(f"{path}: power spectra need a cubic box, BoxSize = {box.tolist()}")
            if box.size not in (1, 3) or not (np.isfinite(box[0]) and box[0] > 0):
                raise ValueError(f"{path}: invalid BoxSize {box.tolist()}")
            mass_table = np.asarray(hdr.get("MassTable", np.zeros(6)), dtype=np.float64).ravel()
            groups: dict[int, tuple[np.ndarray, np.ndarray]] = {}
            for ptype in range(6):
                name = f"PartType{ptype}"
                if name not in f or "Coordinates" not in f[name]:
                    continue
                pos = np.asarray(f[name]["Coordinates"][...], dtype=np.float64)
                if pos.ndim != 2 or pos.shape[1] != 3:
                    raise ValueError(f"{path}: {name}/Coordinates must have shape (N, 3), got {pos.shape}")
                if pos.shape[0] == 0:
                    continue
                if "Masses" in f[name]:
                    mass = np.asarray(f[name]["Masses"][...], dtype=np.float64).ravel()
                    if mass.shape[0] != pos.shape[0]:
                        raise ValueError(f"{path}: {name}/Masses has {mass.shape[0]} entries for "
                                         f"{pos.shape[0]} particles")
                elif ptype < mass_table.size and mass_table[ptype] > 0:
                    mass = np.full(pos.shape[0], mass_table[ptype])
                else:
                    raise ValueError(f"{path}: {name} has no Masses dataset and no Header MassTable entry")
                if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(mass))):
                    raise ValueError(f"{path}: {name} has non-finite Coordinates or Masses")
                if np.any(mass < 0) or not mass.sum() > 0:
                    raise ValueError(f"{path}: {name} needs non-negative masses with a positive total")
                groups[ptype] = (pos, mass)
    except (OSError, KeyError) as exc:
        raise ValueError(f"{path}: corrupt or truncated snapshot ({exc})") from None
    return float(box[0]), groups, hdr


def _read_types(path: Path) -> tuple[float, dict[int, tuple[np.ndarray, np.ndarray]], dict]:
    """:func:`_read_file` over all files of a snapshot.

    A multi-file snapshot (``NumFilesPerSnapshot = n > 1``, files ``<stem>.0.hdf5 .. <stem>.<n-1>.hdf5``) is
    read whole from any of its files or from its base name ``<stem>.hdf5``; the particle counts are checked
    against ``NumPart_Total`` where the header has it.
    """
    if not path.exists():
        stem = path.name.removesuffix(".hdf5")
        first = path.with_name(f"{stem}.0.hdf5")
        if first.exists():
            path = first
    box, groups, hdr = _read_file(path)
    nfiles = int(np.asarray(hdr.get("NumFilesPerSnapshot", 1)).ravel()[0])
    if nfiles <= 1:
        return box, groups, hdr
    m = _MULTI_FILE.match(path.name)
    if m is None:
        raise ValueError(f"{path}: NumFilesPerSnapshot = {nfiles} but the name is not <stem>.<i>.hdf5")
    parts = {t: [g] for t, g in groups.items()}
    for i in range(nfiles):
        other = path.with_name(f"{m['stem']}.{i}.hdf5")
        if other == path:
            continue
        box_i, groups_i, _ = _read_file(other)
        if box_i != box:
            raise ValueError(f"{other}: BoxSize {box_i} differs from {box} in {path}")
        for t, g in groups_i.items():
            parts.setdefault(t, []).append(g)
    merged = {t: (np.concatenate([g[0] for g in gs]), np.concatenate([g[1] for g in gs]))
              for t, gs in sorted(parts.items())}
    if "NumPart_Total" in hdr:
        total = np.asarray(hdr["NumPart_Total"], dtype=np.int64).ravel()
        high = np.asarray(hdr.get("NumPart_Total_HighWord", np.zeros_like(total)), dtype=np.int64).ravel()
        total = total + (high << 32)
        for t in range(min(6, total.size)):
            have = merged[t][0].shape[0] if t in merged else 0
            if have != total[t]:
                raise ValueError(f"{path}: the {nfiles} files hold {have} PartType{t} particles, the header "
                                 f"says NumPart_Total = {total[t]}")
    return box, merged, hdr


def _auto_grid(n_particles: int) -> int:
    """Twice the (FFT-friendly) particles per side, between 16 and :data:`AUTO_GRID_MAX`."""
    import scipy.fft

    side = math.ceil(n_particles ** (1.0 / 3.0) * (1.0 - 1e-12))
    return int(min(AUTO_GRID_MAX, max(16, 2 * scipy.fft.next_fast_len(max(side, 1), real=True))))


def snapshot_power_spectra(
    path: str | os.PathLike,
    n_grid: int | None,
    assignment: str = "cic",
    interlace: bool = True,
    species=("all", "dm", "gas"),
) -> dict[str, dict]:
    """Power spectra of the requested species of one snapshot (module docstring for conventions).

    Parameters
    ----------
    path
        HDF5 snapshot (GADGET-4 / SWIFT layout: ``/Header`` ``BoxSize``, ``/PartType<t>/Coordinates`` and
        ``Masses``, or the Header ``MassTable``); for a multi-file snapshot any of its files
        (``<stem>.<i>.hdf5``) or its base name ``<stem>.hdf5``: all files are read.
    n_grid
        Mesh cells per side; None: twice the particles per side of all matter (FFT-friendly, 16 .. 512).
    assignment
        ``"cic"`` or ``"tsc"``.
    interlace
        Interlaced meshes (Sefusatti et al. 2016).
    species
        Names among ``all``, ``dm``, ``gas``, ``stars`` (a sequence, or one comma-separated string); each must
        be present.  None: ``all`` and whichever of ``dm``, ``gas``, ``stars`` the snapshot holds.

    Returns
    -------
    dict
        ``{species: power_spectrum result}``, each with the extra keys ``n_particles``, ``total_mass``,
        ``box_size``, ``n_grid``, ``assignment``, ``interlace``; plus nothing else.  ``k`` in rad per
        internal length unit, ``P`` and ``shot_noise`` in length^3.

    Raises
    ------
    ValueError
        Missing file, not an HDF5 snapshot, a non-cubic box, an unknown or absent species, a bad mesh
        size or assignment; the message names the file.
    """
    path = Path(path)
    explicit = species is not None
    if species is None:
        species = list(SPECIES)
    if isinstance(species, str):
        species = [s.strip() for s in species.split(",") if s.strip()]
    species = list(dict.fromkeys(species))
    if not species:
        raise ValueError("no species requested")
    unknown = [s for s in species if s not in SPECIES]
    if unknown:
        raise ValueError(f"unknown species {', '.join(unknown)}; choose among {', '.join(SPECIES)}")
    assignment = str(assignment).lower()
    if assignment not in ASSIGNMENT_ORDER:
        raise ValueError(f"assignment must be one of {', '.join(ASSIGNMENT_ORDER)}, got {assignment!r}")
    box, groups, _hdr = _read_types(path)
    if not groups:
        raise ValueError(f"{path}: the snapshot holds no particles")
    present = {}
    for s in species:
        types = [t for t in SPECIES[s] if t in groups]
        if not types and not explicit:
            continue
        if not types:
            have = ", ".join(f"PartType{t}" for t in sorted(groups))
            raise ValueError(f"{path}: species {s} (PartType{SPECIES[s][0]}) is absent; the snapshot holds {have}")
        present[s] = types
    if n_grid is None:
        n_grid = _auto_grid(sum(groups[t][0].shape[0] for t in groups))
    n_grid = int(n_grid)
    if n_grid < 2:
        raise ValueError(f"the mesh needs at least 2 cells per side, got {n_grid}")
    out: dict[str, dict] = {}
    for s, types in present.items():
        pos = np.concatenate([groups[t][0] for t in types]) if len(types) > 1 else groups[types[0]][0]
        mass = np.concatenate([groups[t][1] for t in types]) if len(types) > 1 else groups[types[0]][1]
        res = power_spectrum(pos, box, n_grid, mass=mass, assignment=assignment, interlace=interlace)
        res.update({
            "n_particles": int(pos.shape[0]),
            "total_mass": float(mass.sum()),
            "box_size": box,
            "n_grid": n_grid,
            "assignment": assignment,
            "interlace": bool(interlace),
        })
        log.info("power %s: %d particles, mesh %d^3, shot noise %.4g", s, pos.shape[0], n_grid, res["shot_noise"])
        out[s] = res
    return out


def format_power_table(spectra: dict[str, dict], source: str = "") -> str:
    """Text table: one block per species with ``k  P(k)  n_modes  P/P_shot`` and the shot noise."""
    lines = []
    first = next(iter(spectra.values()))
    lines.append(f"# power spectra of {source}" if source else "# power spectra")
    lines.append(f"# box side L = {first['box_size']:.8g} (internal length unit), mesh {first['n_grid']}^3, "
                 f"{first['assignment'].upper()}{', interlaced' if first['interlace'] else ''}, window deconvolved, "
                 "shot noise not subtracted")
    lines.append("# k in rad / internal length unit, P in internal length^3 (h/Mpc and (Mpc/h)^3 for Mpc/h units); "
                 "P(k) = V <|delta_k|^2>")
    for s, r in spectra.items():
        lines.append("")
        lines.append(f"# species {s}: N = {r['n_particles']}, total mass {r['total_mass']:.8g}, "
                     f"shot noise P_shot = {r['shot_noise']:.8e}")
        lines.append(f"# {'k':>14s} {'P(k)':>16s} {'n_modes':>9s} {'P/P_shot':>12s}")
        for k, p, nm in zip(r["k"], r["P"], r["n_modes"]):
            lines.append(f"  {k:14.8e} {p:16.8e} {int(nm):9d} {p / r['shot_noise']:12.5e}")
    return "\n".join(lines) + "\n"


def _plot(path: str, spectra: dict[str, dict], source: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.3))
    colours = {"all": "k", "dm": "C0", "gas": "C3", "stars": "C2"}
    for s, r in spectra.items():
        c = colours.get(s, None)
        ok = r["P"] > 0
        wide = {"lw": 3.0, "alpha": 0.45} if s == "all" else {"lw": 1.3}  # "all" stays visible under one species
        ax.loglog(r["k"][ok], r["P"][ok], "-", color=c, label=f"{s} (N={r['n_particles']})", **wide)
        ax.axhline(r["shot_noise"], color=c, ls=":", lw=0.9)
    ax.plot([], [], "k:", lw=0.9, label="shot noise (dotted)")
    ax.set_xlabel(r"$k$ [rad / length unit]  (h/Mpc for Mpc/h)")
    ax.set_ylabel(r"$P(k)$ [length$^3$]")
    ax.set_title(Path(source).name)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from ..io.atomic import atomic_file_write

    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    try:
        atomic_file_write(path, lambda tmp: fig.savefig(tmp, dpi=130, format=fmt), error=OSError)
    finally:
        plt.close(fig)


def add_power_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``eunha analyse power``."""
    parser.add_argument("snapshot", help="HDF5 snapshot")
    parser.add_argument("--grid", type=int, default=None, metavar="N",
                        help="FFT mesh cells per side (default: twice the particles per side, at most 512)")
    parser.add_argument("--assignment", choices=["cic", "tsc"], default="cic", help="mass assignment (default cic)")
    parser.add_argument("--no-interlace", action="store_true", help="do not interlace the meshes")
    parser.add_argument("--species", default=None,
                        help="comma-separated species among all, dm, gas, stars, each of which must be present "
                             "(default: all, and each of dm, gas, stars the snapshot holds)")
    parser.add_argument("--plot", default=None, metavar="PNG", help="write a figure of P(k) and the shot noise")
    parser.add_argument("--output", default=None, metavar="TXT", help="also write the table to this file")


def power_command(args: argparse.Namespace) -> int:
    """Run ``eunha analyse power``: print the table (stdout), optionally write it and a figure.  Returns 0.

    Bad input raises ValueError with a one-line message naming the file (the CLI prints it and exits 2).
    """
    for target in (args.plot, args.output):
        if target:
            folder = Path(target).resolve().parent
            if not folder.is_dir():
                raise ValueError(f"{target}: folder {folder} does not exist")
    spectra = snapshot_power_spectra(args.snapshot, args.grid, assignment=args.assignment,
                                     interlace=not args.no_interlace, species=args.species)
    table = format_power_table(spectra, str(args.snapshot))
    sys.stdout.write(table)
    if args.output:
        from ..io.atomic import atomic_file_write

        atomic_file_write(args.output, lambda tmp: tmp.write_text(table))
    if args.plot:
        try:
            _plot(args.plot, spectra, str(args.snapshot))
        except OSError as exc:
            raise ValueError(f"{args.plot}: cannot write: {exc.strerror or exc}") from None
    return 0
