"""Pupil Labs Neon: a native recording folder, read through Pupil Labs' ``pupil-labs-neon-recording``.

The Neon Companion app writes one folder per recording (Pupil Labs, "Neon: Recording format"; the
``pupil_labs.neon_recording`` package reads it, and it is the reference here):

* ``info.json`` -- ``start_time`` and ``duration`` (ns since 1970-01-01, UTC), ``module_serial_number``,
  ``app_version``, ``gaze_frequency`` (Hz), ``gaze_mode``, ``wearer_id``...
* ``gaze ps<N>.raw`` / ``gaze ps<N>.time`` (the real-time gaze, one pair per part of the recording) and
  ``gaze_200hz.raw`` / ``gaze_200hz.time`` (the 200 Hz gaze computed after the recording, which the
  package prefers): little-endian ``float32`` x, y per sample, the gaze in the scene camera's image
  (pixels, origin top left, 1600 x 1200), and ``int64`` ns since the epoch per sample.
* ``worn ps<N>.raw`` / ``worn_200hz.raw`` -- one ``uint8`` per gaze sample, non-zero while the glasses
  are on a face (on the gaze's ``.time``).
* ``fixations ps<N>.raw`` (fixations and saccades, told apart by their ``event_type``) and
  ``blinks ps<N>.raw`` -- the Companion's own event detection, start and end in ns.
* ``event.txt`` / ``event.time`` -- one event name per line and its ns: ``recording.begin``,
  ``recording.end``, and what the lab sent (the Companion's real-time API, ``send_event``).
* ``calibration.bin`` -- the module's camera intrinsics; the scene camera's matrix and eight distortion
  coefficients (OpenCV's rational model) turn scene-camera pixels into degrees.

The reader gives one combined gaze in scene-camera pixels (``x_px``, ``y_px``), with ``x_deg``,
``y_deg``: the angle of the gaze ray right of and below the scene camera's optical axis, from the
undistorted image point (``cv2.undistortPoints``, as Pupil Labs' own tutorials undistort), when
``calibration.bin`` is there. A sample is valid while the glasses are worn and outside the
Companion's blinks (its gaze network keeps estimating through a closed eye, where EyeLink reports the
eye lost). Times are ns since the epoch, in ms (float64 keeps 0.5 µs at today's epoch times).

The gaze is where the eye looks in the scene camera's image, not on a screen: it lines up with a screen
clip's areas of interest only when the scene camera's image is the screen's (a head in a chin rest,
the camera framed on the display); otherwise map it onto the screen first (Pupil Cloud's Marker
Mapper) and give its export as the plain gaze CSV.

Frame sync: Neon has no per-frame video messages of its own. A lab's script sends an event named
``CLIP_START`` (or ``CLIP_START <video>``) when the clip's first frame is shown, and the clip's
constant frame rate places the others (:mod:`study.ingest.clip`); per-frame ``!V VFRAME ...`` events,
when sent, are read as an ASC file's.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

import numpy as np
import pandas as pd

from study.errors import DataError
from study.ingest import build
from study.ingest.recording import EyeLinkRecording

if TYPE_CHECKING:
    from pupil_labs.neon_recording import NeonRecording
    from pupil_labs.neon_recording.timeseries import BlinkTimeseries, FixationTimeseries, SaccadeTimeseries

T = TypeVar("T")

NS_PER_MS = 1_000_000
"""Neon's clock is ns since the epoch; the recording type's is ms."""

_STREAMS = ("gaze", "worn", "fixations", "blinks", "event")
"""The streams the reader reads, as their files begin (``gaze ps1.raw``, ``gaze_200hz.time``, ``event.txt``)."""


def is_neon_recording(path: str | Path) -> bool:
    """Whether ``path`` is a Neon recording folder, or its ``info.json``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "info.json").write_text('{"module_serial_number": "578846", "start_time": 1}')
    >>> is_neon_recording(folder), is_neon_recording(folder / "info.json"), is_neon_recording(folder / "x.csv")
    (True, True, False)
    """
    path = Path(path)
    info = path / "info.json" if path.is_dir() else path
    if info.name != "info.json" or not info.is_file():
        return False
    try:
        text = json.loads(info.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(text, dict) and "module_serial_number" in text and "start_time" in text


def neon_files(path: str | Path) -> tuple[Path, list[Path]]:
    """The recording's folder and the files the reader reads (``info.json`` first).

    Examples
    --------
    >>> neon_files(Path("lab/p01/info.json"))
    (PosixPath('lab/p01'), [PosixPath('lab/p01/info.json')])
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    info = folder / "info.json"
    if not folder.is_dir():
        return folder, [info]
    others = sorted(p for p in folder.iterdir() if p.is_file() and p != info and _read_by_the_reader(p.name))
    return folder, [info, *others]


