"""``study robot align``: an external camera's file put on a session's clock by the start marker.

The tone is found by cross-correlation of the file's audio (decoded by imageio-ffmpeg's
ffmpeg, mono at 48 kHz) with the marker's tone (:func:`scipy.signal.correlate`), normalised
by the audio's energy under the template so that a loud room does not win; the flash by the
first frame whose mean brightness crosses half-way from the file's median to white. The
offset is the file's time of the marker minus the session's.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from scipy import signal

from study._records import record_json
from study._video import read_video_info, transcode
from study.errors import DataError
from study.robot.session import Marker, read_marker, tone

ALIGN_JSON = "align.json"
"""The offset found and how (in the output folder)."""
ALIGNED_MP4 = "aligned.mp4"
"""The external file trimmed to the session clock's origin."""
RATE_HZ = 48000
MIN_CORRELATION = 0.5
"""The normalised correlation a tone must reach (a pure sine in silence: 1; in noise of equal power: about 0.7)."""


@dataclass
class Alignment:
    """Where the marker is in the external file and the offset to the session clock."""

    tone_at_s: float | None
    tone_correlation: float | None
    flash_at_s: float | None
    offset_s: float
    """External time = session time + offset (from the tone where found, else the flash)."""
    found_by: str
    trimmed_from_s: float


def _decode(path: Path, *args: str) -> bytes:
    command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error", "-i", str(path)]
    done = subprocess.run([*command, *args, "-"], capture_output=True, check=False)
    if done.returncode != 0:
        raise DataError(f"{path}: ffmpeg cannot decode it: {done.stderr.decode(errors='replace').strip()[-200:]}")
    return done.stdout


def find_tone(audio: np.ndarray, marker: Marker, rate_hz: int = RATE_HZ) -> tuple[float, float]:
    """Onset (s) of the marker's tone in ``audio`` and its normalised correlation (0 to 1)."""
    template = tone(rate_hz, marker.length_s, marker.tone_hz).astype(float)
    if audio.size < template.size:
        return 0.0, 0.0
    corr = signal.correlate(audio, template, mode="valid", method="fft")
    energy = np.concatenate([[0.0], np.cumsum(audio.astype(float) ** 2)])
    window = energy[template.size :] - energy[: -template.size]
    score = corr / np.sqrt(np.maximum(window, 1e-12) * np.sum(template**2))
    best = int(np.argmax(score))
    return best / rate_hz, float(score[best])


def find_flash(path: Path, fps: float) -> float | None:
    """Time (s) of the first frame that crosses half-way from the file's median brightness to white."""
    raw = _decode(path, "-an", "-vf", "scale=16:12,format=gray", "-f", "rawvideo")
    frames = np.frombuffer(raw, dtype=np.uint8).reshape(-1, 16 * 12).mean(axis=1)
    if frames.size == 0:
        return None
    threshold = (np.median(frames) + 255.0) / 2
    bright = np.flatnonzero(frames > threshold)
    if bright.size == 0 or np.median(frames) > 200:
        return None
    return float(bright[0] / fps)


@dataclass(frozen=True)
class MarkerFound:
    """Where a file's start marker is: by its tone where found, else by its flash."""

    at_s: float
    found_by: str
    tone_at_s: float | None
    tone_correlation: float | None
    flash_at_s: float | None


def find_marker(path: Path, marker: Marker) -> MarkerFound:
    """The time of ``marker`` in the video ``path``: its tone in the audio, else its flash in the frames.

    Raises
    ------
    DataError
        One line: the file does not decode, or neither the tone nor the flash is in it.
    """
    info = read_video_info(path, count_frames=False)
    tone_at = correlation = None
    if info.audio_codec is not None:
        audio = np.frombuffer(_decode(path, "-vn", "-ac", "1", "-ar", str(RATE_HZ), "-f", "f32le"), np.float32)
        tone_at, correlation = find_tone(audio, marker)
        if correlation < MIN_CORRELATION:
            tone_at = None
    flash_at = find_flash(path, info.fps)
    if tone_at is not None:
        at, by = tone_at, "tone"
    elif flash_at is not None:
        at, by = flash_at, "flash"
    else:
        raise DataError(
            f"{path}: no start marker found (no {marker.tone_hz:g} Hz tone with correlation >= "
            f"{MIN_CORRELATION} and no white flash)"
        )
    return MarkerFound(at, by, tone_at, correlation, flash_at)


def align(session: Path, external: Path, out: Path) -> Alignment:
    """Find the start marker in ``external``, write ``align.json`` and the trimmed ``aligned.mp4`` in ``out``.

    Raises
    ------
    DataError
        One line: the session has no marker, the file does not decode, or neither the tone nor
        the flash is in it.
    """
    marker = read_marker(session)
    found = find_marker(external, marker)
    offset = found.at_s - marker.tone_or_flash_start_s(found.found_by)
    out.mkdir(parents=True, exist_ok=True)
    start = max(0.0, offset)
    alignment = Alignment(found.tone_at_s, found.tone_correlation, found.flash_at_s, offset, found.found_by, start)
    # Re-encoded, not stream-copied: a copy could start only at a key frame.
    transcode(external, out / ALIGNED_MP4, video=True, audio=True, start_s=start)
    (out / ALIGN_JSON).write_text(record_json(alignment))
    return alignment


__all__ = ["ALIGNED_MP4", "ALIGN_JSON", "Alignment", "MarkerFound", "align", "find_flash", "find_marker", "find_tone"]
