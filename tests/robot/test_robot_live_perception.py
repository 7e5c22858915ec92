"""`study robot live --perception` and `study robot session --perception` against the LibQi stand-in Nao.

A hand-made bodies stream (tests/_perception_skeleton.py: 'w' waves from 1 s on, 'q' stands and
talks) and a simulated recording of the protocol's microphone array are perceived frame by frame
in the loop; the decision log's percepts must be what `study robot perceive` gives offline.
"""

from __future__ import annotations

import io
import json
import socket
import time

import numpy as np
import pandas as pd
import pytest
from test_robot_faults import assert_ended_safely, make_protocol
from test_robot_live import UNDO

from study.cli import main
from study.errors import DataError
from study.perception.config import PerceptionConfig
from study.protocol import load_protocol
from study.robot import perceived
from study.robot.live import PERCEPTS_JSONL

from _perception_skeleton import write_array_recording, write_bodies

RATE_HZ = 24.0
"""The bodies at the screen predictor's rate: `study robot perceive` then keeps every sensor frame."""


@pytest.fixture
def protocol(tmp_path):
    return make_protocol(tmp_path)


def sensors(protocol):
    return load_protocol(protocol).robot.perception.sensors


def bodies_file(tmp_path, protocol, n_frames: int):
    return write_bodies(tmp_path / "bodies.jsonl", sensors(protocol).pose, n_frames, RATE_HZ)


def array_recording(tmp_path, protocol, seconds: float):
    return write_array_recording(tmp_path / "array.wav", sensors(protocol).sound, seconds, seed=3)


def run(command, capsys):
    status = main(command)
    return status, capsys.readouterr()


def live(protocol, nao, out, *feed):
    return ["robot", "live", str(protocol), "--robot", nao.url, "--out", str(out), *feed]


def assert_restored(nao):
    assert nao.methods()[-len(UNDO) :] == UNDO
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])


def test_live_perception_logs_the_percepts_that_perceive_gives_offline(tmp_path, protocol, nao, capsys):
    bodies = bodies_file(tmp_path, protocol, 60)
    audio = array_recording(tmp_path, protocol, 2.5)
    out = tmp_path / "session"
    status, output = run(live(protocol, nao, out, "--perception", str(bodies), "--audio", str(audio)), capsys)
    assert status == 0, output.err
    assert f"percepts {out / PERCEPTS_JSONL}" in output.out
    assert_restored(nao)

    log = pd.read_csv(out / "decisions.csv")
    logged = [json.loads(line) for line in (out / PERCEPTS_JSONL).read_text().splitlines()]
    assert [record["frame"] for record in logged] == log["frame"].tolist()
    assert len(log) + log["dropped"].sum() == 60 and len(log) >= 40  # a late tick (a busy machine) drops stale ones
    assert all(record["perception_ms"] > 0 for record in logged)
    # The log's features are the percepts': 'w' (19 deg) in the 30-deg slot, 'q' (-18 deg) in the -30-deg one.
    assert (log["person_3_presence"] == 1).all() and (log["person_2_presence"] == 1).all()
    assert log["person_3_distance_m"].to_numpy() == pytest.approx(np.hypot(2.0, 0.7), abs=0.01)
    # 'w' waves from 1 s on, seen once half the 1-s window waves; 'q' talks from the first full 0.25-s window on.
    sensor_t = log["track_t"].to_numpy()
    assert log["person_3_waving"][sensor_t >= 1.6].all() and not log["person_3_waving"][sensor_t < 1.0].any()
    assert log["person_2_talking"][sensor_t >= 1.0].all() and not log["person_3_talking"].any()

    # Offline, on the same files: every logged frame's percepts, to the value.
    offline = tmp_path / "evidence.jsonl"
    command = ["robot", "perceive", str(protocol), "--bodies", str(bodies), "--audio", str(audio)]
    assert main([*command, "-o", str(tmp_path / "tracks.jsonl"), "--evidence", str(offline)]) == 0
    by_time = {record["t"]: record for record in map(json.loads, offline.read_text().splitlines())}
    assert len(by_time) == 60
    for record in logged:
        frame, cost = record.pop("frame"), record.pop("perception_ms")
        assert record == by_time[record["t"]], (frame, cost)
    assert {p["id"] for p in logged[-1]["people"] if p["waving"]} == {"w"}
    assert logged[-1]["direction_deg"] == pytest.approx(np.degrees(np.arctan2(-0.8, 2.5)), abs=10)


