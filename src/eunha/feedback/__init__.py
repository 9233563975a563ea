"""Stellar feedback (``Feedback: {model: ...}``; paper section 5.3).

:data:`MODELS` maps names to :class:`~eunha.feedback.base.FeedbackModel` classes; ``none`` does nothing.
"""

from .base import FeedbackModel
from .none import NoFeedback
from .okamoto08 import Okamoto08Feedback

__all__ = ["FeedbackModel", "NoFeedback", "Okamoto08Feedback", "MODELS"]

#: registry of feedback models (``Feedback.model``)
MODELS: dict[str, type[FeedbackModel]] = {"none": NoFeedback, "okamoto08": Okamoto08Feedback}
