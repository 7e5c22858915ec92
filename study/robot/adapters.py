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

from study._address import Address, reachable, service_url
from study.errors import StudyError
from study.perception import naoqi as nq
from study.perception import ros4hri as hri
from study.perception.chain import PerceivedFrame
from study.perception.config import PerceptionConfig
from study.robot.naoqi import RobotError, _reason, open_services, robot_url
from study.robot.tracks import Poll, TrackedPerson, TrackFrame

log = logging.getLogger("study")

SUBSCRIBER = "study"
"""The name the adapters subscribe to NAOqi's extractors under."""

ROSBRIDGE_PORT = 9090
"""rosbridge_server's default WebSocket port, for an address that names none."""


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
    live = True
    """A live stream (the loop keeps real time with it), as :attr:`TrackSource.live`."""

    def __init__(self, address: str) -> None:
        self.address = address
        self.line = self.events = 0
        self.perceived: PerceivedFrame | None = None
        self._lock = threading.Lock()
        # The messages' handlers, one at a time: LibQi calls them on several threads at once.
        self._handling = threading.Lock()
        self._newest: tuple[TrackFrame, PerceivedFrame, float] | None = None
        self._last_s = -math.inf
        self._taken = 0
        self._oldest = math.nan
        self._error: StudyError | None = None
        self._ended = False
        self._start_s = self._period_s = 0.0
        self._clock: Callable[[], float] = time.perf_counter

    def start(self, start_s: float, period_s: float, clock=time.perf_counter) -> None:
        """Start the clock at ``start_s`` (the loop's) and the subscriptions."""
        self._start_s, self._period_s, self._clock = start_s, period_s, clock
        self._subscribe()

    def _subscribe(self) -> None:
        raise NotImplementedError

    def _on(self, name: str, value: object) -> None:
        raise NotImplementedError

    def _call_failed(self, name: str, error: RuntimeError) -> str:
        """What a callback's failed call back to the robot says (the adapter may know the connection went)."""
        return f"{name}: {_reason(error)}"

    def _handler(self, name: str) -> Callable[[object], None]:
        """A callback for the messages of one event or topic: a bad one is kept for :meth:`poll` to raise."""

        def handle(value: object) -> None:
            try:
                with self._handling:
                    self._on(name, value)
            except StudyError as error:
                self.fail(str(error))
            except RuntimeError as error:  # a call back to the robot on a connection going away
                self.fail(self._call_failed(name, error))
            finally:
                self.handled()

        return handle

    def now(self) -> float:
        """Seconds since :meth:`start`: the frames' ``t``."""
        return max(self._clock() - self._start_s, 0.0)

    def publish(self, perceived: PerceivedFrame) -> None:
        """Keep a frame of Percepts as the newest (any thread)."""
        people = [TrackedPerson.model_validate(p.track_record()) for p in perceived.percepts]
        frame = TrackFrame(t=round(perceived.t, 4), people=people)
        with self._lock:
            now = self._last_s = self._clock()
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

    def _check(self, now_s: float) -> None:
        """Raise when the connection is gone; publish what is due without an event (the adapter's own)."""

    def poll(self, now_s: float) -> Poll:
        """The newest frame since the previous poll, the older ones counted as dropped.

        Raises
        ------
        RobotError
            The connection dropped, or a value arrived that is not in its documented layout.
        """
        self._check(now_s)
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


LOST = "the connection to the robot's perception was lost"
"""What a NAOqi perception source says when the robot goes."""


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
    ``IsFaceDetected`` read with ``ALMemory.getListData``), a ``VisiblePeopleList`` of nobody an empty one,
    and while nobody is seen an empty frame comes each loop period.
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
        self._nobody = False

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

    def _on(self, event: str, value: object) -> None:
        t = self.now()
        if event == nq.PEOPLE_DETECTED:
            _, ids = nq.people_detected(value, event)
            self._nobody = False
            self.publish(self.people.frame(t, *self._heads(ids)))
        elif event == nq.VISIBLE_PEOPLE:
            if isinstance(value, list | tuple) and not value:
                self._nobody = True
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

    def _call_failed(self, name: str, error: RuntimeError) -> str:
        # A robot that drops while an event is handled fails that handler's getListData ("session
        # closed", or "socket is not connected" before the session itself notices): the same loss
        # _check reports, said the same way.
        gone = any(words in _reason(error) for words in ("session closed", "not connected"))
        if gone or self._session is None or not self._session.isConnected():
            return LOST
        return super()._call_failed(name, error)

    def _check(self, now_s: float) -> None:
        if self._session is None or not self._session.isConnected():
            raise RobotError(f"{self.address}: {LOST}")
        # NAOqi raises PeopleDetected only while it sees someone: with nobody seen, an empty frame each
        # period keeps the loop's watchdog for a perception that stopped while people were there.
        with self._handling:
            if self._nobody and self._clock() - self._last_s >= self._period_s:
                self.publish(self.people.frame(self.now(), {}))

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


def rosbridge_url(text: str) -> tuple[str, Address]:
    """The rosbridge URL ``ws://HOST:PORT`` of an address (a bare host gets ``ws://`` and port 9090), parsed.

    Raises
    ------
    RobotError
        ``--perception ros4hri <text>: expected ...``.
    """
    try:
        return service_url(text, ROSBRIDGE_PORT, ("ws", "wss"))
    except ValueError as error:
        raise RobotError(f"--perception ros4hri {text}: {error}") from None