def test_a_bad_bodies_line_ends_in_one_line_with_the_preflight_undone(tmp_path, protocol, nao, capsys):
    bodies = bodies_file(tmp_path, protocol, 30)
    with bodies.open("a") as stream:
        stream.write('{"t": 1.3, "bodies": [{"id": 1, "joints": [[0, 0, 1]]}]}\n')
    out = tmp_path / "session"
    status, output = run(live(protocol, nao, out, "--perception", str(bodies)), capsys)
    assert status == 2
    assert output.err.strip() == f"study: error: {bodies}, line 31: body '1' has 1 joints, kinect_v2 reports 25"
    assert_restored(nao)
    log = pd.read_csv(out / "decisions.csv")
    assert len(log) + log["dropped"].sum() == 30
    assert len((out / PERCEPTS_JSONL).read_text().splitlines()) == len(log)


def test_a_stalled_bodies_stream_trips_the_watchdog(tmp_path, protocol, nao, capsys):
    bodies = bodies_file(tmp_path, protocol, 40)
    lines = bodies.read_text().splitlines()
    for k in range(20, 40):  # the sensor stalls for 8 s after frame 19
        record = json.loads(lines[k])
        record["t"] += 8.0
        lines[k] = json.dumps(record)
    bodies.write_text("\n".join(lines) + "\n")
    out = tmp_path / "session"
    status, output = run(live(protocol, nao, out, "--perception", str(bodies)), capsys)
    assert status == 2
    assert_ended_safely(nao, output.err.strip(), str(bodies), heard=True)
    log = pd.read_csv(out / "decisions.csv")
    assert len(log) + log["dropped"].sum() == 20


def test_a_session_records_the_percepts_in_its_manifest(tmp_path, protocol, nao, capsys):
    bodies = bodies_file(tmp_path, protocol, 24)
    out = tmp_path / "session"
    command = ["robot", "session", str(protocol), "--robot", nao.url, "--perception", str(bodies), "-o", str(out)]
    status, output = run(command, capsys)
    assert status == 0, output.err
    assert_restored(nao)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["perception"] == str(bodies) and manifest["tracks"] is None
    assert manifest["percepts"] == PERCEPTS_JSONL and PERCEPTS_JSONL in manifest["outputs"]
    log = pd.read_csv(out / "decisions.csv")
    assert len((out / PERCEPTS_JSONL).read_text().splitlines()) == len(log) > 15


def test_feeds_refused_before_the_robot_is_touched(tmp_path, protocol, nao, capsys, monkeypatch):
    bodies = bodies_file(tmp_path, protocol, 5)
    tracks = tmp_path / "tracks.jsonl"
    tracks.write_text('{"people": []}\n')
    cases = [
        (["--tracks", str(tracks), "--audio", "x.wav"], "--audio x.wav: the microphone array goes with --perception"),
        (["--perception", "udp://127.0.0.1:99999"], "--perception udp://127.0.0.1:99999: expected a port"),
        (["--perception", str(tmp_path / "none.jsonl")], "none.jsonl: no such bodies file"),
        # Neither a file nor an input device sounddevice knows (there is none here).
        (["--perception", str(bodies), "--audio", "97"], "--audio 97: cannot record 4 channels at 16000 Hz"),
        (["--perception", "naoqi", "--audio", "x.wav"], "--audio x.wav: --perception naoqi hears through its own"),
    ]
    for feed, message in cases:
        status, output = run(live(protocol, nao, tmp_path / "s", *feed), capsys)
        assert status == 2 and output.err.startswith("study: error: ") and message in output.err, output.err
        assert output.err.count("\n") == 1
    status, output = run(live(protocol, nao, tmp_path / "s", "--tracks", str(tracks), "--perception", "-"), capsys)
    assert status == 2 and "not allowed with argument" in output.err
    assert nao.calls == []  # nothing touched


