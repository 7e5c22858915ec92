"""Each baseline beats chance where the answer is known."""

import numpy as np
import pytest

from study.errors import DataError
from study.schedule.model import SCREEN_FEATURES, VR_FEATURES
from study.train.baselines import evaluate_baseline, make_baseline, scene_from_frames

N_PERSONS, N_CLASSES = 4, 5  # four people and the box


def _screen_scenes(n, rng):
    """Last frames where the one talking person is near and looked at; person 1 talks most often."""
    col = {name: i for i, name in enumerate(SCREEN_FEATURES)}
    frames = np.zeros((n, N_PERSONS, len(SCREEN_FEATURES)))
    frames[:, :, col["angle_deg"]] = [-60, -30, 30, 60]
    frames[:, :, col["distance_m"]] = 3.0
    frames[:, :, col["presence"]] = rng.random((n, N_PERSONS)) < 0.7
    talker = np.where(rng.random(n) < 0.5, 0, rng.integers(0, N_PERSONS, n))
    frames[np.arange(n), talker, col["presence"]] = 1
    frames[np.arange(n), talker, col["talking"]] = 1
    frames[np.arange(n), talker, col["distance_m"]] = 1.5
    # Distractors: random waving and pointing on anyone present.
    frames[:, :, col["waving"]] = (rng.random((n, N_PERSONS)) < 0.2) * frames[:, :, col["presence"]]
    frames[:, :, col["pointing"]] = (rng.random((n, N_PERSONS)) < 0.2) * frames[:, :, col["presence"]]
    counts = np.zeros((n, N_CLASSES), dtype=np.int64)
    counts[np.arange(n), talker] = 12  # most participants look at the talker ...
    counts[np.arange(n), 4] = 3  # ... a few at the box
    return frames.reshape(n, -1), counts, talker


@pytest.mark.parametrize(
    ("name", "at_least"),
    [
        ("mashaghi", 0.75),  # the talker is the answer: reachable by the cue weights
        ("aliasghari", 0.75),
        ("nearest", 0.75),  # the talker is also the only near person
        ("majority", 0.30),  # person 1 is the answer more than half the time
    ],
)
def test_baseline_beats_chance_on_known_answers(name, at_least):
    rng = np.random.default_rng(0)
    train_frames, train_counts, _ = _screen_scenes(400, rng)
    test_frames, test_counts, talker = _screen_scenes(200, rng)
    train = scene_from_frames(train_frames, SCREEN_FEATURES, N_PERSONS, N_CLASSES)
    test = scene_from_frames(test_frames, SCREEN_FEATURES, N_PERSONS, N_CLASSES)
    result = evaluate_baseline(
        make_baseline(name, generations=30), train, train_counts, test, test_counts, np.random.default_rng(1)
    )
    chance = 1 / N_CLASSES
    assert result["test"][1] > chance
    assert result["test"][1] >= at_least
    assert result["test"][1] <= result["test"][2] <= result["test"][3]
    if name == "majority":
        # Always person 1: right exactly on the samples that looked at person 1.
        assert result["test"][1] == pytest.approx(12 * np.sum(talker == 0) / test_counts.sum())
    if name in ("mashaghi", "aliasghari", "nearest"):
        # Ceiling: 12 of every 15 samples look at the talker.
        assert result["test"][1] == pytest.approx(0.8, abs=0.02)


def test_vr_features_are_understood():
    col = {name: i for i, name in enumerate(VR_FEATURES)}
    frame = np.zeros((1, 3, len(VR_FEATURES)))
    frame[0, :, col["presence"]] = 1
    frame[0, 0, col["characteristic"]] = 4  # waving
    frame[0, 1, col["characteristic"]] = 7  # entering
    frame[0, 2, col["pointed_at_by"]] = 2
    scene = scene_from_frames(frame.reshape(1, -1), VR_FEATURES, 3, 3)
    assert scene.cues["waving"][0].tolist() == [1, 0, 0]
    assert scene.cues["entering_or_leaving"][0].tolist() == [0, 1, 0]
    assert scene.cues["pointed_at_by"][0].tolist() == [0, 0, 2]


def test_nearest_prefers_the_central_person_on_equal_distance_and_never_the_absent():
    col = {name: i for i, name in enumerate(SCREEN_FEATURES)}
    frame = np.zeros((1, 4, len(SCREEN_FEATURES)))
    frame[0, :, col["angle_deg"]] = [-60, -30, 30, 60]
    frame[0, :, col["distance_m"]] = [1.5, 1.5, 3.0, 0.5]
    frame[0, :3, col["presence"]] = 1  # person 4 (closest) is absent
    scene = scene_from_frames(frame.reshape(1, -1), SCREEN_FEATURES, 4, 5)
    order = np.argsort(-make_baseline("nearest").scores(scene)[0], kind="stable")
    assert order.tolist() == [1, 0, 2, 4, 3]


@pytest.mark.parametrize(
    ("names", "message"),
    [
        (("distance_m", "talking", "angle_deg"), "screen_w12: the baselines need the per-person feature 'presence'"),
        (("presence", "talking", "angle_deg"), "screen_w12: the baselines need the per-person feature 'distance_m'"),
        (("presence", "distance_m", "angle_deg"), "screen_w12: no social cue among the features"),
    ],
)
def test_missing_features_are_data_errors(names, message):
    with pytest.raises(DataError, match=message):
        scene_from_frames(np.zeros((2, 3 * len(names))), names, 3, 3, source="screen_w12")
