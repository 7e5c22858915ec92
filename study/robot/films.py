"""Filmed sessions as the survey's videos: each checked, made browser-safe and blinded as the renders are.

The paper's respondents rated two filmed 2-minute videos of the real Nao (section 4.4, Figure 9).
With ``robot.films`` the robot stage imports one film per condition instead of rendering: each is
checked (:func:`check_film`: it decodes, its length against ``robot.duration_s``, its frame rate,
its size and whether it has sound), written as an MP4 the survey's browsers play
(:func:`import_film`: H.264 yuv420p and AAC with the index in front; a film already so is copied
stream by stream, one whose codec, pixel format or sound is not re-encoded, one in another
container or with its index at the end remuxed), optionally cut at the session recorder's start
marker (:func:`study.robot.align.find_marker`), and named as a rendered video is named
(:func:`study.robot.files.blinded_names` from the stage seed, ``blinding.json``). The survey, the
analysis and the report then read them through :func:`study.robot.files.read_blinding` as they read
renders; ``films.json`` (:func:`study.robot.files.write_films`) keeps each film's source for the
report.
"""

from __future__ import annotations

import logging
import re
import subprocess
from dataclasses import replace
from pathlib import Path

import imageio_ffmpeg

from study._manifest import hash_file
from study._video import VideoInfo, read_video_info, top_level_boxes, transcode
from study.errors import DataError
from study.progress import Progress
from study.robot.align import find_marker
from study.robot.config import FilmsConfig
from study.robot.files import Film, blinded_names, video_file, write_blinding, write_films
from study.robot.session import Marker

log = logging.getLogger("study")

BROWSER_VIDEO = ("h264", "yuv420p")
"""The video codec and pixel format every browser plays in an MP4 (4:2:0 8-bit H.264)."""
BROWSER_AUDIO = "aac"
"""The sound codec every browser plays in an MP4."""


def decode_check(path: Path) -> VideoInfo:
    """The film's streams, once all of its video has decoded without an error (its frames counted then).

    Raises
    ------
    DataError
        One line: the file is missing, holds no video stream, or its frames do not decode.
    """
    info = read_video_info(path, count_frames=False)
    done = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-nostdin", "-v", "error", "-stats", "-i", str(path)]
        + ["-map", "0:v:0", "-f", "null", "-"],
        capture_output=True,
        check=False,
    )
    # -stats writes its progress lines ("frame=  50 fps=..."), each ended by a carriage return, among the errors.
    lines = [line.strip() for line in re.split(r"[\r\n]+", done.stderr.decode("utf-8", "replace")) if line.strip()]
    counted = [int(m.group(1)) for line in lines if (m := re.match(r"frame=\s*(\d+)", line))]
    errors = [line for line in lines if not line.startswith("frame=")]
    frames = counted[-1] if counted else 0
    if done.returncode != 0 or errors or frames == 0:
        # The first error is the decoder's own (ffmpeg prefixes it with the decoder's address).
        why = re.sub(r"^\[[^]]*@ 0x[0-9a-f]+\] ", "", errors[0]) if errors else "no frame decodes"
        raise DataError(f"{path}: does not decode as a video ({info.video_codec}): {why}")
    return replace(info, frames=frames)


def check_film(path: Path, info: VideoInfo, config: FilmsConfig, duration_s: float, length_s: float) -> None:
    """Refuse a film whose length, frame rate, size or sound is not what the protocol declares.

    ``length_s`` is what is kept of it (all of it, or from its start marker on).

    Raises
    ------
    DataError
        One line naming the file, what it has and what was expected.
    """
    tolerance = config.duration_tolerance_s
    if abs(length_s - duration_s) > tolerance:
        kept = "" if length_s == info.duration_s else f" after its start marker (of {info.duration_s:.2f} s)"
        raise DataError(
            f"{path}: lasts {length_s:.2f} s{kept}, expected robot.duration_s {duration_s:g} s within "
            f"robot.films.duration_tolerance_s {tolerance:g} s"
        )
    if info.fps < config.min_fps:
        raise DataError(f"{path}: {info.fps:g} fps, expected at least robot.films.min_fps {config.min_fps:g}")
    if info.height_px < config.min_height_px:
        raise DataError(
            f"{path}: {info.width_px} x {info.height_px} px, expected at least robot.films.min_height_px "
            f"{config.min_height_px} px high"
        )
    if config.audio == "required" and info.audio_codec is None:
        raise DataError(f"{path}: has no sound, expected an audio stream (robot.films.audio: required)")


