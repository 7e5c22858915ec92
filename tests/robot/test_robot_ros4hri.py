"""The ROS4HRI adapter against a server speaking the rosbridge v2 protocol on 127.0.0.1."""

from __future__ import annotations

import math
import socket

import pytest

from study.perception.config import PerceptionConfig
from study.robot.adapters import Ros4hriPerception
from study.robot.naoqi import RobotError

from _robot_qi import Clock, wait_for
from _robot_rosbridge import RosbridgeServer

HEADER = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
STILL = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def _turn(yaw_deg: float) -> dict:
    half = math.radians(yaw_deg) / 2
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def _tf(parent: str, child: str, xyz, rotation=STILL) -> dict:
    """A geometry_msgs/TransformStamped."""
    return {
        "header": {**HEADER, "frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": dict(zip("xyz", xyz)), "rotation": rotation},
    }


@pytest.fixture
def bridge():
    server = RosbridgeServer()
    yield server
    server.close()


def _send(bridge, adapter, topic, msg) -> None:
    before = adapter.events
    assert bridge.publish(topic, msg) == 1
    wait_for(lambda: adapter.events > before, topic)


def _frame(bridge, adapter, clock, t, ids):
    clock.now = 100.0 + t
    _send(bridge, adapter, "/humans/bodies/tracked", {"header": HEADER, "ids": ids})
    poll = adapter.poll(clock.now)
    assert poll.frame is not None and poll.dropped == 0
    return poll.frame, adapter.perceived


def test_ros4hri_topics_become_the_track_frames_frame_by_frame(bridge):
    clock = Clock()
    with Ros4hriPerception(bridge.url, PerceptionConfig()) as adapter:
        adapter.start(100.0, 0.04, clock)
        assert adapter.source == "ros4hri"
        bridge.subscribed(
            ["/humans/bodies/tracked", "/humans/voices/tracked", "/humans/persons/tracked", "/tf", "/tf_static"]
        )
        # The camera 0.1 m ahead of the base and 1 m up, turned 30 deg left; b1 2 m straight out of it.
        _send(bridge, adapter, "/tf_static", {"transforms": [_tf("base_link", "camera", (0.1, 0.0, 1.0), _turn(30))]})
        _send(bridge, adapter, "/tf", {"transforms": [_tf("camera", "body_b1", (2.0, 0.0, -0.1))]})
        frame, perceived = _frame(bridge, adapter, clock, 0.0, ["b1", "b2"])  # b2 has no TF frame yet: left out
        # base: (0.1 + 2 cos 30, 2 sin 30) = (1.832, 1.0): 28.627 deg, 2.087 m.
        assert [(p.id, p.angle_deg, p.distance_m) for p in frame.people] == [("b1", 28.627, 2.087)]
        assert perceived.percepts[0].evidence_from == ("ros4hri:/tf body_b1",)
        bridge.subscribed(["/humans/bodies/b1/gesture", "/humans/bodies/b2/gesture"])
        # b2 appears, waves; a person joins b1 to voice v1, which speaks.
        _send(bridge, adapter, "/tf", {"transforms": [_tf("camera", "body_b2", (3.0, -1.0, 0.0))]})
        clock.now = 100.1
        _send(bridge, adapter, "/humans/bodies/b2/gesture", {"header": HEADER, "gesture": 6})
        _send(bridge, adapter, "/humans/voices/tracked", {"header": HEADER, "ids": ["v1"]})
        _send(bridge, adapter, "/humans/persons/tracked", {"header": HEADER, "ids": ["p1"]})
        bridge.subscribed(
            ["/humans/voices/v1/is_speaking", "/humans/persons/p1/body_id", "/humans/persons/p1/voice_id"]
        )
        _send(bridge, adapter, "/humans/persons/p1/body_id", {"data": "b1"})
        _send(bridge, adapter, "/humans/persons/p1/voice_id", {"data": "v1"})
        _send(bridge, adapter, "/humans/voices/v1/is_speaking", {"data": True})
        frame, perceived = _frame(bridge, adapter, clock, 0.2, ["b1", "b2"])
        assert [(p.id, p.talking, p.waving) for p in frame.people] == [("b1", True, False), ("b2", False, True)]
        assert perceived.percepts[0].evidence_from[-1] == "ros4hri:/humans/voices/v1/is_speaking"
        assert perceived.percepts[1].evidence_from[-1] == "ros4hri:/humans/bodies/b2/gesture WAVING"
        # b1 crosses its arms (the VR layout's characteristic 5); 1.2 s after b2's wave, b2 no longer waves.
        clock.now = 101.0
        _send(bridge, adapter, "/humans/bodies/b1/gesture", {"header": HEADER, "gesture": 2})
        _send(bridge, adapter, "/humans/voices/v1/is_speaking", {"data": False})
        frame, perceived = _frame(bridge, adapter, clock, 1.3, ["b1", "b2"])
        assert [(p.talking, p.waving, p.characteristic) for p in frame.people] == [(False, False, 5), (False, False, 1)]
        # b1 is no longer tracked: its gesture topic is given up.
        frame, _ = _frame(bridge, adapter, clock, 1.4, ["b2"])
        assert [p.id for p in frame.people] == ["b2"]
        wait_for(lambda: "/humans/bodies/b1/gesture" in bridge.ops("unsubscribe"), "the unsubscribe")
        assert adapter.line == 4
    wait_for(lambda: "/humans/bodies/tracked" in bridge.ops("unsubscribe"), "the unsubscribe on close")


