"""The demo's videos are worth judging: every condition turns its head between people several times.

The demo trains its models on very little data, and such a model may prefer one slot whatever
happens; the default scenario makes people come and go so that the head switches target even
then. These tests hold any predictor to it: the hand-written rule of conftest.py, a predictor
that always prefers the same slot (one per slot: the worst case), and the awareness baseline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from study.protocol import load_protocol
from study.robot.controller import AHEAD, HeadGeometry, aim_head
from study.robot.pose import pose_people
from study.robot.scenario import simulate_people
from study.robot.scene import Scene
from study.robot.stage import VideoFrames, drive_awareness, drive_gaze
from study.schedule import SCREEN_FEATURES, SCREEN_TARGETS, VR_FEATURES, VR_TARGETS

DEMO = Path(__file__).resolve().parents[2] / "protocols" / "demo.yaml"


class _Stubborn:
    """A predictor that always gives one target the highest probability (an untrained model's habit)."""

    def __init__(self, experiment: str, favourite: int) -> None:
        self.experiment = experiment
        self.feature_names = SCREEN_FEATURES if experiment == "screen" else VR_FEATURES
        self.target_names = SCREEN_TARGETS if experiment == "screen" else VR_TARGETS
        self.n_persons = 4 if experiment == "screen" else 3
        self.window = 1
        self.p = np.full(len(self.target_names), 0.1 / (len(self.target_names) - 1))
        self.p[favourite] = 0.9

    def reset(self) -> None:
        pass

    def step(self, frame_features):
        return int(np.argmax(self.p)), self.p


@pytest.fixture(scope="module")
def demo():
    config = load_protocol(DEMO).robot
    scene = Scene([person.name for person in config.scenario.people])
    return config, HeadGeometry.from_scene(scene), VideoFrames.of(config)


def _check_video(gaze, frames, geometry, label):
    """The stage's per-frame targets: at least 3 switches, and the head on at least two people."""
    looked = gaze.looked[gaze.step_at(frames.time_s)]
    switches = int(np.count_nonzero(np.diff(looked) != 0))
    assert switches >= 3, f"{label}: {switches} target switches"
    head = gaze.head_at(frames.time_s)
    aims = aim_head(geometry, frames.poses.head_m)  # (frames, people, 2): where each person's head is
    # A person is "covered" when the head points within 5 deg (yaw) of them while they are looked at.
    on_target = [
        k for k in range(aims.shape[1]) if np.any((looked == k) & (np.abs(head[:, 0] - aims[:, k, 0]) < np.radians(5)))
    ]
    assert len(on_target) >= 2, f"{label}: the head only reached {on_target}"
    yaw = np.degrees(head[:, 0])
    assert yaw.max() - yaw.min() > 50, f"{label}: yaw range {yaw.min():.0f}..{yaw.max():.0f} deg"
    return switches


def test_the_demo_films_ten_seconds_of_the_default_scenario(demo):
    config, _, frames = demo
    assert config.duration_s == 10 and frames.time_s.size == 240
    assert config.video.inset and config.video.camera == "front"


@pytest.mark.parametrize("experiment", ["screen", "vr"])
def test_every_stubborn_predictor_still_switches_three_times_in_the_demo(demo, experiment, fake_predictor_cls):
    config, geometry, frames = demo
    n_targets = len(SCREEN_TARGETS if experiment == "screen" else VR_TARGETS)
    predictors = [_Stubborn(experiment, k) for k in range(n_targets)] + [fake_predictor_cls(experiment)]
    for predictor in predictors:
        label = f"{experiment} {getattr(predictor, 'p', 'rule')}"
        gaze = drive_gaze(predictor, experiment, config, geometry)
        _check_video(gaze, frames, geometry, label)


def test_the_awareness_baseline_switches_three_times_in_the_demo(demo):
    config, geometry, frames = demo
    gaze = drive_awareness(config, geometry)
    assert _check_video(gaze, frames, geometry, "awareness") >= 3
    assert (gaze.looked != AHEAD).all()  # someone is always engaged in the demo's 10 s


def test_in_the_two_minute_scenario_people_stand_alone_at_times():
    # The forced switches of the paper-length videos: moments where one person alone is tracked.
    from study.robot.config import PerceptionConfig, default_scenario
    from study.robot.perception import tracked

    times = np.arange(0, 120, 0.1)
    seen = tracked(simulate_people(default_scenario(), times), PerceptionConfig())
    alone = seen.sum(axis=1) == 1
    starts = np.flatnonzero(np.diff(alone.astype(int)) == 1) + 1
    who = [int(np.flatnonzero(seen[i])[0]) for i in starts]
    assert len(starts) >= 4 and len(set(who)) == 3, list(zip(times[starts].round(1), who, strict=True))
    # Nobody walks into the robot: everyone stays at least 1.2 m away once in the scene.
    track = simulate_people(default_scenario(), times)
    assert track.distance_m[track.in_scene].min() >= 1.2
    assert pose_people(track).head_m.shape == (times.size, 3, 3)
