"""`study robot session` and `study robot align` against the LibQi stand-in Nao; audio and camera from files."""

from __future__ import annotations

import json
import wave

import numpy as np
import pandas as pd
import pytest
from test_robot_faults import make_protocol
from test_robot_live import UNDO, _InterruptedStdin, scene_frames, write_tracks

from study._manifest import hash_file
from study._video import AudioTrack, VideoWriter, read_frame, read_video_info
from study.cli import main
from study.robot.session import MARKER_S, TONE_HZ

RATE = 48000
FPS = 25


@pytest.fixture
def protocol(tmp_path):
    return make_protocol(tmp_path)


def write_wav(path, samples: np.ndarray, rate: int = RATE):
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes(np.clip(samples * 32767, -32768, 32767).astype("<i2").tobytes())
    return path


def write_video(path, seconds: float, gray: int = 60, white: tuple[float, float] | None = None, audio=None):
    """A 64 x 48 video at 25 fps of a gray frame with a moving bar; white frames within ``white`` (s)."""
    n = round(seconds * FPS)
    with VideoWriter(path, 64, 48, FPS, audio=audio) as writer:
        for k in range(n):
            frame = np.full((48, 64, 3), gray, dtype=np.uint8)
            frame[:, k % 64] = 200
            if white is not None and white[0] <= k / FPS < white[1]:
                frame[:] = 255
            writer.write(frame)
    return path


def session(protocol, nao, tracks, out, capsys, *extra):
    command = ["robot", "session", str(protocol), "--robot", nao.url, "--tracks", str(tracks), "-o", str(out)]
    status = main([*command, *extra])
    return status, capsys.readouterr()


def test_a_session_records_log_audio_camera_and_marker_on_one_clock(tmp_path, protocol, nao, capsys):
    tracks = write_tracks(tmp_path / "tracks.jsonl", scene_frames(36))  # 1.5 s at 24 Hz
    source_audio = np.random.default_rng(1).uniform(-0.5, 0.5, 4 * RATE)
    wav = write_wav(tmp_path / "room.wav", source_audio)
    camera = write_video(tmp_path / "camera.mp4", 4.0)
    out = tmp_path / "session"
    status, output = session(protocol, nao, tracks, out, capsys, "--audio", str(wav), "--camera", str(camera))
    assert status == 0, output.err
    assert f"session recorded in {out}" in output.out
    clock = json.loads((out / "clock.json").read_text())
    marker = json.loads((out / "marker.json").read_text())
    assert marker["length_s"] == MARKER_S and marker["tone_hz"] == TONE_HZ and marker["flash_on_camera"]
    assert marker["tone_played"] or marker["tone_note"].startswith("not played: ")

    # The decision log on the session clock: each row's time is when its setAngles reached the stand-in.
    log = pd.read_csv(out / "decisions.csv")
    sent = np.array([t for t, _, _ in nao.commands]) - clock["perf_counter_origin_s"]
    assert len(sent) == len(log) > 20
    lag = sent - (clock["loop_start_s"] + log["time_s"].to_numpy())
    assert (lag > 0).all() and (lag < log["latency_ms"].to_numpy() / 1000 + 0.005).all()
    # The marker is over before the robot is touched (the first pre-flight call).
    first_call = nao.times[0] - clock["perf_counter_origin_s"]
    assert marker["start_s"] + MARKER_S <= first_call < clock["loop_start_s"]
    assert nao.methods()[-len(UNDO) :] == UNDO

    # The camera: one stamp a frame written, at the file's 25 fps; the marker's frames white in the video.
    frames = pd.read_csv(out / "camera_frames.csv")
    info = read_video_info(out / "camera.mp4")
    assert info.frames == len(frames) and info.video_codec == "h264" and (info.width_px, info.height_px) == (64, 48)
    assert np.diff(frames["time_s"]).min() > 0
    assert np.median(np.diff(frames["time_s"])) == pytest.approx(1 / FPS, abs=0.004)
    in_marker = (frames["time_s"] >= marker["start_s"]) & (frames["time_s"] < marker["start_s"] + MARKER_S)
    assert (frames["marker"] == in_marker.astype(int)).all() and 4 <= in_marker.sum() <= 6
    white = int(frames.index[frames["marker"] == 1][0])
    assert read_frame(out / "camera.mp4", white).mean() > 250
    assert abs(read_frame(out / "camera.mp4", white + 10).mean() - 60) < 10
    # The recording covers the session: first frame before the marker, last after the loop's last frame.
    assert frames["time_s"].iloc[0] < marker["start_s"] and frames["time_s"].iloc[-1] > sent[-1] - 0.05

    # The audio: the source's samples, in order, each block stamped as it came (real time, one clock).
    blocks = pd.read_csv(out / "audio_blocks.csv")
    with wave.open(str(out / "audio.wav"), "rb") as recorded:
        n = recorded.getnframes()
        samples = np.frombuffer(recorded.readframes(n), dtype="<i2")
    assert (
        n == blocks["samples"].sum()
        and (blocks["first_sample"] == blocks["samples"].cumsum().shift(1, fill_value=0)).all()
    )
    expected = np.clip(source_audio * 32767, -32768, 32767).astype("<i2")[:n]
    np.testing.assert_array_equal(samples, expected)
    # A block is never early; it comes within a few ms, none held up for long (the session collects the garbage
    # before the recorders start, not the loop after), and the least delayed dates the first sample.
    delay = blocks["time_s"] - (blocks["first_sample"] + blocks["samples"]) / RATE
    assert (
        delay.min() == pytest.approx(clock["audio_start_s"], abs=2e-6)
        and 0 < clock["audio_start_s"] < marker["start_s"]
    )
    assert (delay - delay.min()).max() < 0.3 and (delay - delay.min()).quantile(0.9) < 0.02
    assert clock["audio_start_s"] + n / RATE > sent[-1]

    # The manifest: every file with its hash.
    manifest = json.loads((out / "manifest.json").read_text())
    names = {"decisions.csv", "audio.wav", "audio_blocks.csv", "camera.mp4", "camera_frames.csv"}
    assert set(manifest["outputs"]) == names | {"marker.json", "clock.json"}
    for name, entry in manifest["outputs"].items():
        assert entry["sha256"] == hash_file(out / name)
    assert manifest["ended"] == "the track stream ended" and manifest["camera"] == str(camera)

    # The session's own camera aligned by its flash: its file time 0 is its first frame's session time.
    assert main(["robot", "align", str(out), str(out / "camera.mp4"), "-o", str(tmp_path / "self")]) == 0
    found = json.loads((tmp_path / "self" / "align.json").read_text())
    assert found["found_by"] == "flash" and found["tone_at_s"] is None
    assert found["offset_s"] == pytest.approx(-frames["time_s"].iloc[0], abs=1 / FPS)


