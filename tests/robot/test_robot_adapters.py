"""The perception adapters against their stand-in servers: NAOqi's events over LibQi on 127.0.0.1."""

from __future__ import annotations

import csv
import math
import threading
import time

import pytest

from study.perception.config import PerceptionConfig
from study.robot.adapters import NaoqiPerception
from study.robot.config import RobotConfig
from study.robot.controller import HeadGeometry
from study.robot.live import GazeLoop, SimHead, run_loop
from study.robot.naoqi import RobotError
from study.robot.scene import Scene

from _robot_qi import Clock, PerceivingNao, wait_for

HEAD = [0.0, 0.0, 0.45, 0.0, 0.0, 0.0]  # the Nao's head above its feet, looking ahead (Position6D)


@pytest.fixture
def nao():
    robot = PerceivingNao()
    yield robot
    robot.close()


def _people(nao, adapter, clock, t, people: dict[int, tuple[float, float, float]]):
    """At loop time ``t``: the people's keys set, PeopleDetected raised, the frame polled."""
    clock.now = 100.0 + t
    for pid, position in people.items():
        nao.memory.data[f"PeoplePerception/Person/{pid}/PositionInRobotFrame"] = list(position)
        nao.memory.data[f"PeoplePerception/Person/{pid}/IsFaceDetected"] = True
    detected = [[pid, math.hypot(*p[:2]), 0.0, 0.0] for pid, p in people.items()]
    _event(nao, adapter, "PeoplePerception/PeopleDetected", [[int(t), 0], detected, HEAD, HEAD, 0])
    poll = adapter.poll(clock.now)
    assert poll.frame is not None and poll.dropped == 0
    return poll.frame, adapter.perceived


def _event(nao, adapter, key, value) -> None:
    before = adapter.events
    nao.memory.raise_event(key, value)
    wait_for(lambda: adapter.events > before, key)


def test_naoqi_events_become_the_track_frames_frame_by_frame(nao):
    clock = Clock()
    config = PerceptionConfig()
    with NaoqiPerception(nao.url, config) as adapter:
        adapter.start(100.0, 0.04, clock)
        assert adapter.source == "naoqi"
        # Frame 1: two people, from their heads' positions in FRAME_ROBOT.
        frame, perceived = _people(nao, adapter, clock, 0.0, {7: (1.5, 1.5, 1.6), 9: (2.0, -0.5, 1.7)})
        assert [(p.id, p.angle_deg, p.distance_m) for p in frame.people] == [("7", 45.0, 2.121), ("9", -14.036, 2.062)]
        assert not any(p.waving or p.talking for p in frame.people)
        assert perceived.percepts[0].evidence_from == (
            "naoqi:PeoplePerception/Person/7/PositionInRobotFrame",
            "naoqi:PeoplePerception/Person/7/IsFaceDetected",
        )
        # Frame 2: 7 waves (ALWavingDetection names the person).
        clock.now = 100.1
        _event(nao, adapter, "WavingDetection/Waving", [[0, 100000], [[0.9, [0.1, 0.2]]]])
        _event(nao, adapter, "WavingDetection/PersonWaving", 7)
        frame, perceived = _people(nao, adapter, clock, 0.1, {7: (1.5, 1.5, 1.6), 9: (2.0, -0.5, 1.7)})
        assert [p.waving for p in frame.people] == [True, False]
        assert perceived.percepts[0].evidence()["from"][-2:] == [
            "naoqi:WavingDetection/PersonWaving",
            "naoqi:WavingDetection/Waving",
        ]
        # A sound from 12 deg right of the head, toward 9 (14 deg right): talking from its second frame.
        clock.now = 100.2
        sound = [[0, 200000], [math.radians(-12.0), 0.05, 0.8, 0.01], HEAD, HEAD]
        _event(nao, adapter, "ALSoundLocalization/SoundLocated", sound)
        frame, perceived = _people(nao, adapter, clock, 0.2, {7: (1.5, 1.5, 1.6), 9: (2.0, -0.5, 1.7)})
        assert [p.talking for p in frame.people] == [False, False]  # sound.talk_on_frames = 2
        assert perceived.direction_deg == pytest.approx(-12.0)
        frame, perceived = _people(nao, adapter, clock, 0.3, {7: (1.5, 1.5, 1.6), 9: (2.0, -0.5, 1.7)})
        assert [p.talking for p in frame.people] == [False, True]
        assert "naoqi:ALSoundLocalization/SoundLocated" in perceived.percepts[1].evidence_from
        # A sound below naoqi.min_sound_confidence is no speech: 0.55 s after the last, none is heard.
        clock.now = 100.6
        _event(nao, adapter, "ALSoundLocalization/SoundLocated", [[0, 600000], [0.0, 0.0, 0.2, 0.01], HEAD, HEAD])
        frame, perceived = _people(nao, adapter, clock, 0.75, {7: (1.5, 1.5, 1.6), 9: (2.0, -0.5, 1.7)})
        assert perceived.direction_deg is None
        assert [p.talking for p in frame.people] == [False, True]  # held: sound.talk_off_frames = 8
        # 1.2 s after the wave (naoqi.wave_hold_s = 1.0): no longer waving; 9 walked to 3 m, far.
        frame, perceived = _people(nao, adapter, clock, 1.3, {7: (1.5, 1.5, 1.6), 9: (3.0, 0.0, 1.7)})
        assert [p.waving for p in frame.people] == [False, False]
        assert [p.near for p in perceived.percepts] == [True, False]
        # Nobody seen: an empty frame.
        clock.now = 101.4
        _event(nao, adapter, "PeoplePerception/VisiblePeopleList", [])
        poll = adapter.poll(clock.now)
        assert poll.frame is not None and poll.frame.people == [] and poll.frame.t == pytest.approx(1.4)
        assert adapter.line == 7
    calls = nao.methods()
    assert calls.count("ALPeoplePerception.subscribe") == 1 and calls.count("ALPeoplePerception.unsubscribe") == 1
    assert ("ALPeoplePerception", "subscribe", ("study", 100, 0.0)) in nao.calls
    for name in ("ALWavingDetection", "ALSoundLocalization"):
        assert calls.count(f"{name}.unsubscribe") == 1


