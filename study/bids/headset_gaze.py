"""An eye-tracked headset's gaze as a BEP020 eye-tracking physio file beside its Motion-BIDS head orientation.

``motion/sub-<label>_task-vr_recording-eye1_physio.tsv.gz``: the log's time, the gaze in the world
(``x_coordinate``, ``y_coordinate``: its yaw and pitch, head rotation applied) and the eye-in-head
direction (``eye_in_head_yaw``, ``eye_in_head_pitch``) in degrees, with its ``_physio.json`` naming every
column's unit and reference (BIDS 1.11, "Physiological recordings: eye-tracking").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study.bids.files import TASKS, write_json, write_tsv_gz

__all__ = ["write_headset_gaze"]

_ANGLES = "Unity's axes of the headset's log: yaw positive to the right of forward, pitch positive downwards"

_COLUMNS = {
    "timestamp": {
        "Description": "The headset log's time of the rendered frame (its time column, in seconds).",
        "Units": "s",
    },
    "x_coordinate": {
        "LongName": "Gaze in the world (yaw)",
        "Description": f"Yaw of the gaze direction in the world, the head rotation applied to the eye-in-head "
        f"direction ({_ANGLES}; the 360-degree clip's yaw).",
        "Units": "deg",
    },
    "y_coordinate": {
        "LongName": "Gaze in the world (pitch)",
        "Description": f"Pitch of the gaze direction in the world ({_ANGLES}).",
        "Units": "deg",
    },
    "eye_in_head_yaw": {
        "LongName": "Eye-in-head gaze (yaw)",
        "Description": f"Yaw of the combined gaze direction in the head's frame, as the headset's eye tracker "
        f"reported it ({_ANGLES}; 0 is straight ahead of the face).",
        "Units": "deg",
    },
    "eye_in_head_pitch": {
        "LongName": "Eye-in-head gaze (pitch)",
        "Description": f"Pitch of the combined gaze direction in the head's frame ({_ANGLES}).",
        "Units": "deg",
    },
}


def write_headset_gaze(motion: Path, stem: str, samples: pd.DataFrame) -> None:
    """Write an eye-tracked headset log's gaze (:func:`study.ingest.eyegaze.read_eye_headset`) into ``motion/``.

    Parameters
    ----------
    motion : Path
        The subject's ``motion/`` folder.
    stem : str
        ``sub-<label>_task-vr``.
    samples : DataFrame
        The log as read: ``time_s``, ``gaze_yaw_deg``, ``gaze_pitch_deg``, ``eye_yaw_deg``, ``eye_pitch_deg``
        (NaN where the tracker reported the gaze invalid, written ``n/a``).
    """
    time_s = samples["time_s"].to_numpy(np.float64)
    table = pd.DataFrame(
        {
            "timestamp": np.round(time_s - time_s[0], 6),
            # (Rounded to the microdegree, as the head's angles in the motion file.)
            "x_coordinate": np.round(samples["gaze_yaw_deg"].to_numpy(np.float64), 6),
            "y_coordinate": np.round(samples["gaze_pitch_deg"].to_numpy(np.float64), 6),
            "eye_in_head_yaw": np.round(samples["eye_yaw_deg"].to_numpy(np.float64), 6),
            "eye_in_head_pitch": np.round(samples["eye_pitch_deg"].to_numpy(np.float64), 6),
        }
    )
    interval = np.diff(time_s)
    name = f"{stem}_recording-eye1_physio"
    write_tsv_gz(motion / f"{name}.tsv.gz", table)
    write_json(
        motion / f"{name}.json",
        {
            "TaskName": TASKS["vr"],
            "Columns": list(_COLUMNS),
            "SamplingFrequency": round(1.0 / float(np.median(interval)), 3) if len(interval) else "n/a",
            "StartTime": 0,
            "PhysioType": "eyetrack",
            "RecordedEye": "cyclopean",
            "SampleCoordinateSystem": "gaze-in-world",
            "EnvironmentCoordinates": "unity",
            **_COLUMNS,
        },
    )
