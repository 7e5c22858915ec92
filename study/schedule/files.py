"""The files the schedule stage publishes, and their loaders.

Each configured experiment ``<e>`` gets a folder written by :meth:`Schedule.save`;
later stages read it back with :func:`load_schedules`, the report reads the
lighter :func:`load_meta` and :func:`load_events` without the feature tensor.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from study.context import Published
from study.schedule.model import META_JSON, ScheduleMeta, load_schedules

__all__ = ["META_JSON", "PUBLISHES", "ScheduleMeta", "load_events", "load_meta", "load_schedules"]

PUBLISHES = (
    Published("<e>/features.npy", "frames x persons x features, float32"),
    Published("<e>/situation.npy", "the situation (scenario) id of every frame, int32"),
    Published("<e>/positions.csv", "per frame and target: time_s, present, angle_deg, distance_m, screen box in px"),
    Published("<e>/events.csv", "one row per situation: start_s, end_s, people and what each does"),
    Published(f"<e>/{META_JSON}", "experiment, rate_hz, n_frames, feature and target names (ScheduleMeta)"),
)


def load_meta(folder: Path, experiment: str) -> ScheduleMeta:
    """An experiment's ``meta.json`` from a schedule stage folder, as the record the stage wrote.

    Raises
    ------
    DataError
        If the file is missing or does not hold a :class:`~study.schedule.model.ScheduleMeta`: one line
        naming the file, the first bad key and how to write it again.
    """
    return ScheduleMeta.load(Path(folder) / experiment)


def load_events(folder: Path, experiment: str) -> pd.DataFrame:
    """An experiment's ``events.csv`` (one row per situation) from a schedule stage folder."""
    return pd.read_csv(folder / experiment / "events.csv", keep_default_na=False)
