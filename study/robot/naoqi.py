"""A real Nao's head over NAOqi, and head trajectories in the shape ALMotion.angleInterpolation takes.

:class:`NaoqiHead` connects to a robot with LibQi (the ``qi`` package, the ``robot`` extra),
runs the pre-flight before any motion and undoes it on exit, whatever the exit (see its
notes); ``study robot live`` and ``study robot play`` drive the head through it.
:func:`angle_interpolation` and :func:`write_trajectory` write the robot stage's
trajectories; :func:`read_trajectory` reads one back, checked, for ``study robot play``.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from study._address import service_url
from study.errors import DataError, StudyError
from study.robot.scene import HEAD_JOINTS, HeadLimits

log = logging.getLogger("study")

SERVICES = ("ALMotion", "ALAutonomousLife", "ALBasicAwareness")
"""The NAOqi services the pre-flight and the head commands need."""

START_SPEED = 0.1
"""Fraction of the head's maximum speed for the slow move to the start pose."""

START_RAD = (0.0, 0.0)
"""The head's start pose (straight ahead), where trajectories and the live loop begin."""

DECIMALS = 5
"""Angles are written to 1e-5 rad (0.0006 deg), times to 0.1 ms."""


class Trajectory(TypedDict):
    """A head trajectory: the arguments of ``ALMotion.angleInterpolation``, by name, as the JSON file holds them.

    Attributes
    ----------
    names : list of str
        The joints, :data:`~study.robot.scene.HEAD_JOINTS`.
    angleLists : list of list of float
        Per joint, the angle at each key (radians).
    timeLists : list of list of float
        Per joint, the key times (seconds from the call; the same for both joints).
    isAbsolute : bool
        True: the angles are absolute, not relative to the current pose.
    """

    names: list[str]
    angleLists: list[list[float]]
    timeLists: list[list[float]]
    isAbsolute: bool


def angle_interpolation(times_s: np.ndarray, angles_rad: np.ndarray, limits: HeadLimits) -> Trajectory:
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
    Trajectory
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


def write_trajectory(path: Path, trajectory: Trajectory) -> None:
    """Write a trajectory from :func:`angle_interpolation` as JSON."""
    Path(path).write_text(json.dumps(trajectory, separators=(",", ":")) + "\n", encoding="utf-8")


def read_trajectory(path: Path, limits: HeadLimits) -> Trajectory:
    """A trajectory file of the robot stage, checked and clipped into the joint limits.

    Raises
    ------
    DataError
        One line naming ``path``: not JSON, other joints, lists of unequal length, key times
        not positive and increasing.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: no such trajectory file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: not a trajectory (not JSON: {error})") from None
    if not isinstance(data, dict) or set(data) != {"names", "angleLists", "timeLists", "isAbsolute"}:
        raise DataError(f"{path}: not a trajectory (expected names, angleLists, timeLists, isAbsolute)")
    if data["names"] != list(HEAD_JOINTS) or data["isAbsolute"] is not True:
        raise DataError(f"{path}: expected absolute angles of {list(HEAD_JOINTS)}, got {data['names']}")
    try:
        angles = np.array(data["angleLists"], dtype=float).T
        times = np.array(data["timeLists"], dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{path}: angleLists and timeLists must be equal-length lists of numbers per joint") from None
    if times.ndim != 2 or times.shape[0] != len(HEAD_JOINTS) or angles.shape != (times.shape[1], len(HEAD_JOINTS)):
        raise DataError(f"{path}: angleLists and timeLists must be equal-length lists of numbers per joint")
    if not np.all(times == times[0]):
        raise DataError(f"{path}: both joints must have the same key times")
    if not np.isfinite(angles).all():
        raise DataError(f"{path}: angles must be finite numbers")
    try:
        return angle_interpolation(times[0], angles, limits)
    except ValueError as error:
        raise DataError(f"{path}: {error}") from None


@dataclass(frozen=True)
class UndoStep:
    """How to undo one step of the pre-flight: a NAOqi call that puts back what it changed.

    Attributes
    ----------
    what : str
        What the call restores, for the log (``head stiffness restored``).
    missed : str
        The same when it could not be done (``head stiffness left at 1``).
    service, method : str
        The call (``ALMotion``, ``setStiffnesses``).
    args : tuple
        Its arguments: the values read before the pre-flight changed them.
    """

    what: str
    missed: str
    service: str
    method: str
    args: tuple[object, ...]


class RobotError(StudyError):
    """The robot is unreachable, lacks a service, or the connection was lost (one line)."""


def _qi():
    try:
        import qi  # LibQi, the optional robot extra: only the commands that talk to a Nao need it
    except ImportError:
        raise StudyError("the robot commands need LibQi: pip install 'study[robot]' (the qi package)") from None
    # LibQi logs every connection on stderr; the command prints its own lines.
    qi.logging.setLevel(qi.logging.ERROR)
    return qi


NAOQI_PORT = 9559
"""NAOqi's port, for an address that names none."""