def _roslibpy():
    try:
        import roslibpy  # the robot extra: only the ROS4HRI adapter needs it
    except ImportError:
        raise StudyError("the ROS4HRI adapter needs roslibpy: pip install 'study[robot]'") from None
    return roslibpy


class Ros4hriPerception(PerceptSource):
    """ROS4HRI's ``/humans`` topics and TF through a rosbridge, with ``roslibpy``.

    Parameters
    ----------
    address : str
        The rosbridge (``ws://HOST:9090``; a bare host gets ``ws://`` and port 9090).
    config : PerceptionConfig
        Reads ``ros4hri`` (the robot's frame, the gestures' hold), ``sound`` and ``actions.near_max_m``.
    connect_s : float
        The wait for the bridge.

    Notes
    -----
    Connects when made. From :meth:`start` it subscribes to ``/humans/bodies/tracked``,
    ``/humans/voices/tracked``, ``/humans/persons/tracked``, ``/tf`` and ``/tf_static``, and follows
    the ids they list: each tracked body's ``gesture``, each voice's ``is_speaking``, each person's
    ``body_id`` and ``voice_id`` (subscribed when the id appears, unsubscribed when it goes). Each
    ``/humans/bodies/tracked`` message is one frame (:class:`~study.perception.ros4hri.HriPeople`).
    """

    source = "ros4hri"

    def __init__(self, address: str, config: PerceptionConfig, connect_s: float = 5.0) -> None:
        url, where = rosbridge_url(address)
        super().__init__(url)
        self.config = config
        self.people = hri.HriPeople(config)
        roslibpy = _roslibpy()
        # Checked first: roslibpy would retry an unreachable bridge for ever behind its timeout.
        why = reachable(where, connect_s)
        if why is not None:
            raise RobotError(f"{url}: rosbridge is not reachable ({why})")
        # The asyncio transport: Twisted's reactor cannot be restarted once stopped, in one process.
        self._ros = roslibpy.Ros(where.host, where.port, is_secure=url.startswith("wss"), transport="asyncio")
        try:
            self._ros.run(timeout=connect_s)
        except Exception:  # roslibpy's RosTimeoutError, or the WebSocket handshake refused
            raise RobotError(f"{url}: rosbridge did not answer within {connect_s:g} s") from None
        # roslibpy's Topic objects, by topic name.
        self._topics: dict[str, Any] = {}

    def _lost(self, *_: object) -> None:
        self.fail("the connection to rosbridge was lost")

    def _subscribe(self) -> None:
        self._ros.on("close", self._lost)
        for topic, kind in hri.TOPIC_TYPES.items():
            self._listen(topic, kind)

    def _listen(self, topic: str, kind: str) -> None:
        if topic not in self._topics:
            subscription = _roslibpy().Topic(self._ros, topic, kind, reconnect_on_close=False)
            subscription.subscribe(self._handler(topic))
            self._topics[topic] = subscription

    def _follow(self, prefix: str, wanted: dict[str, str]) -> None:
        """Subscribe to the per-id topics of ``wanted``; unsubscribe those under ``prefix`` no longer wanted."""
        for topic in [t for t in self._topics if t.startswith(prefix) and t not in hri.TOPIC_TYPES]:
            if topic not in wanted:
                self._topics.pop(topic).unsubscribe()
        for topic, kind in wanted.items():
            self._listen(topic, kind)

    def _on(self, topic: str, msg: object) -> None:
        t = self.now()
        people = self.people
        parts = topic.split("/")  # "", "humans", "bodies", "<id>", "gesture"
        if topic == hri.BODIES:
            ids = hri.ids_list(msg, topic)
            self._follow("/humans/bodies/", {hri.body_topic(b): "hri_msgs/Gesture" for b in ids})
            self.publish(people.frame(t, ids))
        elif topic in (hri.TF, hri.TF_STATIC):
            people.tf.add(msg, topic)
        elif topic == hri.VOICES:
            people.voices = hri.ids_list(msg, topic)
            self._follow("/humans/voices/", {hri.voice_topic(v): "std_msgs/Bool" for v in people.voices})
        elif topic == hri.PERSONS:
            ids = hri.ids_list(msg, topic)
            people.persons(ids)
            self._follow("/humans/persons/", {t: "std_msgs/String" for p in ids for t in hri.person_topics(p)})
        elif parts[-1] == "gesture":
            people.gesture(parts[3], hri.field(msg, topic, int, "hri_msgs/Gesture"), t)
        elif parts[-1] == "is_speaking":
            people.speaking[parts[3]] = hri.field(msg, topic, bool, "std_msgs/Bool")
        elif parts[-1] in ("body_id", "voice_id"):
            matches = people.person_body if parts[-1] == "body_id" else people.person_voice
            matches[parts[3]] = hri.field(msg, topic, str, "std_msgs/String")

    def close(self) -> None:
        self._ros.off("close", self._lost)
        for subscription in self._topics.values():
            subscription.unsubscribe()
        self._topics = {}
        if self._ros.is_connected:
            try:
                self._ros.close()
            except Exception as error:  # roslibpy's RosTimeoutError: the bridge went meanwhile
                log.info("robot: %s: closing rosbridge failed (%s)", self.address, error)


__all__ = ["NaoqiPerception", "PerceptSource", "ROSBRIDGE_PORT", "Ros4hriPerception", "SUBSCRIBER", "rosbridge_url"]
