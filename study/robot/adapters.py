"""Perception a lab already has, as frame sources of the live loop: NAOqi's own, and ROS4HRI's over rosbridge.

Each adapter meets the contract of :class:`study.robot.tracks.TrackSource` (``start``, ``poll``,
``close``, a context manager, ``source``, ``line``) and keeps the Percepts behind the last polled
frame, with their evidence, in ``perceived``. Events arrive on the connection's threads; each frame
of people is kept as the newest, and :meth:`PerceptSource.poll` hands the loop the newest since its
previous poll and counts the older ones it skipped, as a live track stream does. A connection that
fails or drops is one :class:`~study.robot.naoqi.RobotError` line naming the address.

What the values mean is the perception library's: :mod:`study.perception.naoqi` (NAOqi's documented
layouts) and :mod:`study.perception.ros4hri` (REP-155's topics and messages).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from study.errors import StudyError
from study.perception import naoqi as nq
from study.perception.chain import PerceivedFrame
from study.perception.config import PerceptionConfig
from study.robot.naoqi import RobotError, _reason, open_services, robot_url
from study.robot.tracks import Poll, TrackedPerson, TrackFrame

log = logging.getLogger("study")

SUBSCRIBER = "study"
"""The name the adapters subscribe to NAOqi's extractors under."""


