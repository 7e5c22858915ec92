"""The bodies stream: lines read back, bad lines refused with source and line, and the sensor-to-robot transform."""

from __future__ import annotations

import io
import json
import socket

import numpy as np
import pytest

from study.errors import DataError, ProtocolError
from study.perception.bodies import BodySource, parse_body_line, robot_to_sensor, sensor_to_robot
from study.perception.config import PerceptionConfig, SensorPose
from study.perception.joints import AZURE_KINECT_JOINTS, JOINT_SETS, KINECT_V2_JOINTS, ROLES
from study.protocol import load_protocol

from _tiny_protocol import TINY

KINECT = JOINT_SETS["kinect_v2"]


def _line(t: float, joints: list | None = None, body_id: object = 1) -> str:
    return json.dumps({"t": t, "bodies": [{"id": body_id, "joints": joints or [[0.0, 1.0, 2.0]] * 25}]})


@pytest.mark.parametrize(
    ("joints", "count", "named"),
    [
        # Kinect SDK 2.0 JointType: SpineBase = 0, HandRight = 11, SpineShoulder = 20, ThumbRight = 24.
        (KINECT_V2_JOINTS, 25, {0: "SpineBase", 11: "HandRight", 20: "SpineShoulder", 24: "ThumbRight"}),
        # k4abt_joint_id_t: K4ABT_JOINT_PELVIS = 0, HAND_RIGHT = 15, HEAD = 26, EAR_RIGHT = 31.
        (AZURE_KINECT_JOINTS, 32, {0: "PELVIS", 15: "HAND_RIGHT", 26: "HEAD", 31: "EAR_RIGHT"}),
    ],
)
def test_the_joint_sets_are_the_vendors_enumerations(joints, count, named):
    assert len(joints) == count
    assert {index: joints[index] for index in named} == named


def test_every_joint_set_names_every_role_once():
    for joint_set in JOINT_SETS.values():
        assert sorted(joint_set.roles) == sorted(ROLES)
        assert len(set(joint_set.joints)) == len(joint_set.joints)


def test_a_file_is_read_frame_by_frame(tmp_path):
    path = tmp_path / "bodies.jsonl"
    joints = [[0.1 * k, 0.0, 2.0] for k in range(25)]
    joints[3] = None
    path.write_text(_line(0.0, joints) + "\n\n" + _line(0.033, body_id="a") + "\n" + '{"t": 0.07, "end": true}\n')
    with BodySource(str(path), KINECT) as source:
        frames = list(source)
    assert [f.t for f in frames] == [0.0, 0.033]
    array = frames[0].joints_array()
    assert array.shape == (1, 25, 3)
    assert np.isnan(array[0, 3]).all() and array[0, 4, 0] == pytest.approx(0.4)
    assert frames[1].bodies[0].id == "a"


