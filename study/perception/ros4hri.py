"""ROS4HRI (REP-155): the ``/humans`` topics and the bodies' TF frames -> Percepts.

REP-155, "Conventions, Topics, Interfaces for Perception in Human-Robot Interaction"
(reps.openrobotics.org/rep-0155, rep-0155.rst of ros-infrastructure/rep), and the messages of
ros4hri/hri_msgs:

* ``/humans/bodies/tracked`` (``hri_msgs/IdsList``: ``header``, ``ids: string[]``): the bodies tracked now;
  each body's 3-D pose is the TF frame ``body_<bodyID>`` (its origin the mid point between the hips,
  x out of the body, z toward the head), on ``/tf`` (``tf2_msgs/TFMessage``: ``transforms[]`` of
  ``geometry_msgs/TransformStamped``: ``header.frame_id``, ``child_frame_id``,
  ``transform.translation {x, y, z}``, ``transform.rotation {x, y, z, w}``) and ``/tf_static``;
* ``/humans/bodies/<bodyID>/gesture`` (``hri_msgs/Gesture``: ``header``, ``gesture: uint8``, one of
  ``HANDS_ON_FACE = 1``, ``ARMS_CROSSED = 2``, ``LEFT_HAND_RAISED = 3``, ``RIGHT_HAND_RAISED = 4``,
  ``BOTH_HANDS_RAISED = 5``, ``WAVING = 6``, ``OTHER = 0``);
* ``/humans/voices/tracked`` (``IdsList``), ``/humans/voices/<voiceID>/is_speaking`` (``std_msgs/Bool``),
  and a voice's TF frame ``voice_<voiceID>`` where sound source localisation gives one;
* ``/humans/persons/tracked`` (``IdsList``), ``/humans/persons/<personID>/body_id`` and ``/voice_id``
  (``std_msgs/String``, latched): which body and voice are one person.

:class:`HriPeople` keeps the latest of each and turns a frame of tracked bodies into Percepts:
angle and floor distance of ``body_<id>`` in ``robot.perception.sensors.ros4hri.robot_frame``, talking when the
body's person has a voice that is speaking (or, without persons, the speaking voice whose frame
is nearest the body's direction, within ``sound.max_talker_angle_deg``), waving and arms crossed
from the gestures for ``robot.perception.sensors.ros4hri.gesture_hold_s``. The connection is
:class:`study.robot.adapters.Ros4hriPerception`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from study.errors import DataError
from study.perception.actions import Percept
from study.perception.chain import PerceivedFrame
from study.perception.config import PerceptionConfig
from study.perception.sound import TalkerTracker

BODIES = "/humans/bodies/tracked"
VOICES = "/humans/voices/tracked"
PERSONS = "/humans/persons/tracked"
TF, TF_STATIC = "/tf", "/tf_static"
WAVING, ARMS_CROSSED = 6, 2
"""``hri_msgs/Gesture`` codes the person-track stream uses."""
TOPIC_TYPES = {
    BODIES: "hri_msgs/IdsList",
    VOICES: "hri_msgs/IdsList",
    PERSONS: "hri_msgs/IdsList",
    TF: "tf2_msgs/TFMessage",
    TF_STATIC: "tf2_msgs/TFMessage",
}
"""The topics subscribed to from the start, and their message types."""


def body_topic(body_id: str) -> str:
    """A body's gesture topic (``hri_msgs/Gesture``)."""
    return f"/humans/bodies/{body_id}/gesture"


def voice_topic(voice_id: str) -> str:
    """A voice's ``is_speaking`` topic (``std_msgs/Bool``)."""
    return f"/humans/voices/{voice_id}/is_speaking"


def person_topics(person_id: str) -> tuple[str, str]:
    """A person's ``body_id`` and ``voice_id`` topics (``std_msgs/String``)."""
    return f"/humans/persons/{person_id}/body_id", f"/humans/persons/{person_id}/voice_id"


