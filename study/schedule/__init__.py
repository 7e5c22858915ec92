"""Stimulus schedules of the screen (2D) and VR experiments (paper sections 3.1.1, 3.1.2).

The stage :func:`run` builds each configured experiment's schedule
(:func:`build_screen_schedule`, :func:`build_vr_schedule`) and writes it with
:meth:`Schedule.save` into ``<stage folder>/<experiment>/``; later stages read
it back with :func:`load_schedules`.
"""

from __future__ import annotations

from collections.abc import Mapping

from study.schedule.config import ScreenScheduleConfig, VRScheduleConfig
from study.schedule.model import (
    SCREEN_FEATURES,
    SCREEN_TARGETS,
    VR_FEATURES,
    VR_TARGETS,
    Schedule,
    load_schedules,
)
from study.schedule.screen import MOVEMENT_CODES, build_screen_schedule, offscreen_angle_deg, project_to_screen
from study.schedule.vr import (
    ACTIVITY_KINDS,
    CHARACTERISTIC_CODES,
    VOICE_LINES,
    build_vr_schedule,
    standing_permutations,
)
from study.seeds import make_rng

__all__ = [
    "ACTIVITY_KINDS",
    "CHARACTERISTIC_CODES",
    "MOVEMENT_CODES",
    "SCREEN_FEATURES",
    "SCREEN_TARGETS",
    "VOICE_LINES",
    "VR_FEATURES",
    "VR_TARGETS",
    "Schedule",
    "ScreenScheduleConfig",
    "VRScheduleConfig",
    "build_screen_schedule",
    "build_schedule",
    "build_vr_schedule",
    "load_schedules",
    "offscreen_angle_deg",
    "project_to_screen",
    "run",
    "standing_permutations",
]


def build_schedule(name: str, config: ScreenScheduleConfig | VRScheduleConfig, seed: int) -> Schedule:
    """Build one experiment's schedule from its config and the stage seed.

    The generator is ``make_rng(seed, name)``, so each experiment's schedule
    depends only on its own section and the seed, never on which other
    experiments the protocol has.

    Examples
    --------
    >>> schedule = build_schedule("vr", VRScheduleConfig(permutations=1), seed=3)
    >>> schedule.experiment, schedule.n_frames
    ('vr', 750)
    """
    rng = make_rng(seed, name)
    if isinstance(config, ScreenScheduleConfig):
        return build_screen_schedule(config, rng)
    if isinstance(config, VRScheduleConfig):
        return build_vr_schedule(config, rng)
    raise TypeError(f"no schedule builder for {type(config).__name__}")


def run(config: Mapping[str, ScreenScheduleConfig | VRScheduleConfig], ctx) -> str:
    """The schedule stage: build and save every configured experiment's schedule.

    Parameters
    ----------
    config : mapping of str to ScreenScheduleConfig or VRScheduleConfig
        ``{experiment name: experiments.<name>.schedule}`` ("screen", "vr").
    ctx : study.runner.StageContext
        Writes ``ctx.output / <name> /`` (``features.npy``, ``situation.npy``,
        ``positions.csv``, ``events.csv``, ``meta.json``).

    Returns
    -------
    str
        One summary line, e.g. ``screen: 15360 frames, 128 scenarios; vr: 15000 steps, 120 situations``.
    """
    parts = []
    for name in ctx.progress.track(list(config), "schedule: building stimulus schedules"):
        schedule = build_schedule(name, config[name], ctx.seed)
        schedule.save(ctx.output / name)
        unit = "frames" if schedule.experiment == "screen" else "steps"
        what = "scenarios" if schedule.experiment == "screen" else "situations"
        parts.append(f"{name}: {schedule.n_frames} {unit}, {len(schedule.events)} {what}")
    return "; ".join(parts)