def test_the_newest_frame_is_polled_and_the_older_ones_counted(nao):
    clock = Clock()
    with NaoqiPerception(nao.url, PerceptionConfig()) as adapter:
        adapter.start(100.0, 0.04, clock)
        assert adapter.poll(clock.now).frame is None
        nao.memory.data["PeoplePerception/Person/3/PositionInRobotFrame"] = [2.0, 0.0, 1.6]
        for k in range(3):
            clock.now = 100.0 + k
            _event(nao, adapter, "PeoplePerception/PeopleDetected", [[k, 0], [[3, 2.0, 0.0, 0.0]], HEAD, HEAD, 0])
        poll = adapter.poll(clock.now)
        assert (poll.frame.t, poll.dropped, poll.arrived_s, poll.oldest_s) == (2.0, 2, 102.0, 100.0)
        # A person forgotten between the event and the read (their keys gone) is left out.
        _event(
            nao, adapter, "PeoplePerception/PeopleDetected", [[3, 0], [[3, 2.0, 0, 0], [4, 2.0, 0, 0]], HEAD, HEAD, 0]
        )
        assert [p.id for p in adapter.poll(clock.now).frame.people] == ["3"]
        # Nobody seen: NAOqi raises no PeopleDetected, so an empty frame comes each loop period (0.04 s).
        wait_for(lambda: adapter.events == 4, "the events")
        nao.memory.raise_event("PeoplePerception/VisiblePeopleList", [])
        wait_for(lambda: adapter.events == 5, "VisiblePeopleList")
        assert adapter.poll(clock.now).frame.people == []
        assert adapter.poll(clock.now).frame is None
        clock.now += 0.04
        idle = adapter.poll(clock.now)
        assert idle.frame.people == [] and idle.arrived_s == clock.now