def robot_url(text: str) -> str:
    """The NAOqi URL ``tcp://HOST:PORT`` of ``--robot`` (a bare host gets ``tcp://`` and port 9559).

    Checked when a command starts, before anything else runs: a bad port would
    otherwise surface from LibQi only once the predictor is loaded.

    Raises
    ------
    RobotError
        ``--robot <text>: expected ...``: another scheme than tcp or tcps, no host, or a port outside 1-65535.

    Examples
    --------
    >>> robot_url("nao.local"), robot_url("10.0.0.7:9600")
    ('tcp://nao.local:9559', 'tcp://10.0.0.7:9600')
    """
    try:
        return service_url(text, NAOQI_PORT, ("tcp", "tcps"))[0]
    except ValueError as error:
        raise RobotError(f"--robot {text}: {error}") from None


def open_services(url: str, names, timeout_s: float, optional=()) -> tuple[Any, dict[str, Any]]:
    """A LibQi session to ``url`` and proxies of the NAOqi services ``names`` (and of those of ``optional`` it has).

    Raises
    ------
    RobotError
        ``<url>: the robot is not reachable (...)`` within ``timeout_s``, or ``<url>: the robot has no
        NAOqi service <name> ...`` for a service of ``names`` it lacks (one missing from ``optional`` is left out).
    """
    qi = _qi()
    session = qi.Session()
    future = session.connect(url, _async=True)
    if not future.wait(int(timeout_s * 1000)) == qi.FutureState.FinishedWithValue:
        reason = future.error() if future.isFinished() and future.hasError() else f"no answer in {timeout_s:g} s"
        session.close()
        raise RobotError(f"{url}: the robot is not reachable ({_reason(reason)})")
    services = {}
    for name in (*names, *optional):
        try:
            services[name] = session.service(name)
        except RuntimeError:
            if name in optional:
                continue
            session.close()
            raise RobotError(f"{url}: the robot has no NAOqi service {name} (is NAOqi fully started?)") from None
    return session, services