@pytest.mark.parametrize(
    ("flag", "value", "says"),
    [
        ("--camera", "7", "--camera 7: the camera does not open or gives no frame"),
        ("--camera", "missing.mp4", "--camera missing.mp4: the camera does not open or gives no frame"),
        ("--audio", "missing.wav", "--audio missing.wav: does not open as a WAV file"),
        ("--audio", "no-such-device-xyz", "--audio no-such-device-xyz: the audio device does not open: "),
    ],
)
def test_a_device_that_does_not_open_is_refused_before_any_motion(tmp_path, protocol, nao, capfd, flag, value, says):
    tracks = write_tracks(tmp_path / "tracks.jsonl", scene_frames(10))
    out = tmp_path / "session"
    status = main(["robot", "session", str(protocol), "--robot", nao.url, "--tracks", str(tracks), "-o", str(out)]
                  + [flag, value])  # fmt: skip
    err = capfd.readouterr().err.strip()
    assert status == 2
    assert "\n" not in err and err.startswith(f"study: error: {says}")
    assert nao.methods() == [] and not out.exists()


def test_a_stopped_session_closes_its_files_and_writes_its_manifest(tmp_path, protocol, nao, capsys):
    """The tracker stalls after frame 19: the watchdog ends the session, which still leaves a whole folder."""
    frames = scene_frames(40)
    for frame in frames[20:]:
        frame["t"] += 8.0
    tracks = write_tracks(tmp_path / "tracks.jsonl", frames)
    camera = write_video(tmp_path / "camera.mp4", 4.0)
    out = tmp_path / "session"
    status, output = session(protocol, nao, tracks, out, capsys, "--camera", str(camera))
    assert status == 2 and "the tracker stalled" in output.err
    assert nao.methods()[-len(UNDO) :] == UNDO
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["ended"].startswith("stopped: ") and "the tracker stalled" in manifest["ended"]
    stamps = pd.read_csv(out / "camera_frames.csv")
    assert read_video_info(out / "camera.mp4").frames == len(stamps) > 0
    for name, entry in manifest["outputs"].items():
        assert entry["sha256"] == hash_file(out / name)
    assert len(pd.read_csv(out / "decisions.csv")) > 0


