"""One participant's recording -> labels per frame and a QC row, through :mod:`study.ingest`.

Simulated and recorded files take exactly this path: the device reader, the
framing (24 fps frames, or 0.04 s steps), then the labelling.

A screen recording is read by the reader of its format (:func:`screen_reader`,
:mod:`study.ingest.formats`): EyeLink ASC, the plain gaze CSV, or a tracker's own
export; it is aligned on its frame-sync messages, or on its clip-start message
and the clip's frame rate (:mod:`study.ingest.clip`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study import ingest
from study.errors import DataError
from study.ingest.clip import CLIP_START_HINT, clip_start_sync
from study.ingest.config import ScreenIngestConfig, VRIngestConfig
from study.ingest.events import ScreenGeometry
from study.ingest.eyegaze import has_eye_gaze, read_eye_headset, resample_eye_gaze
from study.ingest.formats import detect_format, read_screen_recording
from study.ingest.quality import data_quality
from study.participants.labelling import label_screen_frames, label_vr_gaze, label_vr_steps
from study.participants.qc import QCRow, calibration_quality, exclusion, qc_row
from study.participants.recordings import Participant
from study.participants.targets import imported_tracks
from study.progress import Progress
from study.schedule.model import Schedule
from study.schedule.targets import TargetTracks


@dataclass(frozen=True)
class Ingested:
    """One participant's recording read back onto the stimulus's frames (screen) or time steps (VR).

    Attributes
    ----------
    labels : ndarray of int8, shape (n_frames,)
        The target looked at per frame (-1: none).
    qc : QCRow
        The participant's QC row (:func:`~study.participants.qc.qc_row`); for an ASC file with
        the calibration columns (:func:`~study.participants.qc.calibration_quality`).
    gaze : ndarray of float32, shape (n_frames, 2)
        Screen: each frame's gaze point (x_px, y_px), NaN where the frame has too few valid
        samples; VR: the head's (yaw_deg, pitch_deg) per step, NaN in gaps (an eye-tracked
        headset: the gaze's).
    """

    labels: np.ndarray
    qc: QCRow
    gaze: np.ndarray


def screen_reader(path: Path) -> str:
    """Which reader a screen recording needs (:func:`study.ingest.formats.detect_format`).

    ``.asc`` is ASC; a header naming a tracker export's columns picks that tracker's reader
    (Tobii Pro Lab, Titta, ...); another ``.csv`` or ``.tsv``, or a file whose header names
    ``time_ms``, is the gaze CSV; anything else is ASC (whose reader then says what it is not).

    Examples
    --------
    >>> screen_reader(Path("P01.ASC")), screen_reader(Path("P01.csv"))
    ('eyelink', 'gaze_csv')
    """
    return detect_format(path)


def _recorded_eyes(recording: ingest.EyeLinkRecording) -> str:
    """The eyes the recording's sample blocks hold: ``L``, ``R`` or ``LR``."""
    blocks = recording.blocks
    if len(blocks) == 0 or "eyes" not in blocks:
        return "L"
    with_samples = blocks[blocks["n_samples"] > 0] if "n_samples" in blocks else blocks
    letters = "".join(str(e) for e in with_samples["eyes"])
    return "".join(e for e in "LR" if e in letters) or "L"


