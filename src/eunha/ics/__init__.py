"""Initial conditions: built-in problems and files.

``make_initial_conditions(params)`` returns ``{"gas": ParticleSet, "dm": ..., "stars": ...}`` for the
``InitialConditions`` section; the ``type`` key selects a generator from :data:`GENERATORS`.
"""

from __future__ import annotations

import os

import numpy as np

from ..config.schema import Parameters
from ..particles import ParticleSet
from .cosmological import make_cosmological
from .from_file import read_initial_conditions
from .glass import make_glass_box
from .problems.riemann import make_riemann
from .problems.nbody import make_plummer, make_two_body
from .problems.sedov import make_sedov
from .problems.zeldovich import make_zeldovich

__all__ = ["GENERATORS", "make_initial_conditions", "ICError"]


class ICError(Exception):
    """Initial conditions are missing or invalid; the message names the file or key and the problem."""


def _from_file(params: Parameters) -> dict[str, ParticleSet]:
    return read_initial_conditions(params.InitialConditions.path, params)


GENERATORS = {
    "riemann": make_riemann,
    "sedov": make_sedov,
    "plummer": make_plummer,
    "two_body": make_two_body,
    "file": _from_file,
    "zeldovich": make_zeldovich,
    "glass": make_glass_box,
    "cosmological": make_cosmological,
}


#: bytes a run needs per byte of particle fields (copies in the predictor, neighbour lists, tree, snapshot
#: buffers); measured peak RSS / particle-field bytes: Sedov 64^3 ~3.5, DM 64^3 ~2.6
MEMORY_FACTOR = 4.0


def expected_particle_counts(params: Parameters) -> dict[str, int] | None:
    """Particle counts that the built-in generators will make (None for files: they are read as they are)."""
    ic = params.InitialConditions
    t = ic.type
    if t == "riemann":
        right = ic.particles_left * ic.right.rho / ic.left.rho
        return {"gas": int(ic.particles_left + right)}
    if t == "sedov":
        return {"gas": ic.particles_per_side**3}
    if t == "plummer":
        return {"dm": ic.particles}
    if t == "two_body":
        return {"dm": 2}
    if t == "cosmological":
        n = ic.particles_per_side**3
        return {"dm": n, "gas": n} if ic.gas else {"dm": n}
    if t == "zeldovich":
        from .problems.zeldovich import lattice_counts

        nx, ny, nz = lattice_counts(ic.particles_per_side)
        return {"dm": nx * ny * nz, "gas": nx * ny * nz} if ic.gas else {"dm": nx * ny * nz}
    return None


def _available_memory_bytes() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(params: Parameters) -> None:
    """Refuse, before allocating anything, initial conditions that cannot fit in the machine's memory."""
    counts = expected_particle_counts(params)
    if not counts:
        return
    from ..particles import REGISTRY

    per = {k: sum(np.dtype(f.dtype).itemsize * f.ncomp for f in REGISTRY[k]) for k in counts}
    need = MEMORY_FACTOR * sum(per[k] * n for k, n in counts.items())
    have = _available_memory_bytes()
    if have is not None and need > have:
        total = sum(counts.values())
        raise ICError(f"InitialConditions ({params.InitialConditions.type}): {total:,d} particles need about "
                      f"{need / 2**30:.3g} GiB of memory, {have / 2**30:.3g} GiB are available")


def make_initial_conditions(params: Parameters) -> dict[str, ParticleSet]:
    """Build (or read) the initial particles described by ``params`` (refused first if they cannot fit in memory)."""
    kind = params.InitialConditions.type
    check_memory(params)
    try:
        return GENERATORS[kind](params)
    except (ValueError, OSError) as exc:
        raise ICError(f"InitialConditions ({kind}): {exc}") from None