def test_a_speaking_voice_without_a_person_goes_to_the_body_nearest_its_frame(bridge):
    clock = Clock()
    with Ros4hriPerception(bridge.url, PerceptionConfig()) as adapter:
        adapter.start(100.0, 0.04, clock)
        bridge.subscribed(["/humans/bodies/tracked", "/humans/voices/tracked", "/tf"])
        bodies = [_tf("base_link", "body_a", (2.0, 1.0, 0.9)), _tf("base_link", "body_b", (2.0, -1.0, 0.9))]
        voice = _tf("base_link", "voice_v7", (2.2, -0.9, 1.5))  # 22 deg right: b is at 26.6 deg right
        _send(bridge, adapter, "/tf", {"transforms": [*bodies, voice]})
        _send(bridge, adapter, "/humans/voices/tracked", {"header": HEADER, "ids": ["v7"]})
        bridge.subscribed(["/humans/voices/v7/is_speaking"])
        _send(bridge, adapter, "/humans/voices/v7/is_speaking", {"data": True})
        frame, _ = _frame(bridge, adapter, clock, 0.0, ["a", "b"])
        assert [(p.id, p.talking) for p in frame.people] == [("a", False), ("b", True)]


def test_a_message_off_its_layout_and_a_dead_bridge_are_one_line_naming_the_address(bridge):
    adapter = Ros4hriPerception(bridge.url, PerceptionConfig())
    adapter.start(0.0, 0.04, Clock())
    bridge.subscribed(["/humans/bodies/tracked"])
    _send(bridge, adapter, "/humans/bodies/tracked", {"header": HEADER, "ids": "b1"})
    with pytest.raises(RobotError, match=rf"^{bridge.url}: /humans/bodies/tracked: expected hri_msgs/IdsList"):
        adapter.poll(0.0)
    adapter.close()
    adapter = Ros4hriPerception(bridge.url, PerceptionConfig())
    adapter.start(0.0, 0.04, Clock())
    bridge.close()
    with pytest.raises(RobotError, match=rf"^{bridge.url}: the connection to rosbridge was lost$"):
        wait_for(lambda: adapter.poll(0.0) is None, "the drop")
    adapter.close()
    with socket.socket() as unused:
        unused.bind(("127.0.0.1", 0))
        port = unused.getsockname()[1]
    with pytest.raises(
        RobotError, match=rf"^ws://127.0.0.1:{port}: rosbridge is not reachable \(connection refused\)$"
    ):
        Ros4hriPerception(f"127.0.0.1:{port}", PerceptionConfig(), connect_s=1.0)
