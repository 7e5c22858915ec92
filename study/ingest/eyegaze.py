"""Eye-tracked headsets: a per-frame log of head pose and eye-in-head gaze, combined into gaze in the world.

WebXR gives a page no continuous eye gaze, so a study on a Quest Pro, Pico 4
Enterprise, Vive Pro Eye or Varjo headset logs from its Unity (or Unreal)
scene, once per rendered frame, one CSV row: the Quest head log of
:mod:`study.ingest.headset` (a time column in seconds and the head's Euler
angles or Unity quaternion ``qx, qy, qz, qw``) plus the eye-in-head gaze:

=================  ================================================================================
column             meaning
=================  ================================================================================
``gaze_dir_x``     the combined (cyclopean) gaze direction in the *head's* frame, Unity's axes:
``gaze_dir_y``     x right, y up, z forward (need not be unit length; (0, 0, 1) is straight ahead)
``gaze_dir_z``
``gaze_valid``     optional: 1 where the tracker reported the gaze valid, 0 where not (blink, lost)
=================  ================================================================================

What each SDK gives, and what the logger writes:

* OpenXR eye gaze (``XR_EXT_eye_gaze_interaction``; Quest Pro through the
  Meta XR SDK's ``OVREyeGaze``, Pico 4 Enterprise through the PICO SDK's
  ``PXR_EyeTracking``): a gaze *pose in the tracking space*; the logger
  writes ``Quaternion.Inverse(head.rotation) * (gazeRotation * Vector3.forward)``,
  valid from the pose's ``isTracked``/confidence flag.
* SRanipal (Vive Pro Eye): ``VerboseData.combined.eye_data.gaze_direction_normalized``
  is in the head's frame but right-handed (x to the left): the logger writes
  it with x negated; valid where ``eye_data_validata_bit_mask`` has
  ``SINGLE_EYE_DATA_GAZE_DIRECTION_VALIDITY``.
* Varjo (``VarjoEyeTracking.GetGaze()``): ``gaze.gaze.forward`` is already the
  head-frame direction in Unity's axes; valid where ``gaze.status`` is ``Valid``.

The gaze in the world is the head rotation applied to that direction
(:func:`world_gaze`): its yaw (positive right, the schedule's convention) and
pitch (positive down, as Unity's and the clip's areas of interest) are what
:func:`study.participants.labelling.label_vr_gaze` labels in two dimensions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from study.errors import DataError
from study.ingest._columns import TextColumns, read_table
from study.ingest.headset import read_headset, resample_headset

GAZE_COLUMNS = ("gaze_dir_x", "gaze_dir_y", "gaze_dir_z")
VALID_COLUMN = "gaze_valid"


def has_eye_gaze(path: str | Path) -> bool:
    """Whether a headset CSV's header names the eye-in-head gaze columns.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "p.csv"
    >>> _ = file.write_text("time_s,qx,qy,qz,qw,gaze_dir_x,gaze_dir_y,gaze_dir_z\\n")
    >>> has_eye_gaze(file)
    True
    """
    try:
        with open(path, "rb") as file:
            first = file.readline(65536).decode("utf-8", errors="replace").lower()
    except OSError:
        return False
    return all(c in first for c in GAZE_COLUMNS)


def world_gaze(
    head_yaw_deg: np.ndarray, head_pitch_deg: np.ndarray, head_roll_deg: np.ndarray, direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Yaw and pitch (degrees) of the eye-in-head direction turned by the head's rotation.

    Parameters
    ----------
    head_yaw_deg, head_pitch_deg, head_roll_deg : ndarray
        Unity Euler angles of the head (:func:`study.ingest.headset.read_headset`).
    direction : ndarray, shape (n, 3)
        Gaze in the head's frame, Unity axes (x right, y up, z forward).

    Returns
    -------
    yaw_deg, pitch_deg : ndarray
        Yaw positive right of forward, pitch positive down.

    Examples
    --------
    Head turned 30 deg right, eyes 10 deg left in the head: the gaze is 20 deg right.

    >>> d = np.array([[np.sin(np.radians(-10)), 0.0, np.cos(np.radians(-10))]])
    >>> yaw, pitch = world_gaze(np.array([30.0]), np.array([0.0]), np.array([0.0]), d)
    >>> round(float(yaw[0]), 6), abs(round(float(pitch[0]), 6))
    (20.0, 0.0)
    """
    # Unity's Quaternion.Euler(pitch, yaw, roll) rotates roll about z, then pitch about x, then yaw about y
    # (world axes), i.e. R = Ry(yaw) Rx(pitch) Rz(roll): scipy's intrinsic "YXZ" with the same angles.
    rotation = Rotation.from_euler("YXZ", np.column_stack([head_yaw_deg, head_pitch_deg, head_roll_deg]), degrees=True)
    return direction_angles(rotation.apply(np.asarray(direction, dtype=np.float64)))


