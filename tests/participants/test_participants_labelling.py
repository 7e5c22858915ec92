"""Labelling by x/y limits (screen) and nearest yaw (VR), and the oracle ceiling, against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from study.participants import (
    EXCLUDED,
    label_screen_frames,
    label_vr_steps,
    majority_labels,
    oracle_ceiling,
    target_tracks,
)
from study.schedule.targets import TargetTracks


def test_a_walking_person_is_labelled_while_the_gaze_is_on_their_moving_box(box_schedule):
    # Person 1's 100 px wide box walks right by 50 px a frame: x from 100 + 50 f to 200 + 50 f.
    schedule = box_schedule(8, lambda f: (100.0 + 50 * f, 300.0, 200.0 + 50 * f, 700.0))
    tracks = target_tracks(schedule)
    x = np.full(8, 260.0)  # a fixed gaze point at x = 260, y = 500
    y = np.full(8, 500.0)
    labels = label_screen_frames(x, y, tracks, margin_px=20.0)
    # Frame f holds x = 260 within the margin when 80 + 50 f <= 260 <= 220 + 50 f: f = 1, 2, 3.
    assert labels.tolist() == [-1, 0, 0, 0, -1, -1, -1, -1]
    # Smooth pursuit: a gaze point that moves with the box stays on it.
    pursuit = label_screen_frames(150.0 + 50 * np.arange(8), y, tracks, margin_px=0.0)
    assert pursuit.tolist() == [0] * 8


@pytest.mark.parametrize(
    ("x", "y", "margin", "expected"),
    [
        (150.0, 500.0, 0.0, 0),  # inside
        (215.0, 500.0, 0.0, -1),  # 15 px right of the box, no margin: noise
        (215.0, 500.0, 20.0, 0),  # within a 20 px margin
        (150.0, 725.0, 20.0, -1),  # 25 px below: beyond the margin
        (float("nan"), 500.0, 20.0, -1),  # no gaze
    ],
)
def test_margin_around_the_box(box_schedule, x, y, margin, expected):
    tracks = target_tracks(box_schedule(1, lambda f: (100.0, 300.0, 200.0, 700.0)))
    assert label_screen_frames(np.array([x]), np.array([y]), tracks, margin).tolist() == [expected]


def test_overlapping_margins_pick_the_box_the_point_is_in():
    # Two boxes 10 px apart; with a 20 px margin a point inside the right box also lies in the left's margin.
    box = np.array([[[100.0, 0, 200, 100], [210.0, 0, 310, 100]]])
    tracks = TargetTracks(("a", "b"), np.ones((1, 2), bool), np.zeros((1, 2)), np.ones((1, 2)), box)
    assert label_screen_frames(np.array([212.0]), np.array([50.0]), tracks, 20.0).tolist() == [1]
    # Between the boxes, nearer to a (3 px) than to b (7 px).
    assert label_screen_frames(np.array([203.0]), np.array([50.0]), tracks, 20.0).tolist() == [0]


def test_an_absent_person_is_never_looked_at(box_schedule):
    schedule = box_schedule(1, lambda f: (100.0, 300.0, 200.0, 700.0))
    tracks = target_tracks(schedule)
    hidden = TargetTracks(
        tracks.target_names, np.zeros_like(tracks.present), tracks.angle_deg, tracks.distance_m, tracks.box_px
    )
    assert label_screen_frames(np.array([150.0]), np.array([500.0]), hidden, 20.0).tolist() == [EXCLUDED]


def test_vr_nearest_person_within_tolerance_and_the_wrap(vr_tracks):
    tracks = vr_tracks(
        [[-45.0, 0.0, 45.0], [-45.0, 0.0, 45.0], [-45.0, 0.0, 45.0], [170.0, 0.0, -170.0], [-45.0, 0.0, 45.0]],
        present=[[1, 1, 1], [1, 1, 1], [1, 0, 1], [1, 1, 1], [1, 1, 1]],
    )
    yaw = np.array([-30.0, 21.0, 10.0, 179.0, np.nan])
    # -30: 15 deg from person 1; 21: 21 deg from person 2 (> 20): noise; 10: person 2 absent, person 3 is 35 away;
    # 179: 9 deg from person 1 at 170, 11 deg from person 3 at -170 across the +-180 wrap; NaN: no gaze.
    assert label_vr_steps(yaw, tracks, 20.0).tolist() == [0, -1, -1, 0, -1]
    assert label_vr_steps(np.array([-178.0]), vr_tracks([[170.0, 0.0, -170.0]]), 20.0).tolist() == [2]


def test_majority_and_oracle_ceiling_by_hand():
    labels = np.array(
        [
            [0, 1, 2, -1],
            [0, 1, 1, -1],
            [1, 2, 1, -1],
            [0, -1, 2, -1],
        ]
    )
    majority, count = majority_labels(labels, 3)
    # Frame 0: 0,0,1,0 -> 0 (3); frame 1: 1,1,2 -> 1 (2); frame 2: 2,1,1,2 -> tie, lowest index 1 (2); frame 3: nobody.
    assert majority.tolist() == [0, 1, 1, -1]
    assert count.tolist() == [3, 2, 2, 0]
    # (3 + 2 + 2) agreeing samples of 11 kept ones.
    assert oracle_ceiling(labels, 3) == pytest.approx(7 / 11)
    assert np.isnan(oracle_ceiling(np.full((2, 3), -1), 3))


def test_a_person_outside_the_frame_is_never_looked_at(box_schedule):
    # Present but walked out of the frame: the schedule gives an empty box (all 0), near the gaze point (5, 5).
    schedule = box_schedule(2, lambda f: (0.0, 0.0, 0.0, 0.0) if f == 0 else (0.0, 0.0, 40.0, 40.0))
    tracks = target_tracks(schedule)
    assert tracks.present[:, 0].all() and tracks.visible[:, 0].tolist() == [False, True]
    assert label_screen_frames(np.array([5.0, 5.0]), np.array([5.0, 5.0]), tracks, 20.0).tolist() == [-1, 0]
