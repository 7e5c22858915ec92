"""The session recorder of ``study robot session``: audio, camera and a start marker on the loop's clock.

Every stream of a session is stamped with :func:`time.perf_counter`, the clock the live loop
(:func:`study.robot.live.run_loop`) ticks on, as seconds from the session's start
(:attr:`SessionClock.start_s`): the decision log's ``time_s`` is from the loop's own start,
which ``clock.json`` gives on the session's clock. The start marker (a tone of known length
played where an output exists, and white frames on the recorded camera) lets an external
camera's file be aligned afterwards (:mod:`study.robot.align`).
"""

from __future__ import annotations

import csv
import json
import math
import threading
import time
import wave
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from study._manifest import MANIFEST, digest, hash_outputs
from study._records import record_json
from study._video import VideoWriter
from study.errors import StudyError

AUDIO_WAV = "audio.wav"
"""The room's audio of a session (16-bit PCM)."""
AUDIO_BLOCKS_CSV = "audio_blocks.csv"
"""When each block of the audio arrived: ``block``, ``first_sample``, ``samples``, ``time_s``."""
CAMERA_MP4 = "camera.mp4"
"""The camera's video of a session (H.264)."""
CAMERA_FRAMES_CSV = "camera_frames.csv"
"""When each camera frame arrived: ``frame``, ``time_s``, ``marker`` (1: a white flash frame)."""
MARKER_JSON = "marker.json"
"""The start marker: when it began on the session clock, the tone's pitch and length, what emitted it."""
CLOCK_JSON = "clock.json"
"""The session clock: its perf_counter origin, the UTC time then, and the loop's start on it."""

TONE_HZ = 1000.0
"""The start marker's tone: 1 kHz, in the band every microphone and camera records well."""
MARKER_S = 0.2
"""The marker's length (tone and flash): five frames at 25 fps, 200 cycles of the tone."""
AUDIO_BLOCK = 1024
"""Samples per block read from a WAV source (21 ms at 48 kHz)."""


@dataclass
class SessionClock:
    """The session's one clock: :func:`time.perf_counter` from :attr:`start_s`."""

    start_s: float = field(default_factory=time.perf_counter)
    utc: str = field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    loop_start_s: float | None = None
    """The live loop's start, on the session clock (the decision log's ``time_s`` origin)."""
    audio_start_s: float | None = None
    """When the audio's first sample was taken, on the session clock (:meth:`AudioRecorder.close`)."""

    def now(self) -> float:
        """Seconds since the session's start."""
        return time.perf_counter() - self.start_s

    def loop_started(self, perf_s: float) -> None:
        """The live loop's ``on_start``: its origin, in perf_counter seconds."""
        self.loop_start_s = perf_s - self.start_s


def _device(text: str) -> int | str:
    return int(text) if text.isdigit() else text


