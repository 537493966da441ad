"""Drake LeafSystems that wrap the paper's equations."""

from .paper_systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    EnvelopeViolationError,
    FixedTimeController,
)

__all__ = ["AdaptiveLaws", "AuxiliarySystem", "DesiredTrajectorySource", "EnvelopeViolationError",
           "FixedTimeController"]
