"""Stimulus schedules of the screen (2D) and VR experiments (paper sections 3.1.1, 3.1.2)."""

from study.schedule.model import (
    SCREEN_FEATURES,
    SCREEN_TARGETS,
    VR_FEATURES,
    VR_TARGETS,
    Schedule,
    load_schedules,
)

__all__ = ["SCREEN_FEATURES", "SCREEN_TARGETS", "VR_FEATURES", "VR_TARGETS", "Schedule", "load_schedules"]
