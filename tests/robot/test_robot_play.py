"""`study robot play` against stand-in NAOqi services served over LibQi on 127.0.0.1."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from study.cli import main
from study.robot.naoqi import angle_interpolation, write_trajectory
from study.robot.scene import head_limits, load_nao

PREFLIGHT_CALLS = 9


@pytest.fixture
def trajectory(tmp_path):
    """A trajectory as the robot stage writes it: 24 keys, one per frame, a turn to the left and back."""
    times = np.arange(1, 25) / 24
    angles = np.stack([0.6 * np.sin(np.pi * times), 0.1 * times], axis=-1)
    path = tmp_path / "vr.json"
    write_trajectory(path, angle_interpolation(times, angles, head_limits(load_nao())))
    return path


def play(path, url, capsys):
    status = main(["robot", "play", str(path), "--robot", url])
    return status, capsys.readouterr()


def test_play_replays_the_file_on_the_robots_clock(trajectory, nao, capsys):
    nao.play_s = 0.3  # angleInterpolation returns when the robot has played it
    start = time.perf_counter()
    status, output = play(trajectory, nao.url, capsys)
    assert status == 0, output.err
    assert time.perf_counter() - start >= 0.3
    assert f"{trajectory}: 24 keys over 1.0 s played on {nao.url}" in " ".join(output.out.split())
    methods = nao.methods()
    assert methods[PREFLIGHT_CALLS - 1] == "ALMotion.angleInterpolationWithSpeed"
    assert methods[PREFLIGHT_CALLS:] == [
        "ALMotion.angleInterpolation",
        "ALMotion.setStiffnesses",
        "ALMotion.setBreathEnabled",
        "ALBasicAwareness.setEnabled",
        "ALAutonomousLife.setState",
    ]
    # The file's keys, as written: the robot interpolates with the trajectory's own times.
    written = json.loads(trajectory.read_text())
    names, angles, times, absolute = nao.calls[PREFLIGHT_CALLS][2]
    assert names == written["names"] and absolute is True
    np.testing.assert_allclose(angles, written["angleLists"], atol=1e-6)
    np.testing.assert_allclose(times, written["timeLists"], atol=1e-6)
    assert nao.head == pytest.approx([written["angleLists"][0][-1], written["angleLists"][1][-1]])
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])


def test_a_bad_trajectory_is_refused_before_the_robot_moves(tmp_path, nao, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.1], [0.2]],
                                "timeLists": [[0.5], [0.4]], "isAbsolute": True}))  # fmt: skip
    status, output = play(path, nao.url, capsys)
    assert status == 2
    assert output.err.strip() == f"study: error: {path}: both joints must have the same key times"
    path.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[0.5]], "isAbsolute": True}))
    status, output = play(path, nao.url, capsys)
    assert status == 2 and "expected absolute angles of ['HeadYaw', 'HeadPitch']" in output.err
    status, output = play(tmp_path / "none.json", nao.url, capsys)
    assert output.err.strip() == f"study: error: {tmp_path / 'none.json'}: no such trajectory file"
    assert nao.calls == []


def test_a_dropped_connection_during_play_is_restored(trajectory, nao, capsys):
    nao.play_s = 1.0

    def drop_and_come_back():
        time.sleep(0.3)
        nao.drop()
        time.sleep(0.3)
        nao.serve()

    thread = threading.Thread(target=drop_and_come_back)
    thread.start()
    status, output = play(trajectory, nao.url, capsys)
    thread.join()
    assert status == 2
    line = output.err.strip()
    assert line.startswith(f"study: error: {nao.url}: the connection to the robot was lost (")
    assert line.endswith("; reconnected, sent the head to its safe pose and undid the pre-flight")
    assert nao.methods()[-4:] == [
        "ALMotion.setStiffnesses",
        "ALMotion.setBreathEnabled",
        "ALBasicAwareness.setEnabled",
        "ALAutonomousLife.setState",
    ]
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])


def runaway(path, speed_rad_s: float = 200.0):
    """A hand-made trajectory whose yaw jumps 0.5 rad in 2.5 ms: ``speed_rad_s`` (24 times the Nao's top speed)."""
    step = 0.5 / speed_rad_s
    times = [0.5, 0.5 + step, 1.0]
    path.write_text(json.dumps({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.0, 0.5, 0.5], [0.0, 0.0, 0.0]],
                                "timeLists": [times, times], "isAbsolute": True}))  # fmt: skip
    return path