class NaoqiHead:
    """A Nao's head over NAOqi, with the pre-flight and its undo.

    Parameters
    ----------
    url : str
        ``tcp://HOST:9559`` (a bare host gets ``tcp://`` and port 9559).
    limits : HeadLimits
        Commands are clipped into the joint ranges; speed fractions into (0, 1].
    start_rad : sequence of float
        The head's start pose, reached slowly at the end of the pre-flight.
    reconnect_s : float
        After a lost connection, how long :meth:`restore` tries to reconnect to undo the pre-flight.
    safe_rad : sequence of float, optional
        Where the head goes after a fault, before the undo (default: the start pose).

    Notes
    -----
    The pre-flight (:meth:`preflight`), in this order: ``ALAutonomousLife`` disabled,
    ``ALBasicAwareness`` stopped (``setEnabled(False)``, NAOqi 2.5 and later), breathing off for
    the head, head stiffness 1, the head moved at :data:`START_SPEED` to the start pose. Each
    step records how to undo it; :meth:`restore` undoes them in reverse order (stiffness,
    breathing, awareness, life state as they were), over a new connection if the old one was
    lost. Used as a context manager it restores on any exit: the end, Ctrl-C, an error; after
    Ctrl-C or an error the head first goes to the safe pose. A failed undo's line says what
    was done and, naming each, what was not ("head stiffness left at 1 (was 0, 0)").
    """

    def __init__(
        self,
        url: str,
        limits: HeadLimits,
        start_rad=START_RAD,
        reconnect_s: float = 5.0,
        connect_s: float = 5.0,
        safe_rad=None,
    ) -> None:
        self.url = robot_url(url)
        self.limits = limits
        self.start_rad = np.clip(np.asarray(start_rad, dtype=float), limits.lower_rad, limits.upper_rad)
        safe = self.start_rad if safe_rad is None else np.asarray(safe_rad, dtype=float)
        self.safe_rad = np.clip(safe, limits.lower_rad, limits.upper_rad)
        self.reconnect_s = reconnect_s
        self.connect_s = connect_s
        self.undo: list[UndoStep] = []
        self.reconnected = False
        self.connection_lost = False
        self._session = None
        # LibQi's service proxies: objects whose methods NAOqi names at run time (qi has no types).
        self._services: dict[str, Any] = {}

    # -- connection -------------------------------------------------------------------------

    def connect(self) -> None:
        """Connect and find the services; :class:`RobotError` (one line) if unreachable or one is missing."""
        self._session, self._services = self._open(self.connect_s)

    def _open(self, timeout_s: float):
        return open_services(self.url, SERVICES, timeout_s)

    def close(self) -> None:
        """Close the connection (without undoing anything)."""
        if self._session is not None:
            self._session.close()
            self._session = None

    def _call(self, service: str, method: str, *args):
        try:
            return getattr(self._services[service], method)(*args)
        except RuntimeError as error:
            if self._lost(error):
                self.connection_lost = True
                raise RobotError(f"{self.url}: the connection to the robot was lost ({_reason(error)})") from None
            raise RobotError(f"{self.url}: {service}.{method} failed: {_reason(error)}") from None

    def _lost(self, error: object) -> bool:
        """Whether a failed call means the connection is gone (NAOqi stopping removes its services first)."""
        if self._session is None or not self._session.isConnected():
            return True
        text = str(error).lower()
        return any(sign in text for sign in ("not connected", "service removed", "disconnected", "session closed"))

    # -- pre-flight and undo ----------------------------------------------------------------

    def preflight(self) -> None:
        """Prepare the robot for head motion, recording how to undo each step (see the class notes)."""
        state = self._call("ALAutonomousLife", "getState")
        if state != "disabled":
            self._call("ALAutonomousLife", "setState", "disabled")
            self.undo.append(
                UndoStep(
                    f"autonomous life back to {state!r}",
                    f"autonomous life left disabled (was {state!r})",
                    "ALAutonomousLife",
                    "setState",
                    (state,),
                )
            )
        if self._call("ALBasicAwareness", "isEnabled"):
            self._call("ALBasicAwareness", "setEnabled", False)
            self.undo.append(
                UndoStep(
                    "basic awareness restarted",
                    "basic awareness left stopped",
                    "ALBasicAwareness",
                    "setEnabled",
                    (True,),
                )
            )
        breathing = bool(self._call("ALMotion", "getBreathEnabled", "Head"))
        self._call("ALMotion", "setBreathEnabled", "Head", False)
        self.undo.append(
            UndoStep(
                "head breathing restored",
                f"head breathing left off (was {'on' if breathing else 'off'})",
                "ALMotion",
                "setBreathEnabled",
                ("Head", breathing),
            )
        )
        stiffness = [float(x) for x in self._call("ALMotion", "getStiffnesses", "Head")]
        self._call("ALMotion", "setStiffnesses", "Head", 1.0)
        self.undo.append(
            UndoStep(
                "head stiffness restored",
                f"head stiffness left at 1 (was {', '.join(f'{x:g}' for x in stiffness)})",
                "ALMotion",
                "setStiffnesses",
                ("Head", stiffness),
            )
        )
        self._call(
            "ALMotion",
            "angleInterpolationWithSpeed",
            list(HEAD_JOINTS),
            [float(a) for a in self.start_rad],
            START_SPEED,
        )

    def restore(self, safe_pose: bool = False) -> tuple[list[str], list[str]]:
        """Undo the pre-flight, last step first; reconnects if the connection was lost.

        Parameters
        ----------
        safe_pose : bool
            First move the head to :attr:`safe_rad` at :data:`START_SPEED` and wait for it (after
            a fault: the head is not released wherever it was).

        Returns
        -------
        done, missed : list of str
            What was done, and what could not be (each with the reason), in order.
        """
        if not self.undo:
            return [], []
        # A lost connection can still look connected for a moment (NAOqi removes its services first),
        # so a call that failed as lost counts, and an undo step that fails as lost reconnects once.
        if self.connection_lost or self._session is None or not self._session.isConnected():
            self._reconnect()
        done: list[str] = []
        missed: list[str] = []
        retried = False
        steps = list(reversed(self.undo))
        if safe_pose:
            pose = [float(a) for a in self.safe_rad]
            steps.insert(
                0,
                UndoStep(
                    "sent the head to its safe pose",
                    "the head not sent to its safe pose",
                    "ALMotion",
                    "angleInterpolationWithSpeed",
                    (list(HEAD_JOINTS), pose, START_SPEED),
                ),
            )
        while steps:
            step = steps[0]
            if not self._services:
                missed.append(step.missed)
                steps.pop(0)
                continue
            try:
                getattr(self._services[step.service], step.method)(*step.args)
                log.info("robot: %s", step.what)
                done.append(step.what)
            except RuntimeError as error:
                if not retried and self._lost(error):
                    retried = True
                    self._reconnect()
                    continue
                missed.append(f"{step.missed} ({_reason(error)})")
            steps.pop(0)
        self.undo = []
        return done, missed

    def _reconnect(self) -> None:
        self.close()
        self._services = {}
        deadline = time.monotonic() + self.reconnect_s
        while True:
            try:
                self._session, self._services = self._open(min(1.0, max(self.reconnect_s, 0.1)))
                self.reconnected = True
                log.info("robot: reconnected to %s to undo the pre-flight", self.url)
                return
            except RobotError:
                if time.monotonic() >= deadline:
                    return
                time.sleep(0.2)

    def __enter__(self) -> NaoqiHead:
        self.connect()
        try:
            self.preflight()
        except BaseException as error:
            self._finish(error)
            raise
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self._finish(value)

    def _finish(self, error: BaseException | None) -> None:
        """Undo the pre-flight and close; say in the error's one line what was and was not done to the robot."""
        lost = self.connection_lost
        done, missed = self.restore(safe_pose=error is not None)
        self.close()
        note = None
        if missed:
            if not done:
                how = f"could not reconnect within {self.reconnect_s:g} s" if lost else "could not undo the pre-flight"
                note = f"{how}; not undone: {'; '.join(missed)}"
            else:
                again = "reconnected and " if self.reconnected else ""
                note = f"{again}{', '.join(done)}; not undone: {'; '.join(missed)}"
        elif self.reconnected:
            moved = "sent the head to its safe pose and " if error is not None else ""
            note = f"reconnected, {moved}undid the pre-flight"
        if note is None:
            return
        if error is None:
            raise RobotError(f"{self.url}: {note}")
        if isinstance(error, StudyError):
            raise type(error)(f"{error}; {note}") from None
        log.error("robot: %s: %s", self.url, note)

    # -- head commands ----------------------------------------------------------------------

    def set_head(self, angles_rad: np.ndarray, speed_fraction: float) -> None:
        """``ALMotion.setAngles`` for HeadYaw and HeadPitch, within the joint limits, non-blocking."""
        angles = np.clip(np.asarray(angles_rad, dtype=float), self.limits.lower_rad, self.limits.upper_rad)
        fraction = float(min(max(speed_fraction, 0.01), 1.0))
        self._call("ALMotion", "setAngles", list(HEAD_JOINTS), [float(a) for a in angles], fraction)

    def head_angles(self) -> np.ndarray:
        """The measured HeadYaw and HeadPitch (``ALMotion.getAngles`` with the sensors)."""
        return np.asarray(self._call("ALMotion", "getAngles", list(HEAD_JOINTS), True), dtype=float)

    def play(self, trajectory: Trajectory, poll: Callable[[], None] | None = None) -> None:
        """Play a trajectory with ``ALMotion.angleInterpolation`` on the robot's clock; returns when it ends.

        The call runs asynchronously so that Ctrl-C can stop it: the head's motion tasks are
        then killed (``killTasksUsingResources``) before the pre-flight is undone.
        """
        args = (trajectory["names"], trajectory["angleLists"], trajectory["timeLists"], trajectory["isAbsolute"])
        try:
            future = self._services["ALMotion"].angleInterpolation(*args, _async=True)
            while not future.isFinished():
                future.wait(50)
                if poll is not None:
                    poll()
        except KeyboardInterrupt:
            try:
                self._services["ALMotion"].killTasksUsingResources(list(HEAD_JOINTS))
            except RuntimeError:
                pass
            raise
        if future.hasError():
            if self._lost(future.error()):
                raise RobotError(f"{self.url}: the connection to the robot was lost ({_reason(future.error())})")
            raise RobotError(f"{self.url}: ALMotion.angleInterpolation failed: {_reason(future.error())}")


def _reason(error: object) -> str:
    text = " ".join(str(error).split())
    return text[:1].lower() + text[1:] if text else type(error).__name__


__all__ = [
    "NaoqiHead",
    "RobotError",
    "Trajectory",
    "angle_interpolation",
    "open_services",
    "read_trajectory",
    "robot_url",
    "write_trajectory",
]
