"""Star formation (``StarFormation: {model: ...}``; paper section 5.2).

:data:`MODELS` maps names to :class:`~eunha.star_formation.base.StarFormationModel` classes; ``none`` forms no stars.
"""

from .base import StarFormationModel
from .katz92 import Katz92StarFormation
from .none import NoStarFormation

__all__ = ["StarFormationModel", "NoStarFormation", "Katz92StarFormation", "MODELS"]

#: registry of star formation models (``StarFormation.model``)
MODELS: dict[str, type[StarFormationModel]] = {"none": NoStarFormation, "katz92": Katz92StarFormation}
