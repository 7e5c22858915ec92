"""The screen experiment's recordings as BEP020 eye-tracking physio files.

Per recorded eye ``<n>``, ``beh/sub-<label>_task-screen_recording-eye<n>_physio.tsv.gz``
(timestamp, gaze x and y on the screen, pupil) with its ``_physio.json`` (the
tracker, its calibrations and validations), and ``_physioevents.tsv.gz`` with
the tracker's fixations, saccades, blinks and messages; beside them one
``_events.tsv`` of the stimulus frames, placed by the frame-sync messages.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from study.bids.events import write_events
from study.bids.files import TASKS, write_json, write_tsv_gz
from study.bids.records import Recording
from study.errors import DataError
from study.ingest.clip import clip_start_sync
from study.ingest.config import ScreenIngestConfig
from study.ingest.formats import read_screen_recording
from study.ingest.recording import EyeLinkRecording
from study.participants.ingestion import screen_reader
from study.schedule.model import Schedule

__all__ = ["frame_onsets_s", "write_screen_subject"]

_SIDES = {"L": "left", "R": "right"}
"""The eye letters of an EyeLink file, and the words of their column names and of BIDS's ``RecordedEye``."""


def write_screen_subject(folder: Path, recording: Recording, schedule: Schedule, ingest: ScreenIngestConfig) -> None:
    """Write one screen participant's ``beh/`` files into the dataset ``folder``.

    Parameters
    ----------
    folder : Path
        The dataset's root.
    recording : Recording
        The participant's recording (any screen format), read here as the participants stage read it.
    schedule : Schedule
        The screen experiment's schedule.
    ingest : ScreenIngestConfig
        ``experiments.screen.ingest``: the frame messages and the screen's geometry.

    Raises
    ------
    DataError
        If the recording's samples are not gaze positions on the screen (HREF or PUPIL).
    """
    raw, subject = recording.raw, recording.subject
    reader = screen_reader(raw)
    screen_px = (ingest.screen_width_px, ingest.screen_height_px)
    tracked = read_screen_recording(raw, reader, frame_pattern=ingest.frame_pattern, screen_px=screen_px)
    if len(tracked.frame_sync) == 0:  # a tracker that marks only the clip's start: frames placed as the framing did
        sync = clip_start_sync(
            tracked.messages, schedule.n_frames, schedule.rate_hz, first_frame=ingest.first_frame, video=ingest.video
        )
        tracked = dataclasses.replace(tracked, frame_sync=sync)
    blocks = tracked.blocks
    if "sample_type" in blocks:
        other = sorted({str(t) for t in blocks["sample_type"] if str(t) not in ("GAZE", "", "nan")})
        if other:
            raise DataError(
                f"{raw}: samples are {', '.join(other)}, not GAZE; the BIDS export writes gaze-on-screen "
                "coordinates only (convert the EDF with gaze samples)"
            )
    beh = folder / f"sub-{subject}" / "beh"
    beh.mkdir(parents=True)
    stem = f"sub-{subject}_task-{TASKS['screen']}"
    time_ms = tracked.samples["time_ms"].to_numpy(np.float64)
    rate_hz = float(tracked.rate_hz)
    pupil_type = str(blocks["pupil_type"].iloc[0]).lower() if "pupil_type" in blocks and len(blocks) else "area"
    pupil_type = pupil_type if pupil_type in ("area", "diameter") else "area"
    eyes = [e for e in "LR" if any(e in str(b) for b in blocks["eyes"])] or ["L"]
    for number, letter in enumerate(eyes, start=1):
        x, y, pupil, recorded = _eye_columns(tracked, letter)
        table = pd.DataFrame({"timestamp": time_ms, "x_coordinate": x, "y_coordinate": y, "pupil_size": pupil}).loc[
            recorded
        ]
        name = f"{stem}_recording-eye{number}"
        write_tsv_gz(beh / f"{name}_physio.tsv.gz", table)
        write_json(beh / f"{name}_physio.json", _physio_sidecar(tracked, letter, reader, rate_hz, pupil_type))
        write_tsv_gz(beh / f"{name}_physioevents.tsv.gz", _physio_events(tracked, letter))
        write_json(beh / f"{name}_physioevents.json", _PHYSIO_EVENTS_SIDECAR)
    write_events(
        beh / f"{stem}_events",
        frame_onsets_s(tracked, schedule, ingest, time_ms[0] if len(time_ms) else 0.0),
        schedule,
        recording.frame_labels,
        "video_frame",
        _screen_events_sidecar(ingest),
    )


