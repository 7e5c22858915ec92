"""Stimulus schedules of the screen (2D) and VR experiments (paper sections 3.1.1, 3.1.2).

The stage builds each configured experiment's schedule (:func:`build_schedule`,
which calls :func:`build_screen_schedule` or :func:`build_vr_schedule`) and writes it with
:meth:`Schedule.save` into ``<stage folder>/<experiment>/``; later stages read
it back with :func:`load_schedules` (:mod:`study.schedule.files`).
"""

from study._lazy import lazy_exports

# Public names and where they live, imported on first use (study/_lazy.py).
_EXPORTS = {
    "ACTIVITY_KINDS": "study.schedule.vr",
    "CHARACTERISTIC_CODES": "study.schedule.vr",
    "MOVEMENT_CODES": "study.schedule.screen",
    "PUBLISHES": "study.schedule.files",
    "SCREEN_FEATURES": "study.schedule.model",
    "SCREEN_TARGETS": "study.schedule.model",
    "VOICE_LINES": "study.schedule.vr",
    "VR_FEATURES": "study.schedule.model",
    "VR_TARGETS": "study.schedule.model",
    "Schedule": "study.schedule.model",
    "ScheduleMeta": "study.schedule.model",
    "ScheduleConfig": "study.schedule.config",
    "ScreenScheduleConfig": "study.schedule.config",
    "VRScheduleConfig": "study.schedule.config",
    "build_schedule": "study.schedule.build",
    "build_screen_schedule": "study.schedule.screen",
    "build_vr_schedule": "study.schedule.vr",
    "load_events": "study.schedule.files",
    "load_meta": "study.schedule.files",
    "load_schedules": "study.schedule.files",
    "offscreen_angle_deg": "study.schedule.screen",
    "project_to_screen": "study.schedule.screen",
    "standing_permutations": "study.schedule.vr",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