class AudioRecorder:
    """The room's audio into ``audio.wav``, each block stamped on the session clock.

    ``source`` is a WAV file (read at its own pace, as a device would deliver it: for tests and
    replays) or a sounddevice input (an index or a name).

    Raises
    ------
    StudyError
        One line naming the source: it does not open.
    """

    def __init__(self, source: str, folder: Path, clock: SessionClock, rate_hz: int = 48000) -> None:
        self.source, self.clock, self.folder = source, clock, folder
        self.blocks: list[tuple[int, int, int, float]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._stream: Any = None
        self._lock = threading.Lock()
        self._written = 0
        if source.lower().endswith(".wav") or Path(source).is_file():
            try:
                self._wav_in: wave.Wave_read | None = wave.open(source, "rb")
            except (OSError, EOFError, wave.Error) as error:
                raise StudyError(f"--audio {source}: does not open as a WAV file: {error}") from None
            self.rate_hz, self.channels = self._wav_in.getframerate(), self._wav_in.getnchannels()
            if self._wav_in.getsampwidth() != 2:
                raise StudyError(f"--audio {source}: {8 * self._wav_in.getsampwidth()}-bit WAV, expected 16-bit PCM")
        else:
            self._wav_in, self.rate_hz, self.channels = None, rate_hz, 1
            try:
                import sounddevice

                self._stream = sounddevice.InputStream(
                    device=_device(source), channels=1, samplerate=rate_hz, dtype="int16", callback=self._callback
                )
            except Exception as error:  # PortAudio missing, no such device, device busy: one line
                text = " ".join(str(error).split())
                raise StudyError(f"--audio {source}: the audio device does not open: {text}") from None
        self._out: wave.Wave_write | None = None

    def _block(self, data: bytes, samples: int) -> None:
        with self._lock:
            if self._out is None:
                return
            self.blocks.append((len(self.blocks), self._written, samples, self.clock.now()))
            self._out.writeframes(data)
            self._written += samples

    def _callback(self, indata: Any, frames: int, time_info: Any, status: Any) -> None:
        self._block(bytes(indata), frames)

    def _read_file(self) -> None:
        assert self._wav_in is not None
        started = time.perf_counter()
        while not self._stop.is_set():
            data = self._wav_in.readframes(AUDIO_BLOCK)
            samples = len(data) // (2 * self.channels)
            if samples == 0:
                return
            # A file plays at its rate: each block arrives when a device would have delivered it.
            due = started + (self._written + samples) / self.rate_hz
            time.sleep(max(0.0, due - time.perf_counter()))
            self._block(data, samples)

    def start(self) -> None:
        """Open ``audio.wav`` and start recording (nothing is written before: a refused device leaves no file)."""
        self._out = wave.open(str(self.folder / AUDIO_WAV), "wb")
        self._out.setnchannels(self.channels)
        self._out.setsampwidth(2)
        self._out.setframerate(self.rate_hz)
        if self._stream is not None:
            self._stream.start()
        else:
            self._thread = threading.Thread(target=self._read_file, name="audio-file", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop, close the WAV and write the block stamps. Idempotent."""
        self._stop.set()
        if self._stream is not None:
            self._stream.stop()
            self._stream.close()
            self._stream = None
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._wav_in is not None:
            self._wav_in.close()
        with self._lock:
            if self._out is None:
                return
            self._out.close()
            self._out = None
        if self.blocks:
            # A block is stamped when it reaches Python: never early, sometimes late (a thread holding the
            # interpreter, the device's buffer). The least delayed block dates the first sample best.
            times = np.array([t - (s + n) / self.rate_hz for _, s, n, t in self.blocks])
            self.clock.audio_start_s = float(times.min())
        with (self.folder / AUDIO_BLOCKS_CSV).open("w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            writer.writerow(["block", "first_sample", "samples", "time_s"])
            writer.writerows([b, s, n, f"{t:.6f}"] for b, s, n, t in self.blocks)


class CameraRecorder:
    """A camera's frames (OpenCV ``VideoCapture``: an index or a file) into ``camera.mp4``, each stamped.

    A file is read at its own frame rate, as a camera delivers it. Frames within the start
    marker (:meth:`flash`) are written white: the flash on the recorded video.

    Raises
    ------
    StudyError
        One line naming the camera: it does not open or gives no frame.
    """

    def __init__(self, source: str, folder: Path, clock: SessionClock) -> None:
        try:
            import cv2
        except ImportError:
            raise StudyError(f"--camera {source}: needs OpenCV (pip install 'study[robot]')") from None

        self.source, self.folder, self.clock = source, folder, clock
        self._cv2 = cv2
        # OpenCV's own warnings (several lines per backend tried) would spoil the one line said here.
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
        try:
            self._capture = cv2.VideoCapture(_device(source) if source.isdigit() else source)
            ok, first = self._capture.read() if self._capture.isOpened() else (False, None)
        finally:
            cv2.utils.logging.setLogLevel(level)
        if not ok or first is None:
            self._capture.release()
            raise StudyError(f"--camera {source}: the camera does not open or gives no frame (OpenCV VideoCapture)")
        fps = float(self._capture.get(cv2.CAP_PROP_FPS))
        self.fps = fps if math.isfinite(fps) and 1 <= fps <= 240 else 30.0
        self.is_file = not source.isdigit()
        self.height_px, self.width_px = (first.shape[0] // 2) * 2, (first.shape[1] // 2) * 2
        self._first: Any = first
        self.stamps: list[tuple[int, float, int]] = []
        self.flash_s: tuple[float, float] | None = None
        self._writer: VideoWriter | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="camera", daemon=True)
        self.error: BaseException | None = None

    def flash(self, start_s: float, length_s: float) -> None:
        """Write the frames that arrive within ``[start_s, start_s + length_s)`` white."""
        self.flash_s = (start_s, start_s + length_s)

    def _read(self) -> None:
        started, frame, index = time.perf_counter(), self._first, 0
        try:
            while not self._stop.is_set():
                if frame is None:
                    if self.is_file:
                        time.sleep(max(0.0, started + index / self.fps - time.perf_counter()))
                    ok, frame = self._capture.read()
                    if not ok:
                        return
                now = self.clock.now()
                rgb = self._cv2.cvtColor(frame[: self.height_px, : self.width_px], self._cv2.COLOR_BGR2RGB)
                assert self._writer is not None
                white = self.flash_s is not None and self.flash_s[0] <= now < self.flash_s[1]
                self._writer.write(np.full_like(rgb, 255) if white else rgb)
                self.stamps.append((index, now, int(white)))
                index, frame = index + 1, None
        except BaseException as error:  # noqa: BLE001  (re-raised by close, in the session's thread)
            self.error = error

    def start(self) -> None:
        """Open ``camera.mp4`` and start reading frames."""
        self._writer = VideoWriter(self.folder / CAMERA_MP4, self.width_px, self.height_px, self.fps)
        self._thread.start()

    def close(self) -> None:
        """Stop, finish the MP4 and write the frame stamps. Idempotent."""
        self._stop.set()
        if self._writer is None:
            self._capture.release()
            return
        self._thread.join()
        self._capture.release()
        video, self._writer = self._writer, None
        video.close()
        with (self.folder / CAMERA_FRAMES_CSV).open("w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            writer.writerow(["frame", "time_s", "marker"])
            writer.writerows([k, f"{t:.6f}", w] for k, t, w in self.stamps)
        if self.error is not None:
            raise StudyError(f"--camera {self.source}: recording failed: {self.error}")


def tone(rate_hz: int, length_s: float = MARKER_S, pitch_hz: float = TONE_HZ) -> np.ndarray:
    """The marker's tone: ``length_s`` of a sine at ``pitch_hz``, amplitude 0.5 (float32)."""
    t = np.arange(round(length_s * rate_hz)) / rate_hz
    return (0.5 * np.sin(2 * np.pi * pitch_hz * t)).astype(np.float32)


@dataclass
class Marker:
    """The start marker as ``marker.json`` gives it."""

    start_s: float
    """When it began (the camera's flash), on the session clock."""
    length_s: float = MARKER_S
    tone_hz: float = TONE_HZ
    tone_played: bool = False
    tone_note: str = ""
    flash_on_camera: bool = False
    tone_start_s: float | None = None
    """When the tone was started, on the session clock (None: not played): ``start_s`` or a little after,
    by how late the sleep until ``start_s`` woke."""

    def tone_or_flash_start_s(self, found_by: str) -> float:
        """The session time of what was found in an external file: the tone's start, else the flash's.

        Examples
        --------
        >>> marker = Marker(start_s=2.0, tone_played=True, tone_start_s=2.004)
        >>> marker.tone_or_flash_start_s("tone"), marker.tone_or_flash_start_s("flash")
        (2.004, 2.0)
        >>> Marker(start_s=2.0).tone_or_flash_start_s("tone")  # a marker.json from before tone_start_s
        2.0
        """
        return self.tone_start_s if found_by == "tone" and self.tone_start_s is not None else self.start_s


def start_marker(clock: SessionClock, camera: CameraRecorder | None, output: str | None = None) -> Marker:
    """Emit the marker now: the tone through sounddevice's output where there is one, the flash on ``camera``.

    Waits out the marker's length, so nothing else happens during it. The flash's window is set
    50 ms ahead, before any frame of it arrives, so that ``start_s`` is exactly where the camera's
    white frames begin; the tone starts when the sleep until then wakes (``tone_start_s``).
    """
    marker = Marker(start_s=clock.now() + 0.05)
    if camera is not None:
        camera.flash(marker.start_s, marker.length_s)
        marker.flash_on_camera = True
    try:
        import sounddevice

        rate = 48000
        time.sleep(max(0.0, marker.start_s - clock.now()))
        started = clock.now()
        sounddevice.play(tone(rate), rate, device=None if output is None else _device(output))
        marker.tone_start_s, marker.tone_played = started, True
    except Exception as error:  # no PortAudio or no output device: the flash (if any) is the marker
        marker.tone_note = "not played: " + " ".join(str(error).split())
    ends_s = max(marker.start_s, marker.tone_start_s or marker.start_s) + marker.length_s
    time.sleep(max(0.0, ends_s - clock.now()))
    return marker


def write_session_files(folder: Path, clock: SessionClock, marker: Marker | None, info: dict[str, Any]) -> None:
    """``clock.json``, ``marker.json`` and the manifest with every file's hash (as a stage folder has)."""
    clock_info = {
        "perf_counter_origin_s": clock.start_s,
        "utc": clock.utc,
        "loop_start_s": clock.loop_start_s,
        "audio_start_s": clock.audio_start_s,
    }
    (folder / CLOCK_JSON).write_text(json.dumps(clock_info, indent=2) + "\n")
    if marker is not None:
        (folder / MARKER_JSON).write_text(record_json(marker))
    outputs = hash_outputs(folder)
    manifest = {"kind": "robot session", **info, "outputs": outputs, "outputs_hash": digest(outputs)}
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")


def read_marker(folder: Path) -> Marker:
    """The start marker of a session folder.

    Raises
    ------
    StudyError
        No ``marker.json`` there, or not one this command wrote.
    """
    path = Path(folder) / MARKER_JSON
    try:
        return Marker(**json.loads(path.read_text()))
    except (OSError, ValueError, TypeError) as error:
        raise StudyError(f"{path}: no start marker of a `study robot session` ({error})") from None


__all__ = [
    "AUDIO_BLOCKS_CSV",
    "AUDIO_WAV",
    "CAMERA_FRAMES_CSV",
    "CAMERA_MP4",
    "CLOCK_JSON",
    "MARKER_JSON",
    "AudioRecorder",
    "CameraRecorder",
    "Marker",
    "SessionClock",
    "read_marker",
    "start_marker",
    "tone",
    "write_session_files",
]
