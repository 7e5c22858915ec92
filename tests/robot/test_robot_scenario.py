"""The scenario: validation of the protocol's events and the simulated people over time."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from study.people.pose import PERSON_JOINTS, pose_people
from study.people.track import CROSS_ARMS, ENTER, LEAVE, MOVE, POINT, STAND, WAVE
from study.robot.config import RobotConfig, ScenarioConfig, default_scenario
from study.robot.scenario import simulate_people


def _scenario(*people: dict, **extra) -> ScenarioConfig:
    return ScenarioConfig.model_validate({"people": list(people), **extra})


A = {"name": "a", "angle_deg": 30, "distance_m": 2.0, "present_at_start": True}
B = {"name": "b", "angle_deg": -30, "distance_m": 2.0, "present_at_start": True}


@pytest.mark.parametrize(
    ("people", "match"),
    [
        ([{**A, "events": [{"start_s": 0, "action": "enter"}]}], "already in the scene"),
        (
            [{**A, "present_at_start": False, "events": [{"start_s": 1, "action": "wave"}]}],
            "an `enter` must come first",
        ),
        (
            [{**A, "events": [{"start_s": 0, "action": "wave"}, {"start_s": 2, "action": "stand"}]}],
            "starts before the previous event ends at 4 s",
        ),
        ([{**A, "events": [{"start_s": 0, "action": "point"}]}], "name the other person with `at`"),
        ([{**A, "events": [{"start_s": 0, "action": "point", "at": "c"}]}, B], r"no person named 'c' \(people: a, b\)"),
        ([{**A, "events": [{"start_s": 0, "action": "point", "at": "a"}]}], "cannot point at themselves"),
        (
            [{**A, "events": [{"start_s": 0, "action": "wave", "at": "b"}]}, B],
            "`at` only applies to point and converse",
        ),
        ([{**A, "events": [{"start_s": 0, "action": "move"}]}], "give the destination"),
        ([{**A, "events": [{"start_s": 0, "action": "wave", "angle_deg": 10}]}], "only apply to enter and move"),
        (
            [{**A, "events": [{"start_s": 0, "action": "stand", "side": "left"}]}],
            "side only applies to enter and leave",
        ),
        (
            [
                {**A, "events": [{"start_s": 5, "action": "point", "at": "b"}]},
                {**B, "events": [{"start_s": 0, "action": "leave"}]},
            ],
            "b is not in the scene from 5 to 9 s",
        ),
        ([A, {**B, "name": "a"}], "'a' is used twice"),
        ([A, B, {**A, "name": "c"}, {**A, "name": "d"}], "at most 3"),
        ([{**A, "angle_deg": 120}], "less than or equal to 85"),
        ([{**A, "distance_m": 0.5}], "greater than or equal to 0.8"),
    ],
)
def test_bad_scenarios_are_refused(people, match):
    with pytest.raises(ValidationError, match=match):
        _scenario(*people)


@pytest.mark.parametrize(
    ("robot", "match"),
    [
        ({"width_px": 641}, "must be even"),
        ({"conditions": ["screen", "screen"]}, "each condition once"),
        ({"conditions": ["kinect"]}, "'screen', 'vr' or 'awareness'"),
        ({"controller": {"hysteresis": 1.5}}, "less than or equal to 1"),
        ({"video": {"crf": 60}}, "less than or equal to 51"),
        ({"duration_s": 0.05}, "less than 2 video frames"),
        ({"perception": {"slot_angles_deg": {"vr": [-45, 45]}}}, "at least 3 items"),
        ({"perception": {"rate_hz": {"vr": 0}}}, "greater than 0"),
    ],
)
def test_bad_robot_sections_are_refused(robot, match):
    with pytest.raises(ValidationError, match=match):
        RobotConfig.model_validate(robot)


def test_default_scenario_is_two_minutes_of_every_action():
    scenario = default_scenario()
    assert [p.name for p in scenario.people] == ["person_a", "person_b", "person_c"]
    events = [e for p in scenario.people for e in p.events]
    assert {e.action for e in events} == {"enter", "leave", "move", "stand", "wave", "point", "cross_arms", "converse"}
    assert max(e.end_s for e in events) <= 120.0
    assert any(e.talking for e in events) and not all(e.talking for e in events)
    # Two to three people at any time, as in the paper's videos (and at least one at every second).
    track = simulate_people(scenario, np.arange(0, 120, 0.5))
    counts = track.in_scene.sum(axis=1)
    assert counts.min() >= 1 and counts.max() == 3
    assert RobotConfig().scenario == scenario


def test_entering_walks_in_from_the_wings_to_the_spot():
    scenario = _scenario(
        {
            "name": "a",
            "angle_deg": 90 - 60,
            "distance_m": 2.0,
            "events": [{"start_s": 1.0, "action": "enter", "side": "left", "speed": "fast"}],
        }
    )
    t = np.array([0.0, 1.0, 1.8, 2.6, 4.0])
    track = simulate_people(scenario, t)
    destination = [2.0 * np.cos(np.radians(30)), 2.0 * np.sin(np.radians(30))]
    np.testing.assert_allclose(track.position_m[0, 0], [destination[0], 5.0])  # waiting in the wings
    np.testing.assert_allclose(track.position_m[-1, 0], destination, atol=1e-12)
    assert track.in_scene[:, 0].tolist() == [False, True, True, True, True]
    assert track.action[:, 0].tolist() == [STAND, ENTER, ENTER, STAND, STAND]
    assert track.fast[2, 0]
    # Halfway through the 1.6 s walk (cycloidal profile, symmetric) the person is halfway.
    np.testing.assert_allclose(track.position_m[2, 0, 1], (5.0 + destination[1]) / 2)
    # Walking along -y: the body faces the walking direction, standing it faces the robot.
    assert track.heading_rad[2, 0] == pytest.approx(-np.pi / 2)
    assert track.heading_rad[-1, 0] == pytest.approx(np.arctan2(-destination[1], -destination[0]))


def test_walks_are_continuous_and_leaving_ends_out_of_the_scene():
    scenario = _scenario(
        {
            **A,
            "events": [
                {"start_s": 1, "action": "move", "angle_deg": 50},
                {"start_s": 4, "action": "move", "distance_m": 1.2},
                {"start_s": 7, "action": "leave", "side": "right"},
            ],
        }
    )
    t = np.arange(0, 12, 0.01)
    track = simulate_people(scenario, t)
    step = np.linalg.norm(np.diff(track.position_m[:, 0], axis=0), axis=1)
    assert step.max() < 0.05  # no jumps at 100 Hz
    assert track.sideways[(t >= 1) & (t < 3), 0].all()
    assert not track.sideways[(t >= 4) & (t < 6), 0].any()
    assert (track.action[(t >= 4) & (t < 6), 0] == MOVE).all()
    assert (track.action[(t >= 7) & (t < 10), 0] == LEAVE).all()
    assert track.in_scene[t < 10, 0].all() and not track.in_scene[t >= 10, 0].any()
    np.testing.assert_allclose(track.angle_deg[t >= 6.5, 0][0], 50.0, atol=1e-9)
    np.testing.assert_allclose(track.distance_m[(t >= 6) & (t < 7), 0], 1.2, atol=1e-9)
    assert track.position_m[-1, 0, 1] == pytest.approx(-5.0)


def test_gestures_and_pointing_pose_the_arms():
    scenario = _scenario(
        {**A, "events": [{"start_s": 0, "action": "point", "at": "b", "duration_s": 3}]},
        {**B, "events": [{"start_s": 0, "action": "wave", "duration_s": 3}, {"start_s": 3, "action": "cross_arms"}]},
    )
    t = np.array([1.5, 5.0])
    track = simulate_people(scenario, t)
    assert track.action.tolist() == [[POINT, WAVE], [STAND, CROSS_ARMS]]
    assert track.partner[0].tolist() == [1, -1]
    poses = pose_people(track)
    j = {name: k for k, name in enumerate(PERSON_JOINTS)}
    # The waving arm is raised sideways, the crossing arms folded.
    assert np.degrees(poses.joints_rad[0, 1, j["shoulder_l_abduct"]]) == pytest.approx(150.0)
    assert np.degrees(poses.joints_rad[1, 1, j["elbow_l"]]) == pytest.approx(-80.0)
    # The pointing arm is aimed at b's chest: rebuild the arm direction from the joint angles.
    a = poses.joints_rad[0, 0, j["shoulder_r_abduct"]]
    f = poses.joints_rad[0, 0, j["shoulder_r_flex"]]
    local = np.array([-np.sin(f), np.sin(a) * np.cos(f), -np.cos(a) * np.cos(f)])
    h = track.heading_rad[0, 0]
    world = np.array(
        [np.cos(h) * local[0] - np.sin(h) * local[1], np.sin(h) * local[0] + np.cos(h) * local[1], local[2]]
    )
    shoulder = np.append(track.position_m[0, 0], 0) + np.array(
        [np.cos(h) * 0 + np.sin(h) * 0.215, np.sin(h) * 0 - np.cos(h) * 0.215, 1.38]
    )
    chest = np.append(track.position_m[0, 1], 1.3)
    expected = (chest - shoulder) / np.linalg.norm(chest - shoulder)
    assert np.degrees(np.arccos(np.clip(world @ expected, -1, 1))) < 0.5
    # And a's head turns toward b while pointing.
    assert abs(poses.joints_rad[0, 0, j["neck_yaw"]]) > np.radians(20)
