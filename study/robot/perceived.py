"""Perception in the live loop: a sensor's stream -> the perception chain -> the loop's frames.

``study robot live --perception SOURCE`` reads frames from one of these instead of a
person-track stream; each meets :class:`study.robot.tracks.FrameSource`:

* a bodies stream (a file, ``-`` or ``udp://HOST:PORT``, docs/perception.md "The bodies
  stream"), optionally with a microphone array (``--audio``: a multichannel WAV replayed on
  the bodies' clock, or a live input through ``sounddevice``): :class:`BodiesPerceptionSource`,
  which runs :class:`study.perception.chain.Perception` on every sensor frame;
* ``naoqi`` or ``ros4hri``: the perception a lab already has, through the adapters of
  :mod:`study.robot.adapters` (imported only when named).

Every source keeps, in ``perceived``, the percepts behind the frame its last poll gave: the
decision log's ``percepts.jsonl`` (docs/formats.md, "Decision log").
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from study._stream import LineStream
from study.errors import DataError
from study.perception.bodies import BodyFrame, parse_body_line
from study.perception.chain import PerceivedFrame, Perception
from study.perception.config import PerceptionConfig
from study.perception.joints import JOINT_SETS
from study.perception.sound import MIC_ARRAYS, LiveArray, RecordedArray, read_wav
from study.robot.tracks import FrameSource, Poll, TrackedPerson, TrackFrame, newest_poll

ADAPTERS = {
    "naoqi": ("study.robot.adapters", "NaoqiPerception"),
    "ros4hri": ("study.robot.adapters", "Ros4hriPerception"),
}
"""``--perception`` names of the adapters: the module and class each is imported from when named."""

ROSBRIDGE_URL = "ws://127.0.0.1:9090"
"""Where ``--perception ros4hri`` finds rosbridge when no address follows (rosbridge_server's default port)."""


def _input_device(text: str) -> int | str:
    """A sounddevice input: its index, or its name."""
    return int(text) if text.isdigit() else text


class BodiesPerceptionSource:
    """Frames perceived from a bodies stream (and a microphone array), newest at each tick.

    Parameters
    ----------
    source : str
        The bodies stream: a file (replayed on its own clock), ``-`` or ``udp://HOST:PORT``.
    config : PerceptionConfig
        ``robot.perception.sensors``: the sensor, its pose, the detectors' thresholds, the array.
    audio : str, optional
        The array's multichannel WAV file (time 0 the bodies stream's time 0, as ``study robot
        perceive --audio`` reads it), or a sounddevice input (an index or a name) recorded live
        at the array's channel count and ``sound.sample_rate_hz``.
    stdin : text stream, optional
        Standard input for ``-``.

    Notes
    -----
    At each poll every sensor frame that arrived since the previous one is perceived, in order
    (the detectors read each body's history, so none is skipped), and the newest becomes the
    loop's frame; the older ones are counted as dropped, as :class:`~study.robot.tracks.TrackSource`
    counts them. A frame's sound is the window ending at it: cut from the WAV at the frame's
    time stamp, or the newest of a live input's.
    """

    def __init__(
        self, source: str, config: PerceptionConfig, audio: str | None = None, stdin: TextIO | None = None
    ) -> None:
        joint_set = JOINT_SETS[config.sensor]

        def parse(text: str, name: str, number: int) -> BodyFrame | None:
            return parse_body_line(text, name, number, joint_set)

        self.perceived: PerceivedFrame | None = None
        self._live_audio: LiveArray | None = None
        recording: RecordedArray | None = None
        self._stream = LineStream(source, parse, "--perception", "bodies", stdin)
        try:
            array = MIC_ARRAYS[config.sound.array]
            if audio is not None and Path(audio).is_file():
                recording = RecordedArray(*read_wav(Path(audio), array))
            elif audio is not None:
                self._live_audio = LiveArray(_input_device(audio), array, config.sound.sample_rate_hz)
            self._chain = Perception(config, self._live_audio or recording)
        except BaseException:
            self._stream.close()
            raise

    @property
    def source(self) -> str:
        """The bodies stream's name (a path, ``<stdin>``, an address)."""
        return self._stream.source

    @property
    def line(self) -> int:
        """The bodies stream's lines read so far."""
        return self._stream.line

    @property
    def live(self) -> bool:
        """Whether the bodies come at their own pace (standard input, a named pipe, UDP)."""
        return self._stream.live

    @property
    def address(self) -> tuple[str, int] | None:
        """The UDP address listened on, else None."""
        return self._stream.address

    def start(self, start_s: float, period_s: float, clock: Callable[[], float] = time.perf_counter) -> None:
        """Start the bodies' clock with the loop's, and a live array's recording."""
        if self._live_audio is not None:
            self._live_audio.start()
        self._stream.start(start_s, period_s, clock)

    def poll(self, now_s: float) -> Poll:
        """Perceive every sensor frame arrived by ``now_s``; the newest as the loop's frame.

        Raises
        ------
        DataError
            A bad bodies line, ``<source>, line <number>: <what is wrong>`` (once the frames before it are used).
        """
        frames, ended = self._stream.take(now_s)
        tracked: list[tuple[TrackFrame, float]] = []
        for body_frame, arrived in frames:
            perceived = self._chain.step(body_frame)
            people = [TrackedPerson.model_validate(p.track_record()) for p in perceived.percepts]
            tracked.append((TrackFrame(t=perceived.t, people=people), arrived))
            self.perceived = perceived
        return newest_poll(tracked, ended)

    def close(self) -> None:
        """Close the bodies stream and a live array."""
        self._stream.close()
        if self._live_audio is not None:
            self._live_audio.close()

    def __enter__(self) -> BodiesPerceptionSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_perception(
    source: str, config: PerceptionConfig, robot: str, audio: str | None = None, stdin: TextIO | None = None
) -> FrameSource:
    """The ``--perception`` source named: an adapter (``naoqi``, ``ros4hri``), else a bodies stream.

    Parameters
    ----------
    source : str
        ``naoqi`` (the robot's own perception, at ``robot``), ``naoqi:tcp://HOST:PORT``,
        ``ros4hri`` (rosbridge at :data:`ROSBRIDGE_URL`), ``ros4hri:ws://HOST:PORT``, or a bodies
        stream (a file, ``-``, ``udp://HOST:PORT``).
    config : PerceptionConfig
        ``robot.perception.sensors``.
    robot : str
        The ``--robot`` URL (``naoqi``'s default address).
    audio : str, optional
        A bodies stream's microphone array (``--audio``); an adapter hears through its own.

    Raises
    ------
    DataError
        One line: ``--audio`` with an adapter, or an adapter this installation lacks.
    """
    name, _, address = source.partition(":")
    if name not in ADAPTERS:
        return BodiesPerceptionSource(source, config, audio, stdin)
    if audio is not None:
        raise DataError(f"--audio {audio}: --perception {name} hears through its own microphones, not --audio")
    if name == "naoqi" and not address and robot == "sim":
        raise DataError("--perception naoqi: the simulated Nao has no NAOqi perception; give naoqi:tcp://HOST:9559")
    module, cls = ADAPTERS[name]
    try:
        adapter = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as error:
        raise DataError(f"--perception {name}: its adapter ({module}.{cls}) is not available here ({error})") from None
    default = robot if name == "naoqi" else ROSBRIDGE_URL
    return adapter(address or default, config)


__all__ = ["ADAPTERS", "BodiesPerceptionSource", "open_perception"]