class PerceptSource:
    """The newest frame of people since the loop's last poll, from events on other threads.

    Attributes
    ----------
    source : str
        The adapter's name (``naoqi``, ``ros4hri``).
    address : str
        Where it connects, for its error lines.
    line : int
        Frames received.
    events : int
        Messages handled (frames, waves, sounds ...), bad ones included.
    perceived : PerceivedFrame or None
        The Percepts behind the last polled frame.
    """

    source = "perception"

    def __init__(self, address: str) -> None:
        self.address = address
        self.line = self.events = 0
        self.perceived: PerceivedFrame | None = None
        self._lock = threading.Lock()
        self._newest: tuple[TrackFrame, PerceivedFrame, float] | None = None
        self._taken = 0
        self._oldest = math.nan
        self._error: StudyError | None = None
        self._ended = False
        self._start_s = 0.0
        self._clock: Callable[[], float] = time.perf_counter

    def start(self, start_s: float, period_s: float, clock=time.perf_counter) -> None:
        """Start the clock at ``start_s`` (the loop's) and the subscriptions."""
        self._start_s, self._clock = start_s, clock
        self._subscribe()

    def _subscribe(self) -> None:
        raise NotImplementedError

    def now(self) -> float:
        """Seconds since :meth:`start`: the frames' ``t``."""
        return max(self._clock() - self._start_s, 0.0)

    def publish(self, perceived: PerceivedFrame) -> None:
        """Keep a frame of Percepts as the newest (any thread)."""
        people = [TrackedPerson.model_validate(p.track_record()) for p in perceived.percepts]
        frame = TrackFrame(t=round(perceived.t, 4), people=people)
        with self._lock:
            now = self._clock()
            if self.line == self._taken:
                self._oldest = now  # the first frame since the loop's last poll
            self._newest = (frame, perceived, now)
            self.line += 1

    def handled(self) -> None:
        """Count one message handled (any thread)."""
        with self._lock:
            self.events += 1

    def fail(self, message: str) -> None:
        """Keep the first error of a callback for the loop's thread (one line naming the address)."""
        with self._lock:
            if self._error is None:
                self._error = RobotError(f"{self.address}: {message}")

    def _check(self) -> None:
        """Raise when the connection is gone (the adapter's own test)."""

    def poll(self, now_s: float) -> Poll:
        """The newest frame since the previous poll, the older ones counted as dropped.

        Raises
        ------
        RobotError
            The connection dropped, or a value arrived that is not in its documented layout.
        """
        self._check()
        with self._lock:
            if self._error is not None:
                raise self._error
            if self._newest is None or self.line == self._taken:
                return Poll(None, ended=self._ended)
            frame, perceived, arrived = self._newest
            dropped = self.line - self._taken - 1
            self._taken = self.line
            self.perceived = perceived
            return Poll(frame, arrived, dropped, self._ended, self._oldest if dropped else math.nan)

    def close(self) -> None:
        """End the subscriptions and the connection."""

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class NaoqiPerception(PerceptSource):
    """NAOqi's ALPeoplePerception, ALWavingDetection and ALSoundLocalization over LibQi.

    Parameters
    ----------
    address : str
        The robot, ``tcp://HOST:9559`` (a bare host gets ``tcp://`` and port 9559).
    config : PerceptionConfig
        ``naoqi`` (period, holds, the sound's confidence), ``sound`` (talker), ``actions.near_max_m``.
    connect_s : float
        How long to wait for the robot.

    Notes
    -----
    Connects when made (:class:`~study.robot.naoqi.RobotError` if the robot is unreachable or has no
    ALMemory or ALPeoplePerception; waving and sound are used when their services are there). From
    :meth:`start` it subscribes to the extractors under :data:`SUBSCRIBER` and connects to the ALMemory
    events: each ``PeopleDetected`` is one frame (its people's ``PositionInRobotFrame`` and
    ``IsFaceDetected`` read with ``ALMemory.getListData``), a ``VisiblePeopleList`` of nobody an empty one.
    :meth:`close` unsubscribes.
    """

    source = "naoqi"

    EVENTS = (nq.PEOPLE_DETECTED, nq.VISIBLE_PEOPLE, *nq.WAVE_EVENTS, nq.WAVING, nq.SOUND_LOCATED)

    def __init__(self, address: str, config: PerceptionConfig, connect_s: float = 5.0) -> None:
        super().__init__(robot_url(address))
        self.config = config
        self.people = nq.NaoqiPeople(config)
        self._session, self._services = open_services(
            self.address, ("ALMemory", "ALPeoplePerception"), connect_s, ("ALWavingDetection", "ALSoundLocalization")
        )
        # LibQi's proxies: ALMemory subscribers and their signal links, to disconnect on close.
        self._links: list[tuple[Any, int]] = []
        self._subscribed: list[str] = []

    def _subscribe(self) -> None:
        period = self.config.naoqi.period_ms
        try:
            for name in ("ALPeoplePerception", "ALWavingDetection", "ALSoundLocalization"):
                if name in self._services:
                    self._services[name].subscribe(SUBSCRIBER, period, 0.0)
                    self._subscribed.append(name)
            memory = self._services["ALMemory"]
            for event in self.EVENTS:
                subscriber = memory.subscriber(event)
                self._links.append((subscriber, subscriber.signal.connect(self._handler(event))))
        except RuntimeError as error:
            raise RobotError(f"{self.address}: could not subscribe to NAOqi's perception ({_reason(error)})") from None

    def _handler(self, event: str) -> Callable[[object], None]:
        def handle(value: object) -> None:
            try:
                self._on(event, value)
            except StudyError as error:
                self.fail(str(error))
            except RuntimeError as error:  # a getListData on a connection going away
                self.fail(f"ALMemory failed: {_reason(error)}")
            finally:
                self.handled()

        return handle

    def _on(self, event: str, value: object) -> None:
        t = self.now()
        if event == nq.PEOPLE_DETECTED:
            _, ids = nq.people_detected(value, event)
            self.publish(self.people.frame(t, *self._heads(ids)))
        elif event == nq.VISIBLE_PEOPLE:
            if isinstance(value, list | tuple) and not value:
                self.publish(self.people.frame(t, {}))
        elif event in nq.WAVE_EVENTS:
            self.people.wave(str(value), t, event)
        elif event == nq.WAVING:
            self.people.clusters(t)
        elif event == nq.SOUND_LOCATED:
            self.people.sound(nq.sound_located(value, event), t)

    def _heads(self, ids: list[str]) -> tuple[dict[str, tuple[float, float, float]], dict[str, bool]]:
        """The people's head positions and whether their faces are seen; one gone meanwhile is left out."""
        keys = [nq.person_key(pid, name) for pid in ids for name in ("PositionInRobotFrame", "IsFaceDetected")]
        values = list(self._services["ALMemory"].getListData(keys)) if keys else []
        heads, faces = {}, {}
        for k, pid in enumerate(ids):
            position, face = values[2 * k], values[2 * k + 1]
            if position in (None, []):
                continue  # left the population since the event
            heads[pid] = nq.head_position(position, keys[2 * k])
            faces[pid] = bool(face)
        return heads, faces

    def _check(self) -> None:
        if self._session is None or not self._session.isConnected():
            raise RobotError(f"{self.address}: the connection to the robot's perception was lost")

    def close(self) -> None:
        for subscriber, link in self._links:
            try:
                subscriber.signal.disconnect(link)
            except RuntimeError:
                pass
        self._links = []
        for name in self._subscribed:
            try:
                self._services[name].unsubscribe(SUBSCRIBER)
            except RuntimeError as error:
                log.info("robot: %s: %s.unsubscribe failed (%s)", self.address, name, _reason(error))
        self._subscribed = []
        if self._session is not None:
            self._session.close()
            self._session = None


__all__ = ["NaoqiPerception", "PerceptSource", "SUBSCRIBER"]