def ingest_screen(
    path: Path,
    participant: str,
    schedule: Schedule,
    tracks: TargetTracks,
    config: ScreenIngestConfig,
    *,
    label_tracks: TargetTracks | None = None,
) -> Ingested:
    """Read an EyeLink ASC file (or the plain gaze CSV), bin it into the schedule's frames and label every frame.

    Parameters
    ----------
    path : Path
        The recording (:func:`screen_reader` picks the reader).
    label_tracks : TargetTracks, optional
        The boxes gaze is labelled against (imported AOIs); default ``tracks``.

    Returns
    -------
    Ingested
        The labels, the QC row (with the calibration columns of an ASC file) and the gaze points.
    """
    reader = screen_reader(path)
    screen_px = (config.screen_width_px, config.screen_height_px)
    recording = read_screen_recording(path, reader, frame_pattern=config.frame_pattern, screen_px=screen_px)
    frames = ingest.bin_to_frames(
        recording,
        _frame_sync(recording, reader, schedule, config),
        schedule.n_frames,
        screen_width_px=config.screen_width_px,
        screen_height_px=config.screen_height_px,
        fps=schedule.rate_hz,
        first_frame=config.first_frame,
        video=config.video,
    )
    if len(frames) != schedule.n_frames:
        raise DataError(f"{path}: framing gave {len(frames)} frames, the stimulus has {schedule.n_frames}")
    enough = frames["n_valid"].to_numpy() >= config.min_valid_samples
    x = np.where(enough, frames["x_px"].to_numpy(np.float64), np.nan)
    y = np.where(enough, frames["y_px"].to_numpy(np.float64), np.nan)
    labels = label_screen_frames(x, y, label_tracks or tracks, config.box_margin_px)
    try:
        rate_hz = recording.rate_hz
    except DataError:  # blocks at several rates: the framing copes, the table says "unknown"
        rate_hz = float("nan")
    row = qc_row(
        participant,
        reader,
        labels,
        tracks.target_names,
        rate_hz=rate_hz,
        samples_read=len(recording.samples),
        samples_framed=int(frames["n_samples"].sum()),
        samples_valid=int(frames["n_valid"].sum()),
        samples_blink=int(frames["n_blink"].sum()),
        samples_missing=int(frames["n_missing"].sum()),
        samples_offscreen=int(frames["n_offscreen"].sum()),
        no_gaze=~enough,
    )
    if reader == "eyelink":
        row.update(calibration_quality(recording, _recorded_eyes(recording)))
    geometry = ScreenGeometry(
        config.screen_width_px, config.screen_height_px, *config.screen_size_m, config.screen_distance_m
    )
    # Over the clip: from the first frame's onset to the end of the last (its expected samples, as framed).
    last_ms = 1000.0 / schedule.rate_hz
    if np.isfinite(rate_hz):
        last_ms = float(frames["n_expected"].iloc[-1]) * 1000.0 / rate_hz
    clip_ms = (float(frames["start_ms"].iloc[0]), float(frames["start_ms"].iloc[-1]) + last_ms)
    row.update(data_quality(recording, geometry, config.events, window_ms=clip_ms).row())
    return Ingested(labels, row, np.column_stack([x, y]).astype(np.float32))


def _frame_sync(
    recording: ingest.EyeLinkRecording, reader: str, schedule: Schedule, config: ScreenIngestConfig
) -> pd.DataFrame:
    """The recording's per-frame sync messages, else the frames its clip-start message and the clip's rate place.

    An EyeLink file or a gaze CSV without either is left to the framing's own refusal; another
    tracker's is refused here, in one line that says which messages were looked for.
    """
    if len(recording.frame_sync):
        return recording.frame_sync
    sync = clip_start_sync(
        recording.messages,
        schedule.n_frames,
        schedule.rate_hz,
        first_frame=config.first_frame,
        video=config.video,
        source=recording.path,
    )
    if len(sync) == 0 and reader not in ("eyelink", "gaze_csv"):
        raise DataError(
            f"{recording.path}: no frame-sync message (Data Viewer's '!V VFRAME <frame> <x> <y> <video>' or the "
            f"configured frame_pattern) and no clip-start message ({CLIP_START_HINT}) among its "
            f"{len(recording.messages)} messages, so the recording cannot be aligned with the stimulus"
        )
    return sync


