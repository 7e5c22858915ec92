"""Video files: the H.264 writer with its feeder thread, the exact-frame reader and the info reader.

Every video of the study goes through here: the robot stage's evaluation videos
(:mod:`study.robot.render`) and the stimuli stage's clips (:mod:`study.stimuli.render`) are
written by :class:`VideoWriter`, each with its own options; filmed sessions imported as the
survey's videos (:mod:`study.robot.films`) by :func:`transcode`; :func:`read_video_info` and
:func:`read_frame` read any video back. Both use the ffmpeg that imageio-ffmpeg's wheel ships
(there is no ffprobe beside it), so nothing needs a system ffmpeg.

Every file is written without metadata and with bit-exact muxing (``-map_metadata -1``,
``+bitexact``): nothing in it tells which condition it shows, and the same frames always give
the same bytes. The index goes in front (``+faststart``), so players start before the whole
file has arrived.
"""

from __future__ import annotations

import queue
import re
import struct
import subprocess
import threading
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import imageio_ffmpeg
import numpy as np
import numpy.typing as npt

from study.errors import DataError, StudyError

__all__ = [
    "QUEUE_FRAMES",
    "AudioTrack",
    "Mp4Box",
    "VideoInfo",
    "VideoWriter",
    "read_frame",
    "read_video_info",
    "top_level_boxes",
    "transcode",
]

Frame = npt.NDArray[np.uint8]
"""An RGB picture, (height, width, 3) uint8."""

QUEUE_FRAMES = 8
"""Frames that may wait for the encoder by default (a 640 x 480 frame is 0.9 MB)."""

_BITEXACT = ["-map_metadata", "-1", "-fflags", "+bitexact", "-flags:v", "+bitexact", "-movflags", "+faststart"]


@dataclass(frozen=True)
class AudioTrack:
    """A WAV muxed beside the frames as AAC (ffmpeg's own encoder, bit-exact)."""

    wav: Path
    """The samples, as long as the video (the caller makes it so)."""
    rate_hz: int
    """The AAC stream's sample rate."""
    bitrate: str
    """The AAC stream's bit rate in ffmpeg's notation (``160k``)."""


