"""Small schedules and hand-made target tracks for the participants tests."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from study.schedule import ScreenScheduleConfig, VRScheduleConfig, build_schedule
from study.schedule.model import SCREEN_FEATURES, SCREEN_TARGETS, Schedule
from study.schedule.targets import TargetTracks


@pytest.fixture(scope="session")
def screen_schedule() -> Schedule:
    """A 20-s screen clip (4 scenarios, 480 frames) from the schedule builder."""
    return build_schedule("screen", ScreenScheduleConfig(scenarios_by_people={2: 2, 3: 2}), 11)


@pytest.fixture(scope="session")
def vr_schedule() -> Schedule:
    """A 10-s VR clip (2 situations, 250 steps) from the schedule builder."""
    return build_schedule("vr", VRScheduleConfig(permutations=1, situations_per_permutation=2), 11)


def _box_schedule(n_frames: int, box_of_frame) -> Schedule:
    """A screen schedule whose person 1 has the box ``box_of_frame(f)``; everyone else is absent."""
    features = np.zeros((n_frames, 4, 7), dtype=np.float32)
    features[:, 0, 0] = 1.0
    features[:, 0, 1] = 1.5
    rows = []
    for f in range(n_frames):
        for k, name in enumerate(SCREEN_TARGETS):
            box = box_of_frame(f) if k == 0 else (0.0, 0.0, 0.0, 0.0)
            rows.append(
                {
                    "frame": f,
                    "time_s": f / 24.0,
                    "target": name,
                    "present": k == 0,
                    "angle_deg": 0.0,
                    "distance_m": 1.5 if k == 0 else 0.0,
                    "x_min_px": box[0],
                    "y_min_px": box[1],
                    "x_max_px": box[2],
                    "y_max_px": box[3],
                }
            )
    return Schedule(
        "screen",
        24.0,
        features,
        SCREEN_FEATURES,
        SCREEN_TARGETS,
        np.zeros(n_frames, np.int32),
        pd.DataFrame(rows),
        pd.DataFrame({"situation_id": [0]}),
    )


@pytest.fixture
def box_schedule():
    """A factory: ``box_schedule(n_frames, box_of_frame)`` -> a screen Schedule with one person."""
    return _box_schedule


@pytest.fixture
def vr_tracks():
    """A factory of VR tracks: ``vr_tracks(angles, present=None)`` with angles (steps x persons)."""

    def make(angles, present=None):
        angles = np.asarray(angles, dtype=np.float64)
        present = np.ones(angles.shape, bool) if present is None else np.asarray(present, bool)
        names = tuple(f"person_{k + 1}" for k in range(angles.shape[1]))
        return TargetTracks(names, present, angles, np.full(angles.shape, 2.0), None)

    return make
