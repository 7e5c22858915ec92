"""Write PsychoPy ioHub HDF5 files as ioHub's DataStore lays them out, with h5py.

The tables and their columns are ioHub's (psychopy/iohub/devices/eyetracker/eye_events.py,
psychopy/iohub/devices/experiment/__init__.py: the event classes' ``_newDataTypes``), in their
order; PyTables stores a table as an HDF5 compound dataset (attribute ``CLASS = TABLE``), which
is what is written here.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

_BASE = [
    ("experiment_id", "u4"),
    ("session_id", "u4"),
    ("device_id", "u2"),
    ("event_id", "u4"),
    ("type", "u1"),
    ("device_time", "f8"),
    ("logged_time", "f8"),
    ("time", "f8"),
    ("confidence_interval", "f4"),
    ("delay", "f4"),
    ("filter_id", "i2"),
]
_RAW_AND_PUPIL = ("raw_x", "raw_y", "pupil_measure1", "pupil_measure1_type", "pupil_measure2", "pupil_measure2_type")
"""The columns an eye's sample has in every ioHub sample table (the Gazepoint's too), in their order."""
_EYE = [
    *("gaze_x", "gaze_y", "gaze_z", "eye_cam_x", "eye_cam_y", "eye_cam_z", "angle_x", "angle_y"),
    *_RAW_AND_PUPIL,
    *("ppd_x", "ppd_y", "velocity_x", "velocity_y", "velocity_xy"),
]
BINOCULAR_DTYPE = np.dtype(
    _BASE
    + [(f"{side}_{c}", "u1" if c.endswith("_type") else "f4") for side in ("left", "right") for c in _EYE]
    + [("status", "u1")]
)
MONOCULAR_DTYPE = np.dtype(
    _BASE + [("eye", "u1")] + [(c, "u1" if c.endswith("_type") else "f4") for c in _EYE] + [("status", "u1")]
)
GAZEPOINT_DTYPE = np.dtype(
    _BASE
    + [
        (f"{side}_{c}", "u1" if c.endswith("_type") else "f4")
        for side in ("left", "right")
        for c in ("gaze_x", "gaze_y", *_RAW_AND_PUPIL)
    ]
    + [(c, "f4") for c in ("dial", "dialv", "gsr", "gsrv", "hr", "hrv", "hrp")]
    + [("status", "u1")]
)
"""ioHub's GazepointSampleEvent (psychopy/iohub/devices/eyetracker/hw/gazepoint: the Gazepoint sample)."""
MESSAGE_DTYPE = np.dtype(_BASE + [("msg_offset", "f4"), ("category", "S32"), ("text", "S128")])
END_EVENT_DTYPE = np.dtype(_BASE + [("eye", "u1"), ("duration", "f4"), ("status", "u1")])


def write_iohub(
    path: Path,
    time_s: np.ndarray,
    *,
    left: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    right: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    status: np.ndarray | None = None,
    messages: list[tuple[float, str]] = (),  # type: ignore[assignment]
    events: dict[str, list[tuple[float, float, int]]] | None = None,
    gazepoint: bool = False,
) -> Path:
    """Write samples (binocular when both eyes are given, else monocular), messages and end events.

    ``left``/``right`` are (gaze_x, gaze_y, pupil) in ioHub pix (centre origin, y up); events map
    ``FixationEndEvent`` ... to (end time s, duration s, eye code) rows.
    """
    n = len(time_s)
    with h5py.File(path, "w") as file:
        group = file.create_group("data_collection/events/eyetracker")
        file.create_group("data_collection/events/experiment")
        if left is not None and right is not None:
            table = np.zeros(n, GAZEPOINT_DTYPE if gazepoint else BINOCULAR_DTYPE)
            for side, values in (("left", left), ("right", right)):
                table[f"{side}_gaze_x"], table[f"{side}_gaze_y"], table[f"{side}_pupil_measure1"] = values
            name = "GazepointSampleEvent" if gazepoint else "BinocularEyeSampleEvent"
        else:
            table = np.zeros(n, MONOCULAR_DTYPE)
            values = left if left is not None else right
            table["gaze_x"], table["gaze_y"], table["pupil_measure1"] = values
            table["eye"] = 21 if left is not None else 22
            name = "MonocularEyeSampleEvent"
        table["time"] = time_s
        table["logged_time"] = time_s
        table["event_id"] = np.arange(n) + 1
        if status is not None:
            table["status"] = status
        group.create_dataset(name, data=table).attrs["CLASS"] = np.bytes_("TABLE")
        rows = np.zeros(len(messages), MESSAGE_DTYPE)
        for k, (t, text) in enumerate(messages):
            rows[k]["time"], rows[k]["text"] = t, text.encode()
        file["data_collection/events/experiment"].create_dataset("MessageEvent", data=rows)
        for table_name, ends in (events or {}).items():
            rows = np.zeros(len(ends), END_EVENT_DTYPE)
            for k, (t, duration, eye) in enumerate(ends):
                rows[k]["time"], rows[k]["duration"], rows[k]["eye"] = t, duration, eye
            group.create_dataset(table_name, data=rows)
    return path