def ids_list(msg: object, topic: str) -> list[str]:
    """The ids of a ``hri_msgs/IdsList``.

    Examples
    --------
    >>> ids_list({"header": {"frame_id": ""}, "ids": ["b1", "b2"]}, BODIES)
    ['b1', 'b2']
    >>> ids_list({"ids": "b1"}, BODIES)
    Traceback (most recent call last):
    ...
    study.errors.DataError: /humans/bodies/tracked: expected hri_msgs/IdsList {header, ids: string[]}, got {'ids': 'b1'}
    """
    ids = msg.get("ids") if isinstance(msg, dict) else None
    if not isinstance(ids, list) or not all(isinstance(i, str) for i in ids):
        raise DataError(f"{topic}: expected hri_msgs/IdsList {{header, ids: string[]}}, got {msg!r}")
    return list(ids)


def field(msg: object, topic: str, kind: type, what: str):
    """``msg["data"]`` (``std_msgs/Bool``, ``std_msgs/String``) or ``msg["gesture"]``, checked."""
    name = "gesture" if what == "hri_msgs/Gesture" else "data"
    value = msg.get(name) if isinstance(msg, dict) else None
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise DataError(f"{topic}: expected {what} {{{name}: {kind.__name__}}}, got {msg!r}")
    return value


@dataclass(frozen=True)
class Transform:
    """One TF edge: a point ``p`` of ``child`` is at ``rotation.apply(p) + translation`` in ``parent``."""

    parent: str
    rotation: Rotation
    translation: np.ndarray


class TfTree:
    """The TF frames seen so far (``/tf`` and ``/tf_static``), each by its parent.

    Examples
    --------
    >>> tree = TfTree()
    >>> half = {"x": 0.0, "y": 0.0, "z": math.sin(math.pi / 4), "w": math.cos(math.pi / 4)}  # 90 deg about z
    >>> still = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    >>> tree.add({"transforms": [
    ...     {"header": {"frame_id": "base_link"}, "child_frame_id": "camera",
    ...      "transform": {"translation": {"x": 0.1, "y": 0.0, "z": 1.0}, "rotation": half}},
    ...     {"header": {"frame_id": "camera"}, "child_frame_id": "body_a",
    ...      "transform": {"translation": {"x": 2.0, "y": 0.0, "z": 0.0}, "rotation": still}},
    ... ]}, TF)
    ['camera', 'body_a']
    >>> [round(float(v), 6) + 0.0 for v in tree.position("base_link", "body_a")]
    [0.1, 2.0, 1.0]
    >>> tree.position("base_link", "body_b") is None
    True
    """

    def __init__(self) -> None:
        self.edges: dict[str, Transform] = {}

    def add(self, msg: object, topic: str) -> list[str]:
        """Keep a ``tf2_msgs/TFMessage``'s transforms; the child frames it named."""
        transforms = msg.get("transforms") if isinstance(msg, dict) else None
        if not isinstance(transforms, list):
            raise DataError(f"{topic}: expected tf2_msgs/TFMessage {{transforms: TransformStamped[]}}, got {msg!r}")
        children = []
        for stamped in transforms:
            try:
                parent = str(stamped["header"]["frame_id"]).lstrip("/")
                child = str(stamped["child_frame_id"]).lstrip("/")
                move, turn = stamped["transform"]["translation"], stamped["transform"]["rotation"]
                translation = np.array([float(move[k]) for k in "xyz"])
                quaternion = np.array([float(turn[k]) for k in "xyzw"])
            except (KeyError, TypeError, ValueError):
                raise DataError(
                    f"{topic}: expected geometry_msgs/TransformStamped {{header.frame_id, child_frame_id, "
                    f"transform {{translation, rotation}}}}, got {stamped!r}"
                ) from None
            if not (np.all(np.isfinite(translation)) and np.all(np.isfinite(quaternion)) and quaternion.any()):
                raise DataError(f"{topic}: {child}: expected a finite translation and a non-zero quaternion")
            self.edges[child] = Transform(parent, Rotation.from_quat(quaternion), translation)
            children.append(child)
        return children

    def _to_root(self, frame: str) -> tuple[str, Rotation, np.ndarray]:
        rotation, translation = Rotation.identity(), np.zeros(3)
        seen = {frame}
        while frame in self.edges:
            edge = self.edges[frame]
            rotation, translation = edge.rotation * rotation, edge.rotation.apply(translation) + edge.translation
            frame = edge.parent
            if frame in seen:
                break  # a loop in the tree: no root
            seen.add(frame)
        return frame, rotation, translation

    def position(self, target: str, frame: str) -> np.ndarray | None:
        """The origin of ``frame`` in ``target`` (None: not connected by the frames seen)."""
        root, _, origin = self._to_root(frame)
        target_root, rotation, translation = self._to_root(target)
        if root != target_root:
            return None
        return rotation.inv().apply(origin - translation)


