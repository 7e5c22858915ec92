"""Simulated EyeLink recordings of the screen experiment: looks -> 1000 Hz samples and events.

The looks of :func:`study.participants.attention.simulate_looks` become eye
positions: each look starts with a saccade whose duration follows the main
sequence (21 ms + 2.2 ms per degree) and a minimum-jerk profile, then a
fixation on a landing point inside the target's box that follows the box while
the person moves (smooth pursuit), with fixational jitter and the participant's
constant calibration error. Blinks (positions missing, pupil 0, inside a
saccade event as the EyeLink parser reports them) and short losses of the
corneal reflection (positions missing, pupil kept) punch holes in the data;
looks at nothing land on empty parts of the screen or off it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from study.participants.attention import NOTHING, Looks
from study.participants.config import ScreenSimulationConfig
from study.schedule.targets import TargetTracks

PX_PER_DEG = 40.0
"""Pixels per degree of visual angle: a 53 cm wide 1920 px screen at 60 cm (about 48 deg)."""

FIXATING, SACCADE, BLINK, LOSS = 0, 1, 2, 3
_BLINK_MARGIN_MS = 8  # the parser's saccade around a blink starts and ends a few samples away


@dataclass(frozen=True)
class EyeRecording:
    """A simulated monocular (left eye) recording, ready for :func:`study.participants.asc.write_asc`.

    Attributes
    ----------
    time_ms : ndarray of int64
        Tracker clock of every sample (1 ms apart).
    x_px, y_px : ndarray of float64
        Gaze position; NaN where missing.
    pupil : ndarray of float64
        Pupil area (0 during blinks).
    state : ndarray of int8
        FIXATING, SACCADE, BLINK or LOSS per sample.
    events : DataFrame
        ``kind`` (fixation, saccade, blink), ``start_ms``, ``end_ms`` (last
        sample, inclusive), ``x_start``, ``y_start``, ``x_end``, ``y_end``,
        ``x_mean``, ``y_mean``, ``pupil_mean``, ``amplitude_deg``, ``peak_velocity``.
    frame_ms : ndarray of int64
        Tracker time at which each video frame was shown.
    calibration_offset_px : tuple of float
    screen_width_px, screen_height_px : int
    video_name : str
    """

    time_ms: np.ndarray
    x_px: np.ndarray
    y_px: np.ndarray
    pupil: np.ndarray
    state: np.ndarray
    events: pd.DataFrame
    frame_ms: np.ndarray
    calibration_offset_px: tuple[float, float]
    screen_width_px: int
    screen_height_px: int
    video_name: str


def frame_onsets_ms(n_frames: int, rate_hz: float, sample_hz: float = 1000.0) -> np.ndarray:
    """Sample index (from the first frame) at which each frame starts.

    At 24 fps and 1000 Hz this is ``ceil(125 f / 3)``: 0, 42, 84, 125, ... so
    that the frames of each 3-frame window get 42, 42 and 41 samples, as the
    paper bins its recordings (section 3.1.3.1).
    """
    per_frame = sample_hz / rate_hz
    return np.ceil(np.arange(n_frames) * per_frame - 1e-9).astype(np.int64)


def _minimum_jerk(p: np.ndarray) -> np.ndarray:
    return p**3 * (10 - 15 * p + 6 * p**2)


def _empty_point(
    tracks: TargetTracks, frame: int, config: ScreenSimulationConfig, width: int, height: int, rng: np.random.Generator
) -> tuple[float, float]:
    """A point that looks at nothing: off the screen, or on it away from every present box."""
    if rng.random() < config.offscreen_share:
        side = rng.integers(4)
        gap = rng.uniform(40, 300)
        if side == 0:
            return -gap, rng.uniform(0, height)
        if side == 1:
            return width + gap, rng.uniform(0, height)
        if side == 2:
            return rng.uniform(0, width), -gap
        return rng.uniform(0, width), height + gap
    boxes = tracks.box_px[frame][tracks.visible[frame]] if tracks.box_px is not None else np.empty((0, 4))
    pad = 80.0
    for _ in range(100):
        x, y = rng.uniform(0, width), rng.uniform(0, height)
        inside = (
            (x >= boxes[:, 0] - pad) & (x <= boxes[:, 2] + pad) & (y >= boxes[:, 1] - pad) & (y <= boxes[:, 3] + pad)
        )
        if not inside.any():
            return x, y
    return x, height - 5.0  # a crowded frame: the bottom edge is free of people's heads


def simulate_eye_recording(
    looks: Looks,
    tracks: TargetTracks,
    rate_hz: float,
    config: ScreenSimulationConfig,
    rng: np.random.Generator,
    *,
    screen_width_px: int = 1920,
    screen_height_px: int = 1080,
    start_ms: int | None = None,
) -> EyeRecording:
    """Turn a look sequence into a 1000 Hz EyeLink recording with events.

    Parameters
    ----------
    looks : Looks
        In stimulus time (ms from the first frame).
    tracks : TargetTracks
        The schedule's on-screen boxes.
    rate_hz : float
        Video frame rate (24 in the paper).
    config : ScreenSimulationConfig
    rng : numpy.random.Generator
    screen_width_px, screen_height_px : int
        Display size in gaze coordinates.
    start_ms : int, optional
        Tracker clock at START (default: drawn between 1,000,000 and 3,000,000 ms,
        as a tracker that has been on for a while).
    """
    n_frames = tracks.n_frames
    width, height = screen_width_px, screen_height_px
    if start_ms is None:
        start_ms = int(rng.integers(1_000_000, 3_000_000))
    lead_in = int(round(config.lead_in_s * 1000))
    onsets = frame_onsets_ms(n_frames, rate_hz)
    stimulus_end = int(np.ceil(n_frames * 1000.0 / rate_hz))
    n = lead_in + stimulus_end + int(round(config.lead_out_s * 1000))
    stim_ms = np.arange(n, dtype=np.int64) - lead_in  # stimulus time of each sample
    frame = np.clip(np.searchsorted(onsets, stim_ms, side="right") - 1, 0, n_frames - 1)

    # The generator is drawn from in a fixed order (goals, jitter, calibration, pupil,
    # blinks): the same seed gives the same file.
    segments = _Segments.of(looks, lead_in, n)
    goal = _segment_goals(segments, tracks, frame, config, width, height, rng)
    x, y, in_saccade = _saccade_paths(segments, goal)
    calibration = _add_jitter_and_calibration(x, y, config, rng)
    state = np.where(in_saccade, SACCADE, FIXATING).astype(np.int8)
    base_pupil = rng.uniform(700, 1400)
    drift = lfilter([0.002], [1, -0.998], rng.normal(size=n)) * 8
    pupil = np.round(base_pupil * (1 + 0.05 * drift), 0)
    blink_events = _blinks_and_losses(state, config, rng)
    missing = state >= BLINK
    x[missing] = np.nan
    y[missing] = np.nan
    pupil[state == BLINK] = 0.0

    time_ms = start_ms + np.arange(n, dtype=np.int64)
    events = _events(time_ms, x, y, pupil, state, segments.index, blink_events)
    return EyeRecording(
        time_ms=time_ms,
        x_px=x,
        y_px=y,
        pupil=pupil,
        state=state,
        events=events,
        frame_ms=start_ms + lead_in + onsets,
        calibration_offset_px=(float(calibration[0]), float(calibration[1])),
        screen_width_px=width,
        screen_height_px=height,
        video_name=config.video_name,
    )


@dataclass(frozen=True)
class _Segments:
    """The recording cut into looks: a lead-in fixation on the screen centre (the fixation cross), then the looks.

    ``start``, ``target`` and ``length`` have one entry per segment; ``index`` is
    each sample's segment and ``local`` its sample number inside it.
    """

    start: np.ndarray
    target: np.ndarray
    length: np.ndarray
    index: np.ndarray
    local: np.ndarray
    lead_in: int

    @classmethod
    def of(cls, looks: Looks, lead_in: int, n: int) -> _Segments:
        start = np.round(looks.start_ms).astype(np.int64) + lead_in
        target = looks.target.astype(np.int64)
        if lead_in > 0:
            start = np.concatenate([[0], start])
            target = np.concatenate([[NOTHING], target])
        start[0] = 0
        # A look shorter than a sample vanishes (keep the later of two looks that start together).
        keep = (np.append(start[1:], n) > start) & (start < n)
        start, target = start[keep], target[keep]
        length = np.diff(np.append(start, n))
        index = np.repeat(np.arange(len(start)), length)
        return cls(start, target, length, index, np.arange(n) - start[index], lead_in)


def _segment_goals(
    segments: _Segments,
    tracks: TargetTracks,
    frame: np.ndarray,
    config: ScreenSimulationConfig,
    width: int,
    height: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Where each sample's gaze rests: inside the target's box (upper body), or an empty point."""
    n_seg = len(segments.start)
    spread = config.fixation_spread
    offset = np.column_stack(
        [
            np.clip(rng.normal(0.0, spread, n_seg), -0.8, 0.8),
            np.clip(rng.normal(-0.35, spread, n_seg), -0.85, 0.6),
        ]
    )
    fixed = np.full((n_seg, 2), np.nan)
    for i in np.nonzero(segments.target == NOTHING)[0]:
        if i == 0 and segments.lead_in > 0:
            fixed[i] = (width / 2, height / 2)
        else:
            fixed[i] = _empty_point(tracks, int(frame[segments.start[i]]), config, width, height, rng)
    seg = segments.index
    target = segments.target[seg]
    on_target = target != NOTHING
    goal = fixed[seg].copy()
    if on_target.any():
        centre = tracks.center_px[frame[on_target], target[on_target]]
        half = tracks.half_size_px[frame[on_target], target[on_target]]
        goal[on_target] = centre + offset[seg[on_target]] * half
        # A person who walks out of the frame mid-look leaves the gaze where it last saw them.
        gone = np.zeros(len(seg), dtype=bool)
        gone[on_target] = ~tracks.visible[frame[on_target], target[on_target]]
        if gone.any():
            goal[gone] = np.nan
            goal = pd.DataFrame(goal).ffill().bfill().to_numpy()
    return goal


