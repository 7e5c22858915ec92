"""`study robot live` under faults, against the LibQi stand-in Nao: stalls, a tracker never started, model faults."""

from __future__ import annotations

import json
import os
import socket
import threading
import time

import numpy as np
import pandas as pd
import pytest
import torch
from test_robot_live import PROTOCOL, RATE_HZ, UNDO, WINDOW, scene_frames, write_tracks

from study.cli import main
from study.schedule import SCREEN_FEATURES, SCREEN_TARGETS
from study.train import Normalisation, PredictorSpec, export_predictor
from study.train.files import predictor_file
from study.train.predictor import GazePredictor

from _robot_qi import FakeNao

WATCHDOG = """  live:
    watchdog_frames: 3
    grace_s: 0.4
    first_frame_s: 0.6
    safe_pose_deg: [0, -10]
"""
TIMEOUT_S = 3 / RATE_HZ
SAFE = [0.0, pytest.approx(np.radians(-10), abs=1e-6)]


def _export(path, nan: bool = False):
    n_features = len(SCREEN_FEATURES)
    linear = torch.nn.Linear(WINDOW * 4 * n_features, len(SCREEN_TARGETS))
    with torch.no_grad():
        linear.weight.zero_()
        linear.bias.zero_()
        if nan:
            linear.bias[1] = float("nan")
    export_predictor(
        path,
        torch.nn.Sequential(torch.nn.Flatten(), linear),
        PredictorSpec("screen", "linear", WINDOW, SCREEN_FEATURES, SCREEN_TARGETS, 4),
        Normalisation(np.zeros(4 * n_features), np.ones(4 * n_features)),
    )


def make_protocol(tmp_path, nan: bool = False):
    folder = tmp_path / "protocols"
    folder.mkdir(exist_ok=True)
    path = folder / "live.yaml"
    path.write_text(PROTOCOL + WATCHDOG)
    target = predictor_file(tmp_path / "runs" / "live" / "train", "screen")
    target.parent.mkdir(parents=True, exist_ok=True)
    _export(target, nan=nan)
    return path


@pytest.fixture
def protocol(tmp_path):
    return make_protocol(tmp_path)


def live(protocol, nao, tracks, out, capsys):
    start = time.perf_counter()
    status = main(["robot", "live", str(protocol), "--robot", nao.url, "--tracks", str(tracks), "--out", str(out)])
    return status, capsys.readouterr(), time.perf_counter() - start


def commands_after_frames(nao, out):
    """The setAngles calls beyond the logged frames' (the watchdog's), and what followed the last of them."""
    log = pd.read_csv(out / "decisions.csv")
    calls = [(m, args) for (_, m, args) in nao.calls]
    sets = [args for m, args in calls if m == "setAngles"]
    return log, sets[len(log) :]


def silence(nao, method, k):
    """When the k-th call of ``method`` came (time.perf_counter)."""
    return [t for (_, m, _), t in zip(nao.calls, nao.times, strict=True) if m == method][k]


def assert_ended_safely(nao, line, source, heard: bool):
    """One line naming the source and the watchdog; the head to the safe pose, then the undo, nothing after."""
    assert "\n" not in line
    what = "the tracker stalled" if heard else "the tracker never started"
    assert line.startswith(f"study: error: {source}: no track frame ")
    assert line.endswith(
        f"(watchdog {TIMEOUT_S if heard else 0.6:.3g} s, grace 0.4 s): {what}; the head was sent to its safe pose"
    )
    methods = nao.methods()
    assert methods[-len(UNDO) :] == UNDO
    # Before the undo: the blocking move to the safe pose at 10 % of the top speed (the head is not released mid-turn).
    assert methods[-len(UNDO) - 1] == "ALMotion.angleInterpolationWithSpeed"
    assert nao.calls[-len(UNDO) - 1][2] == (["HeadYaw", "HeadPitch"], SAFE, pytest.approx(0.1))
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])


def test_a_stalled_recording_goes_to_the_safe_pose_and_ends(tmp_path, protocol, nao, capsys):
    """The file's tracker stalled for 8 s after frame 19: the watchdog, then the end after its grace."""
    frames = scene_frames(40)
    for frame in frames[20:]:
        frame["t"] += 8.0
    tracks = write_tracks(tmp_path / "tracks.jsonl", frames)
    status, output, seconds = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 2
    assert_ended_safely(nao, output.err.strip(), str(tracks), heard=True)
    log, extra = commands_after_frames(nao, tmp_path / "s")
    assert len(log) + log["dropped"].sum() == 20  # the frames before the stall, none after
    assert extra == [(["HeadYaw", "HeadPitch"], SAFE, pytest.approx(0.1))]  # one command: the safe pose
    # The safe pose a watchdog's time after the last frame's command (sent a few ms after its tick), the end
    # its grace later (not 8 s).
    assert (
        TIMEOUT_S - 0.5 / RATE_HZ
        < silence(nao, "setAngles", -1) - silence(nao, "setAngles", -2)
        < TIMEOUT_S + 2 / RATE_HZ
    )
    assert TIMEOUT_S + 0.4 < silence(nao, "angleInterpolationWithSpeed", -1) - silence(nao, "setAngles", -2)
    assert silence(nao, "angleInterpolationWithSpeed", -1) - silence(nao, "setAngles", -2) < TIMEOUT_S + 0.4 + 0.2


