"""``study robot perceive``: a recorded bodies stream (and array audio) -> a person-track file the live loop reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from study.cli import main
from study.protocol import load_protocol
from study.robot.tracks import parse_line

from _perception_skeleton import write_array_recording, write_bodies

SENSORS = load_protocol(Path(__file__).resolve().parents[2] / "protocols" / "demo.yaml").robot.perception.sensors
"""The demo's sensors (robot.perception.sensors), which `study robot perceive protocols/demo.yaml` reads."""


def _bodies_file(path, n_frames: int = 90) -> None:
    """Two people seen by the demo's Kinect v2 at 30 fps: 'w' waves from 1 s on, 'q' stands."""
    write_bodies(path, SENSORS.pose, n_frames)


def test_a_recorded_session_becomes_a_track_file_at_the_predictors_rate(tmp_path, repo_root, capsys):
    bodies = tmp_path / "bodies.jsonl"
    _bodies_file(bodies)
    out = tmp_path / "tracks.jsonl"
    evidence = tmp_path / "evidence.jsonl"
    protocol = repo_root / "protocols" / "demo.yaml"
    code = main(
        ["robot", "perceive", str(protocol), "--bodies", str(bodies), "-o", str(out), "--evidence", str(evidence)]
    )
    assert code == 0
    said = capsys.readouterr().out
    # 90 sensor frames span 89 / 30 = 2.967 s: at 24 fps, frames 0..71.
    assert "72 frames at 24 fps, 2 body ids, person-frames with waving" in said and str(out) in said
    assert "entering" not in said
    # Read back with the track stream's own parser, as `study robot live --tracks` reads a line.
    lines = out.read_text().splitlines()
    frames = [f for n, line in enumerate(lines, 1) if (f := parse_line(line, str(out), n)) is not None]
    assert len(frames) == 72
    assert [f.t for f in frames[:3]] == pytest.approx([0.0, 1 / 24, 2 / 24], abs=1e-4)
    waving = [next(p for p in f.people if p.id == "w").waving for f in frames]
    # The wave starts at 1 s and shows once half the 1 s window waves: 1.5 s, frame 36 at 24 fps.
    first = waving.index(True)
    assert 35 <= first <= 37 and all(waving[first:])
    standing = next(p for p in frames[-1].people if p.id == "q")
    assert not standing.waving and standing.distance_m == pytest.approx(np.hypot(2.5, 0.8), abs=0.01)
    assert standing.angle_deg == pytest.approx(np.degrees(np.arctan2(-0.8, 2.5)), abs=0.5)
    logged = [json.loads(line) for line in evidence.read_text().splitlines()]
    assert len(logged) == 72 and {"arms_crossed", "speed_m_s", "near"} <= set(logged[0]["people"][0])


def test_audio_names_the_talker(tmp_path, repo_root):
    # 'q' talks over the whole session, from its head at (2.5, -0.8, 1.64); the demo's array (a ReSpeaker
    # on the robot's head) hears it about 18 deg to the right.
    bodies = tmp_path / "bodies.jsonl"
    _bodies_file(bodies, n_frames=60)
    audio = write_array_recording(tmp_path / "array.wav", SENSORS.sound, 2.0)
    out = tmp_path / "tracks.jsonl"
    protocol = repo_root / "protocols" / "demo.yaml"
    assert (
        main(["robot", "perceive", str(protocol), "--bodies", str(bodies), "--audio", str(audio), "-o", str(out)]) == 0
    )
    frames = [json.loads(line) for line in out.read_text().splitlines()]
    talking = [{p["id"] for p in f["people"] if p["talking"]} for f in frames]
    # From the first full 0.25 s window (frame 6 at 24 fps) and two frames of speech on.
    assert all(t == {"q"} for t in talking[10:])


def test_a_bad_line_is_one_message_and_nothing_is_written(tmp_path, repo_root, capsys):
    bodies = tmp_path / "bodies.jsonl"
    _bodies_file(bodies, n_frames=5)
    with bodies.open("a") as stream:
        stream.write('{"t": 1.0, "bodies": [{"id": 1, "joints": [[0, 0, 1]]}]}\n')
    out = tmp_path / "tracks.jsonl"
    protocol = repo_root / "protocols" / "demo.yaml"
    assert main(["robot", "perceive", str(protocol), "--bodies", str(bodies), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("bodies.jsonl, line 6: body '1' has 1 joints, kinect_v2 reports 25") and "\n" not in err
    assert not out.exists() and not list(tmp_path.glob(".tracks*"))
    assert main(["robot", "perceive", str(protocol), "--bodies", str(tmp_path / "none.jsonl"), "-o", str(out)]) == 2
    assert "none.jsonl: no such bodies file" in capsys.readouterr().err
