"""The schedule stage: every configured experiment's stimulus schedule."""

from __future__ import annotations

from study.context import StageContext
from study.schedule.config import ScheduleConfig, ScreenScheduleConfig, VRScheduleConfig
from study.schedule.model import Schedule
from study.schedule.screen import build_screen_schedule
from study.schedule.vr import build_vr_schedule
from study.seeds import make_rng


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


def run(config: ScheduleConfig, ctx: StageContext) -> str:
    """The schedule stage: build and save every configured experiment's schedule.

    Parameters
    ----------
    config : ScheduleConfig
        Each configured experiment's ``experiments.<e>.schedule`` section.
    ctx : study.runner.StageContext
        Writes ``ctx.output / <name> /`` (``features.npy``, ``situation.npy``,
        ``positions.csv``, ``events.csv``, ``meta.json``).

    Returns
    -------
    str
        One summary line, e.g. ``screen: 15360 frames, 128 scenarios; vr: 15000 steps, 120 situations``.
    """
    parts = []
    for name, section in ctx.progress.track(config.items(), "schedule: building stimulus schedules"):
        schedule = build_schedule(name, section, ctx.seed)
        schedule.save(ctx.output / name)
        unit = "frames" if schedule.experiment == "screen" else "steps"
        what = "scenarios" if schedule.experiment == "screen" else "situations"
        parts.append(f"{name}: {schedule.n_frames} {unit}, {len(schedule.events)} {what}")
    return "; ".join(parts)