def frame_onsets_s(
    recording: EyeLinkRecording, schedule: Schedule, ingest: ScreenIngestConfig, zero_ms: float
) -> np.ndarray:
    """Each stimulus frame's onset in seconds after the recording's first sample (``zero_ms``).

    From the frame-sync messages; a frame without one between two that have one is interpolated,
    one before the first or after the last message is NaN (and left out of the events file).
    """
    sync = recording.frame_sync
    if ingest.video is not None and len(sync):
        sync = sync[sync["video"] == ingest.video]
    onsets = np.full(schedule.n_frames, np.nan)
    if len(sync):
        frame = sync["frame"].to_numpy(np.int64) - ingest.first_frame
        ok = (frame >= 0) & (frame < schedule.n_frames)
        # A frame shown twice (a repeated message) starts at its first message.
        first = pd.Series(sync["time_ms"].to_numpy(np.float64)[ok]).groupby(frame[ok]).min()
        onsets[first.index.to_numpy()] = (first.to_numpy() - zero_ms) / 1000.0
        # A frame without its own message lies between its neighbours' (as the framing places it).
        known = np.flatnonzero(np.isfinite(onsets))
        if len(known) > 1:
            inside = np.arange(known[0], known[-1] + 1)
            onsets[inside] = np.interp(inside, known, onsets[known])
    return onsets


def _eye_columns(recording: EyeLinkRecording, letter: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, y, pupil of one eye as the file has them (no blink masking), and which samples recorded it."""
    samples = recording.samples
    n = len(samples)
    x, y, pupil = (np.full(n, np.nan) for _ in range(3))
    recorded = np.zeros(n, dtype=bool)
    block = samples["block"].to_numpy()
    side = _SIDES[letter]
    for b, eyes in zip(recording.blocks["block"], recording.blocks["eyes"], strict=True):
        if eyes == "LR":
            columns = (f"x_{side}_px", f"y_{side}_px", f"pupil_{side}")
        elif eyes == letter or (eyes == "" and letter == "L"):
            columns = ("x_px", "y_px", "pupil")
        else:
            continue
        if columns[0] not in samples:
            continue
        rows = block == b
        for array, column in zip((x, y, pupil), columns, strict=True):
            if column in samples:
                array[rows] = samples[column].to_numpy(np.float64)[rows]
        recorded |= rows
    return x, y, pupil, recorded


def _calibrations_of(recording: EyeLinkRecording, letter: str, kind: str) -> pd.DataFrame:
    """The recording's calibrations or validations (``kind``) of one eye, in the file's order."""
    calibrations = recording.calibrations
    return calibrations[
        (calibrations["kind"] == kind) & (calibrations["eye"].astype(str).str[:1].str.upper() == letter)
    ]


def _physio_sidecar(
    recording: EyeLinkRecording, letter: str, reader: str, rate_hz: float, pupil_type: str
) -> dict[str, object]:
    sidecar: dict[str, object] = {
        "TaskName": TASKS["screen"],
        "Columns": ["timestamp", "x_coordinate", "y_coordinate", "pupil_size"],
        "SamplingFrequency": rate_hz,
        "StartTime": 0,
        "PhysioType": "eyetrack",
        "RecordedEye": _SIDES[letter] if reader == "eyelink" or _per_eye(recording) else "cyclopean",
        "SampleCoordinateSystem": "gaze-on-screen",
    }
    if reader == "eyelink":
        sidecar |= _tracker_fields(recording, letter)
    elif reader in _MANUFACTURERS:
        sidecar["Manufacturer"] = _MANUFACTURERS[reader]
        if recording.header.get("TRACKER"):
            sidecar["ManufacturersModelName"] = str(recording.header["TRACKER"])
        if recording.header.get("SERIAL"):
            sidecar["DeviceSerialNumber"] = str(recording.header["SERIAL"])
    columns = _physio_columns(pupil_type)
    if reader == "neon":  # (its clock is the Companion's: ns since the epoch, read as ms)
        columns["timestamp"] = {
            "Description": "The Neon Companion's time stamp of the sample: milliseconds since 1970-01-01 UTC.",
            "Units": "ms",
        }
    return sidecar | columns


_MANUFACTURERS = {
    "tobii_pro_lab": "Tobii",
    "titta": "Tobii",
    "iohub": "PsychoPy ioHub",
    "pupil_core": "Pupil Labs",
    "begaze": "SensoMotoric Instruments",
    "neon": "Pupil Labs",
}
"""BEP020's ``Manufacturer`` of the trackers other than EyeLink (ioHub's file does not name the tracker it drove)."""


def _per_eye(recording: EyeLinkRecording) -> bool:
    """Whether the recording's samples are per eye (not one combined gaze)."""
    return any(str(e) in ("L", "R", "LR") for e in recording.blocks["eyes"])


