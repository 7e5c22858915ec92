"""NAOqi's own perception: what ALPeoplePerception, ALWavingDetection and ALSoundLocalization publish -> Percepts.

The values, as NAOqi 2.8's documentation lays them out (doc.aldebaran.com/2-8/naoqi/,
``peopleperception/alpeopleperception-api.html``, ``peopleperception/alwavingdetection-api.html``,
``audio/alsoundlocalization.html``):

* ``PeoplePerception/PeopleDetected`` (event): ``[TimeStamp, [PersonData_1, ...], CameraPose_InTorsoFrame,
  CameraPose_InRobotFrame, Camera_Id]``, ``TimeStamp = [seconds, microseconds]``,
  ``PersonData = [Id, DistanceToCamera, PitchAngleInImage, YawAngleInImage]``;
* ``PeoplePerception/VisiblePeopleList`` (event, raised when it changes): the ids of the people seen now
  (``PeopleList`` also holds those not seen for up to ``TimeBeforePersonDisappears``, 10 s);
* ``PeoplePerception/Person/<ID>/PositionInRobotFrame`` (key): ``[x, y, z]``, the person's head in
  FRAME_ROBOT (on the floor between the robot's feet, x forward, y left, z up, metres);
  ``.../IsFaceDetected``: whether their face is seen;
* ``WavingDetection/PersonWaving`` and ``PersonWavingCenter``, ``PersonWavingLeft``,
  ``PersonWavingRight`` (events): the id of the person waving (the last three say where the wave is,
  beside the person); ``WavingDetection/Waving``: ``[TimeStamp, [ClusterInfo, ...]]``, clusters of
  waving pixels that name nobody;
* ``ALSoundLocalization/SoundLocated`` (event): ``[[time(sec), time(usec)], [azimuth(rad), elevation(rad),
  confidence, energy], [Head Position[6D]] in FRAME_TORSO, [Head Position[6D]] in FRAME_ROBOT]``, the
  angles relative to the head (NAOqi 2.4 and earlier: no energy, and the FRAME_ROBOT pose may be
  missing). A Position6D is ``[x, y, z, wx, wy, wz]``.

:class:`NaoqiPeople` keeps the waves and the sounds as they come and turns each frame of people
into :class:`~study.perception.actions.Percept` s: angle and floor distance from the robot-frame head
position, waving for ``robot.perception.sensors.naoqi.wave_hold_s`` after a ``PersonWaving`` naming the person,
talking when a confident sound comes from within ``sound.max_talker_angle_deg`` of them, with the
bodies chain's hysteresis (:class:`~study.perception.sound.TalkerTracker`). NAOqi reports no skeleton:
pointing, crossed arms and walking stay off. The connection itself is
:class:`study.robot.adapters.NaoqiPerception`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass

from study.errors import DataError
from study.perception.actions import Percept
from study.perception.chain import PerceivedFrame
from study.perception.config import PerceptionConfig
from study.perception.sound import TalkerTracker

PEOPLE_DETECTED = "PeoplePerception/PeopleDetected"
VISIBLE_PEOPLE = "PeoplePerception/VisiblePeopleList"
WAVE_EVENTS = (
    "WavingDetection/PersonWaving",
    "WavingDetection/PersonWavingCenter",
    "WavingDetection/PersonWavingLeft",
    "WavingDetection/PersonWavingRight",
)
"""The waving events that name a person."""
WAVING = "WavingDetection/Waving"
SOUND_LOCATED = "ALSoundLocalization/SoundLocated"


def person_key(person_id: str, name: str) -> str:
    """The ALMemory key of one person's value (``PositionInRobotFrame``, ``IsFaceDetected``)."""
    return f"PeoplePerception/Person/{person_id}/{name}"


def _numbers(value: object, count: int, where: str, what: str) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) < count:
        raise DataError(f"{where}: expected {what}, got {value!r}")
    try:
        numbers = [float(x) for x in value]
    except (TypeError, ValueError):
        raise DataError(f"{where}: expected {what}, got {value!r}") from None
    if not all(math.isfinite(x) for x in numbers):
        raise DataError(f"{where}: expected finite numbers in {what}, got {value!r}")
    return numbers