def direction_angles(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yaw (positive right of forward) and pitch (positive down) in degrees of directions in Unity's axes.

    Examples
    --------
    >>> yaw, pitch = direction_angles(np.array([[1.0, 0.0, 1.0], [0.0, -1.0, 1.0]]))
    >>> (yaw + 0.0).round(6).tolist(), (pitch + 0.0).round(6).tolist()  # (+ 0.0: -0.0 printed as 0.0)
    ([45.0, 0.0], [0.0, 45.0])
    """
    norm = np.linalg.norm(direction, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        yaw = np.degrees(np.arctan2(direction[:, 0], direction[:, 2]))
        pitch = np.degrees(np.arcsin(np.clip(-direction[:, 1] / norm, -1.0, 1.0)))
    return yaw, pitch


def read_eye_headset(path: str | Path) -> pd.DataFrame:
    """Read an eye-tracked headset log: the head's angles and the gaze's in the world.

    Parameters
    ----------
    path : str or Path
        The log: the head's columns as :func:`read_headset` reads them, and :data:`GAZE_COLUMNS`.

    Returns
    -------
    DataFrame
        ``time_s``, ``yaw_deg``, ``pitch_deg``, ``roll_deg`` (the head, as :func:`read_headset`),
        ``gaze_yaw_deg``, ``gaze_pitch_deg`` (NaN where the gaze is invalid or zero), ``gaze_valid``,
        and the eye-in-head direction's ``eye_yaw_deg``, ``eye_pitch_deg`` (NaN where invalid).

    Raises
    ------
    DataError
        Naming the file and line: the head log's refusals, a missing gaze column, a gaze value that
        is not a number, a ``gaze_valid`` other than 0 or 1.
    """
    path = Path(path)
    head = read_headset(path)
    columns = TextColumns(read_table(path, "eye-tracked headset CSV"), path, first_line=2)
    missing = [c for c in GAZE_COLUMNS if not columns.has(c)]
    if missing:
        raise DataError(f"{path}:1: missing column(s) {', '.join(missing)} (the eye-in-head gaze direction)")
    direction = np.column_stack([columns.numbers(c) for c in GAZE_COLUMNS])
    valid = np.isfinite(direction).all(axis=1) & (np.abs(direction).sum(axis=1) > 0)
    if columns.has(VALID_COLUMN):
        flag = columns.numbers(VALID_COLUMN, empty_ok=False)
        bad = np.flatnonzero(~np.isin(flag, (0.0, 1.0)))
        if len(bad):
            raise DataError(f"{path}:{columns.lines[bad[0]]}: column 'gaze_valid' must be 0 or 1")
        valid &= flag == 1
    yaw, pitch = world_gaze(
        head["yaw_deg"].to_numpy(),
        head["pitch_deg"].to_numpy(),
        head["roll_deg"].to_numpy(),
        np.where(valid[:, None], direction, (0.0, 0.0, 1.0)),
    )
    eye_yaw, eye_pitch = direction_angles(direction)
    return head.assign(
        gaze_yaw_deg=np.where(valid, yaw, np.nan),
        gaze_pitch_deg=np.where(valid, pitch, np.nan),
        gaze_valid=valid,
        eye_yaw_deg=np.where(valid, eye_yaw, np.nan),
        eye_pitch_deg=np.where(valid, eye_pitch, np.nan),
    )


def resample_eye_gaze(
    samples: pd.DataFrame, n_steps: int, *, step_s: float, start_s: float, max_gap_s: float, source: str | Path
) -> pd.DataFrame:
    """The world gaze on the stimulus's time steps: valid samples interpolated, gaps (blinks, loss) left out.

    Returns
    -------
    DataFrame
        ``step``, ``time_s``, ``yaw_deg``, ``pitch_deg`` (the gaze's), ``head_yaw_deg``, ``in_gap``
        (no valid gaze within ``max_gap_s``: NaN angles).
    """
    valid = samples["gaze_valid"].to_numpy(bool)
    if not valid.any():
        raise DataError(f"{source}: no valid eye gaze sample (gaze_valid or the gaze direction)")
    gaze = pd.DataFrame(
        {
            "time_s": samples["time_s"].to_numpy()[valid],
            "yaw_deg": samples["gaze_yaw_deg"].to_numpy()[valid],
            "pitch_deg": samples["gaze_pitch_deg"].to_numpy()[valid],
            "roll_deg": 0.0,
        }
    )
    steps = resample_headset(gaze, n_steps, step_s=step_s, start_s=start_s, max_gap_s=max_gap_s, source=source)
    head = resample_headset(samples, n_steps, step_s=step_s, start_s=start_s, max_gap_s=max_gap_s, source=source)
    return steps.drop(columns="roll_deg").assign(head_yaw_deg=head["yaw_deg"].to_numpy())