def _vr_qc_row(
    participant: str,
    reader: str,
    labels: np.ndarray,
    tracks: TargetTracks,
    samples: pd.DataFrame,
    valid: np.ndarray | None,
    schedule: Schedule,
    onset_s: float,
    no_gaze: np.ndarray,
) -> QCRow:
    """A headset log's QC row over the clip: its rate, and every sample valid unless ``valid`` says otherwise."""
    time_s = samples["time_s"].to_numpy(np.float64) - onset_s
    during = (time_s >= 0) & (time_s < schedule.n_frames / schedule.rate_hz)
    interval = np.diff(time_s[during])
    kept = np.ones(int(during.sum()), dtype=bool) if valid is None else valid[during]
    return qc_row(
        participant,
        reader,
        labels,
        tracks.target_names,
        rate_hz=1.0 / float(np.median(interval)) if len(interval) and np.median(interval) > 0 else float("nan"),
        samples_read=len(samples),
        samples_framed=int(during.sum()),
        samples_valid=int(kept.sum()),
        samples_blink=0,
        samples_missing=int((~kept).sum()) + _dropped_samples(time_s[during]),
        samples_offscreen=0,
        no_gaze=no_gaze,
    )


def _dropped_samples(time_s: np.ndarray) -> int:
    """Samples the headset dropped, estimated from intervals longer than its median one."""
    if len(time_s) < 3:
        return 0
    interval = np.diff(time_s)
    typical = float(np.median(interval))
    return int(np.maximum(np.round(interval / typical) - 1, 0).sum()) if typical > 0 else 0


def ingest_vr(
    path: Path,
    participant: str,
    schedule: Schedule,
    tracks: TargetTracks,
    config: VRIngestConfig,
    *,
    onset_s: float = 0.0,
) -> Ingested:
    """Read a headset CSV, resample it onto the schedule's time steps and label every step.

    Parameters
    ----------
    onset_s : float
        The headset time at which the animation started.

    Returns
    -------
    Ingested
        The labels per step, the QC row and the head's angles per step; for an eye-tracked
        headset's log (:func:`study.ingest.eyegaze.has_eye_gaze`), the gaze's angles, labelled in
        yaw and pitch.
    """
    if has_eye_gaze(path):
        return _ingest_vr_eyes(path, participant, schedule, tracks, config, onset_s=onset_s)
    samples = ingest.read_headset(path)
    steps = _stimulus_steps(ingest.resample_headset, samples, schedule, config, onset_s, path)
    yaw = steps["yaw_deg"].to_numpy(np.float64)
    no_gaze = steps["in_gap"].to_numpy(bool) | ~np.isfinite(yaw)
    labels = label_vr_steps(np.where(no_gaze, np.nan, yaw), tracks, config.tolerance_deg)
    row = _vr_qc_row(participant, "quest", labels, tracks, samples, None, schedule, onset_s, no_gaze)
    pitch = steps["pitch_deg"].to_numpy(np.float64)
    gaze = np.column_stack([np.where(no_gaze, np.nan, yaw), np.where(no_gaze, np.nan, pitch)])
    return Ingested(labels, row, gaze.astype(np.float32))


def _stimulus_steps(
    resample: Callable[..., pd.DataFrame],
    samples: pd.DataFrame,
    schedule: Schedule,
    config: VRIngestConfig,
    onset_s: float,
    path: Path,
) -> pd.DataFrame:
    """A headset's samples resampled to the stimulus's steps by ``resample`` (either headset's: same arguments)."""
    steps = resample(
        samples,
        schedule.n_frames,
        step_s=1.0 / schedule.rate_hz,
        start_s=onset_s,
        max_gap_s=config.max_gap_s,
        source=path,
    )
    if len(steps) != schedule.n_frames:
        raise DataError(f"{path}: resampling gave {len(steps)} steps, the stimulus has {schedule.n_frames}")
    return steps


