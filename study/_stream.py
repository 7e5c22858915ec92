"""A JSON-lines stream read at a loop's ticks: a recording on its own clock, or a live source as lines come.

The person-track stream (``study.robot.tracks``) and the bodies stream (``study.perception.bodies``)
are both one JSON object per line from a file, ``-`` (standard input) or ``udp://HOST:PORT``
(one line per datagram). This module opens such a source, checks each line with the stream's
own model (one :class:`~study.errors.DataError` naming the source and the line), and hands a
loop every frame that arrived since its previous tick (:meth:`LineStream.take`).
"""

from __future__ import annotations

import json
import socket
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Generic, Protocol, TextIO, TypeVar

from pydantic import BaseModel, BeforeValidator, ValidationError

from study._address import Address, parse_address
from study.errors import DataError


class StreamFrame(Protocol):
    """What a stream's frame must have: its time stamp (None: one period after the previous) and the end flag."""

    @property
    def t(self) -> float | None: ...

    @property
    def end(self) -> bool: ...


def _integer_as_text(value: Any) -> Any:
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return value


TrackerId = Annotated[str, BeforeValidator(_integer_as_text)]
"""A tracker's id for a person or body in a stream's line: a string, or an integer read as its digits."""

Model = TypeVar("Model", bound=BaseModel)
Frame = TypeVar("Frame", bound=StreamFrame)


def parse_json_record(text: str, source: str, number: int, model: type[Model], expected: str) -> Model | None:
    """One line as a record of ``model`` (None for a blank line).

    Parameters
    ----------
    text, source, number
        The line, the stream's name and the line's number (for the message).
    model : pydantic model class
    expected : str
        What a line is, for a line that is JSON but not an object ("a JSON object with 'people'").

    Raises
    ------
    DataError
        ``<source>, line <number>: <what is wrong>``: not JSON, not an object, or the model's first complaint.

    Examples
    --------
    >>> from study._config import StrictModel
    >>> class Tick(StrictModel):
    ...     t: float
    >>> parse_json_record('{"t": 2}', "s.jsonl", 1, Tick, "an object with 't'")
    Tick(t=2.0)
    >>> parse_json_record("[1]", "s.jsonl", 4, Tick, "an object with 't'")
    Traceback (most recent call last):
    ...
    study.errors.DataError: s.jsonl, line 4: expected an object with 't', got list
    """
    text = text.strip()
    if not text:
        return None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise DataError(f"{source}, line {number}: not JSON ({error.msg} at column {error.colno})") from None
    if not isinstance(data, dict):
        raise DataError(f"{source}, line {number}: expected {expected}, got {type(data).__name__}")
    try:
        return model.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        message = first["msg"].removeprefix("Value error, ")
        raise DataError(f"{source}, line {number}: {where + ': ' if where else ''}{message}") from None


def udp_address(source: str, flag: str) -> Address | None:
    """The address a ``udp://HOST:PORT`` source listens on (None for a file or ``-``).

    Raises
    ------
    DataError
        ``<flag> <source>: expected ...``: no host, or a port that is not 0-65535 (0: any free port).
    """
    if not source.startswith("udp://"):
        return None
    try:
        return parse_address(source, any_port=True)
    except ValueError as error:
        raise DataError(f"{flag} {source}: {error} (udp://HOST:PORT)") from None


def bind_udp(source: str, flag: str) -> socket.socket | None:
    """A UDP socket bound to a ``udp://`` source's address (None for another source), refused in one line."""
    address = udp_address(source, flag)
    if address is None:
        return None
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((address.host, address.port))
    except OSError as error:
        sock.close()
        raise DataError(f"{flag} {source}: {(error.strerror or str(error)).lower()}") from None
    return sock


