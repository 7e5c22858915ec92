"""Offline eye-movement event detection on any recording: I-VT, I-DT and smooth pursuit (REMoDNaV).

Tracker exports without online events (most but EyeLink's) need fixations found from the samples, and
the people in the clips move, so pursuit matters. Three detectors, chosen by
:class:`study.ingest.config.EventDetectionConfig` (``method``):

* ``ivt``, velocity threshold identification (Salvucci & Goldberg 2000, "Identifying fixations and
  saccades in eye-tracking protocols", ETRA): a sample is a fixation sample when its point-to-point
  velocity is below the threshold; runs of them are fixations, runs above it saccades.
* ``idt``, dispersion threshold identification (the same paper): a window of the minimum duration whose
  dispersion ``(max x - min x) + (max y - min y)`` is within the threshold is a fixation, grown while it
  stays within; fixations only.
* ``remodnav`` (Dar, Wagner & Hanke 2021, "REMoDNaV: robust eye-movement classification for dynamic
  stimulation", Behavior Research Methods 53, 399-414), through the ``remodnav`` package: adaptive
  saccade thresholds, post-saccadic oscillations, and fixations told from smooth pursuit.

All work in degrees of visual angle from the display's geometry (:class:`ScreenGeometry`), on the gaze
of :meth:`EyeLinkRecording.gaze_arrays` (invalid samples are gaps that no event spans), and give one
table (:data:`DETECTED_COLUMNS`) with the tracker's times: an event starts at its first sample and ends
at its last, its duration one sample more (as EyeLink's EFIX counts it), so that detected and recorded
events compare directly (:func:`fixation_agreement`).
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.ingest.config import EventDetectionConfig
from study.ingest.recording import EyeLinkRecording

DETECTED_COLUMNS = ("kind", "start_ms", "end_ms", "duration_ms", "x_px", "y_px", "amplitude_deg", "peak_velocity_deg_s")
"""The columns of a detected events table: ``kind`` (fixation, saccade, pursuit, pso), times in the
tracker's ms, the mean position (fixation, pursuit), the amplitude and peak velocity (saccade, pso)."""

_REMODNAV_KINDS = {
    "FIXA": "fixation",
    "PURS": "pursuit",
    "SACC": "saccade",
    "ISAC": "saccade",
    "HPSO": "pso",
    "LPSO": "pso",
    "IHPS": "pso",
    "ILPS": "pso",
}


