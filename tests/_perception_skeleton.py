"""Hand-made Kinect v2 skeletons in the robot's frame: a standing person whose arms the test places."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.io import wavfile

from study.perception.bodies import robot_to_sensor
from study.perception.config import SensorModel, SensorPose, SoundConfig
from study.perception.joints import JOINT_SETS
from study.perception.simulate_audio import simulate_recording, voiced_signal
from study.perception.sound import MIC_ARRAYS

KINECT = JOINT_SETS["kinect_v2"]
RATE_HZ = 30.0
"""The trackers' frame rate (Kinect v2 and Azure Kinect)."""


def rest_arm(side: str) -> dict[str, tuple[float, float, float]]:
    """An arm hanging at the side, in the person's frame (x forward, y left, z up)."""
    y = 0.2 if side == "l" else -0.2
    return {"elbow": (0.0, 1.1 * y, 1.10), "wrist": (0.0, 1.1 * y, 0.86), "hand": (0.0, 1.1 * y, 0.81)}


def wave_arm(t: float) -> dict[str, tuple[float, float, float]]:
    """The left forearm raised and swinging +-0.5 rad side to side at 2 Hz about the elbow."""
    swing = 0.5 * np.sin(2 * np.pi * 2.0 * t)
    elbow = np.array([0.05, 0.45, 1.30])
    up = np.array([0.0, np.sin(swing), np.cos(swing)])
    return {"elbow": tuple(elbow), "wrist": tuple(elbow + 0.24 * up), "hand": tuple(elbow + 0.29 * up)}


MIDLINE_M = {"SpineBase": 0.95, "SpineMid": 1.19, "SpineShoulder": 1.38, "Neck": 1.52, "Head": 1.64}
"""The heights of the joints on a standing adult's midline, metres."""

PAIRED_M = {"Hip": (0, 0.095, 0.92), "Knee": (0, 0.095, 0.5), "Ankle": (0, 0.095, 0.1), "Foot": (0.1, 0.095, 0.04)}
PAIRED_M["Shoulder"] = (0, 0.215, 1.38)
"""The left joint of each pair in the person's frame (forward, left, up); the right one mirrors it."""

CROSSED = {
    "l": {"elbow": (0.15, 0.2, 1.12), "wrist": (0.2, -0.12, 1.15), "hand": (0.2, -0.17, 1.16)},
    "r": {"elbow": (0.15, -0.2, 1.10), "wrist": (0.2, 0.12, 1.13), "hand": (0.2, 0.17, 1.14)},
}
"""Arms folded: each wrist lies over the other arm's elbow, in front of the chest."""


def skeleton(
    floor_m: tuple[float, float],
    left: dict | None = None,
    right: dict | None = None,
    point_at_m: np.ndarray | None = None,
) -> np.ndarray:
    """One body's 25 Kinect v2 joints in the robot's frame, the person facing the robot.

    ``left``/``right`` place an arm in the person's frame; ``point_at_m`` (robot frame) instead
    aims the straight right arm there (upper arm 0.28 m, hand 0.57 m from the shoulder).
    """
    x, y = floor_m
    heading = np.arctan2(-y, -x)
    turn = np.array([[np.cos(heading), -np.sin(heading), 0.0], [np.sin(heading), np.cos(heading), 0.0], [0, 0, 1.0]])
    root = np.array([x, y, 0.0])

    def world(local) -> np.ndarray:
        return root + turn @ np.asarray(local, dtype=float)

    joints = np.full((25, 3), np.nan)
    put = {name: k for k, name in enumerate(KINECT.joints)}
    for name, height in MIDLINE_M.items():
        joints[put[name]] = world((0.0, 0.0, height))
    for part, (forward, aside, height) in PAIRED_M.items():
        joints[put[part + "Left"]] = world((forward, aside, height))
        joints[put[part + "Right"]] = world((forward, -aside, height))
    for side, arm in (("Left", left or rest_arm("l")), ("Right", right or rest_arm("r"))):
        for part, local in arm.items():
            joints[put[part.capitalize() + side]] = world(local)
    if point_at_m is not None:
        shoulder = joints[put["ShoulderRight"]]
        aim = (np.asarray(point_at_m) - shoulder) / np.linalg.norm(np.asarray(point_at_m) - shoulder)
        for name, reach in (("ElbowRight", 0.28), ("WristRight", 0.52), ("HandRight", 0.57)):
            joints[put[name]] = shoulder + reach * aim
    for side in ("Left", "Right"):
        hand, wrist = joints[put["Hand" + side]], joints[put["Wrist" + side]]
        joints[put["HandTip" + side]] = hand + 0.7 * (hand - wrist)
        joints[put["Thumb" + side]] = hand + np.array([0.0, 0.0, 0.02])
    return joints


def write_bodies(path: Path, pose: SensorPose, n_frames: int, rate_hz: float = RATE_HZ) -> Path:
    """A bodies stream seen by a Kinect v2 at ``pose``.

    'w' waves from 1 s on at (2.0, 0.7); 'q' stands at (2.5, -0.8) (robot frame, metres).
    """
    rotation, translation = robot_to_sensor(pose, KINECT)
    lines = []
    for k in range(n_frames):
        t = k / rate_hz
        bodies = {
            "w": skeleton((2.0, 0.7), left=wave_arm(t) if t >= 1.0 else None),
            "q": skeleton((2.5, -0.8)),
        }
        record = [
            {"id": name, "joints": (joints @ rotation.T + translation).round(4).tolist()}
            for name, joints in bodies.items()
        ]
        lines.append(json.dumps({"t": t, "bodies": record}))  # unrounded: frame k at exactly k / rate_hz
    path.write_text("\n".join(lines) + "\n")
    return path


def write_array_recording(path: Path, sound: SoundConfig, seconds: float, seed: int = 0) -> Path:
    """A 16-bit WAV of ``sound``'s array (its geometry and pose) hearing 'q' talk throughout.

    'q' of :func:`write_bodies`, its mouth at its head (2.5, -0.8, 1.64), in the default sensor
    model's reverberant room with background noise, at 16 kHz.
    """
    rng = np.random.default_rng(seed)
    voice = voiced_signal(seconds, 16000, 150.0, rng)
    mouth = np.array([2.5, -0.8, 1.64])
    array = MIC_ARRAYS[sound.array]
    samples = simulate_recording([(mouth, voice, 0.0)], array, sound.pose, SensorModel(), 16000, seconds, rng)
    wavfile.write(path, 16000, (samples * 32767).astype(np.int16))
    return path
