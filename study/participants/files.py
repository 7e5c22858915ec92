"""The files the participants stage publishes, and their loaders.

Per experiment ``<e>``: the raw device files, who took part, every frame's
label and the quality-control table. The dataset stage reads
:func:`load_labels`, the report :func:`load_participants` and :func:`load_qc`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study.context import Published
from study.errors import DataError

__all__ = ["PARTICIPANT_COLUMNS", "PUBLISHES", "load_gaze", "load_labels", "load_participants", "load_qc"]

PARTICIPANT_COLUMNS = ("id", "sex", "age_y", "file", "source", "onset_s", "excluded")
"""Columns of ``participants.csv``: ``file`` is relative to the experiment's folder; ``sex`` m, f or empty;
``excluded`` the declared exclusion rule that left the participant out of the analysis (empty: analysed)."""

LABELS = "labels.npy"
GAZE = "gaze.npy"
PARTICIPANTS = "participants.csv"
QC = "qc.csv"

PUBLISHES = (
    Published("<e>/raw/", "the device files: simulated ASC or headset CSV, or copies of the recorded ones"),
    Published(f"<e>/{PARTICIPANTS}", "one row per participant: " + ", ".join(PARTICIPANT_COLUMNS)),
    Published(
        f"<e>/{LABELS}",
        "participants x frames, int8 target index, -1 excluded; a row for every participant, load_labels "
        "gives the analysed ones",
    ),
    Published(
        f"<e>/{GAZE}",
        "participants x frames x 2, float32: screen (x_px, y_px) in display pixels, VR (yaw_deg, pitch_deg) "
        "(positive right and down); NaN without gaze",
    ),
    Published(
        f"<e>/{QC}",
        "one row per participant: study.participants.QC_COLUMNS, the calibration columns per recorded eye "
        "(screen), label_<target>",
    ),
)


def load_labels(folder: Path, experiment: str, *, analysed: bool = True) -> tuple[np.ndarray, list[str]]:
    """An experiment's labels (participants x frames) and the participant ids in their row order.

    Parameters
    ----------
    analysed : bool
        Only the participants the declared exclusions kept (``excluded`` empty in
        ``participants.csv``): what every later stage reads, so that an excluded
        participant's frames never reach the dataset. False: everyone recorded.
        ``labels.npy`` itself keeps a row per recorded participant.
    """
    labels_path = folder / experiment / LABELS
    table_path = folder / experiment / PARTICIPANTS
    if not labels_path.is_file() or not table_path.is_file():
        raise DataError(f"{folder / experiment}: no {LABELS} and {PARTICIPANTS}; rerun the participants stage")
    return _per_participant(labels_path, folder, experiment, analysed)


def load_gaze(folder: Path, experiment: str, *, analysed: bool = True) -> tuple[np.ndarray, list[str]]:
    """An experiment's gaze per frame (participants x frames x 2) and the participant ids in their row order.

    Screen: the frame's gaze point (x_px, y_px) in display pixels, the one labelling used;
    VR: the head's (yaw_deg, pitch_deg) on the 0.04 s grid, yaw positive right, pitch positive
    down. NaN where a frame has no gaze. ``analysed`` as in :func:`load_labels`.
    """
    path = folder / experiment / GAZE
    if not path.is_file():
        raise DataError(f"{folder / experiment}: no {GAZE}; rerun the participants stage")
    return _per_participant(path, folder, experiment, analysed)


def _per_participant(path: Path, folder: Path, experiment: str, analysed: bool) -> tuple[np.ndarray, list[str]]:
    """An array with a row per participant of ``participants.csv``, and the ids (the analysed ones only)."""
    rows = np.load(path, allow_pickle=False)
    people = load_participants(folder, experiment)
    if len(people) != len(rows):
        raise DataError(f"{path}: {len(rows)} rows but {len(people)} participants in {PARTICIPANTS}")
    if analysed and "excluded" in people:
        keep = (people["excluded"].astype(str).str.strip() == "").to_numpy()
        return rows[keep], people.loc[keep, "id"].tolist()
    return rows, people["id"].tolist()


def load_participants(folder: Path, experiment: str) -> pd.DataFrame:
    """An experiment's ``participants.csv`` (:data:`PARTICIPANT_COLUMNS`), ids as strings."""
    # Only the numeric columns may be empty: an id such as "NA" stays an id.
    return pd.read_csv(
        folder / experiment / PARTICIPANTS,
        dtype={"id": str, "sex": str, "file": str, "excluded": str},
        keep_default_na=False,
        na_values={"age_y": [""], "onset_s": [""]},
    )


def load_qc(folder: Path, experiment: str) -> pd.DataFrame:
    """An experiment's quality-control table, one row per participant."""
    return pd.read_csv(folder / experiment / QC, dtype={"participant": str})