class VideoWriter:
    """Encode RGB frames (and optionally a WAV) into an H.264 MP4 (yuv420p) through imageio-ffmpeg.

    Frames go to ffmpeg from a background thread through a short queue: a 640 x 480 frame is
    14 times a pipe's buffer, so writing it directly would make rendering wait for the
    encoder on every frame instead of running beside it (about 1.9x faster on 2 cores). An
    error of the encoder is re-raised in the caller's thread, by the next :meth:`write` or by
    :meth:`close`.

    Parameters
    ----------
    path : Path
        The MP4 to write (overwritten).
    width_px, height_px : int
        Even frame sizes (4:2:0 chroma).
    fps : int or float
        Frames per second (a rate such as 29.97 is kept as 30000/1001).
    crf : int
    preset : str
        x264's quality and speed.
    profile : str, optional
        x264's profile (``high``); default: x264's choice for the settings.
    constant_rate : bool
        Mark the stream constant-rate (``-fps_mode cfr -r``): frame k at exactly k / fps,
        never dropped or repeated.
    threads : int, optional
        x264's threads (default: x264's choice, 1.5 per core).
    audio : AudioTrack, optional
        A WAV to mux as AAC.
    rgbx : bool
        Send ffmpeg 4 bytes a pixel (``rgb0``): a frame that is the first three channels of an
        RGBX buffer (a panorama of :class:`study.stimuli.render.PanoramaRenderer`) goes as that
        buffer in one copy; any other frame is padded. Default: 3 bytes a pixel (``rgb24``).
    queue_frames : int
        Frames that may wait for the encoder (memory: that many frame copies).

    Raises
    ------
    StudyError
        An odd frame size, or an audio file that does not exist.

    Examples
    --------
    >>> with VideoWriter(tmp / "clip.mp4", 320, 240, 24) as writer:  # doctest: +SKIP
    ...     for frame in frames:
    ...         writer.write(frame)
    """

    def __init__(
        self,
        path: Path,
        width_px: int,
        height_px: int,
        fps: float,
        crf: int = 20,
        preset: str = "veryfast",
        *,
        profile: str | None = None,
        constant_rate: bool = False,
        threads: int | None = None,
        audio: AudioTrack | None = None,
        rgbx: bool = False,
        queue_frames: int = QUEUE_FRAMES,
    ) -> None:
        if width_px % 2 or height_px % 2 or width_px < 2 or height_px < 2:
            raise StudyError(f"{path}: video size must be even (4:2:0 chroma), got {width_px} x {height_px}")
        if audio is not None and not Path(audio.wav).is_file():
            raise StudyError(f"{audio.wav}: no such audio file")
        self.path = Path(path)
        self.width_px, self.height_px, self.fps = width_px, height_px, fps
        self.rgbx = rgbx
        self.frames = 0
        rate = Fraction(fps).limit_denominator(1001)
        video = [] if profile is None else ["-profile:v", profile]
        video += ["-preset", preset, "-crf", str(crf)]
        if constant_rate:
            video += ["-fps_mode", "cfr", "-r", str(rate)]
        if threads is not None:
            video += ["-threads", str(threads)]
        sound = []
        if audio is not None:
            sound = ["-c:a", "aac", "-b:a", audio.bitrate, "-ar", str(audio.rate_hz), "-flags:a", "+bitexact"]
        self._writer: Any = imageio_ffmpeg.write_frames(
            str(self.path),
            (width_px, height_px),
            fps=rate,
            codec="libx264",
            pix_fmt_in="rgb0" if rgbx else "rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=1,  # the sizes are even: nothing to pad
            ffmpeg_log_level="error",
            audio_path=None if audio is None else str(audio.wav),
            output_params=[*video, *sound, *_BITEXACT],
        )
        self._writer.send(None)  # start ffmpeg
        self._queue: queue.Queue[Frame | None] = queue.Queue(maxsize=queue_frames)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._feed, name="video-feed", daemon=True)
        self._thread.start()

    def _feed(self) -> None:
        try:
            while (frame := self._queue.get()) is not None:
                self._writer.send(frame)
        except BaseException as error:  # noqa: BLE001  (re-raised in the caller's thread)
            self._error = error
            while self._queue.get() is not None:  # keep the producer from blocking
                pass

    def write(self, frame: Frame) -> None:
        """Queue one RGB frame (height, width, 3) of uint8; it is copied, so the caller may reuse it.

        Raises
        ------
        ValueError
            A frame of another size.
        """
        if self._writer is None:
            raise RuntimeError("VideoWriter.write called after close")
        if self._error is not None:
            raise self._error
        if frame.shape != (self.height_px, self.width_px, 3):
            raise ValueError(f"frame of shape {frame.shape}, expected {(self.height_px, self.width_px, 3)}")
        if not self.rgbx:
            copy = np.array(frame, dtype=np.uint8, order="C", copy=True)
        elif (rgbx := _rgbx_base(frame)) is not None:
            copy = rgbx.copy()
        else:
            copy = np.empty((self.height_px, self.width_px, 4), dtype=np.uint8)
            copy[..., :3] = frame
        self._queue.put(copy)
        self.frames += 1

    def close(self) -> None:
        """Finish the file (waits for ffmpeg); re-raises an error of the encoder. Idempotent."""
        if self._writer is None:
            return
        self._queue.put(None)
        self._thread.join()
        writer, self._writer = self._writer, None
        if self._error is not None:
            raise self._error
        writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.close()


def _rgbx_base(frame: Frame) -> Frame | None:
    """The (height, width, 4) buffer ``frame`` is the first three channels of, if it is one."""
    base = frame.base
    if (
        isinstance(base, np.ndarray)
        and base.dtype == np.uint8
        and base.shape == (*frame.shape[:2], 4)
        and base.flags.c_contiguous
        and frame.ctypes.data == base.ctypes.data
        and frame.strides == (*base.strides[:2], 1)
    ):
        return base
    return None


# ------------------------------------------------------------------ reading videos back


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`read_video_info` finds in an MP4."""

    frames: int
    """Frames, counted by decoding the video (0 where :func:`read_video_info` was told not to count them)."""
    width_px: int
    height_px: int
    fps: float
    duration_s: float
    video_codec: str
    video_profile: str | None
    pix_fmt: str
    audio_codec: str | None
    audio_rate_hz: int | None
    audio_channels: int | None
    spherical: str | None
    """The projection of the video's spherical metadata (``equirectangular``), None without."""
    faststart: bool
    """The index (moov) precedes the samples (mdat): players start before the whole file is read."""
    container: str = "mp4"
    """The container as ffmpeg names its demuxer (``mov,mp4,m4a,3gp,3g2,mj2`` for MP4 and QuickTime, ``avi``)."""


def _ffmpeg(*args: str) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", *args], capture_output=True, check=False
    )