def _saccade_paths(segments: _Segments, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gaze x and y with a saccade at the start of every segment but the first, and where saccades are.

    Durations follow the main sequence (21 ms + 2.2 ms per degree), positions a
    minimum-jerk profile.
    """
    n = len(goal)
    seg, local = segments.index, segments.local
    first = segments.start
    last = np.append(segments.start[1:] - 1, n - 1)
    landing = goal[first]
    leaving = np.vstack([landing[:1], goal[last[:-1]]])
    amplitude = np.hypot(*(landing - leaving).T) / PX_PER_DEG
    duration = np.clip(np.round(21 + 2.2 * amplitude), 8, None).astype(np.int64)
    duration[0] = 0
    duration = np.minimum(duration, np.maximum(segments.length - 20, 0))
    in_saccade = local < duration[seg]
    p = (local[in_saccade] + 1) / duration[seg[in_saccade]]
    s = seg[in_saccade]
    x = goal[:, 0].copy()
    y = goal[:, 1].copy()
    x[in_saccade] = leaving[s, 0] + (landing[s, 0] - leaving[s, 0]) * _minimum_jerk(p)
    y[in_saccade] = leaving[s, 1] + (landing[s, 1] - leaving[s, 1]) * _minimum_jerk(p)
    return x, y, in_saccade


def _add_jitter_and_calibration(
    x: np.ndarray, y: np.ndarray, config: ScreenSimulationConfig, rng: np.random.Generator
) -> np.ndarray:
    """Add fixational jitter (AR(1): slow drift plus tremor) and one calibration error to x and y; return the error."""
    n = len(x)
    tremor = config.tremor_px
    if tremor > 0:
        a = 0.95
        x += lfilter([np.sqrt(1 - a * a) * tremor], [1, -a], rng.normal(size=n))
        y += lfilter([np.sqrt(1 - a * a) * tremor], [1, -a], rng.normal(size=n))
    calibration = rng.normal(0.0, config.calibration_offset_sd_px, 2)
    x += calibration[0]
    y += calibration[1]
    return calibration


def _blinks_and_losses(
    state: np.ndarray, config: ScreenSimulationConfig, rng: np.random.Generator
) -> list[tuple[int, int]]:
    """Mark blinks and corneal-reflection losses in ``state``; return the blinks as (first, last) samples.

    Both are Poisson processes whose rate doubles linearly over the last minute,
    as participants tire (thinning of a 2x process). The parser reports a blink
    inside a saccade that starts and ends a few samples away, so the samples
    around a blink become saccade samples.
    """
    n = len(state)
    minutes = n / 60000.0
    fatigue_ms = 60000.0
    blink_events = []
    for kind, events in ((BLINK, config.blinks), (LOSS, config.tracking_losses)):
        rate, median = events.per_min, events.median_ms
        count = rng.poisson(2.0 * rate * minutes)
        times = np.sort(rng.uniform(0, n, count)).astype(np.int64)
        tired = np.clip((times - (n - fatigue_ms)) / fatigue_ms, 0.0, 1.0)
        accepted = times[rng.random(count) < (1.0 + tired) / 2.0]
        lengths = np.clip(rng.lognormal(np.log(median), 0.35, len(accepted)), 40, 600).astype(np.int64)
        for t0, length in zip(accepted.tolist(), lengths.tolist(), strict=True):
            t1 = min(n, t0 + length)
            margin = _BLINK_MARGIN_MS
            if t0 < margin + 1 or t1 > n - margin - 1 or (state[t0 - margin : t1 + margin] >= BLINK).any():
                continue
            state[t0:t1] = kind
            if kind == BLINK:
                blink_events.append((t0, t1 - 1))
    for t0, t1 in blink_events:
        lo, hi = max(0, t0 - _BLINK_MARGIN_MS), min(n, t1 + 1 + _BLINK_MARGIN_MS)
        window = state[lo:hi]
        window[window == FIXATING] = SACCADE
    return blink_events


def _runs(mask: np.ndarray, split: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Start and inclusive end index of each run of True (also broken where ``split`` changes)."""
    m = mask.astype(np.int8)
    edges = np.diff(np.concatenate([[0], m, [0]]))
    starts = np.nonzero(edges == 1)[0]
    ends = np.nonzero(edges == -1)[0] - 1
    if split is not None:
        breaks = np.nonzero(mask[1:] & mask[:-1] & (split[1:] != split[:-1]))[0]
        starts = np.sort(np.concatenate([starts, breaks + 1]))
        ends = np.sort(np.concatenate([ends, breaks]))
    return starts, ends


def _events(time_ms, x, y, pupil, state, seg, blinks) -> pd.DataFrame:
    """Fixation, saccade and blink events from the per-sample state."""
    rows = []
    fs, fe = _runs(state == FIXATING, seg)
    if len(fs):
        # Means over each fixation's samples via cumulative sums (vectorised).
        cx = np.concatenate([[0], np.cumsum(np.nan_to_num(x))])
        cy = np.concatenate([[0], np.cumsum(np.nan_to_num(y))])
        cp = np.concatenate([[0], np.cumsum(pupil)])
        count = fe - fs + 1
        fix = pd.DataFrame(
            {
                "kind": "fixation",
                "start_ms": time_ms[fs],
                "end_ms": time_ms[fe],
                "x_mean": (cx[fe + 1] - cx[fs]) / count,
                "y_mean": (cy[fe + 1] - cy[fs]) / count,
                "pupil_mean": (cp[fe + 1] - cp[fs]) / count,
            }
        )
        rows.append(fix)
    ss, se = _runs(state != FIXATING)
    # A run of non-fixation samples is a saccade unless it is a bare corneal-reflection loss.
    has_saccade = np.array([(state[a : b + 1] == SACCADE).any() for a, b in zip(ss, se)], dtype=bool)
    ss, se = ss[has_saccade], se[has_saccade]
    if len(ss):
        x0 = np.where(state[ss] == SACCADE, x[ss], np.nan)
        y0 = np.where(state[ss] == SACCADE, y[ss], np.nan)
        x1 = np.where(state[se] == SACCADE, x[se], np.nan)
        y1 = np.where(state[se] == SACCADE, y[se], np.nan)
        amplitude = np.hypot(x1 - x0, y1 - y0) / PX_PER_DEG
        sac = pd.DataFrame(
            {
                "kind": "saccade",
                "start_ms": time_ms[ss],
                "end_ms": time_ms[se],
                "x_start": x0,
                "y_start": y0,
                "x_end": x1,
                "y_end": y1,
                "amplitude_deg": amplitude,
                "peak_velocity": np.where(np.isnan(amplitude), np.nan, 30 + 650 * (1 - np.exp(-amplitude / 14))),
            }
        )
        rows.append(sac)
    if blinks:
        b = np.asarray(blinks)
        rows.append(pd.DataFrame({"kind": "blink", "start_ms": time_ms[b[:, 0]], "end_ms": time_ms[b[:, 1]]}))
    events = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=["kind", "start_ms", "end_ms"])
    for column in (
        "x_start",
        "y_start",
        "x_end",
        "y_end",
        "x_mean",
        "y_mean",
        "pupil_mean",
        "amplitude_deg",
        "peak_velocity",
    ):
        if column not in events:
            events[column] = np.nan
    return events.sort_values(["start_ms", "kind"], kind="stable").reset_index(drop=True)