class LineStream(Generic[Frame]):
    """Frames from a file, standard input or UDP; a loop takes those that arrived at each tick (:meth:`take`).

    Parameters
    ----------
    source : str
        A file path (a recording; a named pipe is read as a live stream), ``-`` for standard
        input, or ``udp://HOST:PORT``.
    parse : callable
        ``parse(text, source, number)``: the line's frame, None for a blank line; raises
        :class:`~study.errors.DataError` for a bad one.
    flag, what : str
        The command-line flag and the kind of file, for messages (``--tracks``, ``track``).
    stdin : text stream, optional
        Standard input (a test may pass another stream).

    Notes
    -----
    A recording (a regular file) is replayed on its own clock: a line arrives at its time
    stamp ``t`` less the first line's, from :meth:`start` (a line without ``t`` one loop
    period after the previous), so its gaps and its rate are kept. A live stream (standard
    input, a named pipe, UDP) is read by a thread as lines come; each keeps the time it
    arrived. A bad line is raised when its turn comes, after the frames before it.
    """

    def __init__(
        self,
        source: str,
        parse: Callable[[str, str, int], Frame | None],
        flag: str,
        what: str,
        stdin: TextIO | None = None,
    ) -> None:
        self.source = source
        self.line = 0
        self._parse = parse
        self._file: TextIO | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # Live streams: the frames arrived since the last take, with their arrival times.
        self._arrived: list[tuple[Frame, float]] = []
        self._ended = False
        self._error: BaseException | None = None
        # Recordings: the next line, read ahead (a frame, or the error its line makes), and the clock.
        self._pending: Frame | BaseException | None = None
        self._start_s = self._period_s = 0.0
        self._clock: Callable[[], float] = time.perf_counter
        self._first_t: float | None = None
        self._last_due: float | None = None
        self._pipe: Path | None = None
        self._socket = bind_udp(source, flag)
        if self._socket is not None:
            self._socket.settimeout(0.05)  # the reader looks at its stop flag this often
        elif source == "-":
            self._file = stdin if stdin is not None else sys.stdin
            self.source = "<stdin>"
        else:
            path = Path(source)
            if not path.exists() or path.is_dir():
                raise DataError(f"{source}: no such {what} file")
            if path.is_file():
                self._file = path.open(encoding="utf-8")
            else:
                # A named pipe opens only once its writer does: the reader thread waits for it, the watchdog times it.
                self._pipe = path
        self.live = self._file is None or self.source == "<stdin>"

    @property
    def address(self) -> tuple[str, int] | None:
        """The UDP address listened on (its port when ``:0`` was asked), else None."""
        return self._socket.getsockname() if self._socket is not None else None

    def start(self, start_s: float, period_s: float, clock: Callable[[], float] = time.perf_counter) -> None:
        """Start the stream's clock at ``start_s`` (the loop's), a live stream's reader with it."""
        self._start_s, self._period_s, self._clock = start_s, period_s, clock
        if self.live:
            self._thread = threading.Thread(target=self._read, name=f"stream {self.source}", daemon=True)
            self._thread.start()
        else:
            self._pending = self._read_line()

    def take(self, now_s: float) -> tuple[list[tuple[Frame, float]], bool]:
        """Every frame arrived by ``now_s`` (the loop's clock) and not yet taken, oldest first, with its arrival.

        Returns
        -------
        frames : list of (frame, arrived_s)
        ended : bool
            The stream has ended (end of the file or standard input, or ``{"end": true}``).

        Raises
        ------
        DataError
            A bad line, ``<source>, line <number>: <what is wrong>``, once the frames before it are taken.
        """
        if self.live:
            with self._lock:
                frames, self._arrived = self._arrived, []
                if self._error is not None and not frames:
                    raise self._error
                return frames, self._ended and self._error is None
        frames = []
        while self._pending is not None:
            if isinstance(self._pending, BaseException):
                if frames:
                    break  # the frames before the bad line are used first
                raise self._pending
            due = self._due(self._pending)
            # Due within half a period: the loop's tick and the file's stamps need not line up exactly.
            if due > now_s + self._period_s / 2:
                break
            frames.append((self._pending, due))
            self._last_due = due
            self._pending = self._read_line()
        return frames, self._pending is None

    def _due(self, frame: Frame) -> float:
        if frame.t is None:
            return self._start_s if self._last_due is None else self._last_due + self._period_s
        if self._first_t is None:
            self._first_t = frame.t
        return self._start_s + frame.t - self._first_t

    def _read_line(self) -> Frame | BaseException | None:
        """The recording's next frame (None at its end), or the error its line makes."""
        assert self._file is not None
        while True:
            text = self._file.readline()
            if not text:
                return None
            self.line += 1
            try:
                frame = self._parse(text, self.source, self.line)
            except DataError as error:
                return error
            if frame is not None:
                return None if frame.end else frame

    def _read(self) -> None:
        """The reader thread of a live stream: every line as it comes."""
        try:
            if self._pipe is not None:
                self._file = self._pipe.open(encoding="utf-8")
            while not self._stop.is_set():
                text = self._receive()
                if text is None:
                    break
                if not text:
                    continue
                self.line += 1
                frame = self._parse(text, self.source, self.line)
                if frame is None:
                    continue
                if frame.end:
                    break
                with self._lock:
                    self._arrived.append((frame, self._clock()))
        except BaseException as error:  # handed to the loop's thread: a bad line, Ctrl-C, a closed stream
            with self._lock:
                self._error = error
        finally:
            with self._lock:
                self._ended = True

    def _receive(self) -> str | None:
        """The next line or datagram ("" when none came in the socket's timeout, None at the end)."""
        if self._socket is not None:
            try:
                data = self._socket.recv(65536)
            except TimeoutError:
                return ""
            except OSError:
                return None  # closed under the reader
            return data.decode("utf-8", errors="replace")
        assert self._file is not None
        return self._file.readline() or None

    def close(self) -> None:
        """Stop the reader; close the recording or the socket.

        Standard input and a named pipe stay open: closing a stream another thread is reading
        waits for that read (a tracker that stalled would hang the exit); the process's end closes them.
        """
        self._stop.set()
        if self._socket is not None:
            if self._thread is not None:
                self._thread.join(1.0)  # it looks at the stop flag every 50 ms
            self._socket.close()
        if self._file is not None and not self.live:
            self._file.close()


__all__ = ["LineStream", "StreamFrame", "TrackerId", "bind_udp", "parse_json_record", "udp_address"]
