"""Calibration and validation: the reports of the tracker's set-up, read into their tables.

A calibration report is a ``>>>>>>> CALIBRATION (HV9,P-CR) FOR LEFT: <<<<<<<<<`` header (a line of its
own, or a message's text as the Windows edf2asc writes it), then messages: ``!CAL CALIBRATION HV9 L
LEFT GOOD`` (the result, given to the last calibration of that eye without one), ``!CAL VALIDATION
HV9 L LEFT GOOD ERROR 0.27 avg. 0.83 max OFFSET 0.11 deg. 4.2,-1.9 pix.``, each point of a
validation (``VALIDATE ... POINT``) and each drift check (``DRIFTCORRECT``).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

_CALIBRATION = re.compile(r"CALIBRATION\s+\((?P<points>[^,)]+),(?P<model>[^)]+)\)\s+FOR\s+(?P<eye>\w+)")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)"
_VALIDATION = re.compile(
    r"^!CAL\s+VALIDATION\s+(?P<points>\S+)\s+\S+\s+(?P<eye>LEFT|RIGHT)\s+(?P<result>\w+)"
    r"(?:\s+ERROR\s+(?P<avg>[-+.\deE]+)\s+avg\.\s+(?P<max>[-+.\deE]+)\s+max)?"
    rf"(?:\s+OFFSET\s+(?P<deg>{_NUMBER})\s+deg\.\s+(?P<ox>{_NUMBER})\s*,\s*(?P<oy>{_NUMBER})\s+pix\.)?"
)
_CAL_RESULT = re.compile(r"^!CAL\s+CALIBRATION\s+(?P<points>\S+)\s+\S+\s+(?P<eye>LEFT|RIGHT)\s+(?P<result>\w+)")
# "VALIDATE LR POINT 0  LEFT  at 960,540  OFFSET 0.48 deg.  20.7,7.9 pix." (binocular files write the right
# eye's as "4POINT"); "DRIFTCORRECT LR LEFT  at 960,540  OFFSET 0.06 deg.  2.4,1.1 pix.".
_AT_OFFSET = (
    rf"(?P<eye>LEFT|RIGHT)\s+at\s+(?P<tx>{_NUMBER})\s*,\s*(?P<ty>{_NUMBER})\s+"
    rf"OFFSET\s+(?P<deg>{_NUMBER})\s+deg\.\s+(?P<ox>{_NUMBER})\s*,\s*(?P<oy>{_NUMBER})\s+pix\."
)
VALIDATE_POINT = re.compile(rf"^VALIDATE\s+\S+\s+\w*POINT\s+(?P<point>\d+)\s+{_AT_OFFSET}")
"""A validation point's message."""
DRIFT_CORRECT = re.compile(rf"^DRIFTCORRECT\s+\S+\s+{_AT_OFFSET}")
"""A drift check's message."""

_NUMBERS = ("time_ms", "error_avg_deg", "error_max_deg", "offset_deg", "offset_x_px", "offset_y_px")
_COLUMNS = ("time_ms", "kind", "eye", "points", "model", "result", *_NUMBERS[1:], "line")


@dataclass(frozen=True)
class CalibrationRow:
    """A row of the calibrations table: a calibration (its header and result) or a validation."""

    time_ms: float
    kind: str
    """``calibration`` or ``validation``."""
    eye: str
    points: str
    """The calibration type (``HV9``)."""
    line: int
    """1-based line of the header or message."""
    model: str | None = None
    """The calibration model (``P-CR``); a validation has none."""
    result: str | None = None
    """``GOOD``, ``FAIR``, ``POOR``...; None until the result message."""
    error_avg_deg: float = np.nan
    error_max_deg: float = np.nan
    offset_deg: float = np.nan
    offset_x_px: float = np.nan
    offset_y_px: float = np.nan
    message: int = -1
    """For a header line of its own: the MSG line before it (its time is that message's), -1 none."""

    def value(self, name: str) -> object:
        """Column ``name``'s cell (NaN for what a row of this kind has not)."""
        value = getattr(self, name)
        return np.nan if value is None else value


def calibration_header(text: str, time_ms: float, line: int, message: int = -1) -> CalibrationRow:
    """The row of a ``>>>>>>> CALIBRATION (<points>,<model>) FOR <eye>`` header (its fields empty if not so)."""
    found = _CALIBRATION.search(text)
    return CalibrationRow(
        time_ms=time_ms,
        kind="calibration",
        eye=found["eye"] if found else "",
        points=found["points"] if found else "",
        model=found["model"] if found else "",
        line=line,
        message=message,
    )