def _tracker_fields(recording: EyeLinkRecording, letter: str) -> dict[str, object]:
    """An EyeLink file's tracker, serial number, calibrations and last validation of one eye, as BEP020 names them."""
    fields: dict[str, object] = {"Manufacturer": "SR-Research"}
    tracker = str(recording.header.get("TRACKER", "") or "")
    if tracker:
        fields["ManufacturersModelName"] = tracker
    if recording.header.get("SERIAL NUMBER"):
        fields["DeviceSerialNumber"] = str(recording.header["SERIAL NUMBER"])
    if len(recording.calibrations):
        done = _calibrations_of(recording, letter, "calibration")
        fields["CalibrationCount"] = len(done)
        if len(done) and str(done["points"].iloc[-1]):
            fields["CalibrationType"] = str(done["points"].iloc[-1])
        if len(done) and str(done["model"].iloc[-1]):
            fields["EyeTrackingMethod"] = str(done["model"].iloc[-1])
        validations = _calibrations_of(recording, letter, "validation")
        if len(validations):
            last = validations.iloc[-1]
            if np.isfinite(last.get("error_avg_deg", np.nan)):
                fields["AverageCalibrationError"] = float(last["error_avg_deg"])
            if np.isfinite(last.get("error_max_deg", np.nan)):
                fields["MaximalCalibrationError"] = float(last["error_max_deg"])
    return fields


def _physio_columns(pupil_type: str) -> dict[str, object]:
    """The physio sidecar's descriptions of its columns; the pupil's names the file's ``pupil_type``."""
    return {
        "timestamp": {
            "Description": "The tracker's time stamp of the sample (EyeLink: milliseconds since the tracker "
            "started; the plain gaze CSV: its time_ms).",
            "Units": "ms",
            "Origin": "System startup",
        },
        "x_coordinate": {
            "LongName": "Gaze position (x)",
            "Description": "Gaze position x-coordinate of the recorded eye on the screen (origin top left).",
            "Units": "pixel",
        },
        "y_coordinate": {
            "LongName": "Gaze position (y)",
            "Description": "Gaze position y-coordinate of the recorded eye on the screen (origin top left).",
            "Units": "pixel",
        },
        "pupil_size": {
            "Description": f"Pupil {pupil_type} of the recorded eye as the eye tracker measured it, in "
            "arbitrary units (0 during a blink).",
            "Units": "arbitrary",
        },
    }


def _physio_events(recording: EyeLinkRecording, letter: str) -> pd.DataFrame:
    """The eye's fixations, saccades and blinks (onset in the tracker's ms, duration in s) and every message."""
    events = recording.events
    mine = events[(events["eye"].astype(str) == letter) | (events["eye"].astype(str) == "")] if len(events) else events
    kinds = pd.DataFrame(
        {
            "onset": mine["start_ms"].to_numpy(np.float64) if len(mine) else np.empty(0),
            "duration": mine["duration_ms"].to_numpy(np.float64) / 1000.0 if len(mine) else np.empty(0),
            "trial_type": mine["kind"].astype(str).to_numpy() if len(mine) else np.empty(0, object),
            "blink": (mine["kind"].astype(str) == "blink").astype(int).to_numpy() if len(mine) else np.empty(0),
            "message": np.full(len(mine), np.nan, dtype=object),
        }
    )
    messages = recording.messages
    texts = messages["text"].astype(str).str.replace(r"[\t\r\n]+", " ", regex=True) if len(messages) else []
    logged = pd.DataFrame(
        {
            "onset": messages["time_ms"].to_numpy(np.float64) if len(messages) else np.empty(0),
            "duration": np.nan,
            "trial_type": np.nan,
            "blink": np.nan,
            "message": np.asarray(texts, dtype=object),
        }
    )
    table = pd.concat([kinds, logged], ignore_index=True)
    table = table[np.isfinite(table["onset"].to_numpy(np.float64))]
    table["blink"] = table["blink"].astype("Int64")
    return table.sort_values("onset", kind="stable").reset_index(drop=True)


_PHYSIO_EVENTS_SIDECAR = {
    "TaskName": TASKS["screen"],
    "Columns": ["onset", "duration", "trial_type", "blink", "message"],
    "Description": "Events the eye tracker's own model detected (fixations, saccades, blinks) and the messages "
    "it logged, among them the video frame messages (!V VFRAME) the stimulus sent.",
    "OnsetSource": "timestamp",
    "duration": {"Description": "Duration of the detected event.", "Units": "s"},
    "trial_type": {
        "Description": "Event type as identified by the eye tracker's model.",
        "Levels": {"fixation": "a fixation", "saccade": "a saccade", "blink": "a blink"},
    },
    "blink": {
        "Description": "Gives the status of the eye during the event.",
        "Levels": {"0": "the eye was open", "1": "the eye was closed"},
    },
    "message": {"Description": "String messages logged by the eye tracker."},
}


def _screen_events_sidecar(ingest: ScreenIngestConfig) -> dict[str, object]:
    width, height = ingest.screen_size_m
    return {
        "TaskName": TASKS["screen"],
        "TaskDescription": "Free viewing of a 2D animation of people interacting around a robot.",
        "StimulusPresentation": {
            "ScreenDistance": ingest.screen_distance_m,
            "ScreenOrigin": ["top", "left"],
            "ScreenResolution": [ingest.screen_width_px, ingest.screen_height_px],
            "ScreenSize": [width, height],
        },
    }
