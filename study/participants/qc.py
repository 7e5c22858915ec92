"""The quality-control table: one row per participant (``qc.csv``), read by the report.

Besides the sample and frame counts, a screen participant's row carries the
calibration quality the EyeLink file records (:func:`calibration_quality`) and
every participant's row the declared exclusion that applied to them
(:func:`exclusion`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from study.ingest.config import GRADES, ScreenExcludeConfig, VRExcludeConfig
from study.ingest.quality import QUALITY_COLUMNS
from study.participants.labelling import EXCLUDED

QC_COLUMNS = (
    "participant",
    "device",
    "rate_hz",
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
    "excluded",
    "exclusion_reason",
)
"""Leading columns of ``qc.csv``; then the calibration columns (:data:`CALIBRATION_COLUMNS`, screen
only, per recorded eye), the data-quality columns (:data:`study.ingest.quality.QUALITY_COLUMNS`:
screen, and an eye-tracked headset's gaze in the world without the per-eye shares)
and ``label_<target>`` (kept frames per target).

``rate_hz`` is the sampling rate (the tracker's declared rate; for the
headset the median sample interval's, to 0.1 Hz). ``samples_read`` counts
the file's samples, ``samples_framed`` those that fall on stimulus frames;
of these, ``samples_blink``, ``samples_missing`` (no position outside a blink: the corneal reflection was lost) and
``samples_offscreen`` were excluded and ``samples_valid`` were averaged into
frames. For the headset, ``samples_missing`` estimates the samples it dropped
(from intervals longer than its median one) and blinks and off-screen do not
apply (0). ``frames`` is the stimulus length; ``frames_no_gaze`` are frames
without enough valid samples (eye tracker) or inside a logging gap (headset);
``frames_noise`` had gaze on no target; ``frames_kept`` carry a label.
``excluded`` names the declared exclusion rule that left the participant out
of the analysis (``require_validation``, ``validation``, ``max_avg_error_deg``,
``max_error_deg``, ``max_precision_rms_deg``, ``max_data_loss_share``, ``min_kept_share``; empty:
analysed) and
``exclusion_reason`` says why in words (e.g. ``left eye's last validation POOR``).
"""

TRACKER_COLUMNS = ("tracker", "tracking_mode", "calibration_type")
"""Set-up columns of a screen ``qc.csv`` read from an ASC file (the first calibration columns).

``tracker`` is the tracker named in the preamble (e.g. ``EYELINK II CL v5.50 ... (EyeLink 1000 Plus)``),
``tracking_mode`` ``head-stabilised`` or ``remote`` (the blocks' mode, joined by ``+`` when they differ),
``calibration_type`` the last calibration's points and model (e.g. ``HV9 P-CR``); empty where the file
does not say.
"""

CALIBRATION_COLUMNS = (
    "calibrations_{eye}",
    "validations_{eye}",
    "validation_{eye}",
    "error_avg_{eye}_deg",
    "error_max_{eye}_deg",
    "offset_{eye}_deg",
    "offset_x_{eye}_px",
    "offset_y_{eye}_px",
    "drift_corrections_{eye}",
    "drift_mean_{eye}_deg",
    "drift_max_{eye}_deg",
)
"""Calibration columns of a screen ``qc.csv``, ``{eye}`` ``left`` or ``right``, for each eye anyone recorded.

``calibrations_<eye>`` and ``validations_<eye>`` count the eye's calibrations
(``>>>>>>> CALIBRATION ... FOR LEFT``) and validation results (``!CAL
VALIDATION``) in the file; ``validation_<eye>`` is the grade of the eye's last
validation (GOOD, FAIR or POOR as the EyeLink host graded it; the thresholds
are in :data:`study.ingest.config.GRADES`), ``error_avg_<eye>_deg`` and
``error_max_<eye>_deg`` its average and worst point error, ``offset_<eye>_deg``,
``offset_x_<eye>_px``, ``offset_y_<eye>_px`` its mean offset; the
``drift_*`` columns count the eye's drift corrections (``DRIFTCORRECT``) and
give the mean and largest offset they measured. Empty where the file has no
such line (a count is then 0). The VR headset has no calibration: its
``qc.csv`` has none of these columns.
"""

QCRow = dict[str, str | float]
"""One participant's ``qc.csv`` row, column -> value: a text (``participant``, ``device``, a grade, a
rule), a count or a measure (NaN where the file does not say). A mapping rather than a record: the
columns depend on the targets (``label_<target>``) and on the eyes recorded (:data:`CALIBRATION_COLUMNS`)."""

_EYES = {"L": "left", "R": "right"}


def qc_row(
    participant: str,
    device: str,
    labels: np.ndarray,
    target_names: tuple[str, ...],
    *,
    rate_hz: float,
    samples_read: int,
    samples_framed: int,
    samples_valid: int,
    samples_blink: int,
    samples_missing: int,
    samples_offscreen: int,
    no_gaze: np.ndarray,
) -> QCRow:
    """One participant's QC row.

    Parameters
    ----------
    participant, device : str
    labels : ndarray of int8, shape (n_frames,)
        The participant's labels (:data:`~study.participants.labelling.EXCLUDED` when excluded).
    target_names : tuple of str
    rate_hz : float
        The sampling rate (NaN when unknown).
    samples_read, samples_framed, samples_valid, samples_blink, samples_missing, samples_offscreen : int
        Device sample counts.
    no_gaze : ndarray of bool, shape (n_frames,)
        Frames excluded for lack of gaze; the other excluded frames are noise.
    """
    labels = np.asarray(labels)
    kept = labels != EXCLUDED
    row: QCRow = {
        "participant": participant,
        "device": device,
        "rate_hz": round(float(rate_hz), 1),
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


def _eye_letter(value: object) -> str:
    """``L`` or ``R`` from the reader's eye names (``LEFT``, ``L``, ``left``...); empty when neither."""
    text = str(value).strip().upper()[:1]
    return text if text in _EYES else ""


def _column(table: pd.DataFrame | None, name: str) -> np.ndarray:
    if table is None or name not in table.columns:
        return np.full(0 if table is None else len(table), np.nan)
    return pd.to_numeric(table[name], errors="coerce").to_numpy(np.float64)


def calibration_quality(recording: object, eyes: str) -> QCRow:
    """The calibration columns (:data:`CALIBRATION_COLUMNS`) of one EyeLink recording, for its recorded eyes.

    Parameters
    ----------
    recording : EyeLinkRecording
        Its ``calibrations`` table (and ``drift_corrections``, where the reader gives one).
    eyes : str
        The recorded eyes, ``L``, ``R`` or ``LR`` (the plain gaze CSV's unnamed eye counts as ``L``).

    Returns
    -------
    dict
        Per recorded eye the :data:`CALIBRATION_COLUMNS`.

    Examples
    --------
    Two validations of the left eye: the last one counts (hand-made table).

    >>> import pandas as pd
    >>> class Rec:
    ...     calibrations = pd.DataFrame({"kind": ["calibration", "validation", "validation"],
    ...                                  "eye": ["LEFT"] * 3, "result": ["GOOD", "POOR", "FAIR"],
    ...                                  "error_avg_deg": [None, 2.1, 1.2], "error_max_deg": [None, 3.0, 1.7]})
    >>> row = calibration_quality(Rec(), "L")
    >>> row["calibrations_left"], row["validations_left"], row["validation_left"], row["error_max_left_deg"]
    (1, 2, 'FAIR', 1.7)
    """
    calibrations = getattr(recording, "calibrations", None)
    drifts = getattr(recording, "drift_corrections", None)
    row: QCRow = dict.fromkeys(TRACKER_COLUMNS, "")
    row["tracker"] = str(getattr(recording, "header", {}).get("TRACKER", "") or "")
    blocks = getattr(recording, "blocks", None)
    if blocks is not None and "mode" in blocks and len(blocks):
        row["tracking_mode"] = "+".join(dict.fromkeys(str(m) for m in blocks["mode"] if str(m)))
    if calibrations is not None and len(calibrations):
        done = calibrations[calibrations["kind"].astype(str) == "calibration"]
        if len(done):
            last = done.iloc[-1]
            row["calibration_type"] = " ".join(str(last.get(c, "") or "") for c in ("points", "model")).strip()
    for letter in [e for e in "LR" if e in (eyes or "L")]:
        eye = _EYES[letter]
        names = {c: c.format(eye=eye) for c in CALIBRATION_COLUMNS}
        values: QCRow = dict.fromkeys(names.values(), np.nan)
        values[names["validation_{eye}"]] = ""
        if calibrations is not None and len(calibrations):
            mine = calibrations[calibrations["eye"].map(_eye_letter) == letter]
            kinds = mine["kind"].astype(str)
            values[names["calibrations_{eye}"]] = int((kinds == "calibration").sum())
            validations = mine[kinds == "validation"]
            values[names["validations_{eye}"]] = len(validations)
            if len(validations):
                last = validations.iloc[[-1]]
                result = str(last["result"].iloc[0]).upper()
                values[names["validation_{eye}"]] = result if result in GRADES else ""
                for key, source in (
                    ("error_avg_{eye}_deg", "error_avg_deg"),
                    ("error_max_{eye}_deg", "error_max_deg"),
                    ("offset_{eye}_deg", "offset_deg"),
                    ("offset_x_{eye}_px", "offset_x_px"),
                    ("offset_y_{eye}_px", "offset_y_px"),
                ):
                    values[names[key]] = float(_column(last, source)[0]) if source in last else np.nan
        else:
            values[names["calibrations_{eye}"]] = 0
            values[names["validations_{eye}"]] = 0
        if drifts is not None:
            mine = drifts[drifts["eye"].map(_eye_letter) == letter] if len(drifts) else drifts
            offset = _column(mine, "offset_deg")
            values[names["drift_corrections_{eye}"]] = len(mine)
            if np.isfinite(offset).any():
                values[names["drift_mean_{eye}_deg"]] = round(float(np.nanmean(offset)), 6)
                values[names["drift_max_{eye}_deg"]] = float(np.nanmax(offset))
        row.update(values)
    return row


def exclusion(row: QCRow, rules: ScreenExcludeConfig | VRExcludeConfig) -> tuple[str, str]:
    """The declared exclusion rule a participant's QC row breaks, and why in words; ``("", "")`` if none.

    Parameters
    ----------
    row : dict
        The participant's QC row (:func:`qc_row`, with :func:`calibration_quality` on the screen).
    rules : ScreenExcludeConfig or VRExcludeConfig
        The experiment's ``ingest.exclude`` section; the first rule that applies, in the
        order its docstring gives, names the exclusion.

    Examples
    --------
    >>> rules = ScreenExcludeConfig(validation="POOR", max_error_deg=1.5, min_kept_share=0.6)
    >>> exclusion({"validation_left": "POOR", "error_max_left_deg": 2.4, "kept_share": 0.9}, rules)
    ('validation', "left eye's last validation POOR")
    >>> exclusion({"validation_left": "GOOD", "error_max_left_deg": 1.6, "kept_share": 0.9}, rules)
    ('max_error_deg', "left eye's last validation: worst point error 1.6 deg > 1.5")
    >>> exclusion({"validation_left": "GOOD", "error_max_left_deg": 0.7, "kept_share": 0.5}, rules)
    ('min_kept_share', 'kept 50.0% of frames < 60.0%')
    """
    if isinstance(rules, ScreenExcludeConfig):
        eyes = [eye for eye in _EYES.values() if f"validation_{eye}" in row]
        graded = {eye: str(row[f"validation_{eye}"] or "") for eye in eyes}
        if rules.require_validation:
            for eye in eyes:
                if not graded[eye]:
                    return "require_validation", f"no validation of the {eye} eye"
            if not eyes:
                return "require_validation", "no validation"
        if rules.validation is not None:
            worst = GRADES.index(rules.validation)
            for eye in eyes:
                if graded[eye] in GRADES and GRADES.index(graded[eye]) >= worst:
                    return "validation", f"{eye} eye's last validation {graded[eye]}"
        for rule, limit, column, words in (
            ("max_avg_error_deg", rules.max_avg_error_deg, "error_avg_{eye}_deg", "average error"),
            ("max_error_deg", rules.max_error_deg, "error_max_{eye}_deg", "worst point error"),
        ):
            if limit is None:
                continue
            for eye in eyes:
                value = float(row.get(column.format(eye=eye), np.nan))
                if np.isfinite(value) and value > limit:
                    return rule, f"{eye} eye's last validation: {words} {value:g} deg > {limit:g}"
    precision = float(row.get("precision_rms_deg", np.nan))
    if rules.max_precision_rms_deg is not None and np.isfinite(precision) and precision > rules.max_precision_rms_deg:
        return "max_precision_rms_deg", f"precision (RMS-S2S) {precision:g} deg > {rules.max_precision_rms_deg:g}"
    loss = float(row.get("data_loss_share", np.nan))
    if rules.max_data_loss_share is not None and np.isfinite(loss) and loss > rules.max_data_loss_share:
        return "max_data_loss_share", f"data loss {loss:.1%} of samples > {rules.max_data_loss_share:.1%}"
    if rules.min_kept_share is not None and float(row["kept_share"]) < rules.min_kept_share:
        return "min_kept_share", f"kept {float(row['kept_share']):.1%} of frames < {rules.min_kept_share:.1%}"
    return "", ""


def excluded_words(rows: list[QCRow], rules: ScreenExcludeConfig | VRExcludeConfig) -> str:
    """``1 excluded (validation 1), 3 analysed, `` -- or nothing when no rule is declared and nobody excluded.

    Parameters
    ----------
    rows : list of dict
        QC rows with their ``excluded`` rule (:func:`exclusion`).
    rules : ScreenExcludeConfig or VRExcludeConfig
        The experiment's ``ingest.exclude`` section.
    """
    excluded = [r for r in rows if r["excluded"]]
    declared = any(v not in (None, False) for v in rules.model_dump().values())
    if not excluded and not declared:
        return ""
    counts = pd.Series([r["excluded"] for r in excluded], dtype=object).value_counts(sort=False)
    by_rule = f" ({', '.join(f'{rule} {n}' for rule, n in counts.items())})" if len(counts) else ""
    return f"{len(excluded)} excluded{by_rule}, {len(rows) - len(excluded)} analysed, "


def qc_table(rows: list[QCRow]) -> pd.DataFrame:
    """The rows as a table: :data:`QC_COLUMNS`, the calibration columns of the eyes anyone recorded, the labels.

    Rows without the exclusion columns (a caller that applied no rules) get them empty.
    """
    table = pd.DataFrame(rows)
    for name in ("excluded", "exclusion_reason"):
        if name not in table:
            table[name] = ""
    calibration = [c for c in TRACKER_COLUMNS if c in table] + [
        c.format(eye=eye) for eye in _EYES.values() for c in CALIBRATION_COLUMNS if c.format(eye=eye) in table
    ]
    calibration += [c for c in QUALITY_COLUMNS if c in table]
    rest = [c for c in table.columns if c not in QC_COLUMNS and c not in calibration]
    return table[[*QC_COLUMNS, *calibration, *rest]]