def _validation(found: re.Match[str], time_ms: float, line: int) -> CalibrationRow:
    def number(group: str) -> float:
        return float(found[group]) if found[group] else np.nan

    return CalibrationRow(
        time_ms=time_ms,
        kind="validation",
        eye=found["eye"],
        points=found["points"],
        result=found["result"],
        error_avg_deg=number("avg"),
        error_max_deg=number("max"),
        offset_deg=number("deg"),
        offset_x_px=number("ox"),
        offset_y_px=number("oy"),
        line=line,
    )


def calibrations_table(headers: Sequence[CalibrationRow], messages: pd.DataFrame, set_up: pd.DataFrame) -> pd.DataFrame:
    """The calibrations table: ``headers`` (the header lines of their own), then the ``!CAL`` messages.

    Parameters
    ----------
    headers : sequence of CalibrationRow
        The header lines of their own (their ``message`` gives their time).
    messages : DataFrame
        The messages table.
    set_up : DataFrame
        The messages that may hold a calibration header (:func:`._messages.set_up_messages`).

    Returns
    -------
    DataFrame
        A row per calibration and validation, by line.
    """
    times = messages["time_ms"].to_numpy()
    rows = [
        dataclasses.replace(row, time_ms=times[row.message] if row.message >= 0 else np.nan, message=-1)
        for row in headers
    ]
    # (Lists, not pandas' string methods and tables: their fixed cost is most of a small file's.)
    cal = _starting(messages, "!CAL ")
    # The Windows EDF2ASC writes the calibration headers as messages: "MSG 2135819 >>>>>>> CALIBRATION ...".
    set_up_headers = _starting(set_up, ">>>>>>>")
    if set_up_headers:
        cal = sorted(cal + set_up_headers, key=lambda message: message[2])  # (by line; sorted is stable)
    for time_ms, text, line in cal:
        if text.startswith(">"):
            rows.append(calibration_header(text, time_ms, line))
            continue
        found = _VALIDATION.match(text)
        if found:
            rows.append(_validation(found, time_ms, line))
            continue
        found = _CAL_RESULT.match(text)
        if found:
            for k in range(len(rows) - 1, -1, -1):
                row = rows[k]
                if row.kind == "calibration" and row.eye == found["eye"] and row.result is None:
                    rows[k] = dataclasses.replace(row, result=found["result"])
                    break
    if not rows:
        table = pd.DataFrame([], columns=list(_COLUMNS))
        table[list(_NUMBERS)] = table[list(_NUMBERS)].astype(float)
        return table
    # (Built column by column: a table of a few rows, whose pandas overhead is what it costs.)
    rows.sort(key=lambda row: row.line)
    return pd.DataFrame(
        {
            name: np.array([row.value(name) for row in rows], dtype=np.float64)
            if name in _NUMBERS
            else [row.value(name) for row in rows]
            for name in _COLUMNS
        }
    )


def _starting(messages: pd.DataFrame, head: str) -> list[tuple[float, str, int]]:
    """``(time_ms, text, line)`` of the messages whose text starts with ``head``, in the table's order."""
    if not len(messages):
        return []
    return [
        (time_ms, text, line)
        for time_ms, text, line in zip(
            messages["time_ms"].tolist(), messages["text"].tolist(), messages["line"].tolist(), strict=True
        )
        if isinstance(text, str) and text.startswith(head)
    ]


def at_offset_table(
    messages: pd.DataFrame, head: str, pattern: re.Pattern[str], columns: tuple[str, ...]
) -> pd.DataFrame:
    """The ``VALIDATE`` or ``DRIFTCORRECT`` messages (``head``) that ``pattern`` reads, as a table of ``columns``.

    A message of that kind written otherwise (``DRIFTCORRECT ... ABORTED``, say) has no result to keep.
    """
    found, times, lines = [], [], []
    for time_ms, text, line in _starting(messages, head):
        match = pattern.match(text)
        if match is not None:
            found.append(match)
            times.append(time_ms)
            lines.append(line)

    def numbers(group: str) -> np.ndarray:
        return np.array([float(match[group]) for match in found], dtype=np.float64)

    values = {
        "time_ms": np.array(times, dtype=np.float64),
        "eye": np.array([match["eye"] for match in found], dtype=object),
        "point": np.array([int(match["point"]) for match in found] if "point" in columns else [], dtype=np.int64),
        "target_x_px": numbers("tx"),
        "target_y_px": numbers("ty"),
        "error_deg": numbers("deg"),
        "offset_deg": numbers("deg"),
        "offset_x_px": numbers("ox"),
        "offset_y_px": numbers("oy"),
        "line": np.array(lines, dtype=np.int64),
    }
    return pd.DataFrame({name: values[name] for name in columns})
