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

from _robot_qi import FakeNao

PREFLIGHT_CALLS = 9


@pytest.fixture
def nao():
    robot = FakeNao()
    yield robot
    robot.close()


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
    assert line.endswith("; reconnected and undid the pre-flight")
    assert nao.methods()[-4:] == [
        "ALMotion.setStiffnesses",
        "ALMotion.setBreathEnabled",
        "ALBasicAwareness.setEnabled",
        "ALAutonomousLife.setState",
    ]
    assert (nao.life, nao.awareness, nao.breathing, nao.stiffness) == ("solitary", True, True, [0.0, 0.0])
