"""The latent attention model and the device simulators behave like viewers and devices."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from _social_schedules import screen_schedule as standing_schedule

from study.context import StageContext
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.participants import (
    NOTHING,
    ParticipantsConfig,
    ScreenParticipantsConfig,
    VRParticipantsConfig,
    cue_channels,
    simulate_eye_recording,
    simulate_looks,
    target_tracks,
)
from study.participants.simulate_screen import BLINK
from study.participants.stage import run
from study.progress import Progress
from study.schedule import ScreenScheduleConfig, VRScheduleConfig, build_schedule
from study.schedule.model import Schedule

from _participants_aois import write_aois


def test_looks_tile_the_stimulus_and_land_on_present_targets(screen_schedule):
    tracks = target_tracks(screen_schedule)
    looks = simulate_looks(
        screen_schedule, tracks, ScreenParticipantsConfig().simulation.attention, np.random.default_rng(0)
    )
    assert looks.start_ms[0] == 0.0
    np.testing.assert_array_equal(looks.start_ms[1:], looks.end_ms[:-1])
    assert looks.end_ms[-1] >= screen_schedule.n_frames * 1000 / 24
    frame = np.minimum((looks.start_ms * 24 / 1000).astype(int), screen_schedule.n_frames - 1)
    on = looks.target != NOTHING
    assert tracks.present[frame[on], looks.target[on]].all()
    # Fixations of scene viewing: a median of a few hundred ms.
    assert 180 < np.median(looks.end_ms - looks.start_ms) < 450


def test_same_generator_seed_same_looks(screen_schedule):
    tracks = target_tracks(screen_schedule)
    attention = ScreenParticipantsConfig().simulation.attention
    a = simulate_looks(screen_schedule, tracks, attention, np.random.default_rng(4))
    b = simulate_looks(screen_schedule, tracks, attention, np.random.default_rng(4))
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(a.start_ms, b.start_ms)


def _share_looking(looks_list, target, t0_ms, t1_ms):
    grid = np.arange(t0_ms, t1_ms, 10.0)
    hits = [looks.target[np.searchsorted(looks.start_ms, grid, side="right") - 1] == target for looks in looks_list]
    return float(np.mean(hits))


def test_someone_who_starts_talking_captures_the_gaze():
    schedule = standing_schedule(24 * 8, talk={1: (4.0, 8.0)})  # person 2 talks from 4 s on
    tracks = target_tracks(schedule)
    attention = ScreenParticipantsConfig().simulation.attention
    looks = [simulate_looks(schedule, tracks, attention, np.random.default_rng(k)) for k in range(40)]
    before = _share_looking(looks, 1, 2500, 4000)
    after = _share_looking(looks, 1, 4500, 6000)
    assert before < 0.6 and after > before + 0.25


def test_fatigue_raises_looks_at_nothing_in_the_last_minute():
    schedule = standing_schedule(24 * 180)  # 3 minutes of two people standing
    tracks = target_tracks(schedule)
    attention = ScreenParticipantsConfig().simulation.attention
    looks = [simulate_looks(schedule, tracks, attention, np.random.default_rng(k)) for k in range(20)]
    early = _share_looking(looks, NOTHING, 10_000, 110_000)
    late = _share_looking(looks, NOTHING, 150_000, 180_000)  # the second half of the last minute
    assert late > 1.8 * early


def test_blink_rate_and_calibration_offset():
    schedule = standing_schedule(24 * 120)
    tracks = target_tracks(schedule)
    config = ScreenParticipantsConfig().simulation
    rng = np.random.default_rng(2)
    recording = simulate_eye_recording(
        simulate_looks(schedule, tracks, config.attention, rng), tracks, 24.0, config, rng
    )
    blinks = recording.events[recording.events["kind"] == "blink"]
    minutes = len(recording.time_ms) / 60_000
    # 12 per minute on average, up to twice that as fatigue sets in over the last minute: about 18 in 2 minutes.
    assert 12 * minutes * 0.6 < len(blinks) < 12 * minutes * 1.5 * 1.6
    assert (recording.state == BLINK).sum() == (blinks["end_ms"] - blinks["start_ms"] + 1).sum()
    assert (
        np.isnan(recording.x_px[recording.state == BLINK]).all()
        and (recording.pupil[recording.state == BLINK] == 0).all()
    )
    assert 0 < np.hypot(*recording.calibration_offset_px) < 60


def test_cues_from_features_by_hand():
    features = np.zeros((1, 3, 6), dtype=np.float32)
    features[0, :, 0] = 1.0
    features[0, :, 1] = [1.5, 3.0, 1.5]
    features[0, :, 2] = [4, 8, 7]  # waving, pointing, entering
    features[0, :, 3] = [0, 1, 0]  # person 2 talks
    features[0, :, 4] = [1, 0, 0]  # person 1 is pointed at
    features[0, :, 5] = [-45.0, 0.0, 45.0]
    schedule = build_schedule("vr", VRScheduleConfig(permutations=1, situations_per_permutation=1), 0)
    schedule = Schedule(
        "vr",
        25.0,
        features,
        schedule.feature_names,
        schedule.target_names,
        np.zeros(1, np.int32),
        pd.DataFrame(
            {
                "frame": [0, 0, 0],
                "time_s": 0.0,
                "target": list(schedule.target_names),
                "present": True,
                "angle_deg": [-45.0, 0.0, 45.0],
                "distance_m": [1.5, 3.0, 1.5],
            }
        ),
        schedule.events,
    )
    cues = cue_channels(schedule, target_tracks(schedule))
    assert cues["waving"][0].tolist() == [1, 0, 0]
    assert cues["pointing"][0].tolist() == [0, 1, 0]
    assert cues["moving"][0].tolist() == [0, 0, 1]
    assert cues["talking"][0].tolist() == [0, 1, 0]
    assert cues["pointed_at"][0].tolist() == [1, 0, 0]
    assert cues["proximity"][0].tolist() == [1, 0, 1]
    assert cues["centrality"][0].tolist() == [0.5, 1.0, 0.5]


def test_screen_box_is_pointed_at_by_every_pointing_person(screen_schedule):
    cues = cue_channels(screen_schedule, target_tracks(screen_schedule))
    names = list(screen_schedule.feature_names)
    pointing = (
        screen_schedule.features[:, :, names.index("pointing")]
        * screen_schedule.features[:, :, names.index("presence")]
    )
    np.testing.assert_array_equal(cues["pointed_at"][:, 4], pointing.sum(axis=1))


@pytest.mark.slow
def test_oracle_ceilings_of_the_paper_sized_groups_match_the_paper(tmp_path):
    """15 simulated participants per experiment on the paper's full schedules (about 40 s)."""
    for name, config in (("screen", ScreenScheduleConfig()), ("vr", VRScheduleConfig())):
        schedule = build_schedule(name, config, 20240601)
        schedule.save(tmp_path / "schedule" / name)
        write_aois(tmp_path / "stimuli", {name: schedule})
    (tmp_path / "out").mkdir()
    ctx = StageContext(
        "participants",
        99,
        {"schedule": tmp_path / "schedule", "stimuli": tmp_path / "stimuli"},
        tmp_path / "out",
        Progress(quiet=True),
        "paper",
    )
    summary = run(
        ParticipantsConfig.model_validate(
            {
                "screen": {"participants": ScreenParticipantsConfig(), "ingest": ScreenIngestConfig()},
                "vr": {"participants": VRParticipantsConfig(), "ingest": VRIngestConfig()},
            }
        ),
        ctx,
    )
    ceiling = {
        part.split(":")[0]: float(part.rsplit("oracle ceiling ", 1)[1].rstrip("%")) for part in summary.split("; ")
    }
    # The paper's training accuracies: about 67% (screen) and 75% (VR).
    assert 64.0 < ceiling["screen"] < 70.0
    assert 72.0 < ceiling["vr"] < 78.0
    qc = pd.read_csv(tmp_path / "out" / "screen" / "qc.csv")
    assert len(qc) == 15 and (qc["kept_share"] > 0.85).all()


def test_simulated_looks_never_go_to_a_person_outside_the_frame(screen_schedule):
    tracks = target_tracks(screen_schedule)
    assert (tracks.present & ~tracks.visible).any()  # people walk in from outside the frame in this clip
    attention = ScreenParticipantsConfig().simulation.attention
    for k in range(5):
        looks = simulate_looks(screen_schedule, tracks, attention, np.random.default_rng(k))
        frame = np.minimum((looks.start_ms * 24 / 1000).astype(int), screen_schedule.n_frames - 1)
        on = looks.target != NOTHING
        assert tracks.visible[frame[on], looks.target[on]].all()