def test_a_too_fast_trajectory_is_refused_before_any_motion(tmp_path, nao, capsys):
    path = runaway(tmp_path / "fast.json")
    status, output = play(path, nao.url, capsys)
    assert status == 2
    line = output.err.strip()
    # 0.5 rad in 2.5 ms: 200 rad/s, 200 / 8.26797 = 24.19 times the top speed; key 1 is the jump. The
    # accelerations (200 rad/s within (0.5 + 0.0025) / 2 s, 796 rad/s^2) need only sqrt(796 / 50) = 4.
    assert line == (
        f"study: error: {path}: HeadYaw would turn at 200.0 rad/s at key 1 (0.502 s), 24.2 times the Nao's top "
        "speed of 8.27 rad/s; refused before any motion (--slow-to-limits plays it 24.19 times slower)"
    )
    assert nao.calls == []  # not even the pre-flight

    # Accelerations: 1 rad over 0.1 s from rest is 10 rad/s (within the speed), reached within 0.1 s.
    jerk = tmp_path / "jerk.json"
    times = [0.5, 0.6, 0.7]
    jerk.write_text(json.dumps({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.0, 0.0, 0.7], [0.0, 0.0, 0.0]],
                                "timeLists": [times, times], "isAbsolute": True}))  # fmt: skip
    status, output = play(jerk, nao.url, capsys)
    assert status == 2
    # Segment speeds 0, 0, 7 rad/s: across key 1, 7 rad/s within 0.1 s is 70 rad/s^2, 1.4 times 50.
    assert "HeadYaw would accelerate at 70.0 rad/s^2 at key 1 (0.600 s), 1.4 times the bound of 50" in output.err
    assert nao.calls == []


def test_slow_to_limits_stretches_the_times(tmp_path, nao, capsys):
    path = runaway(tmp_path / "fast.json")
    status = main(["robot", "play", str(path), "--robot", nao.url, "--slow-to-limits"])
    output = capsys.readouterr()
    assert status == 0, output.err
    # 24.19 and a hair (0.1 %) so that the rounded times stay inside.
    assert "3 keys over 24.2 s, slowed 24.21 times to the head's limits" in " ".join(output.out.split())
    _, angles, times, _ = nao.calls[PREFLIGHT_CALLS][2]
    # The jump now at the top speed less the hair; the times all stretched alike.
    times = np.array(times[0])
    spans = np.diff(np.concatenate([[0.0], times]))
    speed = np.abs(np.diff(np.concatenate([[0.0], angles[0]]))) / spans
    assert speed.max() == pytest.approx(8.26797 / 1.001, rel=1e-3) and speed.max() <= 8.26797
    assert times.tolist() == pytest.approx([0.5 * 24.214, 0.5025 * 24.214, 24.214], rel=1e-4)


def test_the_stages_own_trajectory_is_within_the_limits(trajectory):
    from study.robot.limits import key_rates, slowdown

    keys = json.loads(trajectory.read_text())
    rates = key_rates(np.array(keys["timeLists"][0]), np.array(keys["angleLists"]).T, np.zeros(2))
    assert slowdown(rates, head_limits(load_nao())) == 1.0


def test_a_controller_beyond_the_heads_acceleration_bound_is_refused_at_load(tmp_path, capsys):
    path = tmp_path / "fast.yaml"
    path.write_text(
        "name: fast\nseed: 1\nexperiments:\n  screen: {}\nrobot:\n  controller:\n    acceleration_rad_s2: 80\n"
    )
    assert main(["validate", str(path)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"study: error: {path}:7: robot.controller.acceleration_rad_s2: must be <= 50.0, got 80"
    )