_VIDEO = re.compile(r"Stream #0:\d+.*?: Video: (\w+)(?: \(([^)]*)\))?.*?, (\w+)(?:\([^)]*\))?, (\d+)x(\d+)")
_FPS = re.compile(r"Stream #0:\d+.*?: Video: .*?, ([\d.]+) fps")
_AUDIO = re.compile(r"Stream #0:\d+.*?: Audio: (\w+).*?, (\d+) Hz, ([\w.()]+)")
_DURATION = re.compile(r"Duration: (\d+):(\d+):(\d+(?:\.\d+)?)")
_CONTAINER = re.compile(r"Input #0, ([\w,]+), from")
_SPHERICAL = re.compile(r"[Ss]pherical(?: Mapping)?: (\w+)")
_CHANNELS = {"mono": 1, "stereo": 2, "2.1": 3, "quad": 4, "5.0": 5, "5.1": 6, "7.1": 8}


def _streams(path: Path) -> tuple[str, re.Match[str]]:
    """ffmpeg's description of the file's streams, and its video stream's line."""
    if not path.is_file():
        raise DataError(f"{path}: no such video")
    text = _ffmpeg("-i", str(path)).stderr.decode("utf-8", "replace")
    video = _VIDEO.search(text)
    if video is None:
        raise DataError(f"{path}: no video stream ffmpeg can read")
    return text, video


def read_video_info(path: Path, count_frames: bool = True) -> VideoInfo:
    """Streams, sizes, rates, frame count, spherical metadata and box order of an MP4 (or any video ffmpeg reads).

    The streams come from ``ffmpeg -i``; the frames are counted by decoding the video (0 without
    ``count_frames``, which reads the header alone); the box order from the file's top-level MP4 boxes.

    Raises
    ------
    DataError
        The file is missing or holds no video stream ffmpeg can read.
    """
    path = Path(path)
    text, video = _streams(path)
    fps = _FPS.search(text)
    duration = _DURATION.search(text)
    audio = _AUDIO.search(text)
    spherical = _SPHERICAL.search(text)
    container = _CONTAINER.search(text)
    frames = []
    if count_frames:
        counted = _ffmpeg("-i", str(path), "-map", "0:v:0", "-f", "null", "-").stderr.decode("utf-8", "replace")
        frames = re.findall(r"frame=\s*(\d+)", counted)
    hours, minutes, seconds = (float(g) for g in duration.groups()) if duration else (0.0, 0.0, 0.0)
    return VideoInfo(
        frames=int(frames[-1]) if frames else 0,
        width_px=int(video.group(4)),
        height_px=int(video.group(5)),
        fps=float(fps.group(1)) if fps else 0.0,
        duration_s=hours * 3600 + minutes * 60 + seconds,
        video_codec=video.group(1),
        video_profile=video.group(2),
        pix_fmt=video.group(3),
        audio_codec=audio.group(1) if audio else None,
        audio_rate_hz=int(audio.group(2)) if audio else None,
        audio_channels=_CHANNELS.get(audio.group(3)) if audio else None,
        spherical=spherical.group(1).lower() if spherical else None,
        faststart=_moov_first(path),
        container=container.group(1) if container else "",
    )


def read_duration_s(path: Path) -> float:
    """The duration of a video, seconds (ffmpeg's, to 10 ms), without decoding it.

    Raises
    ------
    DataError
        The file is missing, holds no video stream ffmpeg can read, or states no duration.
    """
    text, _ = _streams(Path(path))
    duration = _DURATION.search(text)
    if duration is None:
        raise DataError(f"{path}: states no duration")
    hours, minutes, seconds = (float(g) for g in duration.groups())
    return hours * 3600 + minutes * 60 + seconds


def _moov_first(path: Path) -> bool:
    try:
        kinds = [kind for kind, _, _ in top_level_boxes(path)]
    except DataError:  # not an MP4 (an AVI, a Matroska file): it has no moov to put first
        return False
    return "moov" in kinds and "mdat" in kinds and kinds.index("moov") < kinds.index("mdat")


