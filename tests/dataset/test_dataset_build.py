"""build_dataset: next-frame labels, exclusions, unique windows that expand to the per-sample set."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from study.dataset import WindowDataset, build_dataset, unique_windows
from study.errors import DataError, ProtocolError


def naive_samples(schedule, labels, window):
    """The per-sample dataset built the obvious way: one copied window per participant and labelled frame."""
    frames = schedule.features.reshape(schedule.n_frames, -1)
    x, y, who, when, situation = [], [], [], [], []
    for p in range(labels.shape[0]):
        for t in range(window, schedule.n_frames):
            if labels[p, t] >= 0:
                x.append(frames[t - window : t])
                y.append(labels[p, t])
                who.append(p)
                when.append(t)
                situation.append(schedule.situation[t])
    return np.array(x), np.array(y), np.array(who), np.array(when), np.array(situation)


@pytest.mark.parametrize("window", [1, 4, 12])
def test_expands_to_exactly_the_per_sample_dataset(repetitive_schedule, window):
    rng = np.random.default_rng(window)
    labels = rng.integers(-1, 5, (3, repetitive_schedule.n_frames)).astype(np.int8)
    ds = build_dataset(repetitive_schedule, labels, window, ["P1", "P2", "P3"])
    x, y, who, when, situation = naive_samples(repetitive_schedule, labels, window)

    unique, label = ds.expand()
    assert ds.n_samples == len(y)
    np.testing.assert_array_equal(ds.windows(unique), x)
    np.testing.assert_array_equal(label, y)
    np.testing.assert_array_equal(ds.sample_participant, who)
    np.testing.assert_array_equal(ds.sample_frame, when)
    np.testing.assert_array_equal(ds.situation[unique], situation)
    # Per-label counts are the samples' labels tallied per unique window.
    tally = np.zeros_like(ds.counts)
    np.add.at(tally, (unique, label), 1)
    np.testing.assert_array_equal(ds.counts, tally)
    # Stored windows are distinct: no two share (situation, content).
    keys = {(int(s), ds.windows(np.array([u]))[0].tobytes()) for u, s in enumerate(ds.situation)}
    assert len(keys) == ds.n_unique
    assert ds.n_unique < ds.n_samples


def test_labels_are_the_next_frame(make_schedule):
    # One participant, 6 frames, each frame's features distinct; window 2.
    features = np.zeros((6, 4, 7))
    features[:, 0, 1] = np.arange(6)  # distance of person 1 numbers the frames
    schedule = make_schedule(features, np.zeros(6))
    labels = np.array([[0, 1, 2, 3, 4, 0]], dtype=np.int8)
    ds = build_dataset(schedule, labels, 2, ["P1"])
    assert ds.sample_frame.tolist() == [2, 3, 4, 5]
    assert ds.sample_label.tolist() == [2, 3, 4, 0]
    # The window labelled by frame 2 holds frames 0 and 1.
    assert ds.windows(ds.sample_unique[:1])[0, :, 1].tolist() == [0.0, 1.0]
    assert ds.end_frame.tolist() == [1, 2, 3, 4]


def test_excluded_frames_drop_samples_not_features(repetitive_schedule):
    labels = np.ones((2, repetitive_schedule.n_frames), dtype=np.int8)
    full = build_dataset(repetitive_schedule, labels, 4, ["P1", "P2"])
    labels[0, 33] = -1  # P1 looked at nothing on frame 33
    cut = build_dataset(repetitive_schedule, labels, 4, ["P1", "P2"])
    assert cut.n_samples == full.n_samples - 1
    np.testing.assert_array_equal(cut.frames, full.frames)
    assert not ((cut.sample_participant == 0) & (cut.sample_frame == 33)).any()
    # P2's sample on frame 33 keeps the window, with the same content as before.
    p2 = np.nonzero((cut.sample_participant == 1) & (cut.sample_frame == 33))[0]
    q2 = np.nonzero((full.sample_participant == 1) & (full.sample_frame == 33))[0]
    np.testing.assert_array_equal(cut.windows(cut.sample_unique[p2]), full.windows(full.sample_unique[q2]))


def test_identical_windows_merge_within_a_situation_only(make_schedule):
    features = np.zeros((30, 4, 7))  # nothing ever changes
    situation = np.repeat([0, 1, 2], 10)
    schedule = make_schedule(features, situation)
    labels = np.zeros((4, 30), dtype=np.int8)
    labels[:, 15] = 2
    ds = build_dataset(schedule, labels, 5, ["a", "b", "c", "d"])
    # Labelled frames 5..29 fall in situations 0, 1, 2: one window each.
    assert ds.n_unique == 3
    assert ds.situation.tolist() == [0, 1, 2]
    assert ds.counts.tolist() == [[20, 0, 0, 0, 0], [36, 0, 4, 0, 0], [40, 0, 0, 0, 0]]
    assert ds.compression_ratio == pytest.approx(100 / 3)


def test_unique_windows_hand_example():
    frames = np.array([[0.0], [1.0], [0.0], [1.0], [0.0], [-0.0]])
    first, inverse = unique_windows(frames, np.zeros(5, dtype=int), 2)
    # Windows (0,1) (1,0) (0,1) (1,0) (0,-0): the last equals (0,0), a third distinct one.
    assert first.tolist() == [0, 1, 4]
    assert inverse.tolist() == [0, 1, 0, 1, 2]


def test_round_trip_through_npz(tmp_path, repetitive_schedule):
    labels = np.random.default_rng(1).integers(-1, 5, (2, repetitive_schedule.n_frames)).astype(np.int8)
    ds = build_dataset(repetitive_schedule, labels, 6, ["P1", "P2"])
    ds.save(tmp_path / "screen_w6.npz")
    back = WindowDataset.load(tmp_path / "screen_w6.npz")
    for field in fields(WindowDataset):
        kept, read = getattr(ds, field.name), getattr(back, field.name)
        if isinstance(kept, np.ndarray):
            np.testing.assert_array_equal(read, kept)
            assert read.dtype == kept.dtype, field.name
        else:  # the names and numbers come back as the field's type, not as 0-d arrays
            assert read == kept and type(read) is type(kept), field.name
    assert back.participant_ids == ("P1", "P2") and back.window == 6


@pytest.mark.parametrize(
    ("features_kind", "labels", "window", "ids", "error", "match"),
    [
        (
            "zeros",
            np.zeros((1, 10), np.int8),
            10,
            ["P1"],
            ProtocolError,
            "a window of 10 frames leaves no frame to label",
        ),
        (
            "zeros",
            np.zeros((1, 9), np.int8),
            3,
            ["P1"],
            DataError,
            r"labels.npy: shape \(1, 9\) does not match the schedule's 10 frames",
        ),
        ("zeros", np.zeros((2, 10), np.int8), 3, ["P1"], DataError, "2 rows but 1 participant ids"),
        ("zeros", np.full((1, 10), 5, np.int8), 3, ["P1"], DataError, r"labels must lie in -1..4"),
        (
            "zeros",
            np.full((1, 10), -1, np.int8),
            3,
            ["P1"],
            DataError,
            "no samples: every screen frame after the first 3 is excluded",
        ),
        (
            "nan",
            np.zeros((1, 10), np.int8),
            3,
            ["P1"],
            DataError,
            "features.npy: frame 3 has a value that is not finite",
        ),
    ],
)
def test_bad_input(make_schedule, features_kind, labels, window, ids, error, match):
    features = np.zeros((10, 4, 7))
    if features_kind == "nan":
        features[3, 1, 2] = np.nan
    with pytest.raises(error, match=match):
        build_dataset(make_schedule(features, np.zeros(10)), labels, window, ids)
