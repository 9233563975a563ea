"""Entropy SPH with artificial conduction (Price 2008) and the Cullen & Dehnen (2010) viscosity switch
(``Hydro: {scheme: entropy_sph_ac}``; :mod:`.scheme` has the equations).

- :class:`~eunha.hydro.entropy_sph_ac.scheme.EntropySPHAC` -- the scheme
- :func:`~eunha.hydro.entropy_sph_ac.forces.sph_forces_ac` -- its force loop (forces.py)
"""

from eunha.hydro.entropy_sph_ac.forces import sph_forces_ac
from eunha.hydro.entropy_sph_ac.scheme import EntropySPHAC

__all__ = ["EntropySPHAC", "sph_forces_ac"]