def _stamp(value: object, where: str) -> float:
    seconds, micro = _numbers(value, 2, where, "a time stamp [seconds, microseconds]")[:2]
    return seconds + micro * 1e-6


def people_detected(value: object, where: str = PEOPLE_DETECTED) -> tuple[float, list[str]]:
    """The time stamp and the person ids of a ``PeopleDetected`` value (``[]``: nobody).

    Examples
    --------
    >>> pose = [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
    >>> people_detected([[12, 500000], [[7, 1.9, 0.1, 0.2], [9, 2.5, 0.0, -0.3]], pose, pose, 0])
    (12.5, ['7', '9'])
    >>> people_detected([[12, 0], "x"])
    Traceback (most recent call last):
    ...
    study.errors.DataError: PeoplePerception/PeopleDetected: expected [TimeStamp, [PersonData...]], got [[12, 0], 'x']
    """
    if value in ([], None):
        return math.nan, []
    if not isinstance(value, list | tuple) or len(value) < 2 or not isinstance(value[1], list | tuple):
        raise DataError(f"{where}: expected [TimeStamp, [PersonData...]], got {value!r}")
    ids = []
    for person in value[1]:
        if not isinstance(person, list | tuple) or not person:
            raise DataError(f"{where}: expected PersonData [Id, DistanceToCamera, Pitch, Yaw], got {person!r}")
        ids.append(str(person[0]))
    return _stamp(value[0], where), ids


@dataclass(frozen=True)
class SoundLocated:
    """One ``ALSoundLocalization/SoundLocated`` value."""

    t: float
    """The robot's time stamp, seconds."""
    azimuth_deg: float
    """Relative to the head, positive to its left."""
    elevation_deg: float
    confidence: float
    energy: float
    """NaN when NAOqi gives none (2.4 and earlier)."""
    head: tuple[float, ...]
    """The head's Position6D, in FRAME_ROBOT when given, else in FRAME_TORSO."""

    @property
    def direction_deg(self) -> float:
        """The sound's direction in the robot's frame: the azimuth turned by the head's yaw (``wz``)."""
        return (self.azimuth_deg + math.degrees(self.head[5]) + 180.0) % 360.0 - 180.0

    def angle_from_head_deg(self, position: tuple[float, float, float]) -> float:
        """A point's direction as seen from the head (where the microphones are), robot frame."""
        return math.degrees(math.atan2(position[1] - self.head[1], position[0] - self.head[0]))


def sound_located(value: object, where: str = SOUND_LOCATED) -> SoundLocated:
    """A ``SoundLocated`` value (see the module notes for the layout).

    Examples
    --------
    >>> head = [0.0, 0.0, 0.45, 0.0, 0.0, math.radians(10.0)]
    >>> sound = sound_located([[3, 250000], [math.radians(20.0), 0.1, 0.8, 0.02], head, head])
    >>> sound.t, round(sound.direction_deg, 6), sound.confidence
    (3.25, 30.0, 0.8)
    """
    if not isinstance(value, list | tuple) or len(value) < 3:
        raise DataError(f"{where}: expected [[sec, usec], [azimuth, elevation, confidence, energy], head6D, ...]")
    angles = _numbers(value[1], 3, where, "[azimuth, elevation, confidence, energy]")
    head = _numbers(value[3] if len(value) > 3 and value[3] else value[2], 6, where, "a head Position6D")
    return SoundLocated(
        _stamp(value[0], where),
        math.degrees(angles[0]),
        math.degrees(angles[1]),
        angles[2],
        angles[3] if len(angles) > 3 else math.nan,
        tuple(head[:6]),
    )


def head_position(value: object, where: str) -> tuple[float, float, float]:
    """A ``PositionInRobotFrame`` value: the head's ``(x, y, z)``."""
    x, y, z = _numbers(value, 3, where, "[x, y, z] (metres, FRAME_ROBOT)")[:3]
    return x, y, z