def test_standard_input_and_udp_are_sources():
    with BodySource("-", KINECT, stdin=io.StringIO(_line(1.0) + "\n")) as source:
        assert [f.t for f in source] == [1.0]
    with BodySource("udp://127.0.0.1:0", KINECT, idle_s=0.5) as source:
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sender.sendto(_line(2.0).encode(), source.address)
        sender.sendto(b'{"t": 2.1, "end": true}', source.address)
        sender.close()
        assert [f.t for f in source] == [2.0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{not json", r"^b\.jsonl, line 3: not JSON \(Expecting property name"),
        ("[1, 2]", r"^b\.jsonl, line 3: expected a JSON object with 't' and 'bodies', got list$"),
        ('{"bodies": []}', r"^b\.jsonl, line 3: t: Field required$"),
        (_line(0.0, [[0.0, 0.0, 1.0]] * 24), r"^b\.jsonl, line 3: body '1' has 24 joints, kinect_v2 reports 25$"),
        (_line(0.0, [[0.0, 0.0]] * 25), r"^b\.jsonl, line 3: bodies\.0\.joints\.0\.2: Field required$"),
        (
            json.dumps({"t": 0, "bodies": [{"id": 1, "joints": [[0, 0, 1]] * 25}, {"id": "1", "joints": []}]}),
            r"^b\.jsonl, line 3: body id '1' appears twice$",
        ),
        (_line(0.0, [[0.0, 0.0, 1e999]] * 25), r"^b\.jsonl, line 3: body '1' has a joint that is not a finite number$"),
    ],
)
def test_a_bad_line_names_the_source_and_line(text, message):
    with pytest.raises(DataError, match=message):
        parse_body_line(text, "b.jsonl", 3, KINECT)


def test_a_bad_line_in_a_file_names_its_number(tmp_path):
    path = tmp_path / "bodies.jsonl"
    path.write_text(_line(0.0) + "\n" + _line(0.1, [[0, 0, 1]] * 32) + "\n")
    with BodySource(str(path), KINECT) as source, pytest.raises(DataError, match=r"bodies\.jsonl, line 2: .*32 joints"):
        list(source)
    with pytest.raises(DataError, match=r"^missing\.jsonl: no such bodies file$"):
        BodySource("missing.jsonl", KINECT)
    with pytest.raises(DataError, match=r"^--bodies udp://127\.0\.0\.1:99999: "):
        BodySource("udp://127.0.0.1:99999", KINECT)


def test_the_sensor_axes_and_its_pose_reach_the_robot_frame():
    # A Kinect v2 point 2 m out, 0.5 m to the sensor's left, 0.1 m up; an Azure Kinect point 2 m out, 0.5 m
    # to its right, 0.1 m down: with the sensor 1 m behind the torso and 0.3 m up, facing forward.
    pose = SensorPose(position_m=(-1.0, 0.0, 0.3))
    rotation, translation = sensor_to_robot(pose, KINECT)
    assert (rotation @ [0.5, 0.1, 2.0] + translation).tolist() == pytest.approx([1.0, 0.5, 0.4])
    rotation, translation = sensor_to_robot(pose, JOINT_SETS["azure_kinect"])
    assert (rotation @ [0.5, 0.1, 2.0] + translation).tolist() == pytest.approx([1.0, -0.5, 0.2])
    # Pitched down 30 deg: a point straight out of the sensor at 2 m lies 1 m below it.
    rotation, translation = sensor_to_robot(SensorPose(position_m=(0.0, 0.0, 1.0), pitch_deg=30.0), KINECT)
    assert (rotation @ [0.0, 0.0, 2.0] + translation).tolist() == pytest.approx([np.sqrt(3), 0.0, 0.0])
    # The inverse goes back.
    pose = SensorPose(position_m=(0.2, -0.1, 0.5), yaw_deg=20.0, pitch_deg=10.0, roll_deg=-5.0)
    forward, shift = sensor_to_robot(pose, KINECT)
    back, unshift = robot_to_sensor(pose, KINECT)
    point = np.array([0.3, -0.2, 2.2])
    assert back @ (forward @ point + shift) + unshift == pytest.approx(point)


def test_the_calibration_is_checked_when_the_protocol_loads(tmp_path):
    text = TINY.format(seed=1)
    assert PerceptionConfig().sensor == "kinect_v2"
    bad = text + "robot:\n  perception:\n    sensors:\n      sensor: kinect_v2\n      pose:\n        pitch_deg: 120\n"
    path = tmp_path / "p.yaml"
    path.write_text(bad)
    line = bad.splitlines().index("        pitch_deg: 120") + 1
    with pytest.raises(
        ProtocolError,
        match=rf"p\.yaml:{line}: robot\.perception\.sensors\.pose\.pitch_deg: must be <= 90\.0, got 120$",
    ):
        load_protocol(path)
    path.write_text(text + "robot:\n  perception:\n    sensors: {sensor: kinect_v3}\n")
    with pytest.raises(
        ProtocolError,
        match=r"p\.yaml:\d+: robot\.perception\.sensors\.sensor: must be one of 'kinect_v2', 'azure_kinect' or "
        "'orbbec_femto', got",
    ):
        load_protocol(path)
