"""The NAOqi angleInterpolation JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from study.robot.naoqi import angle_interpolation, write_trajectory
from study.robot.scene import head_limits, load_nao


@pytest.fixture(scope="module")
def limits():
    return head_limits(load_nao())


def test_shape_and_clipping(tmp_path, limits):
    times = np.array([0.04, 0.08, 0.12])
    angles = np.radians([[10.0, 5.0], [130.0, -45.0], [-150.0, 40.0]])
    trajectory = angle_interpolation(times, angles, limits)
    path = tmp_path / "t.json"
    write_trajectory(path, trajectory)
    loaded = json.loads(path.read_text())
    assert loaded == trajectory
    assert list(loaded) == ["names", "angleLists", "timeLists", "isAbsolute"]
    assert loaded["names"] == ["HeadYaw", "HeadPitch"] and loaded["isAbsolute"] is True
    assert loaded["timeLists"] == [[0.04, 0.08, 0.12]] * 2
    yaw, pitch = np.array(loaded["angleLists"])
    np.testing.assert_allclose(yaw, [0.17453, 2.08566, -2.08566])  # 119.5 deg, rounded inward
    np.testing.assert_allclose(pitch, [0.08727, -0.67195, 0.51487])
    assert (yaw <= limits.upper_rad[0]).all() and (yaw >= limits.lower_rad[0]).all()
    assert (pitch <= limits.upper_rad[1]).all() and (pitch >= limits.lower_rad[1]).all()


@pytest.mark.parametrize(
    ("times", "angles", "match"),
    [
        ([0.0, 0.1], [[0, 0], [0, 0]], "positive and strictly increasing"),
        ([0.2, 0.1], [[0, 0], [0, 0]], "positive and strictly increasing"),
        ([0.1, 0.2], [[0, 0, 0], [0, 0, 0]], r"shape \(2, 2\)"),
    ],
)
def test_bad_keys(limits, times, angles, match):
    with pytest.raises(ValueError, match=match):
        angle_interpolation(np.array(times), np.array(angles, dtype=float), limits)