class NaoqiPeople:
    """NAOqi's events, as they come, into frames of Percepts.

    Parameters
    ----------
    config : PerceptionConfig
        ``naoqi`` (the holds and the sound's confidence), ``sound`` (the talker's angle and
        hysteresis), ``actions.near_max_m``.

    Examples
    --------
    >>> people = NaoqiPeople(PerceptionConfig())
    >>> people.wave("7", 1.0, "WavingDetection/PersonWaving")
    >>> frame = people.frame(1.2, {"7": (1.5, 1.5, 1.6), "9": (2.0, -0.5, 1.7)})
    >>> [(p.id, round(p.angle_deg), round(p.distance_m, 2), p.waving) for p in frame.percepts]
    [('7', 45, 2.12, True), ('9', -14, 2.06, False)]
    >>> [p.waving for p in people.frame(2.5, {"7": (1.5, 1.5, 1.6)}).percepts]  # 1.5 s after the wave
    [False]
    """

    def __init__(self, config: PerceptionConfig) -> None:
        self.config = config
        self.talkers = TalkerTracker(config.sound)
        self._waves: dict[str, tuple[float, str]] = {}
        self._sound: tuple[float, SoundLocated] | None = None
        self._clusters_t = -math.inf

    def wave(self, person_id: str, t: float, event: str) -> None:
        """A waving event naming ``person_id`` arrived at ``t`` (the loop's clock)."""
        self._waves[str(person_id)] = (t, event)

    def clusters(self, t: float) -> None:
        """A ``WavingDetection/Waving`` (clusters of waving pixels, nobody named) arrived at ``t``."""
        self._clusters_t = t

    def sound(self, located: SoundLocated, t: float) -> None:
        """A located sound arrived at ``t``; it counts when confident enough."""
        if located.confidence >= self.config.naoqi.min_sound_confidence:
            self._sound = (t, located)

    def frame(
        self, t: float, heads: Mapping[str, tuple[float, float, float]], faces: Mapping[str, bool] | None = None
    ) -> PerceivedFrame:
        """The people of one frame (id -> head position, FRAME_ROBOT) as Percepts, at ``t``."""
        began = time.perf_counter()
        settings = self.config.naoqi
        faces = faces or {}
        heard = self._sound[1] if self._sound is not None and t - self._sound[0] <= settings.sound_hold_s else None
        if heard is not None:
            angles = {pid: heard.angle_from_head_deg(head) for pid, head in heads.items()}
            talking = self.talkers.update(heard.direction_deg, angles)
        else:
            talking = self.talkers.update(None, {pid: 0.0 for pid in heads})
        for pid in [pid for pid, (when, _) in self._waves.items() if t - when > settings.wave_hold_s]:
            del self._waves[pid]
        clusters = t - self._clusters_t <= settings.wave_hold_s
        percepts = []
        for pid, (x, y, _) in heads.items():
            wave = self._waves.get(pid)
            said = [
                (person_key(pid, "PositionInRobotFrame"), True),
                (person_key(pid, "IsFaceDetected"), bool(faces.get(pid))),
                (wave[1] if wave else "", wave is not None),
                (WAVING, wave is not None and clusters),
                (SOUND_LOCATED, pid in talking),
            ]
            percepts.append(
                Percept.located(
                    pid,
                    x,
                    y,
                    self.config.actions.near_max_m,
                    talking=pid in talking,
                    waving=wave is not None,
                    evidence_from=tuple(f"naoqi:{key}" for key, shown in said if shown),
                )
            )
        direction = None if heard is None else heard.direction_deg
        return PerceivedFrame(t, percepts, direction, time.perf_counter() - began, source_t=t)


__all__ = [
    "NaoqiPeople",
    "PEOPLE_DETECTED",
    "SOUND_LOCATED",
    "SoundLocated",
    "VISIBLE_PEOPLE",
    "WAVE_EVENTS",
    "WAVING",
    "head_position",
    "people_detected",
    "person_key",
    "sound_located",
]