def _read_by_the_reader(name: str) -> bool:
    """Whether a file of the folder holds a stream the reader reads (``gaze ps1.raw``, ``worn_200hz.raw``...)."""
    stream = name.split(" ")[0].split("_")[0].split(".")[0]
    return stream in _STREAMS or name == "calibration.bin"


def read_neon(path: str | Path, *, frame_pattern: str | None = None) -> EyeLinkRecording:
    """Read a Neon recording folder's gaze, worn state, own events and lab events.

    Parameters
    ----------
    path : str or Path
        The recording's folder, or its ``info.json``.
    frame_pattern : str, optional
        Frame-sync pattern searched in the events (default Data Viewer's VFRAME).

    Returns
    -------
    EyeLinkRecording
        One combined gaze in scene-camera pixels (with ``x_deg``, ``y_deg`` when the recording has its
        camera calibration), in ms since the epoch; the Companion's fixations, saccades and blinks;
        ``event.txt`` as messages; the header's ``TRACKER`` (``Pupil Labs Neon``), ``SERIAL``,
        ``APP_VERSION``, ``RECORDING_ID``, ``GAZE_SPACE``.

    Raises
    ------
    DataError
        When the folder is not a Neon recording, a stream cannot be read, or times do not increase.
    """
    import pupil_labs.neon_recording as nr  # (lazy: PyAV and protobuf come with it, for the Neon reader only)

    path = Path(path)
    folder = path if path.is_dir() else path.parent
    if not is_neon_recording(folder):
        raise DataError(f"{folder}: not a Neon recording folder (expected its info.json with module_serial_number)")
    recording = nr.load(folder)
    gaze = _stream(lambda: recording.gaze, "gaze", folder)
    time_ns = np.asarray(gaze.time, dtype=np.int64)
    time_ms = time_ns / NS_PER_MS
    rows = np.arange(1, len(time_ns) + 1)
    build.check_times(time_ms, rows, folder / "gaze", "gaze time")
    point = np.asarray(gaze.point, dtype=np.float64)
    x, y = point[:, 0], point[:, 1]
    valid = np.isfinite(x) & np.isfinite(y) & _worn(recording, time_ns)
    events = _events(recording)
    for start, end in events.loc[events["kind"] == "blink", ["start_ms", "end_ms"]].itertuples(index=False):
        valid &= ~((time_ms >= start) & (time_ms <= end))
    header = {
        "TRACKER": "Pupil Labs Neon",
        "SERIAL": str(recording.device_serial or ""),
        "APP_VERSION": str(recording.info.get("app_version", "")),
        "RECORDING_ID": str(recording.id or ""),
        "GAZE_SPACE": "scene camera (px, origin top left)",
    }
    read = build.TrackerSamples(
        time_ms,
        {"": build.Eye(np.where(valid, x, np.nan), np.where(valid, y, np.nan), np.full(len(x), np.nan))},
        rows,
        _messages(recording),
        events=events,
        rate_hz=float(recording.info["gaze_frequency"]) if recording.info.get("gaze_frequency") else None,
        header=header,
    )
    built = build.tracker_recording(folder / "info.json", read, frame_pattern)
    try:
        calibration = recording.calibration
    except (OSError, ValueError, IndexError):  # (the package's reader of a short file indexes an empty array)
        size = (folder / "calibration.bin").stat().st_size
        raise DataError(
            f"{folder / 'calibration.bin'}: not a Neon camera calibration ({size} bytes, expected 803)"
        ) from None
    if calibration is None:
        return built
    x_deg, y_deg = scene_camera_deg(
        built.samples["x_px"].to_numpy(),
        built.samples["y_px"].to_numpy(),
        calibration.scene_camera_matrix,
        calibration.scene_distortion_coefficients,
    )
    return replace(built, samples=built.samples.assign(x_deg=x_deg, y_deg=y_deg))