class HriPeople:
    """The latest of each ROS4HRI topic, and frames of Percepts from them.

    Parameters
    ----------
    config : PerceptionConfig
        ``ros4hri`` (the robot's frame, the gestures' hold), ``sound.max_talker_angle_deg``,
        ``actions.near_max_m``.
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        self.tf = TfTree()
        self.speaking: dict[str, bool] = {}
        self.voices: list[str] = []
        self.person_body: dict[str, str] = {}
        self.person_voice: dict[str, str] = {}
        self.gestures: dict[str, tuple[float, int]] = {}
        self._nearest = TalkerTracker(config.sound).nearest

    def gesture(self, body_id: str, code: int, t: float) -> None:
        """A ``hri_msgs/Gesture`` of a body arrived at ``t``."""
        self.gestures[body_id] = (t, code)

    def persons(self, ids: list[str]) -> None:
        """The tracked persons: the others' body and voice matches are forgotten."""
        for matches in (self.person_body, self.person_voice):
            for pid in [p for p in matches if p not in ids]:
                del matches[pid]

    def _angle(self, point: np.ndarray) -> float:
        return math.degrees(math.atan2(point[1], point[0]))

    def _talkers(self, positions: Mapping[str, np.ndarray]) -> dict[str, str]:
        """Body id -> the speaking voice given to it."""
        speaking = [v for v in self.voices if self.speaking.get(v)]
        out: dict[str, str] = {}
        matched = set()
        for pid, body in self.person_body.items():
            voice = self.person_voice.get(pid)
            if voice in speaking and body in positions:
                out[body] = voice
            if voice is not None:
                matched.add(voice)
        robot = self.config.ros4hri.robot_frame
        angles = {body: self._angle(p) for body, p in positions.items()}
        for voice in speaking:
            where = self.tf.position(robot, f"voice_{voice}") if voice not in matched else None
            nearest = None if where is None else self._nearest(self._angle(where), angles)
            if nearest is not None:
                out.setdefault(nearest, voice)
        return out

    def frame(self, t: float, bodies: list[str]) -> PerceivedFrame:
        """The tracked bodies as Percepts at ``t`` (a body whose frame is not in TF yet is left out)."""
        began = time.perf_counter()
        settings = self.config.ros4hri
        positions = {}
        for body in bodies:
            where = self.tf.position(settings.robot_frame, f"body_{body}")
            if where is not None:
                positions[body] = where
        talkers = self._talkers(positions)
        percepts = []
        for body, where in positions.items():
            sources = [f"ros4hri:{TF} body_{body}"]
            when, code = self.gestures.get(body, (-math.inf, 0))
            shown = code if t - when <= settings.gesture_hold_s else 0
            if shown in (WAVING, ARMS_CROSSED):
                sources.append(f"ros4hri:{body_topic(body)} {'WAVING' if shown == WAVING else 'ARMS_CROSSED'}")
            if body in talkers:
                sources.append(f"ros4hri:{voice_topic(talkers[body])}")
            percepts.append(
                Percept.located(
                    body,
                    float(where[0]),
                    float(where[1]),
                    self.config.actions.near_max_m,
                    talking=body in talkers,
                    waving=shown == WAVING,
                    arms_crossed=shown == ARMS_CROSSED,
                    evidence_from=tuple(sources),
                )
            )
        return PerceivedFrame(t, percepts, cost_s=time.perf_counter() - began, source_t=t)


__all__ = [
    "ARMS_CROSSED",
    "BODIES",
    "HriPeople",
    "PERSONS",
    "TF",
    "TF_STATIC",
    "TOPIC_TYPES",
    "TfTree",
    "VOICES",
    "WAVING",
    "body_topic",
    "field",
    "ids_list",
    "person_topics",
    "voice_topic",
]
