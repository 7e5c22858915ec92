"""Head trajectories in the shape NAOqi's ALMotion.angleInterpolation takes, to replay on a real Nao.

A lab replays a trajectory with::

    import json, qi
    trajectory = json.load(open("trajectories/vr.json"))
    motion = qi.Session(...).service("ALMotion")
    motion.setAngles(["HeadYaw", "HeadPitch"], [0.0, 0.0], 0.2)   # the trajectories start there
    motion.angleInterpolation(**trajectory)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from study.robot.scene import HEAD_JOINTS, HeadLimits

DECIMALS = 5
"""Angles are written to 1e-5 rad (0.0006 deg), times to 0.1 ms."""


def angle_interpolation(times_s: np.ndarray, angles_rad: np.ndarray, limits: HeadLimits) -> dict[str, Any]:
    """The keyword arguments of ``ALMotion.angleInterpolation`` for a head trajectory.

    Parameters
    ----------
    times_s : ndarray, shape (N,)
        Key times, strictly increasing and positive (NAOqi counts from the call).
    angles_rad : ndarray, shape (N, 2)
        HeadYaw and HeadPitch at each key, radians.
    limits : HeadLimits
        Angles are clipped into the joint ranges (after rounding, so they stay inside).

    Returns
    -------
    dict
        ``{"names": ["HeadYaw", "HeadPitch"], "angleLists": [[...], [...]],
        "timeLists": [[...], [...]], "isAbsolute": True}``

    Examples
    --------
    >>> from study.robot.scene import HeadLimits
    >>> limits = HeadLimits(np.array([-2.0857, -0.672]), np.array([2.0857, 0.5149]), np.array([8.27, 7.19]))
    >>> out = angle_interpolation(np.array([0.5, 1.0]), np.array([[0.1, 0.0], [3.0, -1.0]]), limits)
    >>> out["angleLists"], out["timeLists"][0]
    ([[0.1, 2.0857], [0.0, -0.672]], [0.5, 1.0])
    """
    times = np.asarray(times_s, dtype=float)
    angles = np.asarray(angles_rad, dtype=float)
    if angles.shape != (times.size, len(HEAD_JOINTS)):
        raise ValueError(f"angles must have shape ({times.size}, {len(HEAD_JOINTS)}), got {angles.shape}")
    if times.size and (times[0] <= 0 or np.any(np.diff(times) <= 0)):
        raise ValueError("key times must be positive and strictly increasing")
    scale = 10.0**DECIMALS
    lower = np.ceil(limits.lower_rad * scale) / scale
    upper = np.floor(limits.upper_rad * scale) / scale
    clipped = np.clip(np.round(angles, DECIMALS), lower, upper)
    key_times = [round(float(t), 4) for t in times]
    return {
        "names": list(HEAD_JOINTS),
        "angleLists": [[float(a) for a in clipped[:, j]] for j in range(len(HEAD_JOINTS))],
        "timeLists": [list(key_times) for _ in HEAD_JOINTS],
        "isAbsolute": True,
    }


def write_trajectory(path: Path, trajectory: dict[str, Any]) -> None:
    """Write a trajectory from :func:`angle_interpolation` as JSON."""
    Path(path).write_text(json.dumps(trajectory, separators=(",", ":")) + "\n", encoding="utf-8")