def test_a_stream_that_resumes_within_the_grace_goes_on(tmp_path, protocol, nao, capsys):
    frames = scene_frames(40)
    for frame in frames[20:]:
        frame["t"] += 0.3  # a 0.3 s gap: past the 0.125 s watchdog, within the 0.4 s grace
    tracks = write_tracks(tmp_path / "tracks.jsonl", frames)
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 0, output.err
    assert "1 stalls to the safe pose" in output.out
    log = pd.read_csv(tmp_path / "s" / "decisions.csv")
    assert len(log) + log["dropped"].sum() == 40
    sets = [args for (_, m, args) in nao.calls if m == "setAngles"]
    assert len(sets) == len(log) + 1 and (["HeadYaw", "HeadPitch"], SAFE, pytest.approx(0.1)) in sets


def _pipe_writer(lines, rate_hz, then_s):
    """Standard input from a pipe: ``lines`` at ``rate_hz``, then silence for ``then_s`` (None: closed at once)."""
    read, write = os.pipe()
    stream = os.fdopen(read, encoding="utf-8")

    def feed():
        with os.fdopen(write, "w", encoding="utf-8") as out:
            for text in lines:
                out.write(text + "\n")
                out.flush()
                time.sleep(1 / rate_hz)
            if then_s:
                time.sleep(then_s)

    thread = threading.Thread(target=feed, daemon=True)
    return stream, thread


def test_a_stalled_standard_input_ends_safely(tmp_path, protocol, nao, capsys, monkeypatch):
    stream, feeder = _pipe_writer([json.dumps(f) for f in scene_frames(12)], RATE_HZ, then_s=6.0)
    monkeypatch.setattr("sys.stdin", stream)
    feeder.start()
    status, output, seconds = live(protocol, nao, "-", tmp_path / "s", capsys)
    assert status == 2
    assert_ended_safely(nao, output.err.strip(), "<stdin>", heard=True)
    # Ended the watchdog and its grace after the last frame, not after the 6 s the writer keeps the pipe open.
    assert silence(nao, "angleInterpolationWithSpeed", -1) - silence(nao, "setAngles", -2) < TIMEOUT_S + 0.4 + 0.2
    log, extra = commands_after_frames(nao, tmp_path / "s")
    assert len(log) + log["dropped"].sum() == 12 and len(extra) == 1


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_stalled_udp_stream_and_a_tracker_that_never_starts(tmp_path, protocol, nao, capsys):
    port = _free_udp_port()
    url = f"udp://127.0.0.1:{port}"

    def send():
        time.sleep(0.5)  # the robot's pre-flight first
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for frame in scene_frames(10):
                sender.sendto(json.dumps(frame).encode(), ("127.0.0.1", port))
                time.sleep(1 / RATE_HZ)

    thread = threading.Thread(target=send)
    thread.start()
    status, output, _ = live(protocol, nao, url, tmp_path / "s", capsys)
    thread.join()
    assert status == 2
    assert_ended_safely(nao, output.err.strip(), url, heard=True)
    log, extra = commands_after_frames(nao, tmp_path / "s")
    assert 1 <= len(log) <= 10 and len(extra) == 1

    # Nobody sends: the first frame's 0.6 s, the grace, then the end (not 5 s of the same empty frame).
    other = FakeNao()
    try:
        status, output, seconds = live(protocol, other, f"udp://127.0.0.1:{_free_udp_port()}", tmp_path / "t", capsys)
        assert status == 2
        assert_ended_safely(other, output.err.strip(), output.err.split(": ")[2], heard=False)
        assert "no track frame in " in output.err
        assert len(pd.read_csv(tmp_path / "t" / "decisions.csv")) == 0
        assert [args for (_, m, args) in other.calls if m == "setAngles"] == [
            (["HeadYaw", "HeadPitch"], SAFE, pytest.approx(0.1))
        ]
    finally:
        other.close()


