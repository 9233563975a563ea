"""Initial conditions: built-in problems and files.

``make_initial_conditions(params)`` returns ``{"gas": ParticleSet, "dm": ..., "stars": ...}`` for the
``InitialConditions`` section; the ``type`` key selects a generator from :data:`GENERATORS`.
"""

from __future__ import annotations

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


def make_initial_conditions(params: Parameters) -> dict[str, ParticleSet]:
    """Build (or read) the initial particles described by ``params``."""
    kind = params.InitialConditions.type
    try:
        return GENERATORS[kind](params)
    except (ValueError, OSError) as exc:
        raise ICError(f"InitialConditions ({kind}): {exc}") from None
