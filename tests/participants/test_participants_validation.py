"""Validation statistics of a group's gaze: hand-computed on hand-made labels, and read back from a stage run."""

from __future__ import annotations

import numpy as np
import pytest
from _social_schedules import screen_schedule as _screen
from _social_schedules import vr_point_schedule as _vr_point

from study.context import StageContext
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants import ParticipantsConfig, ScreenParticipantsConfig, VRParticipantsConfig, target_tracks
from study.participants.files import load_labels
from study.participants.stage import run
from study.participants.validation import dwell_durations_ms, gaze_statistics
from study.progress import Progress

from _participants_aois import write_aois

FRAME_MS = 1000.0 / 24


def test_dwells_leave_out_runs_at_the_edges_and_beside_excluded_frames():
    labels = np.array([[0, 0, 1, 1, 1, 0, 0, 4, 4], [1, -1, 2, 2, 0, 3, 3, 3, 0]])
    # Row 0: runs 0,0 (edge) | 1,1,1 | 0,0 | 4,4 (edge); row 1: 1 (edge) | -1 | 2,2 (after -1) | 0 | 3,3,3 | 0 (edge).
    np.testing.assert_allclose(np.sort(dwell_durations_ms(labels, 40.0)), [40.0, 80.0, 120.0, 120.0])


def test_onset_latency_speaker_share_and_agreement_by_hand():
    schedule = _screen(24 * 4, talk={1: (2.0, 4.0)})  # person 2 talks from frame 48 on
    tracks = target_tracks(schedule)
    labels = np.zeros((3, 96), dtype=np.int64)  # everyone on person 1 ...
    labels[0, 53:] = 1  # ... participant 0 turns to the talker 5 frames after the onset
    labels[1, 40:] = 1  # participant 1 is on the talker already: not counted
    labels[2, 60:70] = -1  # participant 2 never looks, and loses 10 frames
    stats = gaze_statistics(labels, schedule, tracks)
    np.testing.assert_allclose(stats.onset_latency_ms["talking"], [5 * FRAME_MS])
    assert stats.onset_looked_share["talking"] == 0.5
    # Talk frames 48-95: participant 0 on the talker 43 of 48, participant 1 48, participant 2 0 of 38.
    assert stats.speaker_share == pytest.approx((43 + 48) / (48 + 48 + 38))
    assert stats.n_points == 0 and np.isnan(stats.point_share)
    # Majority per frame: frames 0-39 all agree (3), 40-52 two of three, 53-95 two of three or two of two.
    agreed = 40 * 3 + 13 * 2 + 43 * 2
    assert stats.agreement == pytest.approx(agreed / (96 * 3 - 10))


def test_share_of_shifts_before_the_next_speakers_onset_by_hand():
    schedule = _screen(24 * 8, talk={0: (1.0, 4.0), 1: (4.25, 7.0)})
    tracks = target_tracks(schedule)
    onset = 102  # 4.25 s at 24 fps
    labels = np.zeros((4, 24 * 8), dtype=np.int64)
    labels[0, onset - 5 :] = 1  # before the onset
    labels[1, onset + 6 :] = 1  # after it
    labels[2, onset + 3 :] = 1  # after it
    labels[3, :] = 2  # never: the box
    stats = gaze_statistics(labels, schedule, tracks, seed=1, chance_draws=4000)
    assert stats.n_speaker_shifts == 3
    assert stats.anticipation_share == pytest.approx(1 / 3)
    # The chance baseline moves the onset to a random frame g in [24, 192) (person 2 is always visible). A
    # participant whose look starts at F counts when they are away 24 frames ahead of g (g < F + 24) and look
    # within 48 frames after it (g > F - 48): 71 frames of g, of which the 23 with g > F come after the look.
    # Participant 0 (F = 97) counts from g = 50 on, participants 1 and 2 (F = 108, 105) later: 23 of 71 each.
    assert stats.anticipation_chance == pytest.approx(23 / 71, abs=0.03)


def test_share_of_looks_at_the_pointed_target_within_a_second_by_hand():
    schedule = _vr_point(25 * 6, point_from_s=2.0)  # person 1 points at person 2 from frame 50
    tracks = target_tracks(schedule)
    labels = np.zeros((3, 150), dtype=np.int64)
    labels[0, 60:] = 1  # 400 ms after the point
    labels[1, 80:] = 1  # 1.2 s after: too late
    labels[2, 50:80] = -1  # no gaze in the window: not counted
    stats = gaze_statistics(labels, schedule, tracks)
    assert (stats.n_points, stats.point_share) == (2, 0.5)


def test_statistics_read_back_from_a_stage_run_of_the_social_model(tmp_path, screen_schedule, vr_schedule):
    screen_schedule.save(tmp_path / "schedule" / "screen")
    vr_schedule.save(tmp_path / "schedule" / "vr")
    write_aois(tmp_path / "stimuli", {"screen": screen_schedule, "vr": vr_schedule})
    social = {"simulation": {"attention": {"model": "social"}}, "count": 4}
    config = ParticipantsConfig.model_validate(
        {
            "screen": {"participants": ScreenParticipantsConfig(**social), "ingest": ScreenIngestConfig()},
            "vr": {"participants": VRParticipantsConfig(**social), "ingest": VRIngestConfig()},
        }
    )
    out = tmp_path / "participants"
    out.mkdir()
    inputs = {"schedule": tmp_path / "schedule", "stimuli": tmp_path / "stimuli"}
    run(config, StageContext("participants", 3, inputs, out, Progress(quiet=True), "test"))
    for name, schedule in (("screen", screen_schedule), ("vr", vr_schedule)):
        labels, ids = load_labels(out, name)
        stats = gaze_statistics(labels, schedule, target_tracks(schedule))
        assert len(ids) == 4 and len(stats.dwell_ms) > 10
        # Dwells are whole frames; the group's agreement is the stage's oracle ceiling (in its summary).
        frame_ms = 1000.0 / schedule.rate_hz
        np.testing.assert_allclose(stats.dwell_ms / frame_ms, np.round(stats.dwell_ms / frame_ms))
        assert 1 / schedule.features.shape[1] < stats.agreement <= 1.0
        # Onsets were looked at, within the window, no sooner than the onset's own frame.
        latencies = np.concatenate(list(stats.onset_latency_ms.values()))
        assert len(latencies) > 0 and ((latencies >= 0) & (latencies <= 2000)).all()