class NamedAdapter:
    """Stands in for an adapter class only to see what open_perception hands it (the adapters have their own tests)."""

    def __init__(self, address: str, config: PerceptionConfig) -> None:
        self.address, self.config = address, config


def test_adapters_are_imported_when_named(monkeypatch):
    config = PerceptionConfig()
    monkeypatch.setitem(perceived.ADAPTERS, "naoqi", (__name__, "NamedAdapter"))
    adapter = perceived.open_perception("naoqi", config, "tcp://10.0.0.5:9559")
    assert isinstance(adapter, NamedAdapter) and adapter.address == "tcp://10.0.0.5:9559" and adapter.config is config
    assert perceived.open_perception("naoqi:tcp://10.0.0.6:9559", config, "sim").address == "tcp://10.0.0.6:9559"
    with pytest.raises(DataError, match=r"^--perception naoqi: the simulated Nao has no NAOqi perception"):
        perceived.open_perception("naoqi", config, "sim")
    monkeypatch.setitem(perceived.ADAPTERS, "ros4hri", (__name__, "NamedAdapter"))
    assert perceived.open_perception("ros4hri", config, "sim").address == perceived.ROSBRIDGE_URL
    monkeypatch.setitem(perceived.ADAPTERS, "ros4hri", ("study.perception.no_such_adapter", "Ros4hriPerception"))
    with pytest.raises(DataError, match=r"^--perception ros4hri: its adapter \(study\.perception\.no_such_adapter"):
        perceived.open_perception("ros4hri:ws://127.0.0.1:9", config, "sim")


def test_live_bodies_streams_are_perceived_frame_by_frame(tmp_path, protocol):
    """UDP and standard input: every datagram or line perceived, the newest handed on, the older dropped."""
    lines = bodies_file(tmp_path, protocol, 3).read_text()
    config = sensors(protocol)
    with perceived.BodiesPerceptionSource("udp://127.0.0.1:0", config) as source:
        source.start(time.perf_counter(), 1 / RATE_HZ)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for line in lines.splitlines():
                sender.sendto(line.encode(), source.address)
            time.sleep(0.2)
            poll = source.poll(time.perf_counter())
            assert poll.dropped == 2 and poll.frame.t == pytest.approx(2 / RATE_HZ) and not poll.ended
            assert sorted(p.id for p in poll.frame.people) == ["q", "w"]
            assert source.perceived.t == poll.frame.t and source.line == 3
            sender.sendto(b'{"t": 1, "bodies": 3}', source.address)
            time.sleep(0.2)
            with pytest.raises(DataError, match=r"^udp://127\.0\.0\.1:0, line 4: bodies: Input should be a valid list"):
                source.poll(time.perf_counter())
    with perceived.BodiesPerceptionSource("-", config, stdin=io.StringIO(lines)) as source:
        source.start(time.perf_counter(), 1 / RATE_HZ)
        time.sleep(0.2)
        poll = source.poll(time.perf_counter())
        assert poll.dropped == 2 and poll.ended and source.source == "<stdin>"
        # What the loop logs for that frame: the percepts with their evidence, distance read back.
        standing = next(p for p in source.perceived.evidence()["people"] if p["id"] == "q")
        assert standing["distance_m"] == pytest.approx(np.hypot(2.5, 0.8), abs=0.01) and not standing["waving"]