def test_a_value_off_its_documented_layout_is_one_line_naming_the_address(nao):
    with NaoqiPerception(nao.url, PerceptionConfig()) as adapter:
        adapter.start(0.0, 0.04, Clock())
        _event(nao, adapter, "ALSoundLocalization/SoundLocated", [[0, 0], ["left", 0.0, 0.9], HEAD])
        with pytest.raises(RobotError) as error:
            adapter.poll(0.0)
    assert str(error.value).startswith(f"{nao.url}: ALSoundLocalization/SoundLocated: expected [azimuth")
    assert "\n" not in str(error.value)


def test_a_dead_robot_is_one_line_naming_the_address(nao):
    adapter = NaoqiPerception(nao.url, PerceptionConfig())
    adapter.start(0.0, 0.04, Clock())
    nao.drop()
    deadline = time.monotonic() + 5.0
    with pytest.raises(RobotError, match=rf"^{nao.url}: the connection to the robot's perception was lost$"):
        while time.monotonic() < deadline:
            adapter.poll(0.0)
            time.sleep(0.01)
    adapter.close()
    with pytest.raises(RobotError, match=r"^tcp://127.0.0.1:1: the robot is not reachable"):
        NaoqiPerception("127.0.0.1:1", PerceptionConfig(), connect_s=1.0)


def test_a_robot_without_people_perception_is_refused():
    nao = PerceivingNao(("ALMemory",))
    try:
        with pytest.raises(RobotError, match=r"has no NAOqi service ALPeoplePerception"):
            NaoqiPerception(nao.url, PerceptionConfig())
    finally:
        nao.close()


def test_the_live_loop_runs_on_naoqi_perception_until_the_robot_goes(nao, tmp_path, fake_predictor_cls):
    config = RobotConfig()
    geometry = HeadGeometry.from_scene(Scene([]))
    loop = GazeLoop(fake_predictor_cls("screen"), "screen", config.perception, config.controller, geometry)
    adapter = NaoqiPerception(nao.url, PerceptionConfig())
    # What is checked is the adapter's frames and its loss, not the watchdog's timing: on a loaded
    # machine the stand-in's events may come later than the default three frames.
    live = config.live.model_copy(update={"watchdog_frames": 50, "grace_s": 10.0, "first_frame_s": 20.0})

    def robot() -> None:
        """NAOqi seeing person 7 at 30 deg, 2 m, every 50 ms for 1.5 s, waving from 0.5 s; then it stops."""
        # Every event subscribed (the adapter subscribes them in order, each connected before the next), or
        # the first waves may go to nobody, as on a real robot.
        wait_for(lambda: set(NaoqiPerception.EVENTS) <= set(nao.memory.subscribers), "the subscriptions", 20.0)
        head = [2.0 * math.cos(math.radians(30)), 2.0 * math.sin(math.radians(30)), 1.6]
        nao.memory.data["PeoplePerception/Person/7/PositionInRobotFrame"] = head
        for k in range(30):
            if k >= 10:
                nao.memory.raise_event("WavingDetection/PersonWaving", 7)
            nao.memory.raise_event("PeoplePerception/PeopleDetected", [[k, 0], [[7, 2.0, 0.0, 0.0]], HEAD, HEAD, 0])
            time.sleep(0.05)
        nao.drop()

    threading.Thread(target=robot, daemon=True).start()
    log = tmp_path / "decisions.csv"
    with adapter, pytest.raises(RobotError, match=rf"^{nao.url}: the connection to the robot's perception was lost$"):
        run_loop(loop, adapter, SimHead(geometry.limits, loop.dt_s), log, live=live)
    rows = list(csv.DictReader(log.open()))
    slot = next(s for s in ("person_1", "person_2", "person_3", "person_4") if rows[0][f"{s}_presence"] == "1")
    assert len(rows) >= 10  # 30 frames arrived; the loop used the newest at each of its 24 fps ticks
    assert {round(float(r[f"{slot}_angle_deg"]), 3) for r in rows} == {30.0}
    assert {float(r[f"{slot}_distance_m"]) for r in rows} == {2.0}
    waving = [r[f"{slot}_waving"] == "1" for r in rows]
    assert not waving[0] and waving[-1] and waving == sorted(waving)  # off, then on from the first wave
    assert adapter.perceived is not None and adapter.perceived.percepts[0].waving
