"""The VR experiment's head orientation as Motion-BIDS.

``motion/sub-<label>_task-vr_tracksys-quest_motion.tsv`` (latency and the
head's yaw, pitch and roll) with ``_channels.tsv``, ``_channels.json`` (Unity's
reference frame), ``_motion.json``, and an ``_events.tsv`` of the 0.04 s time steps; an eye-tracked
headset's log adds its gaze as eye-tracking physio (:mod:`study.bids.headset_gaze`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study.bids.events import write_events
from study.bids.files import TASKS, TRACKING_SYSTEM, tsv_text, write_json, write_tsv
from study.bids.headset_gaze import write_headset_gaze
from study.bids.records import Recording
from study.ingest.eyegaze import has_eye_gaze, read_eye_headset
from study.ingest.headset import read_headset
from study.schedule.model import Schedule

__all__ = ["write_vr_subject"]

_CHANNELS = pd.DataFrame(
    {
        "name": ["latency", "head_yaw", "head_pitch", "head_roll"],
        "component": ["n/a", "y", "x", "z"],
        "type": ["LATENCY", "ORNT", "ORNT", "ORNT"],
        "tracked_point": ["Head", "Head", "Head", "Head"],
        "units": ["s", "deg", "deg", "deg"],
        "reference_frame": ["n/a", "unity", "unity", "unity"],
    }
)

_CHANNELS_SIDECAR = {
    "reference_frame": {
        "Levels": {
            "unity": {
                "Description": "Unity's world frame, as the headset logged transform.eulerAngles: x right, y up, "
                "z forward (left-handed); yaw about y (positive turns the head right), pitch about x "
                "(positive looks down), roll about z; angles wrapped to [-180, 180).",
                "SpatialAxes": "RSA",
                "RotationOrder": "ZXY",
                "RotationRule": "left-hand",
            }
        }
    }
}

_NO_CHANNELS = ("ACCEL", "ANGACCEL", "GYRO", "JNTANG", "MAGN", "POS", "VEL")
"""The Motion-BIDS channel types the headset's log has none of."""


def write_vr_subject(folder: Path, recording: Recording, schedule: Schedule) -> None:
    """Write one VR participant's ``motion/`` files into the dataset ``folder`` (its root).

    The headset's log (``recording.raw``) is read as the participants stage
    read it; the events are the schedule's time steps from the clip's onset.
    """
    subject = recording.subject
    eye_tracked = has_eye_gaze(recording.raw)
    samples = read_eye_headset(recording.raw) if eye_tracked else read_headset(recording.raw)
    motion = folder / f"sub-{subject}" / "motion"
    motion.mkdir(parents=True)
    stem = f"sub-{subject}_task-{TASKS['vr']}_tracksys-{TRACKING_SYSTEM}"
    time_s = samples["time_s"].to_numpy(np.float64)
    start = float(time_s[0])
    table = pd.DataFrame(
        {
            "latency": np.round(time_s - start, 6),
            # (Rounded to the microdegree: the wrapping leaves binary noise in the last digits.)
            "head_yaw": np.round(samples["yaw_deg"].to_numpy(np.float64), 6),
            "head_pitch": np.round(samples["pitch_deg"].to_numpy(np.float64), 6),
            "head_roll": np.round(samples["roll_deg"].to_numpy(np.float64), 6),
        }
    )
    (motion / f"{stem}_motion.tsv").write_text(tsv_text(table, header=False), encoding="utf-8")
    write_tsv(motion / f"{stem}_channels.tsv", _CHANNELS)
    write_json(motion / f"{stem}_channels.json", _CHANNELS_SIDECAR)
    write_json(motion / f"{stem}_motion.json", _motion_sidecar(time_s, eye_tracked))
    if eye_tracked:
        write_headset_gaze(motion, f"sub-{subject}_task-{TASKS['vr']}", samples)
    steps = recording.onset_s + np.arange(schedule.n_frames) / schedule.rate_hz - start
    write_events(
        motion / f"sub-{subject}_task-{TASKS['vr']}_events",
        steps,
        schedule,
        recording.frame_labels,
        "time_step",
        {"TaskName": TASKS["vr"]},
    )


def _motion_sidecar(time_s: np.ndarray, eye_tracked: bool = False) -> dict[str, object]:
    """The ``_motion.json`` of a log with samples at ``time_s``: the headset, the rates, the channel counts."""
    duration = float(time_s[-1] - time_s[0])
    interval = np.diff(time_s)
    return {
        "TaskName": TASKS["vr"],
        "TaskDescription": "Free viewing of a 3D animation of people interacting around a robot in VR; "
        + (
            "participants turned their heads and eyes to look (the eye tracker's gaze: *_physio.tsv.gz)."
            if eye_tracked
            else "participants turned their heads to look (the headset has no eye tracker)."
        ),
        "SamplingFrequency": round(1.0 / float(np.median(interval)), 3) if len(interval) else "n/a",
        "SamplingFrequencyEffective": round((len(time_s) - 1) / duration, 6) if duration > 0 else "n/a",
        "Manufacturer": "Oculus",
        "ManufacturersModelName": "Quest 1",
        "TrackingSystemName": "Oculus Quest 1 headset",
        "RecordingDuration": round(duration, 6),
        "MotionChannelCount": 4,
        "ORNTChannelCount": 3,
        "LATENCYChannelCount": 1,
        **dict.fromkeys((f"{kind}ChannelCount" for kind in _NO_CHANNELS), 0),
        "MiscChannelCount": 0,
        "TrackedPointsCount": 1,
        "MissingValues": "n/a",
    }
