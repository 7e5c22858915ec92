"""The quality-control table: one row per participant (``qc.csv``), read by the report."""

from __future__ import annotations

import numpy as np
import pandas as pd

from study.participants.labelling import EXCLUDED

QC_COLUMNS = (
    "participant",
    "device",
    "samples_read",
    "samples_framed",
    "samples_blink",
    "samples_missing",
    "samples_offscreen",
    "samples_valid",
    "frames",
    "frames_no_gaze",
    "frames_noise",
    "frames_kept",
    "kept_share",
)
"""Leading columns of ``qc.csv``; then ``label_<target>`` (kept frames per target).

``samples_read`` counts the file's samples, ``samples_framed`` those that fall
on stimulus frames; of these, ``samples_blink``, ``samples_missing`` (no
position outside a blink: the corneal reflection was lost) and
``samples_offscreen`` were excluded and ``samples_valid`` were averaged into
frames. For the headset, ``samples_missing`` estimates the samples it dropped
(from intervals longer than its median one) and blinks and off-screen do not
apply (0). ``frames`` is the stimulus length; ``frames_no_gaze`` are frames
without enough valid samples (eye tracker) or inside a logging gap (headset);
``frames_noise`` had gaze on no target; ``frames_kept`` carry a label.
"""


def qc_row(
    participant: str,
    device: str,
    labels: np.ndarray,
    target_names: tuple[str, ...],
    *,
    samples_read: int,
    samples_framed: int,
    samples_valid: int,
    samples_blink: int,
    samples_missing: int,
    samples_offscreen: int,
    no_gaze: np.ndarray,
) -> dict[str, object]:
    """One participant's QC row.

    Parameters
    ----------
    participant, device : str
    labels : ndarray of int8, shape (n_frames,)
        The participant's labels (:data:`~study.participants.labelling.EXCLUDED` when excluded).
    target_names : tuple of str
    samples_read, samples_framed, samples_valid, samples_blink, samples_missing, samples_offscreen : int
        Device sample counts.
    no_gaze : ndarray of bool, shape (n_frames,)
        Frames excluded for lack of gaze; the other excluded frames are noise.
    """
    labels = np.asarray(labels)
    kept = labels != EXCLUDED
    row: dict[str, object] = {
        "participant": participant,
        "device": device,
        "samples_read": int(samples_read),
        "samples_framed": int(samples_framed),
        "samples_blink": int(samples_blink),
        "samples_missing": int(samples_missing),
        "samples_offscreen": int(samples_offscreen),
        "samples_valid": int(samples_valid),
        "frames": int(len(labels)),
        "frames_no_gaze": int(no_gaze.sum()),
        "frames_noise": int((~kept & ~no_gaze).sum()),
        "frames_kept": int(kept.sum()),
        "kept_share": round(float(kept.mean()) if len(labels) else 0.0, 6),
    }
    for k, name in enumerate(target_names):
        row[f"label_{name}"] = int((labels == k).sum())
    return row


def qc_table(rows: list[dict[str, object]]) -> pd.DataFrame:
    """The rows as a table with :data:`QC_COLUMNS` first."""
    table = pd.DataFrame(rows)
    rest = [c for c in table.columns if c not in QC_COLUMNS]
    return table[[*QC_COLUMNS, *rest]]