def transcode(
    source: Path, target: Path, *, video: bool, audio: bool, start_s: float = 0.0, length_s: float | None = None
) -> None:
    """Write ``source``'s first video and audio streams into the MP4 ``target``, re-encoded or copied.

    Parameters
    ----------
    source, target : Path
        Any file ffmpeg reads; the MP4 to write (overwritten).
    video, audio : bool
        Re-encode the stream (H.264 yuv420p at even sizes; AAC) or copy it as it is.
    start_s, length_s : float
        Keep ``length_s`` seconds from ``start_s`` (default: all); a cut re-encodes the video,
        since a copy could start only at a key frame.
    crf, preset : int, str
        x264's quality and speed.

    Notes
    -----
    As every video of the study: no metadata (a camera's title or date could name the
    condition), bit-exact muxing and the index in front (``+faststart``).

    Raises
    ------
    DataError
        One line: ffmpeg's last message about the file.
    """
    cut = start_s > 0 or length_s is not None
    # x264 as the robot's videos are written by default (robot.video: crf 20, veryfast).
    codecs = ["-c:v", "libx264", "-preset", "veryfast", "-crf", "20", "-pix_fmt", "yuv420p"]
    codecs += ["-vf", "scale=trunc(iw/2)*2:trunc(ih/2)*2"]
    if not (video or cut):
        codecs = ["-c:v", "copy"]
    codecs += ["-c:a", "aac", "-flags:a", "+bitexact"] if audio or cut else ["-c:a", "copy"]
    window = ["-ss", f"{start_s:.6f}"] if start_s > 0 else []
    window += [] if length_s is None else ["-t", f"{length_s:.6f}"]
    done = _ffmpeg(
        *("-loglevel", "error", "-i", str(source), *window, "-map", "0:v:0", "-map", "0:a:0?"),
        *(*codecs, *_BITEXACT, "-y", str(target)),
    )
    if done.returncode != 0:
        message = done.stderr.decode("utf-8", "replace").strip().splitlines()
        raise DataError(f"{source}: ffmpeg could not convert it: {message[-1] if message else 'no message'}")


def read_frame(path: Path, frame_index: int) -> Frame:
    """Decode frame ``frame_index`` (0-based) of a video exactly, as (height, width, 3) uint8 RGB.

    Seeks to the keyframe before it and decodes up to it (ffmpeg's accurate seek: frames
    before the requested time are decoded and dropped), selecting the frame by its time
    half a frame early, so rounding never picks a neighbour.

    Raises
    ------
    DataError
        The file is missing, holds no video stream or has no such frame.
    """
    path = Path(path)
    text, video = _streams(path)
    fps = _FPS.search(text)
    if fps is None:
        raise DataError(f"{path}: no video stream ffmpeg can read")
    width, height = int(video.group(4)), int(video.group(5))
    start = max(0.0, (frame_index - 0.5) / float(fps.group(1)))
    result = _ffmpeg(
        *("-ss", f"{start:.6f}", "-i", str(path), "-map", "0:v:0", "-frames:v", "1"),
        *("-f", "rawvideo", "-pix_fmt", "rgb24", "-"),
    )
    size = width * height * 3
    if frame_index < 0 or len(result.stdout) < size:
        raise DataError(f"{path}: no frame {frame_index}")
    return np.frombuffer(result.stdout[:size], dtype=np.uint8).reshape(height, width, 3).copy()


class Mp4Box(NamedTuple):
    """One top-level box of an MP4 file."""

    kind: str
    """Its four-letter type (``ftyp``, ``moov``, ``mdat``, ...)."""
    offset: int
    """Where it starts, in bytes from the start of the file."""
    size: int
    """Its size in bytes, header included."""


def top_level_boxes(path: Path) -> list[Mp4Box]:
    """The MP4 file's top-level boxes in file order.

    Raises
    ------
    DataError
        The file does not parse as a sequence of MP4 boxes.
    """
    path = Path(path)
    boxes: list[Mp4Box] = []
    total = path.stat().st_size
    with path.open("rb") as file:
        offset = 0
        while offset < total:
            file.seek(offset)
            header = file.read(16)
            if len(header) < 8:
                raise DataError(f"{path}: truncated MP4 box header at byte {offset}")
            size, kind = struct.unpack(">I4s", header[:8])
            if size == 1:
                if len(header) < 16:
                    raise DataError(f"{path}: truncated MP4 box header at byte {offset}")
                size = struct.unpack(">Q", header[8:16])[0]
            elif size == 0:
                size = total - offset
            if size < 8 or not kind.isalnum():
                raise DataError(f"{path}: not an MP4 file (no box at byte {offset})")
            if offset + size > total:
                raise DataError(
                    f"{path}: truncated: its {kind.decode('ascii')} box at byte {offset} needs {size} bytes, "
                    f"{total - offset} are left"
                )
            boxes.append(Mp4Box(kind.decode("ascii"), offset, size))
            offset += size
    return boxes
