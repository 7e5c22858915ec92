"""The bodies stream: what a body tracker sees, one JSON line per sensor frame.

A line (documented in ``docs/perception.md``, "The bodies stream")::

    {"t": 0.033, "bodies": [{"id": 2, "joints": [[0.1, 0.2, 2.5], null, ...]}]}

``joints`` lists every joint of the sensor's joint set (:data:`study.perception.joints.JOINT_SETS`)
in its order, each ``[x, y, z]`` in metres in the sensor's own axes, or ``null`` when the joint
is not tracked. Sources: a file, ``-`` (standard input) or ``udp://HOST:PORT`` (one line per
datagram), as the person-track stream's. A bad line is one :class:`~study.errors.DataError`
naming the source and the line number.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, TextIO

import numpy as np
from pydantic import Field, model_validator
from scipy.spatial.transform import Rotation

from study._config import StrictModel, refuse_repeated
from study._stream import TrackerId, bind_udp, parse_json_record
from study.errors import DataError
from study.perception.config import SensorPose
from study.perception.joints import JointSet

Point = tuple[float, float, float]


class Body(StrictModel):
    """One tracked body in one sensor frame."""

    id: TrackerId = Field(description="The tracker's body id, kept while the body is tracked (a string or integer).")
    joints: list[Point | None] = Field(description="Every joint of the sensor's set, metres in its axes; null: lost.")


class BodyFrame(StrictModel):
    """One frame of the bodies stream."""

    t: Annotated[float, Field(ge=0)] = Field(description="The sensor's time stamp, seconds.")
    bodies: list[Body] = Field(default_factory=list, description="Every body tracked in this frame.")
    end: bool = Field(default=False, description="True: the stream ends here (for UDP).")

    @model_validator(mode="after")
    def _distinct(self) -> BodyFrame:
        refuse_repeated([body.id for body in self.bodies], "body id")
        return self

    def joints_array(self) -> np.ndarray:
        """The joints of every body, shape (bodies, joints, 3), NaN where a joint is lost."""
        if not self.bodies:
            return np.zeros((0, 0, 3))
        nan = (np.nan, np.nan, np.nan)
        return np.array([[nan if j is None else j for j in body.joints] for body in self.bodies], dtype=float)


def parse_body_line(text: str, source: str, number: int, joint_set: JointSet) -> BodyFrame | None:
    """One line of the bodies stream as a frame (None for a blank line).

    Raises
    ------
    DataError
        ``<source>, line <number>: <what is wrong>``, also when a body's joint count is not the sensor's.

    Examples
    --------
    >>> import json
    >>> from study.perception.joints import JOINT_SETS
    >>> kinect = JOINT_SETS["kinect_v2"]
    >>> line = json.dumps({"t": 0.5, "bodies": [{"id": 4, "joints": [[0, 1, 2]] * 25}]})
    >>> parse_body_line(line, "b.jsonl", 1, kinect).bodies[0].id
    '4'
    >>> parse_body_line('{"t": 1, "bodies": [{"id": 1, "joints": [[0, 1, 2]]}]}', "b.jsonl", 7, kinect)
    Traceback (most recent call last):
    ...
    study.errors.DataError: b.jsonl, line 7: body '1' has 1 joints, kinect_v2 reports 25
    """
    frame = parse_json_record(text, source, number, BodyFrame, "a JSON object with 't' and 'bodies'")
    if frame is None:
        return None
    for body in frame.bodies:
        if len(body.joints) != len(joint_set.joints):
            raise DataError(
                f"{source}, line {number}: body {body.id!r} has {len(body.joints)} joints, "
                f"{joint_set.name} reports {len(joint_set.joints)}"
            )
        if any(j is not None and not np.all(np.isfinite(j)) for j in body.joints):
            raise DataError(f"{source}, line {number}: body {body.id!r} has a joint that is not a finite number")
    return frame


class BodySource:
    """Frames from a file, standard input or UDP, one per call of :meth:`next_frame`.

    Parameters
    ----------
    source : str
        A file path, ``-`` for standard input, or ``udp://HOST:PORT``.
    joint_set : JointSet
        The sensor's joints, which every body must list.
    idle_s : float
        UDP only: the stream ends after this long without a datagram.
    stdin : text stream, optional
        Standard input (a test may pass another stream).
    """

    def __init__(self, source: str, joint_set: JointSet, idle_s: float = 5.0, stdin: TextIO | None = None) -> None:
        self.source = source
        self.joint_set = joint_set
        self.line = 0
        self._file: TextIO | None = None
        self._socket = bind_udp(source, "--bodies")
        if self._socket is not None:
            self._socket.settimeout(idle_s)
        elif source == "-":
            self._file = stdin if stdin is not None else sys.stdin
            self.source = "<stdin>"
        else:
            path = Path(source)
            if not path.is_file():
                raise DataError(f"{source}: no such bodies file")
            self._file = path.open(encoding="utf-8")

    @property
    def address(self) -> tuple[str, int] | None:
        """The UDP address listened on (its port when ``:0`` was asked), else None."""
        return self._socket.getsockname() if self._socket is not None else None

    def next_frame(self) -> BodyFrame | None:
        """The next frame (blocking), or None when the stream has ended (end of file, ``"end": true``, UDP idle)."""
        while True:
            if self._file is not None:
                text = self._file.readline()
                if not text:
                    return None
            else:
                assert self._socket is not None
                try:
                    text = self._socket.recv(65536).decode("utf-8", errors="replace")
                except TimeoutError:
                    return None
            self.line += 1
            frame = parse_body_line(text, self.source, self.line, self.joint_set)
            if frame is not None:
                return None if frame.end else frame

    def __iter__(self):
        while (frame := self.next_frame()) is not None:
            yield frame

    def close(self) -> None:
        """Close the file or socket (not standard input)."""
        if self._socket is not None:
            self._socket.close()
        if self._file is not None and self.source != "<stdin>":
            self._file.close()

    def __enter__(self) -> BodySource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def sensor_to_robot(pose: SensorPose, joint_set: JointSet) -> tuple[np.ndarray, np.ndarray]:
    """The rotation and translation that take a point in the sensor's axes into the robot's torso frame.

    Returns
    -------
    rotation : ndarray, shape (3, 3)
    translation : ndarray, shape (3,)
        ``p_robot = rotation @ p_sensor + translation``.

    Examples
    --------
    >>> from study.perception.joints import JOINT_SETS
    >>> pose = SensorPose(position_m=(0.0, 0.0, 0.3), yaw_deg=90.0)
    >>> rotation, translation = sensor_to_robot(pose, JOINT_SETS["kinect_v2"])
    >>> (rotation @ np.array([0.0, 0.0, 2.0]) + translation).round(6).tolist()  # 2 m out of a sensor facing left
    [0.0, 2.0, 0.3]
    """
    mount = Rotation.from_euler("ZYX", [pose.yaw_deg, pose.pitch_deg, pose.roll_deg], degrees=True).as_matrix()
    return mount @ joint_set.to_forward_left_up, np.asarray(pose.position_m, dtype=float)


def robot_to_sensor(pose: SensorPose, joint_set: JointSet) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`sensor_to_robot`: ``p_sensor = rotation @ p_robot + translation``."""
    rotation, translation = sensor_to_robot(pose, joint_set)
    return rotation.T, -rotation.T @ translation


__all__ = ["Body", "BodyFrame", "BodySource", "parse_body_line", "robot_to_sensor", "sensor_to_robot"]
