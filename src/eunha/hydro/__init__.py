"""Hydrodynamics: kernels, and the hydro schemes behind one interface (:mod:`eunha.hydro.base`).

``Hydro: {scheme: NAME}`` selects a scheme from :data:`SCHEMES`; :data:`DEFAULT_SCHEME` is the paper's
entropy-conserving SPH (:mod:`eunha.hydro.entropy_sph.scheme`); ``entropy_sph_ac`` adds artificial conduction and a viscosity switch
(:mod:`eunha.hydro.entropy_sph_ac.scheme`).  Adding a scheme: a class implementing
:class:`~eunha.hydro.base.HydroScheme` and one entry here (docs/architecture.md).
"""

from .base import Frame, HydroScheme
from .entropy_sph.scheme import EntropySPH
from .entropy_sph_ac.scheme import EntropySPHAC

__all__ = ["Frame", "HydroScheme", "EntropySPH", "EntropySPHAC", "SCHEMES", "DEFAULT_SCHEME", "make_scheme"]

#: Registry of hydro schemes (``Hydro: {scheme: ...}``).
SCHEMES: dict[str, type[HydroScheme]] = {"entropy_sph": EntropySPH, "entropy_sph_ac": EntropySPHAC}
DEFAULT_SCHEME = "entropy_sph"


def make_scheme(params, ndim: int, box, periodic: bool) -> HydroScheme:
    """The scheme ``params.Hydro.scheme`` of a run."""
    return SCHEMES[params.Hydro.scheme](params.Hydro, ndim, box, periodic)