def scene_camera_deg(
    x_px: np.ndarray, y_px: np.ndarray, camera_matrix: np.ndarray, distortion: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Scene-camera pixels as the gaze ray's angles right of and below the optical axis, in degrees.

    Parameters
    ----------
    x_px, y_px : ndarray
        Image points (NaN stays NaN).
    camera_matrix : ndarray, shape (3, 3)
    distortion : ndarray
        OpenCV's distortion coefficients (Neon's eight: k1, k2, p1, p2, k3, k4, k5, k6).

    Returns
    -------
    (ndarray, ndarray)
        ``atan(x_n)`` and ``atan(y_n)`` of the undistorted normalised point ``(x_n, y_n, 1)``.

    Examples
    --------
    The principal point is straight ahead; a point one focal length right of it, without distortion, 45 deg.

    >>> K = np.array([[900.0, 0, 800], [0, 900, 600], [0, 0, 1]])
    >>> x, y = scene_camera_deg(np.array([800.0, 1700.0]), np.array([600.0, 600.0]), K, np.zeros(8))
    >>> np.round(x, 6).tolist(), np.round(y, 6).tolist()
    ([0.0, 45.0], [0.0, 0.0])
    """
    import cv2  # (lazy: only the Neon reader undistorts)

    x_px, y_px = np.asarray(x_px, np.float64), np.asarray(y_px, np.float64)
    points = np.column_stack([x_px, y_px]).reshape(-1, 1, 2)
    ok = np.isfinite(points).all(axis=2).ravel()
    normal = np.full((len(x_px), 2), np.nan)
    if ok.any():
        undistorted = cv2.undistortPoints(points[ok], np.asarray(camera_matrix, np.float64), np.asarray(distortion))
        normal[ok] = undistorted.reshape(-1, 2)
    return np.degrees(np.arctan(normal[:, 0])), np.degrees(np.arctan(normal[:, 1]))


def _stream(get: Callable[[], T], name: str, folder: Path) -> T:
    """One of the recording's streams (``get`` reads it), or a one-line refusal naming it."""
    import pupil_labs.neon_recording as nr

    try:
        return get()
    except nr.NeonRecording.SensorError as error:
        cause = error.__cause__ or error
        raise DataError(f"{folder}: the Neon recording's {name} stream cannot be read ({cause})") from None


def _optional(get: Callable[[], T]) -> T | None:
    """A stream the recording may lack (the Companion's events, the worn state): None when it does."""
    import pupil_labs.neon_recording as nr

    try:
        return get()
    except nr.NeonRecording.SensorError:
        return None


def _worn(recording: NeonRecording, time_ns: np.ndarray) -> np.ndarray:
    """Per gaze sample, whether the glasses were worn (every sample, without the worn stream)."""
    worn = _optional(lambda: recording.worn)
    if worn is None or len(worn) == 0:
        return np.ones(len(time_ns), bool)
    worn_time = np.asarray(worn.time, np.int64)
    at = np.clip(np.searchsorted(worn_time, time_ns, side="right") - 1, 0, len(worn_time) - 1)
    return np.asarray(worn.worn)[at] > 0


def _events(recording: NeonRecording) -> pd.DataFrame:
    """The Companion's fixations, saccades and blinks as the recording's events table."""
    tables = []
    streams: list[tuple[str, Callable[[], FixationTimeseries | SaccadeTimeseries | BlinkTimeseries]]] = [
        ("fixation", lambda: recording.fixations),
        ("saccade", lambda: recording.saccades),
        ("blink", lambda: recording.blinks),
    ]
    for kind, get in streams:
        found = _optional(get)
        if found is None or len(found) == 0:
            continue
        start = np.asarray(found.start_time, np.int64) / NS_PER_MS
        end = np.asarray(found.stop_time, np.int64) / NS_PER_MS
        tables.append(
            pd.DataFrame(
                {
                    "kind": kind,
                    "eye": "",
                    "start_ms": start,
                    "end_ms": end,
                    "duration_ms": end - start,
                    "block": 0,
                    "line": np.arange(1, len(start) + 1),
                    "complete": True,
                }
            )
        )
    if not tables:
        return build.empty_events()
    table = pd.concat(tables, ignore_index=True).sort_values("start_ms", kind="stable").reset_index(drop=True)
    return table[list(build.EVENT_COLUMNS)]


def _messages(recording: NeonRecording) -> pd.DataFrame:
    """``event.txt`` with its times, as messages (their line in ``event.txt``)."""
    events = _optional(lambda: recording.events)
    if events is None or len(events) == 0:
        return build.messages_table(np.empty(0), [], np.empty(0, np.int64))
    time_ms = np.asarray(events.time, np.int64) / NS_PER_MS
    return build.messages_table(time_ms, [str(e) for e in events.event], np.arange(1, len(time_ms) + 1))