def test_a_session_stopped_by_ctrl_c_closes_its_files_and_writes_its_manifest(
    tmp_path, protocol, nao, capsys, monkeypatch
):
    lines = [json.dumps(f) for f in scene_frames(40)]
    monkeypatch.setattr("sys.stdin", _InterruptedStdin(lines, after=12))
    wav = write_wav(tmp_path / "room.wav", np.random.default_rng(2).uniform(-0.5, 0.5, 4 * RATE))
    camera = write_video(tmp_path / "camera.mp4", 4.0)
    out = tmp_path / "session"
    status, output = session(protocol, nao, "-", out, capsys, "--audio", str(wav), "--camera", str(camera))
    assert status == 130 and output.err.strip() == "study: interrupted"
    assert nao.methods()[-len(UNDO) :] == UNDO
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["ended"] == "stopped: KeyboardInterrupt"
    assert set(manifest["outputs"]) >= {"decisions.csv", "audio.wav", "camera.mp4", "camera_frames.csv"}
    for name, entry in manifest["outputs"].items():
        assert entry["sha256"] == hash_file(out / name)
    assert read_video_info(out / "camera.mp4").frames == len(pd.read_csv(out / "camera_frames.csv")) > 0
    with wave.open(str(out / "audio.wav"), "rb") as recorded:
        assert recorded.getnframes() == pd.read_csv(out / "audio_blocks.csv")["samples"].sum() > 0


def _external(tmp_path, tone_at: float, flash_at: float | None, with_audio: bool = True):
    """An external camera's file (3 s, 25 fps): room noise, the tone at ``tone_at``, a flash at ``flash_at``."""
    audio = None
    if with_audio:
        room = np.random.default_rng(5).normal(0, 0.05, 3 * RATE)
        start = round(tone_at * RATE)
        t = np.arange(round(MARKER_S * RATE)) / RATE
        room[start : start + t.size] += 0.3 * np.sin(2 * np.pi * TONE_HZ * t)
        audio = AudioTrack(write_wav(tmp_path / "external.wav", room), RATE, "128k")
    white = None if flash_at is None else (flash_at, flash_at + MARKER_S)
    return write_video(tmp_path / "external.mp4", 3.0, gray=40, white=white, audio=audio)


def _marker_session(tmp_path, start_s: float):
    folder = tmp_path / "session"
    folder.mkdir()
    marker = {"start_s": start_s, "length_s": MARKER_S, "tone_hz": TONE_HZ, "tone_played": True,
              "tone_note": "", "flash_on_camera": True}  # fmt: skip
    (folder / "marker.json").write_text(json.dumps(marker))
    return folder


def test_align_finds_the_tone_and_the_flash_and_trims(tmp_path, capsys):
    session_dir = _marker_session(tmp_path, 0.4)
    external = _external(tmp_path, tone_at=1.2345, flash_at=1.24)
    assert main(["robot", "align", str(session_dir), str(external), "-o", str(tmp_path / "aligned")]) == 0
    found = json.loads((tmp_path / "aligned" / "align.json").read_text())
    assert found["found_by"] == "tone" and found["tone_correlation"] > 0.5
    assert found["tone_at_s"] == pytest.approx(1.2345, abs=0.005)
    assert found["flash_at_s"] == pytest.approx(1.24, abs=1 / FPS)
    assert found["offset_s"] == pytest.approx(1.2345 - 0.4, abs=0.005)
    assert "offset to the session clock +0.83" in capsys.readouterr().out
    # The trimmed copy starts at the session clock's zero: the flash is now at the session's 0.4 s.
    trimmed = tmp_path / "aligned" / "aligned.mp4"
    info = read_video_info(trimmed)
    assert info.duration_s == pytest.approx(3.0 - found["offset_s"], abs=2 / FPS) and info.audio_codec == "aac"
    brightness = [read_frame(trimmed, k).mean() for k in range(6, 16)]
    assert 6 + int(np.argmax(np.array(brightness) > 150)) == pytest.approx((1.24 - found["offset_s"]) * FPS, abs=1)


def test_align_by_the_flash_alone_and_a_file_without_marker(tmp_path, capsys):
    session_dir = _marker_session(tmp_path, 0.3)
    external = _external(tmp_path, tone_at=0.0, flash_at=2.0, with_audio=False)
    assert main(["robot", "align", str(session_dir), str(external), "-o", str(tmp_path / "a")]) == 0
    found = json.loads((tmp_path / "a" / "align.json").read_text())
    assert found["found_by"] == "flash" and found["tone_at_s"] is None
    assert found["offset_s"] == pytest.approx(2.0 - 0.3, abs=1 / FPS)
    capsys.readouterr()
    (tmp_path / "external.mp4").unlink()
    bare = _external(tmp_path, tone_at=0.0, flash_at=None, with_audio=False)
    assert main(["robot", "align", str(session_dir), str(bare), "-o", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"study: error: {bare}: no start marker found")
    assert not (tmp_path / "b").exists()