def test_a_faster_tracker_does_not_fall_behind(tmp_path, protocol, nao, capsys, monkeypatch):
    """A 30 Hz tracker on standard input, read at 24 fps: the newest frame each tick, the older dropped."""
    frames = [{"t": round(i / 30, 4), "people": [{"id": 7, "angle_deg": 20.0, "distance_m": 2.0}]} for i in range(60)]
    stream, feeder = _pipe_writer([json.dumps(f) for f in frames], 30.0, then_s=None)
    monkeypatch.setattr("sys.stdin", stream)
    feeder.start()
    status, output, seconds = live(protocol, nao, "-", tmp_path / "s", capsys)
    assert status == 0, output.err
    log = pd.read_csv(tmp_path / "s" / "decisions.csv")
    # Every frame the loop used was under two of its periods old (83 ms); 60 at 30 Hz in 2 s, read at 24 fps.
    assert log["frame_age_ms"].max() < 2000 / RATE_HZ
    assert log["dropped"].sum() >= 6 and len(log) + log["dropped"].sum() == 60
    # A dropped frame is older than the one used, and came within two of the loop's periods (one at 30 Hz).
    dropped = log[log["dropped"] > 0]
    assert (dropped["dropped_age_ms"] > dropped["frame_age_ms"]).all()
    assert dropped["dropped_age_ms"].max() < 2000 / RATE_HZ
    assert log.loc[log["dropped"] == 0, "dropped_age_ms"].isna().all()
    # The stream's last frame was used within a period of its arrival: the loop kept up.
    assert log["track_t"].iloc[-1] == pytest.approx(59 / 30, abs=1e-3)
    assert f"{log['dropped'].sum()} stale frames dropped" in output.out


def test_non_finite_predictor_output_ends_safely(tmp_path, nao, capsys):
    protocol = make_protocol(tmp_path, nan=True)
    tracks = write_tracks(tmp_path / "tracks.jsonl", scene_frames(20))
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 2
    line = output.err.strip()
    assert line == "study: error: the screen predictor gave probabilities that are not finite at frame 0: " \
        "[nan, nan, nan, nan, nan]"  # fmt: skip
    assert nao.methods().count("ALMotion.setAngles") == 0
    assert nao.methods()[-len(UNDO) - 1 :] == ["ALMotion.angleInterpolationWithSpeed", *UNDO]
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])


def test_a_raising_predictor_ends_safely(tmp_path, protocol, nao, capsys, monkeypatch):
    real = GazePredictor.predict
    calls = []

    def predict(self, windows):
        calls.append(1)
        if len(calls) == 6:
            raise RuntimeError("CUDA error: an illegal memory access was encountered\nCompile with TORCH_USE_CUDA_DSA")
        return real(self, windows)

    monkeypatch.setattr(GazePredictor, "predict", predict)
    tracks = write_tracks(tmp_path / "tracks.jsonl", scene_frames(20))
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 2
    frame = len(pd.read_csv(tmp_path / "s" / "decisions.csv"))
    assert output.err.strip() == (
        f"study: error: the screen predictor failed at frame {frame}: RuntimeError: CUDA error: an illegal memory "
        "access was encountered Compile with TORCH_USE_CUDA_DSA"
    )
    assert nao.methods().count("ALMotion.setAngles") == frame == 5
    assert nao.methods()[-len(UNDO) - 1 :] == ["ALMotion.angleInterpolationWithSpeed", *UNDO]


def test_a_connection_lost_for_good_says_what_was_not_undone(tmp_path, protocol, nao, capsys):
    """The robot never comes back: the line names each step left as it is, none in the past tense."""
    nao.drop_after = 5
    tracks = write_tracks(tmp_path / "tracks.jsonl", scene_frames(30))
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 2
    line = output.err.strip()
    assert line.startswith(f"study: error: {nao.url}: the connection to the robot was lost (")
    assert line.endswith(
        "; could not reconnect within 5 s; not undone: the head not sent to its safe pose; head stiffness left at 1 "
        "(was 0, 0); head breathing left off (was on); basic awareness left stopped; autonomous life left disabled "
        "(was 'solitary')"
    )
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("disabled", False, False, [1.0, 1.0])


def test_people_beyond_the_tracking_range_or_field_are_not_tracked(tmp_path, protocol, nao, capsys, caplog):
    """robot.perception's defaults: 4.5 m and +-75 deg; a person at 6 m and one at 80 deg are absent slots."""
    frames = [
        {"t": round(i / RATE_HZ, 4), "people": [
            {"id": 1, "angle_deg": -30.0, "distance_m": 2.0},
            {"id": 2, "angle_deg": 30.0, "distance_m": 6.0},
            {"id": 3, "angle_deg": 80.0, "distance_m": 1.5},
        ]}
        for i in range(10)
    ]  # fmt: skip
    tracks = write_tracks(tmp_path / "tracks.jsonl", frames)
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 0, output.err
    log = pd.read_csv(tmp_path / "s" / "decisions.csv")
    presence = log[[f"person_{k}_presence" for k in range(1, 5)]].to_numpy()
    assert (presence == [0, 1, 0, 0]).all()  # only person 1, in the -30 deg slot
    # Two a frame, of the frames used (a stale frame dropped is never seen).
    assert f"{2 * len(log)} person-frames not tracked: beyond robot.perception.tracking_range_m" in caplog.text


