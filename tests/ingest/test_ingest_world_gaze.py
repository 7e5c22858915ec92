"""Event detection and data quality of an eye-tracked headset's gaze in the world, on hand-made traces.

Each trace is made as a headset logs it, a head rotation and an eye-in-head direction, and combined by
the reader's own :func:`study.ingest.eyegaze.world_gaze`.
"""

from __future__ import annotations

import numpy as np
import pytest

from study.ingest.config import EventDetectionConfig
from study.ingest.eyegaze import world_gaze
from study.ingest.world_gaze import angular_speed_deg_s, detect_world_events, gaze_directions, world_data_quality

RATE_HZ = 200.0


def _eye(yaw_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """Eye-in-head unit directions (Unity axes) of in-head yaw and pitch."""
    return gaze_directions(yaw_deg, pitch_deg)


def _trace(head_yaw_deg: np.ndarray, eye_yaw_deg: np.ndarray, seed: int = 28) -> tuple[np.ndarray, ...]:
    """Times (ms) and the world gaze of a head and an eye yawing, with 0.01 deg of noise on the eye."""
    n = len(head_yaw_deg)
    rng = np.random.default_rng(seed)
    eye_pitch = 5.0 + rng.normal(0.0, 0.01, n)
    direction = _eye(eye_yaw_deg + rng.normal(0.0, 0.01, n), eye_pitch)
    yaw, pitch = world_gaze(head_yaw_deg, np.zeros(n), np.zeros(n), direction)
    return np.arange(n) * 1000.0 / RATE_HZ, yaw, pitch


@pytest.mark.parametrize("method", ["ivt", "idt"])
def test_a_head_turn_with_counter_rotating_eyes_is_one_fixation(method):
    # 2 s: the head turns 30 deg/s (from -30 to +30 deg), the eyes 30 deg/s back, on a person at 10 deg.
    t_s = np.arange(int(2 * RATE_HZ)) / RATE_HZ
    head = -30.0 + 30.0 * t_s
    t, yaw, pitch = _trace(head, 10.0 - head)
    found = detect_world_events(t, yaw, pitch, EventDetectionConfig(method=method))
    assert found["kind"].tolist() == ["fixation"]
    assert found["start_ms"].iloc[0] == 0.0 and found["end_ms"].iloc[0] == t[-1]
    assert found["x_px"].iloc[0] == pytest.approx(10.0, abs=0.01)  # its mean yaw: the person
    # The eye in the head moved at the head's 30 deg/s, the threshold's speed: only the world gaze is still.
    in_head = angular_speed_deg_s(t, _eye(10.0 - head, np.full(len(t), 5.0)), 20.0)
    assert np.median(in_head) == pytest.approx(30.0 * np.cos(np.radians(5.0)), rel=1e-3)
    assert np.nanmax(angular_speed_deg_s(t, gaze_directions(yaw, pitch), 20.0)) < 5.0


def test_an_eye_saccade_with_the_head_still_is_found_at_its_time():
    # 2 s with the head still at 40 deg: the eye jumps 10 deg (0 -> 10 in the head) from 1000 to 1030 ms.
    t_s = np.arange(int(2 * RATE_HZ)) / RATE_HZ
    eye = np.interp(t_s, [0.0, 1.0, 1.03, 2.0], [0.0, 0.0, 10.0, 10.0])
    t, yaw, pitch = _trace(np.full(len(t_s), 40.0), eye)
    found = detect_world_events(t, yaw, pitch, EventDetectionConfig())
    assert found["kind"].tolist() == ["fixation", "saccade", "fixation"]
    saccade = found.iloc[1]
    # The velocity's 20 ms window reaches 10 ms either side of the movement: within a window of its times.
    assert abs(saccade["start_ms"] - 1000.0) <= 10.0 and abs(saccade["end_ms"] - 1030.0) <= 10.0
    assert saccade["amplitude_deg"] == pytest.approx(10.0, abs=0.5)
    assert found["x_px"].tolist()[::2] == pytest.approx([40.0, 50.0], abs=0.05)


def test_a_yaw_across_180_deg_is_no_saccade():
    # Gaze held at the back of the sphere: the world yaw wraps from 179.9 to -179.9 deg.
    n = int(RATE_HZ)
    t = np.arange(n) * 1000.0 / RATE_HZ
    yaw = np.where(np.arange(n) % 2 == 0, 179.95, -179.95)
    found = detect_world_events(t, yaw, np.zeros(n), EventDetectionConfig())
    assert found["kind"].tolist() == ["fixation"]


def test_precision_and_data_loss_of_a_world_gaze_by_hand():
    # 100 Hz, 1 s, gaze still at pitch 60 deg (where yaw degrees are half as wide), steps of 0.2 deg of yaw:
    # 0.1 deg of visual angle; the clip's window is 1.2 s, so 20 expected samples were never written.
    n = 100
    t_s = np.arange(n) / 100.0
    yaw = 30.0 + np.where(np.arange(n) % 2 == 1, 0.2, 0.0)
    quality = world_data_quality(t_s, yaw, np.full(n, 60.0), EventDetectionConfig(), (0.0, 1.2))
    assert quality.fixations == 1
    assert quality.precision_rms_deg == pytest.approx(0.1, abs=1e-4)  # 0.2 deg of yaw x cos 60 deg
    assert quality.precision_sd_deg == pytest.approx(0.05, abs=1e-4)
    assert quality.data_loss_share == pytest.approx(20 / 120)
    assert set(quality.row()) == {"precision_rms_deg", "precision_sd_deg", "data_loss_share", "quality_fixations"}
