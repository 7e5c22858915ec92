"""Hand-made schedules and labels for the dataset tests."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from study.schedule.model import SCREEN_FEATURES, SCREEN_TARGETS, Schedule


def _make_schedule(features: np.ndarray, situation: np.ndarray) -> Schedule:
    """A screen schedule with the given features (frames x 4 x 7) and situations; positions are unused."""
    return Schedule(
        experiment="screen",
        rate_hz=24.0,
        features=features.astype(np.float32),
        feature_names=SCREEN_FEATURES,
        target_names=SCREEN_TARGETS,
        situation=situation.astype(np.int32),
        positions=pd.DataFrame(),
        events=pd.DataFrame({"situation_id": np.unique(situation)}),
    )


@pytest.fixture
def repetitive_schedule() -> Schedule:
    """60 frames in 3 situations; inside each, a person is still, then walks, so windows recur."""
    rng = np.random.default_rng(5)
    n = 60
    features = np.zeros((n, 4, 7))
    situation = np.repeat([0, 1, 2], 20)
    for s in range(3):
        block = slice(20 * s, 20 * s + 20)
        features[block, :, 0] = rng.integers(0, 2, 4)  # presence, constant within a situation
        features[block, :, 5] = [-60, -30, 30, 60]
    # Person 1 walks in frames 30..37 (angle changes every frame); situation 2 repeats situation 0's content.
    features[30:38, 0, 5] = np.linspace(-90, -60, 8)
    features[40:60] = features[0:20]
    return _make_schedule(features, situation)


@pytest.fixture
def make_schedule():
    """A factory: ``make_schedule(features, situation)`` -> a screen Schedule (positions unused)."""
    return _make_schedule