def _turn_frames(n: int = 30) -> list[dict]:
    return [{"t": round(i / RATE_HZ, 4), "people": [{"id": 9, "angle_deg": 60.0, "distance_m": 2.0}]} for i in range(n)]


def _model(commands, at: float, top=(8.26797, 7.19407), scale: float = 1.0) -> np.ndarray:
    """The head by hand: from the start pose (0, 0), each command followed from where the head was, at its speed."""
    head = np.zeros(2)
    since, goal, fraction = 0.0, np.zeros(2), 1.0
    for t, angles, f in [c for c in commands if c[0] <= at] + [(at, None, None)]:
        reach = fraction * np.array(top) * scale * (t - since)
        head = head + np.clip(goal - head, -reach, reach)
        if angles is not None:
            since, goal, fraction = t, np.array(angles), f
    return head


def test_measured_angles_lag_the_command_as_the_head_model_says(tmp_path, protocol, nao, capsys):
    tracks = write_tracks(tmp_path / "tracks.jsonl", _turn_frames())
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 0, output.err
    log = pd.read_csv(tmp_path / "s" / "decisions.csv")
    measured = np.radians(log[["measured_yaw_deg", "measured_pitch_deg"]].to_numpy())
    commanded = np.radians(log[["commanded_yaw_deg", "commanded_pitch_deg"]].to_numpy())
    # Each frame's measured angles are the sensors' (getAngles with True), where the model puts the head then.
    assert [args[1] for (_, m, args) in nao.calls if m == "getAngles"] == [True] * len(log)
    expected = np.array([_model(nao.commands, at) for at, _ in nao.readings])
    np.testing.assert_allclose(measured, expected, atol=2e-6)
    # It lags: read right after a command, the head has not reached it while turning (yaw toward 60 deg) ...
    turning = np.abs(np.diff(commanded[:, 0], prepend=0.0)) > 1e-3
    assert turning.sum() >= 5 and (measured[turning, 0] < commanded[turning, 0] - 1e-4).all()
    # The tracking error is the measured head's distance from what it was sent a frame earlier; how far short it
    # falls depends on when the tick came (a busy machine moves it), so the check is the relation, not a figure.
    previous = np.vstack([commanded[:1], commanded[:-1]])
    np.testing.assert_allclose(
        log["tracking_error_deg"], np.degrees(np.abs(measured - previous)).max(axis=1), atol=1e-3
    )
    flagged = int((log["tracking_error_deg"] > 10.0).sum())
    assert ("tracking errors" in output.out) == (flagged > 0)


def test_a_head_that_cannot_follow_is_flagged(tmp_path, protocol, nao, capsys, caplog):
    """A head held back (a quarter of its speed): the measured angle falls behind by more than the bound."""
    nao.speed_scale = 0.25
    tracks = write_tracks(tmp_path / "tracks.jsonl", _turn_frames())
    status, output, _ = live(protocol, nao, tracks, tmp_path / "s", capsys)
    assert status == 0, output.err
    log = pd.read_csv(tmp_path / "s" / "decisions.csv")
    measured = np.radians(log[["measured_yaw_deg", "measured_pitch_deg"]].to_numpy())
    np.testing.assert_allclose(measured, [_model(nao.commands, at, scale=0.25) for at, _ in nao.readings], atol=2e-6)
    flagged = int((log["tracking_error_deg"] > 10.0).sum())
    assert flagged >= 3
    assert f"{flagged} tracking errors" in output.out
    assert f"{flagged} frames with the measured head more than 10 deg from the command" in caplog.text


def test_a_named_pipe_whose_tracker_never_opens_it(tmp_path, protocol, nao, capsys):
    """--tracks a FIFO no tracker writes to: opening it would block for ever; the watchdog ends the session."""
    fifo = tmp_path / "tracks.fifo"
    os.mkfifo(fifo)
    try:
        status, output, _ = live(protocol, nao, fifo, tmp_path / "s", capsys)
        assert status == 2
        assert_ended_safely(nao, output.err.strip(), str(fifo), heard=False)
    finally:
        # Let the reader thread's open() return (it sees the end of the stream and stops).
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
