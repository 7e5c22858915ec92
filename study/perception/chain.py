"""The perception chain: bodies (and a microphone array's samples) -> person-track frames.

Per sensor frame: the joints move into the robot's frame (the extrinsic calibration), the
sound of the window ending at the frame gives a direction when it is speech, the talker is the
body nearest that direction as seen from the array, and the action detectors turn the joint
history into each body's record of the person-track stream (``study.robot.tracks``, documented
in docs/formats.md). :func:`perceive_session` does this for a recorded session and resamples
to the predictor's rate.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from study.perception.actions import ActionDetector, Percept, TrackedArea
from study.perception.bodies import BodyFrame, sensor_to_robot
from study.perception.config import PerceptionConfig
from study.perception.joints import JOINT_SETS
from study.perception.sound import MIC_ARRAYS, ArrayAudio, RecordedArray, SoundLocalizer, TalkerTracker


@dataclass
class PerceivedFrame:
    """One frame of perception: the track stream's people and the evidence behind them."""

    t: float
    percepts: list[Percept]
    direction_deg: float | None = None
    """The direction speech came from, array frame (None: no speech in the window)."""
    cost_s: float = 0.0
    """How long perception took for this frame."""
    sound_s: float = 0.0
    """Of which the sound: voice activity, direction and talker."""
    source_t: float | None = None
    """The sensor frame's time this frame was perceived at (resampled frames repeat one)."""
    extra: dict[str, object] = field(default_factory=dict)

    def track_line(self) -> str:
        """The frame as one line of the person-track stream."""
        people = [p.track_record() for p in self.percepts]
        return json.dumps({"t": round(self.t, 4), "people": people}, separators=(",", ":"))

    def evidence(self) -> dict[str, object]:
        """The frame's time, the sound's direction and every percept with its evidence."""
        people = [p.evidence() for p in self.percepts]
        direction = None if self.direction_deg is None else round(self.direction_deg, 1)
        return {"t": round(self.t, 4), "direction_deg": direction, "people": people}

    def evidence_line(self) -> str:
        """:meth:`evidence` as one JSON line (``study robot perceive --evidence``)."""
        return json.dumps(self.evidence(), separators=(",", ":"))


class Perception:
    """The chain, one sensor frame at a time.

    Parameters
    ----------
    config : PerceptionConfig
    audio : tuple of (int, ndarray), or ArrayAudio, optional
        A recording's rate and samples (samples, microphones), its time 0 the bodies stream's; or
        where each frame's window comes from (:class:`~study.perception.sound.LiveArray`, a live array).
    """

    def __init__(self, config: PerceptionConfig, audio: tuple[int, np.ndarray] | ArrayAudio | None = None) -> None:
        self.config = config
        if isinstance(audio, tuple):
            audio = RecordedArray(*audio)
        self.joint_set = JOINT_SETS[config.sensor]
        self.rotation, self.translation = sensor_to_robot(config.pose, self.joint_set)
        self.detector = ActionDetector(self.joint_set, config.actions, TrackedArea(self.joint_set, config.pose))
        self.audio = audio
        self._head = self.joint_set.index("head")
        self._neck = self.joint_set.index("neck")
        sound = config.sound
        self.array = MIC_ARRAYS[sound.array]
        self.talkers = TalkerTracker(sound)
        self.localizer = SoundLocalizer(self.array, sound, audio.rate_hz) if audio is not None else None
        mount = Rotation.from_euler(
            "ZYX", [sound.pose.yaw_deg, sound.pose.pitch_deg, sound.pose.roll_deg], degrees=True
        )
        self._array_rotation = mount.as_matrix()
        self._array_position = np.asarray(sound.pose.position_m, dtype=float)

    def body_directions_deg(self, ids: list[str], joints: np.ndarray) -> dict[str, float]:
        """Each body's head as the array hears it: azimuth for a planar array, the angle off broadside for a
        linear one (which hears ``asin`` of the direction's component along the array, elevation included)."""
        out = {}
        for body_id, body in zip(ids, joints):
            head = body[self._head] if np.all(np.isfinite(body[self._head])) else body[self._neck]
            if not np.all(np.isfinite(head)):
                continue
            local = self._array_rotation.T @ (head - self._array_position)
            unit = local / max(np.linalg.norm(local), 1e-9)
            if self.array.linear:
                out[body_id] = float(np.degrees(np.arcsin(np.clip(unit[1], -1, 1))))
            else:
                out[body_id] = float(np.degrees(np.arctan2(unit[1], unit[0])))
        return out

    def _direction(self, t: float) -> float | None:
        if self.localizer is None or self.audio is None:
            return None
        window = self.audio.window(t, self.config.sound.window_s)
        if window is None or not self.localizer.is_speech(window):
            return None
        return self.localizer.direction_deg(window)

    def step(self, frame: BodyFrame) -> PerceivedFrame:
        """Perceive one sensor frame."""
        began = time.perf_counter()
        ids = [body.id for body in frame.bodies]
        joints = frame.joints_array()
        if len(ids):
            joints = joints @ self.rotation.T + self.translation
        else:
            joints = np.zeros((0, len(self.joint_set.joints), 3))
        heard = time.perf_counter()
        direction = self._direction(frame.t)
        talking = self.talkers.update(direction, self.body_directions_deg(ids, joints)) if self.audio else set()
        sound_s = time.perf_counter() - heard
        percepts = self.detector.update(frame.t, ids, joints, talking)
        return PerceivedFrame(frame.t, percepts, direction, time.perf_counter() - began, sound_s, frame.t)


def perceive_session(
    frames: Iterable[BodyFrame],
    config: PerceptionConfig,
    rate_hz: float,
    audio: tuple[int, np.ndarray] | None = None,
) -> list[PerceivedFrame]:
    """A recorded session's bodies (and audio) as person-track frames at the predictor's rate.

    Every sensor frame is perceived; output frame ``k`` (time ``k / rate_hz`` from the first
    sensor frame) is the latest sensor frame at or before it, so a 30 fps sensor feeds a 24 or
    25 fps predictor as the live loop would see it.
    """
    chain = Perception(config, audio)
    perceived = [chain.step(frame) for frame in frames]
    if not perceived:
        return []
    start, stop = perceived[0].t, perceived[-1].t
    times = start + np.arange(int(np.floor((stop - start) * rate_hz + 1e-9)) + 1) / rate_hz
    sensor_t = np.array([p.t for p in perceived])
    latest = np.searchsorted(sensor_t, times + 1e-9, side="right") - 1
    return [
        PerceivedFrame(float(t), p.percepts, p.direction_deg, p.cost_s, p.sound_s, p.t)
        for t, p in ((t, perceived[k]) for t, k in zip(times, latest))
    ]


__all__ = ["PerceivedFrame", "Perception", "perceive_session"]
