"""Events and data quality of an eye-tracked headset's gaze in the world, head movement compensated.

In a headset the eye turns in the head and the head in the world. When the head turns and the eyes
counter-rotate to keep a person in view (the vestibulo-ocular reflex), the eye-in-head direction moves
as fast as the head while the gaze in the world stays still: that is a fixation, not a saccade. So the
detectors of :mod:`study.ingest.events` run here on the gaze-in-world direction, the head rotation
applied to the eye-in-head direction (:func:`study.ingest.eyegaze.world_gaze`), as Lappi (2016,
"Eye movements in the wild", Neuroscience & Biobehavioral Reviews 69, 49-68) and Agtzidis, Startsev &
Dorr (2019, "360-degree video gaze behaviour", ACM MM) classify head-free gaze:

* I-VT on the angular speed of the world direction: the great-circle angle between the unit vectors half
  a window before and after each sample, over the time between them (the same window as on a screen);
* I-DT and REMoDNaV on the world gaze's yaw (unwrapped across +-180 deg) and pitch, in degrees (a
  fixation's few degrees are far from the poles, where yaw and pitch are no longer even).

Precision (:func:`world_data_quality`) is measured as on a screen (Holmqvist, Nyström & Mulvey 2012),
inside the fixations found: RMS sample-to-sample of the great-circle steps, and the SD of each
fixation's samples on the plane tangent to its mean direction (gnomonic, in degrees).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from study.ingest.config import EventDetectionConfig
from study.ingest.events import detect_idt, detect_ivt, detect_remodnav
from study.ingest.quality import DataQuality, precision_deg


def gaze_directions(yaw_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """Unit vectors of gaze angles (Unity's axes: x right, y up, z forward; yaw right, pitch down positive).

    Examples
    --------
    >>> gaze_directions(np.array([90.0, 0.0]), np.array([0.0, 90.0])).round(6).tolist()
    [[1.0, -0.0, 0.0], [0.0, -1.0, 0.0]]
    """
    yaw, pitch = np.radians(np.asarray(yaw_deg, np.float64)), np.radians(np.asarray(pitch_deg, np.float64))
    return np.column_stack([np.sin(yaw) * np.cos(pitch), -np.sin(pitch), np.cos(yaw) * np.cos(pitch)])


def angular_speed_deg_s(time_ms: np.ndarray, directions: np.ndarray, window_ms: float) -> np.ndarray:
    """Each sample's angular speed: the great-circle angle across a window centred on it, per second.

    As :func:`study.ingest.events.speed_deg_s` (the window cut at the signal's ends, NaN where either
    end is invalid), on unit vectors instead of screen angles.

    Examples
    --------
    100 Hz, turning 1 deg per sample about the vertical: 100 deg/s everywhere.

    >>> t = np.arange(0.0, 50.0, 10.0)
    >>> angular_speed_deg_s(t, gaze_directions(np.arange(5.0), np.zeros(5)), 20.0).round(6).tolist()
    [100.0, 100.0, 100.0, 100.0, 100.0]
    """
    n = len(time_ms)
    if n < 2:
        return np.full(n, np.nan)
    period = float(np.median(np.diff(time_ms)))
    half = max(1, int(round(window_ms / period / 2)))
    index = np.arange(n)
    before, after = np.maximum(index - half, 0), np.minimum(index + half, n - 1)
    a, b = directions[before], directions[after]
    # atan2(|a x b|, a . b): exact at the small angles a fixation's steps are, where acos(a . b) is not.
    angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b)))
    return angle / ((time_ms[after] - time_ms[before]) / 1000.0)


def detect_world_events(
    time_ms: np.ndarray, yaw_deg: np.ndarray, pitch_deg: np.ndarray, config: EventDetectionConfig
) -> pd.DataFrame:
    """Fixations and saccades (and with ``remodnav`` pursuits) of the gaze in the world.

    Parameters
    ----------
    time_ms : ndarray
        Sample times, increasing (one rate).
    yaw_deg, pitch_deg : ndarray
        The gaze in the world (head rotation applied; :func:`study.ingest.eyegaze.read_eye_headset`);
        NaN where invalid.
    config : EventDetectionConfig
        The protocol's ``ingest.events`` of the VR experiment.

    Returns
    -------
    DataFrame
        :data:`study.ingest.events.DETECTED_COLUMNS`, by start time; the mean positions ``x_px``,
        ``y_px`` are the events' yaw and pitch in degrees.
    """
    time_ms = np.asarray(time_ms, np.float64)
    pitch = np.asarray(pitch_deg, np.float64)
    yaw = _unwrapped(np.asarray(yaw_deg, np.float64))
    if config.method == "remodnav":
        return detect_remodnav(time_ms, yaw, pitch, 1.0, config)
    if config.method == "idt":
        return detect_idt(time_ms, yaw, pitch, config.dispersion_threshold_deg, config.min_fixation_ms)
    speed = angular_speed_deg_s(time_ms, gaze_directions(yaw, pitch), config.velocity_window_ms)
    return detect_ivt(
        time_ms,
        yaw,
        pitch,
        config.velocity_threshold_deg_s,
        config.min_fixation_ms,
        config.velocity_window_ms,
        speed=speed,
    )


def world_data_quality(
    time_s: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, config: EventDetectionConfig, window_s: tuple[float, float]
) -> DataQuality:
    """Precision (RMS-S2S, SD) and data loss of a headset's gaze in the world over a window of its clock.

    Parameters
    ----------
    time_s : ndarray
        Sample times (s), increasing.
    yaw, pitch : ndarray
        The gaze in the world (deg); NaN where the tracker reported it invalid.
    config : EventDetectionConfig
        How the fixations precision is measured in are found (:func:`detect_world_events`).
    window_s : (float, float)
        ``[start, end)``: the clip on the headset's clock.

    Returns
    -------
    DataQuality
        No per-eye shares (the log has one combined gaze): ``valid_share_left``/``right`` NaN.

    Notes
    -----
    The expected samples are the window's duration times the log's rate (its median interval's), so
    that frames the logger dropped count as lost, as a screen tracker's missing samples do.

    Examples
    --------
    A 100 Hz second, still but for a 0.1 deg jitter on every other sample, with its last 10 samples invalid.

    >>> t = np.arange(100) / 100.0
    >>> yaw = np.where(np.arange(100) % 2 == 1, 0.1, 0.0)
    >>> yaw[90:] = np.nan
    >>> q = world_data_quality(t, yaw, np.zeros(100), EventDetectionConfig(), (0.0, 1.0))
    >>> q.fixations, round(q.precision_rms_deg, 6), round(q.data_loss_share, 6)  # every step 0.1; 10 of 100 lost
    (1, 0.1, 0.1)

    The fixation ends one sample before the invalid ones (its last velocity window reaches them): 89 samples,
    45 at 0 and 44 at 0.1 deg, an SD of ``0.1 * sqrt(45 * 44) / 89``.

    >>> round(q.precision_sd_deg, 6), round(float(0.1 * np.sqrt(45 * 44) / 89), 6)
    (0.049997, 0.049997)
    """
    time_ms = np.asarray(time_s, np.float64) * 1000.0
    start, end = window_s[0] * 1000.0, window_s[1] * 1000.0
    inside = (time_ms >= start) & (time_ms < end)
    interval = np.diff(time_ms)
    rate_hz = 1000.0 / float(np.median(interval)) if len(interval) and np.median(interval) > 0 else float("nan")
    expected = (end - start) * rate_hz / 1000.0 if np.isfinite(rate_hz) else float(inside.sum())
    expected = max(expected, float(inside.sum()))
    valid = np.isfinite(yaw) & np.isfinite(pitch) & inside
    loss = 1.0 - valid.sum() / expected if expected > 0 else float("nan")
    found = detect_world_events(time_ms, yaw, pitch, config)
    fixations = found[(found["kind"] == "fixation") & (found["start_ms"] >= start) & (found["end_ms"] < end)]
    x_deg, y_deg = _tangent_angles(time_ms, gaze_directions(yaw, pitch), fixations)
    rms, sd = precision_deg(time_ms, x_deg, y_deg, fixations)
    return DataQuality(rms, sd, float(loss), float("nan"), float("nan"), len(fixations))


def _unwrapped(yaw_deg: np.ndarray) -> np.ndarray:
    """Yaw without the jump at +-180 deg across the valid samples (NaN kept)."""
    out = yaw_deg.copy()
    ok = np.isfinite(yaw_deg)
    out[ok] = np.degrees(np.unwrap(np.radians(yaw_deg[ok])))
    return out


def _tangent_angles(time_ms: np.ndarray, directions: np.ndarray, fixations: pd.DataFrame) -> tuple[np.ndarray, ...]:
    """Each fixation's samples on the plane tangent to its mean direction, in degrees (NaN outside fixations).

    Angles ``atan(d . e / d . m)`` along the plane's horizontal ``e1`` and vertical ``e2`` (the gnomonic
    projection): a fixation's steps and spread in degrees of visual angle wherever it lies.
    """
    x, y = np.full(len(time_ms), np.nan), np.full(len(time_ms), np.nan)
    first = np.searchsorted(time_ms, fixations["start_ms"].to_numpy(np.float64), side="left")
    after = np.searchsorted(time_ms, fixations["end_ms"].to_numpy(np.float64), side="right")
    for a, b in zip(first.tolist(), after.tolist(), strict=True):
        d = directions[a:b]
        mean = np.nanmean(d, axis=0)
        mean /= np.linalg.norm(mean)
        e1 = np.cross((0.0, 1.0, 0.0), mean)  # (right of the mean direction, level)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(mean, e1)  # (up; the y of the table is down, as pitch is)
        along = d @ mean
        x[a:b] = np.degrees(np.arctan2(d @ e1, along))
        y[a:b] = -np.degrees(np.arctan2(d @ e2, along))
    return x, y
