"""``eunha ics`` for the built-in problems that are not cosmological (disc galaxy, Sedov, Kelvin-Helmholtz ...):
build a problem's initial particles and write them to an HDF5 file that ``InitialConditions: {type: file}``
(:mod:`eunha.ics.from_file`) reads back into the same particles.

Layout (GADGET / SWIFT; internal units, float64): ``/Header`` with ``BoxSize`` (the run's box, one length per
dimension), ``Dimension``, ``Time`` (``TimeIntegration.time_begin``), ``Redshift`` (0), ``NumPart_ThisFile``,
``NumPart_Total``, ``NumPart_Total_HighWord``, ``MassTable`` (equal masses), ``NumFilesPerSnapshot`` (1),
``Flag_DoublePrecision``, ``UnitLength_in_cm``, ``UnitMass_in_g``, ``UnitVelocity_in_cm_per_s``, ``Seed``,
``Code``, ``Problem`` (the problem's type); per type (0 gas, 1 dark matter, 4 stars) ``Coordinates``,
``Velocities``, ``Masses``, ``ParticleIDs``, for gas ``InternalEnergy`` (physical; the problem's pending u) or
``Entropy`` (where the problem set the entropic function itself), and every optional field the particles carry
that :data:`eunha.ics.from_file.OPTIONAL_DATASETS` names: ``Metallicity`` of gas and stars, the stars'
``BirthTime`` (also as GADGET-4's ``StellarFormationTime``), ``InitialMass`` and ``BirthDensity``.  Written
atomically.  Cosmological initial conditions keep their own writer
(:func:`eunha.ics.cosmological.write_initial_conditions`: spectra, velocity conventions, P(k) check).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from ..config.schema import Parameters
from ..particles import ParticleSet

__all__ = ["problem_ics_command", "write_problem_file"]

logger = logging.getLogger(__name__)

_TYPES = {"gas": 0, "dm": 1, "stars": 4}


def write_problem_file(params: Parameters, path, parts: dict[str, ParticleSet]) -> None:
    """Write ``parts`` (a problem's initial particles, internal units) to ``path`` (module docstring)."""
    from ..io.snapshot import DATASET_ALIASES, atomic_h5_write
    from .from_file import OPTIONAL_DATASETS

    ndim = int(params.Run.dimension)
    npart = np.zeros(6, dtype=np.int64)
    mass_table = np.zeros(6, dtype=np.float64)
    for kind, ps in parts.items():
        if kind not in _TYPES:
            raise ValueError(f"write_problem_file: unexpected particle kind {kind!r}")
        npart[_TYPES[kind]] = ps.n
        if ps.n and np.all(ps.mass == ps.mass[0]):
            mass_table[_TYPES[kind]] = float(ps.mass[0])

    def writer(f):
        hdr = f.create_group("Header")
        hdr.attrs["BoxSize"] = np.asarray(params.Run.box_vector(), dtype=np.float64)[:ndim]
        hdr.attrs["Dimension"] = np.int32(ndim)
        hdr.attrs["Time"] = float(params.TimeIntegration.time_begin)
        hdr.attrs["Redshift"] = 0.0
        hdr.attrs["NumPart_ThisFile"] = npart.astype(np.int32) if npart.max() < 2**31 else npart
        hdr.attrs["NumPart_Total"] = (npart & 0xFFFFFFFF).astype(np.uint32)
        hdr.attrs["NumPart_Total_HighWord"] = (npart >> 32).astype(np.uint32)
        hdr.attrs["MassTable"] = mass_table
        hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)
        hdr.attrs["Flag_DoublePrecision"] = np.int32(1)
        hdr.attrs["UnitLength_in_cm"] = float(params.Units.length_in_cm)
        hdr.attrs["UnitMass_in_g"] = float(params.Units.mass_in_g)
        hdr.attrs["UnitVelocity_in_cm_per_s"] = float(params.Units.velocity_in_cm_per_s)
        hdr.attrs["Seed"] = np.int64(params.Run.seed)
        hdr.attrs["Code"] = np.bytes_(b"eunha ics")
        hdr.attrs["Problem"] = np.bytes_(str(params.InitialConditions.type).encode("ascii"))
        for kind, ps in parts.items():
            if ps.n == 0:
                continue
            g = f.create_group(f"PartType{_TYPES[kind]}")
            g.create_dataset("Coordinates", data=np.asarray(ps.pos, dtype=np.float64))
            g.create_dataset("Velocities", data=np.asarray(ps.vel, dtype=np.float64))
            g.create_dataset("Masses", data=np.asarray(ps.mass, dtype=np.float64))
            g.create_dataset("ParticleIDs", data=np.asarray(ps.ids, dtype=np.int64))
            if kind == "gas":
                if ps.pending_internal_energy is not None:
                    u = np.broadcast_to(np.asarray(ps.pending_internal_energy, dtype=np.float64), (ps.n,))
                    g.create_dataset("InternalEnergy", data=u)
                elif "entropy" in ps.data:
                    g.create_dataset("Entropy", data=np.asarray(ps.entropy, dtype=np.float64))
                else:
                    raise ValueError("write_problem_file: the gas has neither an internal energy nor an entropy")
            for name, field in OPTIONAL_DATASETS.get(kind, {}).items():
                if field in ps.data:
                    g.create_dataset(name, data=np.asarray(ps.data[field], dtype=np.float64))
                    for alias in DATASET_ALIASES.get(name, ()):
                        g.create_dataset(alias, data=np.asarray(ps.data[field], dtype=np.float64))

    atomic_h5_write(path, writer)
    logger.info("wrote initial conditions %s (%s)", path, ", ".join(f"{k} {ps.n}" for k, ps in parts.items()))


def problem_ics_command(args: argparse.Namespace, params: Parameters) -> int:
    """``eunha ics`` for a non-cosmological problem: build, write, say how to run the file.  Returns 0; bad input
    raises ``ValueError`` with a one-line message naming the parameter file."""
    from ..problems.registry import get_problem
    from . import ICError, make_initial_conditions

    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    kind = params.InitialConditions.type
    if kind == "file":
        raise ValueError(f"{args.params}: InitialConditions.type is 'file': the initial conditions are a file already")
    problem = get_problem(kind)
    out = args.output or str(Path(args.params).with_name(Path(args.params).stem + "_ics.hdf5"))
    try:
        if problem.check_parameters is not None:
            problem.check_parameters(params)
        parts = make_initial_conditions(params)
        write_problem_file(params, out, parts)
    except (ICError, ValueError, OSError) as exc:
        raise ValueError(f"{args.params}: {' '.join(str(exc).splitlines())}") from None
    logger.info("run it with InitialConditions: {type: file, path: %s} and the rest of %s", out, args.params)
    return 0
