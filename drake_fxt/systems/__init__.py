"""Drake LeafSystems that wrap the paper's equations."""

from .paper_systems import (
    AdaptiveLaws,
    AuxiliarySystem,
    DesiredTrajectorySource,
    FixedTimeController,
)

__all__ = ["AdaptiveLaws", "AuxiliarySystem", "DesiredTrajectorySource", "FixedTimeController"]