@dataclass(frozen=True)
class ScreenGeometry:
    """The display in the tracker's gaze coordinates and in the room, for pixels to degrees.

    Examples
    --------
    >>> g = ScreenGeometry(1920, 1080, 0.531, 0.299, 0.6)
    >>> round(float(g.to_deg(np.array([1920.0]), np.array([540.0]))[0][0]), 2)  # the right edge
    23.87
    """

    width_px: int
    height_px: int
    width_m: float
    height_m: float
    distance_m: float

    def to_deg(self, x_px: np.ndarray, y_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gaze positions as visual angles from the screen's centre (x right, y down), in degrees.

        Each axis ``atan(offset_m / distance_m)``, as pymovements' ``pix2deg`` converts (the eye in
        front of the centre).
        """
        x_m = (np.asarray(x_px, dtype=np.float64) - self.width_px / 2) * (self.width_m / self.width_px)
        y_m = (np.asarray(y_px, dtype=np.float64) - self.height_px / 2) * (self.height_m / self.height_px)
        return np.degrees(np.arctan2(x_m, self.distance_m)), np.degrees(np.arctan2(y_m, self.distance_m))

    @property
    def deg_per_px(self) -> float:
        """Degrees per pixel at the centre, horizontally (remodnav's ``px2deg``, from its ``deg_per_pixel``)."""
        return math.degrees(math.atan2(0.5 * self.width_m, self.distance_m)) / (0.5 * self.width_px)


def detect_events(
    recording: EyeLinkRecording, config: EventDetectionConfig, geometry: ScreenGeometry, *, eye: str = "auto"
) -> pd.DataFrame:
    """Fixations, saccades and (with ``remodnav``) pursuits of a recording, found from its samples.

    Parameters
    ----------
    recording : EyeLinkRecording
        Any reader's recording (its samples' gaze per :meth:`EyeLinkRecording.gaze_arrays`).
    config : EventDetectionConfig
        The method and its thresholds (the protocol's ``ingest.events``).
    geometry : ScreenGeometry
    eye : {"auto", "left", "right"}
        As for :meth:`EyeLinkRecording.gaze`.

    Returns
    -------
    DataFrame
        :data:`DETECTED_COLUMNS` and ``block``, by start time; each block detected on its own (no event
        spans the gap between two).
    """
    gaze = recording.gaze_arrays(eye, with_pupil=False)
    tables = []
    for block in np.unique(gaze.block):
        rows = gaze.block == block
        time_ms, x_px, y_px = gaze.time_ms[rows], gaze.x_px[rows], gaze.y_px[rows]
        if config.method == "remodnav":
            found = detect_remodnav(time_ms, x_px, y_px, geometry.deg_per_px, config)
        else:
            x_deg, y_deg = geometry.to_deg(x_px, y_px)
            if config.method == "ivt":
                found = detect_ivt(
                    time_ms,
                    x_deg,
                    y_deg,
                    config.velocity_threshold_deg_s,
                    config.min_fixation_ms,
                    config.velocity_window_ms,
                )
            else:
                found = detect_idt(time_ms, x_deg, y_deg, config.dispersion_threshold_deg, config.min_fixation_ms)
            found = _with_pixels(found, time_ms, x_px, y_px)
        tables.append(found.assign(block=np.int32(block)))
    if not tables:
        return _empty().assign(block=np.empty(0, np.int32))
    table = pd.concat(tables, ignore_index=True)
    return table.sort_values("start_ms", kind="stable", ignore_index=True)


def detect_ivt(
    time_ms: np.ndarray,
    x_deg: np.ndarray,
    y_deg: np.ndarray,
    threshold_deg_s: float,
    min_fixation_ms: float,
    window_ms: float = 20.0,
    *,
    speed: np.ndarray | None = None,
) -> pd.DataFrame:
    """Velocity-threshold identification (I-VT, Salvucci & Goldberg 2000).

    Parameters
    ----------
    time_ms, x_deg, y_deg : ndarray
        Sample times (increasing, one rate) and gaze angles; NaN where invalid.
    threshold_deg_s : float
        A sample slower than this is a fixation sample.
    min_fixation_ms : float
        Shorter runs of fixation samples are not fixations (nor saccades).
    window_ms : float
        The velocity's window (:func:`speed_deg_s`).
    speed : ndarray, optional
        Each sample's speed (deg/s) when the caller measures it otherwise (a headset's gaze in the world:
        :func:`study.ingest.world_gaze.angular_speed_deg_s`); default :func:`speed_deg_s` of ``x_deg``, ``y_deg``.

    Returns
    -------
    DataFrame
        :data:`DETECTED_COLUMNS`, fixations and saccades; positions in degrees in ``x_px``/``y_px`` until
        :func:`detect_events` puts the pixels there.

    Notes
    -----
    A sample's velocity is taken over ``window_ms`` around it (:func:`speed_deg_s`), so a sample within
    half a window of an invalid one has none and belongs to no event.

    Examples
    --------
    >>> t = np.arange(0.0, 300.0)  # 1000 Hz: still, a 10 deg jump in 20 ms, still
    >>> x = np.concatenate([np.zeros(140), np.linspace(0, 10, 20), np.full(140, 10.0)])
    >>> detect_ivt(t, x, np.zeros(300), 20.0, 50.0, 2.0)[["kind", "start_ms", "end_ms"]].values.tolist()
    [['fixation', 0.0, 139.0], ['saccade', 140.0, 159.0], ['fixation', 160.0, 299.0]]
    """
    speed = speed_deg_s(time_ms, x_deg, y_deg, window_ms) if speed is None else speed
    slow = speed < threshold_deg_s
    fast = speed >= threshold_deg_s  # (NaN is neither)
    period = _period_ms(time_ms)
    rows = []
    for kind, mask in (("fixation", slow), ("saccade", fast)):
        for start, end in _runs(mask, time_ms):
            duration = time_ms[end - 1] - time_ms[start] + period
            if kind == "fixation" and duration < min_fixation_ms:
                continue
            rows.append(_row(kind, time_ms, x_deg, y_deg, speed, start, end, period))
    return _table(rows)


def detect_idt(
    time_ms: np.ndarray, x_deg: np.ndarray, y_deg: np.ndarray, dispersion_deg: float, min_fixation_ms: float
) -> pd.DataFrame:
    """Dispersion-threshold identification (I-DT, Salvucci & Goldberg 2000): fixations.

    Parameters
    ----------
    time_ms, x_deg, y_deg : ndarray
        As for :func:`detect_ivt`.
    dispersion_deg : float
        The largest ``(max x - min x) + (max y - min y)`` of a fixation's samples.
    min_fixation_ms : float
        The window a fixation starts as (and so its least duration).

    Returns
    -------
    DataFrame
        :data:`DETECTED_COLUMNS`, fixations only.

    Examples
    --------
    >>> t = np.arange(0.0, 300.0)
    >>> x = np.concatenate([np.zeros(140), np.linspace(0, 10, 20), np.full(140, 10.0)])
    >>> detect_idt(t, x, np.zeros(300), 1.0, 100.0)[["kind", "start_ms", "end_ms"]].values.tolist()
    [['fixation', 0.0, 141.0], ['fixation', 158.0, 299.0]]
    """
    n = len(time_ms)
    period = _period_ms(time_ms)
    window = max(1, math.ceil(min_fixation_ms / period - 1e-9))
    valid = np.isfinite(x_deg) & np.isfinite(y_deg)
    # (A gap in time ends a fixation as an invalid sample does: its first sample starts a new window.)
    after_gap = np.zeros(n, dtype=bool)
    after_gap[_gaps(time_ms)] = True
    rows = []
    start = 0
    no_speed = np.full(n, np.nan)  # (fixations only: the table's peak velocity is a saccade's)
    while start + window <= n:
        end = start + window
        if not valid[start:end].all() or after_gap[start + 1 : end].any():
            start += 1
            continue
        lo_x, hi_x = x_deg[start:end].min(), x_deg[start:end].max()
        lo_y, hi_y = y_deg[start:end].min(), y_deg[start:end].max()
        if (hi_x - lo_x) + (hi_y - lo_y) > dispersion_deg:
            start += 1
            continue
        # Grow the window while the next sample keeps the dispersion within the threshold.
        while end < n and valid[end] and not after_gap[end]:
            nx, ny = x_deg[end], y_deg[end]
            wider = (max(hi_x, nx) - min(lo_x, nx)) + (max(hi_y, ny) - min(lo_y, ny))
            if wider > dispersion_deg:
                break
            lo_x, hi_x, lo_y, hi_y = min(lo_x, nx), max(hi_x, nx), min(lo_y, ny), max(hi_y, ny)
            end += 1
        rows.append(_row("fixation", time_ms, x_deg, y_deg, no_speed, start, end, period))
        start = end
    return _table(rows)


def detect_remodnav(
    time_ms: np.ndarray, x_px: np.ndarray, y_px: np.ndarray, deg_per_px: float, config: EventDetectionConfig
) -> pd.DataFrame:
    """REMoDNaV (Dar, Wagner & Hanke 2021) on one block: fixations, saccades, post-saccadic oscillations, pursuits.

    Parameters
    ----------
    time_ms, x_px, y_px : ndarray
        One block's samples (one rate, no gaps in time); NaN where invalid.
    deg_per_px : float
        remodnav's one pixel-to-degree factor: a screen's :attr:`ScreenGeometry.deg_per_px`, 1 for angles.
    config : EventDetectionConfig
        ``pursuit_velocity_threshold_deg_s`` and ``min_fixation_ms`` (remodnav's ``pursuit_velthresh`` and
        ``min_fixation_duration``); its other parameters keep remodnav's defaults, the paper's.

    Returns
    -------
    DataFrame
        :data:`DETECTED_COLUMNS`.
    """
    from remodnav.clf import EyegazeClassifier  # (imported on use: it imports matplotlib)

    period = _period_ms(time_ms)
    rate_hz = 1000.0 / period
    # Its Savitzky-Golay window (19 ms, the paper's) must be an odd number of samples at this rate.
    savgol = int(round(0.019 * rate_hz))
    savgol += savgol % 2 == 0
    # The filter fits a polynomial to each end's first window, which must be valid: start and stop there.
    full = np.convolve(np.isfinite(x_px) & np.isfinite(y_px), np.ones(savgol, dtype=int), mode="valid") == savgol
    whole = np.flatnonzero(full)
    if len(whole) == 0 or whole[-1] + savgol - whole[0] < rate_hz:  # (its saccade context window is a second)
        return _empty()
    time_ms, x_px, y_px = (a[whole[0] : whole[-1] + savgol] for a in (time_ms, x_px, y_px))
    classifier = EyegazeClassifier(
        px2deg=deg_per_px,
        sampling_rate=rate_hz,
        pursuit_velthresh=config.pursuit_velocity_threshold_deg_s,
        min_fixation_duration=config.min_fixation_ms / 1000.0,
    )
    columns = [np.asarray(x_px, np.float64), np.asarray(y_px, np.float64)]
    data = np.rec.fromarrays(columns, dtype=[("x", np.float64), ("y", np.float64)])
    log = logging.getLogger("remodnav.clf")
    level = log.level
    log.setLevel(logging.ERROR)  # (a warning per sample faster than 1000 deg/s, as blinks' edges are)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # (its numpy.core.records)
            prepared = classifier.preproc(data, savgol_length=(savgol + 0.5) / rate_hz)
            found = classifier(prepared)
    finally:
        log.setLevel(level)
    rows = []
    t0 = float(time_ms[0])
    for event in found:
        start = t0 + round(event["start_time"] * rate_hz) * period
        end = t0 + (round(event["end_time"] * rate_hz) - 1) * period  # (its end is the sample after)
        kind = _REMODNAV_KINDS.get(event["label"], event["label"].lower())
        moving = kind in ("saccade", "pso")
        rows.append(
            {
                "kind": kind,
                "start_ms": start,
                "end_ms": end,
                "duration_ms": end - start + period,
                "x_px": np.nan if moving else (event["start_x"] + event["end_x"]) / 2,
                "y_px": np.nan if moving else (event["start_y"] + event["end_y"]) / 2,
                "amplitude_deg": float(event["amp"]) if moving else np.nan,
                "peak_velocity_deg_s": float(event["peak_vel"]) if moving else np.nan,
            }
        )
    return _table(rows)


@dataclass(frozen=True)
class FixationAgreement:
    """How a detector's fixations agree with the tracker's own (:func:`fixation_agreement`)."""

    n_recorded: int
    n_detected: int
    n_matched: int
    """Recorded fixations that overlap a detected one (each matched to the one it overlaps most)."""
    onset_mae_ms: float
    """Mean absolute onset difference of the matched pairs."""
    duration_mae_ms: float
    """Mean absolute duration difference of the matched pairs."""
    onset_within_20ms: float
    """Share of the matched pairs whose onsets differ by at most 20 ms."""

    @property
    def matched_share(self) -> float:
        """Share of the recorded fixations matched."""
        return self.n_matched / self.n_recorded if self.n_recorded else float("nan")


def fixation_agreement(detected: pd.DataFrame, recorded: pd.DataFrame) -> FixationAgreement:
    """Agreement of detected fixations with recorded ones (e.g. EyeLink's EFIX): onsets and durations.

    Parameters
    ----------
    detected, recorded : DataFrame
        With ``kind``, ``start_ms``, ``end_ms``, ``duration_ms``; only the fixations are compared.

    Returns
    -------
    FixationAgreement

    Examples
    --------
    >>> rec = pd.DataFrame({"kind": ["fixation"] * 2, "start_ms": [0.0, 300.0], "end_ms": [199.0, 599.0],
    ...                     "duration_ms": [200.0, 300.0]})
    >>> det = rec.assign(start_ms=[10.0, 300.0], duration_ms=[190.0, 300.0])
    >>> a = fixation_agreement(det, rec)
    >>> a.n_matched, a.onset_mae_ms, a.duration_mae_ms, a.onset_within_20ms
    (2, 5.0, 5.0, 1.0)
    """
    mine = detected[detected["kind"] == "fixation"]
    theirs = recorded[recorded["kind"] == "fixation"]
    d_start, d_end = mine["start_ms"].to_numpy(np.float64), mine["end_ms"].to_numpy(np.float64)
    d_duration = mine["duration_ms"].to_numpy(np.float64)
    onsets, durations = [], []
    for start, end, duration in zip(
        theirs["start_ms"].to_numpy(np.float64),
        theirs["end_ms"].to_numpy(np.float64),
        theirs["duration_ms"].to_numpy(np.float64),
        strict=True,
    ):
        overlap = np.minimum(d_end, end) - np.maximum(d_start, start)
        if not len(overlap) or overlap.max() < 0:
            continue
        best = int(np.argmax(overlap))
        onsets.append(d_start[best] - start)
        durations.append(d_duration[best] - duration)
    onset, duration = np.abs(np.array(onsets)), np.abs(np.array(durations))
    return FixationAgreement(
        n_recorded=len(theirs),
        n_detected=len(mine),
        n_matched=len(onsets),
        onset_mae_ms=float(onset.mean()) if len(onset) else float("nan"),
        duration_mae_ms=float(duration.mean()) if len(duration) else float("nan"),
        onset_within_20ms=float((onset <= 20).mean()) if len(onset) else float("nan"),
    )


def speed_deg_s(time_ms: np.ndarray, x_deg: np.ndarray, y_deg: np.ndarray, window_ms: float) -> np.ndarray:
    """Each sample's angular speed over a window centred on it (Olsen 2012's velocity for the Tobii I-VT filter).

    The distance between the samples half a window before and after, over the time between them; at the
    ends of the signal the window is cut. A window of two sample periods or less is the central difference.

    Parameters
    ----------
    time_ms, x_deg, y_deg : ndarray
    window_ms : float

    Returns
    -------
    ndarray
        deg/s; NaN where either end of the window is invalid.

    Examples
    --------
    >>> speed_deg_s(np.arange(5.0), np.array([0.0, 0.0, 0.1, 0.2, 0.2]), np.zeros(5), 2.0).round(1).tolist()
    [0.0, 50.0, 100.0, 50.0, 0.0]
    """
    n = len(time_ms)
    if n < 2:
        return np.full(n, np.nan)
    half = max(1, int(round(window_ms / _period_ms(time_ms) / 2)))
    index = np.arange(n)
    before, after = np.maximum(index - half, 0), np.minimum(index + half, n - 1)
    seconds = (time_ms[after] - time_ms[before]) / 1000.0
    with np.errstate(invalid="ignore"):
        return np.hypot(x_deg[after] - x_deg[before], y_deg[after] - y_deg[before]) / seconds


def _period_ms(time_ms: np.ndarray) -> float:
    """The sample period: the median step (one rate per block)."""
    return float(np.median(np.diff(time_ms))) if len(time_ms) > 1 else 1.0


def _runs(mask: np.ndarray, time_ms: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` of each run of True, cut where the samples skip time (a gap in the recording)."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    runs = zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True)
    gaps = _gaps(time_ms)
    out = []
    for start, end in runs:
        cuts = gaps[(gaps > start) & (gaps < end)].tolist()
        bounds = [start, *cuts, end]
        out += list(zip(bounds[:-1], bounds[1:], strict=True))
    return out


def _gaps(time_ms: np.ndarray) -> np.ndarray:
    """The samples that come more than one and a half periods after the one before."""
    return np.flatnonzero(np.diff(time_ms) > 1.5 * _period_ms(time_ms)) + 1


def _row(
    kind: str,
    time_ms: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    speed: np.ndarray,
    start: int,
    end: int,
    period: float,
) -> dict[str, object]:
    moving = kind == "saccade"
    return {
        "kind": kind,
        "start_ms": float(time_ms[start]),
        "end_ms": float(time_ms[end - 1]),
        "duration_ms": float(time_ms[end - 1] - time_ms[start] + period),
        "x_px": np.nan if moving else float(np.nanmean(x[start:end])),
        "y_px": np.nan if moving else float(np.nanmean(y[start:end])),
        "amplitude_deg": float(np.hypot(x[end - 1] - x[start], y[end - 1] - y[start])) if moving else np.nan,
        "peak_velocity_deg_s": float(np.nanmax(speed[start:end])) if moving else np.nan,
    }


def _with_pixels(table: pd.DataFrame, time_ms: np.ndarray, x_px: np.ndarray, y_px: np.ndarray) -> pd.DataFrame:
    """The mean positions in pixels (the detectors averaged degrees), over each event's samples."""
    if not len(table):
        return table
    first = np.searchsorted(time_ms, table["start_ms"].to_numpy())
    after = np.searchsorted(time_ms, table["end_ms"].to_numpy(), side="right")
    still = (table["kind"] != "saccade").to_numpy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        table["x_px"] = [np.nanmean(x_px[a:b]) if s else np.nan for a, b, s in zip(first, after, still, strict=True)]
        table["y_px"] = [np.nanmean(y_px[a:b]) if s else np.nan for a, b, s in zip(first, after, still, strict=True)]
    return table


def _table(rows: list[dict[str, object]]) -> pd.DataFrame:
    if not rows:
        return _empty()
    table = pd.DataFrame(rows, columns=list(DETECTED_COLUMNS))
    return table.sort_values("start_ms", kind="stable", ignore_index=True)


def _empty() -> pd.DataFrame:
    table = pd.DataFrame({name: np.empty(0) for name in DETECTED_COLUMNS})
    return table.astype({"kind": object})