def _ingest_vr_eyes(
    path: Path,
    participant: str,
    schedule: Schedule,
    tracks: TargetTracks,
    config: VRIngestConfig,
    *,
    onset_s: float,
) -> Ingested:
    """An eye-tracked headset's log: world gaze per step, labelled in yaw and pitch (:func:`label_vr_gaze`)."""
    samples = read_eye_headset(path)
    steps = _stimulus_steps(resample_eye_gaze, samples, schedule, config, onset_s, path)
    yaw, pitch = steps["yaw_deg"].to_numpy(np.float64), steps["pitch_deg"].to_numpy(np.float64)
    no_gaze = steps["in_gap"].to_numpy(bool) | ~np.isfinite(yaw)
    labels = label_vr_gaze(np.where(no_gaze, np.nan, yaw), pitch, tracks, config.tolerance_deg)
    valid = samples["gaze_valid"].to_numpy(bool)
    row = _vr_qc_row(participant, "headset_eye", labels, tracks, samples, valid, schedule, onset_s, no_gaze)
    gaze = np.column_stack([np.where(no_gaze, np.nan, yaw), np.where(no_gaze, np.nan, pitch)])
    return Ingested(labels, row, gaze.astype(np.float32))


@dataclass(frozen=True)
class IngestedGroup:
    """An experiment's participants read back through :mod:`study.ingest`, in their order.

    Attributes
    ----------
    labels : ndarray of int8, shape (participants, frames)
        The target looked at per frame (-1: none).
    gaze : ndarray of float32, shape (participants, frames, 2)
        The gaze per frame (:data:`study.participants.files.GAZE`); NaN without gaze.
    rows : list of dict
        One QC row each (:func:`study.participants.qc.qc_row`), with the declared exclusion that
        applies (``excluded``, ``exclusion_reason``; :func:`study.participants.qc.exclusion`).
    """

    labels: np.ndarray
    gaze: np.ndarray
    rows: list[QCRow]

    @property
    def analysed(self) -> np.ndarray:
        """Per participant, whether the declared exclusions left them in the analysis."""
        return np.array([not row["excluded"] for row in self.rows], dtype=bool)


def ingest_group(
    name: str,
    people: list[Participant],
    schedule: Schedule,
    tracks: TargetTracks,
    config: ScreenIngestConfig | VRIngestConfig,
    progress: Progress,
) -> IngestedGroup:
    """Read every participant's file back: labels and gaze per frame, and a QC row with its exclusion.

    Parameters
    ----------
    name : str
        The experiment, as the protocol names it.
    people : list of Participant
        Read from :attr:`Participant.read_from`.
    schedule, tracks
        The stimulus and its targets' areas of interest.
    config : ScreenIngestConfig or VRIngestConfig
        The experiment's ``ingest`` section.
    progress : Progress

    Raises
    ------
    DataError
        A participant nobody excluded has no frame on any target (naming their file), or the
        declared exclusions leave nobody to analyse.
    """
    labels = np.full((len(people), schedule.n_frames), -1, dtype=np.int8)
    gaze = np.full((len(people), schedule.n_frames, 2), np.nan, dtype=np.float32)
    label_tracks = None
    if isinstance(config, ScreenIngestConfig) and config.aois is not None:
        label_tracks = imported_tracks(config.aois, tracks)
    rows: list[QCRow] = []
    for k, person in enumerate(progress.track(people, f"{name}: ingesting recordings")):
        path = person.read_from
        if isinstance(config, ScreenIngestConfig):
            ingested = ingest_screen(path, person.id, schedule, tracks, config, label_tracks=label_tracks)
        else:
            ingested = ingest_vr(path, person.id, schedule, tracks, config, onset_s=person.onset_s)
        labels[k], gaze[k] = ingested.labels, ingested.gaze
        rule, reason = exclusion(ingested.qc, config.exclude)
        row: QCRow = {**ingested.qc, "excluded": rule, "exclusion_reason": reason}
        if row["frames_kept"] == 0 and not row["excluded"]:
            raise DataError(
                f"{path}: no frame looks at any target ({row['frames_no_gaze']} without gaze, "
                f"{row['frames_noise']} on nothing); check the recording and the ingest settings"
            )
        rows.append(row)
    if rows and all(row["excluded"] for row in rows):
        reasons = "; ".join(f"{row['participant']}: {row['exclusion_reason']}" for row in rows)
        raise DataError(f"{name}: the declared exclusions (ingest.exclude) leave no participant to analyse ({reasons})")
    return IngestedGroup(labels, gaze, rows)