def conversion(path: Path, info: VideoInfo) -> tuple[bool, bool, list[str]]:
    """Whether the video and the sound need re-encoding, and every reason the file cannot be served as it is.

    A reason without a re-encoding (another container, the index at the end) is mended by
    remuxing: the streams are copied into an MP4 with the index in front.
    """
    video = (info.video_codec, info.pix_fmt) != BROWSER_VIDEO or info.width_px % 2 or info.height_px % 2
    audio = info.audio_codec is not None and info.audio_codec != BROWSER_AUDIO
    reasons = []
    if video:
        reasons.append(f"video {info.video_codec} {info.pix_fmt} {info.width_px}x{info.height_px}, not H.264 yuv420p")
    if audio:
        reasons.append(f"sound {info.audio_codec}, not AAC")
    if not _is_mp4(path):
        reasons.append(f"container {info.container}, not MP4")
    elif not info.faststart:
        reasons.append("index (moov) after the samples (mdat)")
    return bool(video), audio, reasons


def _is_mp4(path: Path) -> bool:
    """An ISO MP4 (its first box ``ftyp``, whose major brand is not QuickTime's ``qt  ``)."""
    try:
        boxes = top_level_boxes(path)
    except DataError:
        return False
    with path.open("rb") as file:
        brand = file.read(12)[8:12]
    return bool(boxes) and boxes[0].kind == "ftyp" and brand != b"qt  "


def import_film(condition: str, source: Path, target: Path, config: FilmsConfig, duration_s: float) -> Film:
    """Check ``source``, write it to ``target`` as a browser-safe MP4, and say what was done.

    Raises
    ------
    DataError
        One line naming the file: it does not decode, a check fails (:func:`check_film`), its
        start marker is not found, or ffmpeg cannot convert it.
    """
    info = decode_check(source)
    start_s = None
    length_s = info.duration_s
    if config.trim_to_marker:
        marker = Marker(start_s=0.0)  # the session recorder's tone and flash (study.robot.session)
        # The session starts as the marker ends; it lasts robot.duration_s (a camera runs on after it).
        start_s = find_marker(source, marker).at_s + marker.length_s
        length_s = min(info.duration_s - start_s, duration_s)
    check_film(source, info, config, duration_s, length_s)
    video, audio, reasons = conversion(source, info)
    if start_s is not None:
        transcode(source, target, video=True, audio=True, start_s=start_s, length_s=length_s)
        action = "cut at the start marker and re-encoded"
    else:
        # A film already browser-safe has its streams copied all the same, not its bytes: its
        # metadata (a camera's title, date or file name) could tell the condition.
        transcode(source, target, video=video, audio=audio)
        action = "re-encoded" if video or audio else "remuxed" if reasons else "copied"
    served = read_video_info(target, count_frames=False)
    if served.audio_codec is None:
        log.info("%s: film of %s has no sound; the survey plays it silent", source.name, condition)
    return Film(
        condition=condition,
        name=target.name,
        source=source.name,
        source_sha256=hash_file(source),
        source_codec=info.video_codec,
        source_audio_codec=info.audio_codec,
        source_duration_s=round(info.duration_s, 3),
        action=action,
        reasons=tuple(reasons),
        trimmed_from_s=None if start_s is None else round(start_s, 3),
        duration_s=round(served.duration_s, 3),
        fps=served.fps,
        width_px=served.width_px,
        height_px=served.height_px,
        video_codec=served.video_codec,
        audio_codec=served.audio_codec,
    )


def import_films(config: FilmsConfig, duration_s: float, out: Path, seed: int, progress: Progress) -> str:
    """Import every condition's film into the robot stage's folder ``out``; returns the stage's summary line.

    Raises
    ------
    DataError
        One line naming the file that fails, or a film given for two conditions (nothing is kept: the
        runner drops the stage's folder).
    """
    names = blinded_names(seed, list(config.videos))
    first: dict[str, str] = {}
    for condition, source in config.videos.items():
        twin = first.setdefault(hash_file(Path(source)), condition)
        if twin != condition:
            raise DataError(
                f"{source}: the same bytes as {Path(config.videos[twin]).name} (condition {twin!r}); each condition "
                "needs a film of its own"
            )
    films = []
    with progress.task("robot: importing the films", total=len(names)) as task:
        for condition, source in config.videos.items():
            target = video_file(out, names[condition])
            target.parent.mkdir(parents=True, exist_ok=True)
            films.append(import_film(condition, Path(source), target, config, duration_s))
            task.advance()
    write_films(out, films)
    write_blinding(out, names)
    done = ", ".join(f"{f.condition} {f.action} ({f.duration_s:g} s, {'sound' if f.audio_codec else 'silent'})"
                     for f in films)  # fmt: skip
    return f"{len(films)} filmed videos imported: {done}"


__all__ = ["BROWSER_AUDIO", "BROWSER_VIDEO", "check_film", "conversion", "decode_check", "import_film", "import_films"]
