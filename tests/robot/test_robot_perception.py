"""The simulated Kinect: feature matrices in each experiment's layout, checked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from study.robot.config import PerceptionConfig, ScenarioConfig
from study.robot.perception import assign_slots, perceive
from study.robot.scenario import simulate_people
from study.schedule import SCREEN_FEATURES, VR_FEATURES
from study.seeds import make_rng

SCENARIO = ScenarioConfig.model_validate(
    {
        "people": [
            {
                "name": "a",
                "angle_deg": 30,
                "distance_m": 2.0,
                "present_at_start": True,
                "events": [{"start_s": 0, "action": "stand", "talking": True}],
            },
            {
                "name": "b",
                "angle_deg": -30,
                "distance_m": 1.5,
                "present_at_start": True,
                "events": [{"start_s": 0, "action": "point", "at": "a"}],
            },
            {
                "name": "c",
                "angle_deg": 10,
                "distance_m": 2.5,
                "events": [{"start_s": 1, "action": "enter", "speed": "fast", "side": "right"}],
            },
        ]
    }
)


def test_screen_features_by_hand():
    track = simulate_people(SCENARIO, np.array([0.1, 2.0]))
    features, slots = perceive(track, "screen", PerceptionConfig())
    assert slots.tolist() == [2, 1, 3]  # a at 30 deg, b at -30 deg, c at 10 deg -> the 60 deg slot
    assert features.shape == (2, 4, len(SCREEN_FEATURES)) and features.dtype == np.float32
    # presence, distance_m, waving, pointing, talking, angle_deg, movement
    at_2s = features[1]
    np.testing.assert_allclose(at_2s[0], [0, 0, 0, 0, 0, -60, 0])  # empty slot: only its angle
    np.testing.assert_allclose(at_2s[1], [1, 1.5, 0, 1, 0, -30, 0], atol=1e-5)  # b points
    np.testing.assert_allclose(at_2s[2], [1, 2.0, 0, 0, 1, 30, 0], atol=1e-5)  # a talks
    # c walks in fast from the right (1.6 s from y = -5 m): 1 s in, on the cycloidal profile.
    c_x, c_y = 2.5 * np.cos(np.radians(10)), 2.5 * np.sin(np.radians(10))
    u = 1.0 / 1.6
    y = -5.0 + (c_y + 5.0) * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
    np.testing.assert_allclose(at_2s[3], [1, np.hypot(c_x, y), 0, 0, 0, np.degrees(np.arctan2(y, c_x)), 2], rtol=1e-5)
    # At 0.1 s b's arm is still rising (not yet seen as pointing) and c is in the wings.
    np.testing.assert_allclose(features[0, 1], [1, 1.5, 0, 0, 0, -30, 0], atol=1e-5)
    np.testing.assert_allclose(features[0, 3], [0, 0, 0, 0, 0, 60, 0])


def test_vr_features_by_hand():
    track = simulate_people(SCENARIO, np.array([2.0, 4.0]))
    features, slots = perceive(track, "vr", PerceptionConfig())
    assert slots.tolist() == [2, 0, 1]
    assert features.shape == (2, 3, len(VR_FEATURES))
    # presence, distance_m, characteristic, talking, pointed_at_by, angle_deg
    np.testing.assert_allclose(features[0, 0], [1, 1.5, 8, 0, 0, -30], atol=1e-5)  # b: pointing
    np.testing.assert_allclose(features[0, 2], [1, 2.0, 1, 1, 1, 30], atol=1e-5)  # a: standing, talking, pointed at
    assert features[0, 1, 2] == 7  # c: entering
    # After 4 s b's gesture is over and c stands at 10 deg, 2.5 m.
    np.testing.assert_allclose(features[1, 0], [1, 1.5, 1, 0, 0, -30], atol=1e-5)
    np.testing.assert_allclose(features[1, 1], [1, 2.5, 1, 0, 0, 10], atol=1e-5)


def test_tracking_zone_limits_presence():
    far = ScenarioConfig.model_validate(
        {"people": [{"name": "a", "angle_deg": 0, "distance_m": 4.0, "present_at_start": True}]}
    )
    track = simulate_people(far, np.array([0.0]))
    near_sensor = PerceptionConfig(tracking_range_m=3.5)
    features, _ = perceive(track, "vr", near_sensor)
    np.testing.assert_allclose(features[0, 1], [0, 0, 0, 0, 0, 0])
    features, _ = perceive(track, "vr", PerceptionConfig())
    assert features[0, 1, 0] == 1


def test_noise_is_seeded_and_of_the_asked_size():
    t = np.arange(0, 4, 0.04)
    track = simulate_people(SCENARIO, t)
    clean, _ = perceive(track, "vr", PerceptionConfig())
    noisy_config = PerceptionConfig(noise={"angle_deg": 2.0, "distance_m": 0.05, "flag_flip": 0.1})
    first, _ = perceive(track, "vr", noisy_config, make_rng(3, "perception", "vr"))
    again, _ = perceive(track, "vr", noisy_config, make_rng(3, "perception", "vr"))
    np.testing.assert_array_equal(first, again)
    present = clean[:, :, 0] == 1
    angle_error = (first - clean)[:, :, 5][present]
    assert angle_error.std() == pytest.approx(2.0, rel=0.15)
    assert (first - clean)[:, :, 1][present].std() == pytest.approx(0.05, rel=0.15)
    flipped = (first[:, :, 3] != clean[:, :, 3])[present].mean()
    assert flipped == pytest.approx(0.1, abs=0.04)
    np.testing.assert_array_equal(first[~present], clean[~present])  # absent slots keep their exact angle
    with pytest.raises(ValueError, match="needs a random generator"):
        perceive(track, "vr", noisy_config)


def test_slot_assignment_keeps_left_to_right_order():
    assert assign_slots(np.array([-50.0, 50.0]), [-45.0, 0.0, 45.0]).tolist() == [0, 2]
    assert assign_slots(np.array([5.0, -40.0]), [-45.0, 0.0, 45.0]).tolist() == [1, 0]
    with pytest.raises(ValueError, match="only 3 slots"):
        assign_slots(np.zeros(4), [-45.0, 0.0, 45.0])
