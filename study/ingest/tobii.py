"""Tobii: Pro Lab (and Tobii Studio) TSV data exports, and the Tobii Pro SDK's gaze stream as Titta saves it.

Tobii Pro Lab's *Data Export* (Tobii Pro Lab User Manual, "Data export", the
"Data export column descriptions" table) writes one tab-separated row per
sensor sample and per event. The columns read (their unit in brackets in
recent versions, which are allowed and used: ``Recording timestamp [μs]`` is
divided by 1000, ``[ms]`` or no unit is milliseconds):

* ``Recording timestamp`` -- time from the recording's start (the clock of
  every row); ``Sensor`` -- ``Eye Tracker`` rows are gaze samples, others
  (``Mouse``, ``Gyroscope``...) are skipped; a row with an ``Event`` is a message.
* ``Gaze point left X``/``Y``, ``Gaze point right X``/``Y`` (``[DACS px]``,
  display area pixels, origin top left), ``Pupil diameter left``/``right``
  (mm), ``Validity left``/``right`` (``Valid``/``Invalid``); an export with
  only ``Gaze point X``/``Y`` (the eyes' average) is read as one combined gaze.
* ``Eye movement type`` (``Fixation``, ``Saccade``, ``EyesNotFound``,
  ``Unclassified``) with ``Eye movement type index``: the export's I-VT
  filter's events, one per run of equal type and index.
* ``Event`` and ``Event value``: the message text is ``<Event> <Event value>``,
  e.g. ``VideoStimulusStart animation_2d.mp4`` (the clip start of
  :mod:`study.ingest.clip`), or a lab's ``!V VFRAME 12 0 0 clip.mp4`` sent as a
  custom event.

Tobii Studio's older export names the same columns without spaces
(``RecordingTimestamp``, ``GazePointLeftX (ADCSpx)``, ``ValidityLeft`` with
codes 0 to 4, of which 0 and 1 are valid, ``StudioEvent``/``StudioEventData``);
they are read alike.

The Tobii Pro SDK's gaze data (``EyeTracker.subscribe_to(EYETRACKER_GAZE_DATA)``),
as Titta (Niehorster, Andersson & Nystrom 2020, Behav Res Methods 52:1970) saves
it flattened, one column per component: ``system_time_stamp`` (µs, the SDK's
system clock, on which Titta's messages are logged), ``left_gaze_point_on_display_area_x``/``_y``
(normalised 0..1 of the display area, origin top left, scaled here to
``screen_px``), ``left_gaze_point_valid``, ``left_pupil_diameter`` (mm),
``left_pupil_valid``, and the same for ``right``. Titta's messages (its ``msg``
stream: ``system_time_stamp``, ``msg``) are read from a ``<stem>_msg.tsv``
beside the gaze file when there is one.

Titta's own file (``Titta.save_data``: ``<name>.h5``) holds the same two tables
as pandas writes them with ``DataFrame.to_hdf(file, key='gaze')`` and
``key='msg'`` (pandas' *fixed* format through PyTables: per dtype block
``block<i>_items``, the column names, and ``block<i>_values``, rows x columns;
text columns are one pickled object array). :func:`read_titta_hdf5` reads it
with h5py; the pickled message texts are unpickled with only numpy's array
constructors allowed (a file that asks for anything else is refused).
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from study.errors import DataError
from study.ingest._columns import TextColumns, read_table
from study.ingest.build import (
    Eye,
    TrackerSamples,
    check_times,
    empty_events,
    messages_table,
    tracker_recording,
)
from study.ingest.recording import EyeLinkRecording

_STUDIO_NAMES = {
    "recordingtimestamp": "recording timestamp",
    "gazepointleftx (adcspx)": "gaze point left x",
    "gazepointlefty (adcspx)": "gaze point left y",
    "gazepointrightx (adcspx)": "gaze point right x",
    "gazepointrighty (adcspx)": "gaze point right y",
    "gazepointx (adcspx)": "gaze point x",
    "gazepointy (adcspx)": "gaze point y",
    "pupilleft": "pupil diameter left",
    "pupilright": "pupil diameter right",
    "validityleft": "validity left",
    "validityright": "validity right",
    "studioevent": "event",
    "studioeventdata": "event value",
    "gazeeventtype": "eye movement type",
    "fixationindex": "eye movement type index",
}
"""Tobii Studio's column names, as Pro Lab's (bare, lower case)."""


def read_tobii_pro_lab(path: str | Path, *, frame_pattern: str | None = None) -> EyeLinkRecording:
    """Read a Tobii Pro Lab (or Tobii Studio) TSV data export.

    Parameters
    ----------
    path : str or Path
    frame_pattern : str, optional
        Frame-sync pattern searched in the events' texts (default Data Viewer's VFRAME).

    Returns
    -------
    EyeLinkRecording
        The eye tracker rows as samples (binocular, or one combined gaze), the
        events' texts as messages, the export's fixations and saccades as events.

    Raises
    ------
    DataError
        Naming the file and line: no timestamp or gaze columns, a value that is not a number,
        eye-tracker rows whose times do not increase, no eye-tracker rows.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "p01.tsv"
    >>> _ = file.write_text(
    ...     "Recording timestamp [ms]\\tSensor\\tEvent\\tEvent value\\t"
    ...     "Gaze point X [DACS px]\\tGaze point Y [DACS px]\\n"
    ...     "0\\t\\tVideoStimulusStart\\tclip.mp4\\t\\t\\n"
    ...     "0\\tEye Tracker\\t\\t\\t960\\t540\\n"
    ...     "8\\tEye Tracker\\t\\t\\t\\t\\n")
    >>> rec = read_tobii_pro_lab(file)
    >>> rec.samples["x_px"].tolist(), rec.messages["text"].tolist(), rec.rate_hz
    ([960.0, nan], ['VideoStimulusStart clip.mp4'], 125.0)
    """
    path = Path(path)
    table = read_table(path, "Tobii Pro Lab TSV export")
    table.columns = [_STUDIO_NAMES.get(str(c).strip().lower(), str(c)) for c in table.columns]
    every = TextColumns(table, path, first_line=2)
    every.require("recording timestamp", what="Tobii Pro Lab TSV export")
    time_all = _milliseconds(every, "recording timestamp")
    event = every.text("event") if every.has("event") else np.full(len(table), "", dtype=object)
    value = every.text("event value") if every.has("event value") else np.full(len(table), "", dtype=object)
    has_event = event != ""
    if every.has("sensor"):
        sample_rows = np.flatnonzero(every.text("sensor") == "Eye Tracker")
    else:
        sample_rows = np.flatnonzero(~has_event)
    columns = TextColumns(table, path, first_line=2, rows=sample_rows)
    time_ms = time_all[sample_rows]
    check_times(time_ms, columns.lines, path, "Recording timestamp")
    eyes = {}
    for side in ("left", "right"):
        if columns.has(f"gaze point {side} x", f"gaze point {side} y"):
            eyes[side] = _tobii_eye(columns, side)
    if not eyes:
        columns.require("gaze point x", "gaze point y", what="Tobii Pro Lab TSV export with gaze points")
        eyes[""] = Eye(columns.numbers("gaze point x"), columns.numbers("gaze point y"), np.full(len(time_ms), np.nan))
    rows = np.flatnonzero(has_event)
    texts = [f"{e} {v}".strip() for e, v in zip(event[rows], value[rows], strict=True)]
    messages = messages_table(time_all[rows], texts, rows + 2)
    events = _movement_events(columns, time_ms)
    header = {"TRACKER": "Tobii (Pro Lab export)"}
    if columns.has("eyetracker serial number"):  # (not every export has it)
        header["SERIAL"] = str(columns.text("eyetracker serial number")[0]) if len(sample_rows) else ""
    read = TrackerSamples(time_ms, eyes, columns.lines, messages, events, header=header)
    return tracker_recording(path, read, frame_pattern)


def _milliseconds(columns: TextColumns, name: str) -> np.ndarray:
    """A time column in ms: ``[μs]``/``[us]`` is divided by 1000; ``[ms]`` or none is ms already."""
    values = columns.numbers(name, empty_ok=False)
    return values / 1000.0 if columns.unit(name) in ("μs", "µs", "us") else values


def _tobii_eye(columns: TextColumns, side: str) -> Eye:
    x = columns.numbers(f"gaze point {side} x")
    y = columns.numbers(f"gaze point {side} y")
    pupil = columns.numbers(f"pupil diameter {side}") if columns.has(f"pupil diameter {side}") else np.nan * x
    if columns.has(f"validity {side}"):
        validity = columns.text(f"validity {side}")
        valid = validity == "Valid"
        if not (valid | (validity == "Invalid")).all():
            # Tobii Studio writes a code 0 (certain) to 4 (missing), of which 0 and 1 are valid.
            codes = pd.to_numeric(pd.Series(validity), errors="coerce").to_numpy(np.float64)
            valid = np.where(np.isfinite(codes), codes <= 1, valid)
        x, y, pupil = (np.where(valid, v, np.nan) for v in (x, y, pupil))
    return Eye(x, y, pupil)


def _movement_events(columns: TextColumns, time_ms: np.ndarray) -> pd.DataFrame:
    """Fixations and saccades of the export's own filter: runs of equal type (and index where it is given)."""
    if not columns.has("eye movement type") or len(time_ms) == 0:
        return empty_events()
    kind = columns.text("eye movement type")
    index = columns.text("eye movement type index") if columns.has("eye movement type index") else kind
    change = np.concatenate(([True], (kind[1:] != kind[:-1]) | (index[1:] != index[:-1])))
    starts = np.flatnonzero(change)
    ends = np.append(starts[1:], len(kind)) - 1
    keep = np.isin(kind[starts], ("Fixation", "Saccade"))
    starts, ends = starts[keep], ends[keep]
    return pd.DataFrame(
        {
            "kind": np.array([k.lower() for k in kind[starts]], dtype=object),
            "eye": "",
            "start_ms": time_ms[starts],
            "end_ms": time_ms[ends],
            "duration_ms": time_ms[ends] - time_ms[starts],
            "block": 0,
            "line": columns.lines[starts],
            "complete": True,
        }
    )


def read_titta(
    path: str | Path, *, frame_pattern: str | None = None, screen_px: tuple[float, float] = (1920, 1080)
) -> EyeLinkRecording:
    """Read the Tobii Pro SDK's gaze stream as Titta saves it: a TSV (or CSV) of flattened gaze data.

    Parameters
    ----------
    path : str or Path
        The gaze table; its messages, when there are any, in ``<stem>_msg.tsv`` beside it.
    frame_pattern : str, optional
        Frame-sync pattern searched in the messages (default Data Viewer's VFRAME).
    screen_px : (float, float)
        The display area in pixels: normalised gaze is scaled to it.

    Returns
    -------
    EyeLinkRecording
        Binocular samples on the system clock (ms), the messages.

    Raises
    ------
    DataError
        Naming the file and line.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "p01.tsv"
    >>> cols = [f"{s}_{c}" for s in ("left", "right") for c in ("gaze_point_on_display_area_x",
    ...         "gaze_point_on_display_area_y", "gaze_point_valid", "pupil_diameter", "pupil_valid")]
    >>> _ = file.write_text("system_time_stamp\\t" + "\\t".join(cols) + "\\n"
    ...     "1000000\\t0.5\\t0.5\\t1\\t3.1\\t1\\t0.5\\t0.5\\t0\\tnan\\t0\\n")
    >>> read_titta(file).samples[["time_ms", "x_left_px", "x_right_px"]].to_numpy().tolist()
    [[1000.0, 960.0, nan]]
    """
    path = Path(path)
    table = read_table(path, "Titta gaze TSV")
    columns = TextColumns(table, path, first_line=2)
    columns.require("system_time_stamp", what="Titta gaze TSV")
    time_ms = columns.numbers("system_time_stamp", empty_ok=False) / 1000.0
    check_times(time_ms, columns.lines, path, "system_time_stamp")
    eyes = {}
    for side in ("left", "right"):
        x_name = f"{side}_gaze_point_on_display_area_x"
        if not columns.has(x_name):
            continue
        columns.require(f"{side}_gaze_point_on_display_area_y", f"{side}_gaze_point_valid", what="Titta gaze TSV")
        valid = _flags(columns, f"{side}_gaze_point_valid")
        x = np.where(valid, columns.numbers(x_name) * screen_px[0], np.nan)
        y = np.where(valid, columns.numbers(f"{side}_gaze_point_on_display_area_y") * screen_px[1], np.nan)
        pupil = np.full(len(time_ms), np.nan)
        if columns.has(f"{side}_pupil_diameter"):
            pupil_valid = _flags(columns, f"{side}_pupil_valid") if columns.has(f"{side}_pupil_valid") else valid
            pupil = np.where(pupil_valid & valid, columns.numbers(f"{side}_pupil_diameter"), np.nan)
        eyes[side] = Eye(x, y, pupil)
    if not eyes:
        columns.require("left_gaze_point_on_display_area_x", what="Titta gaze TSV")
    read = TrackerSamples(time_ms, eyes, columns.lines, _titta_messages(path), header={"TRACKER": "Tobii (Titta)"})
    return tracker_recording(path, read, frame_pattern)


def _flags(columns: TextColumns, name: str) -> np.ndarray:
    """A validity column as bool: ``1``/``0`` or ``True``/``False`` as pandas writes a bool column."""
    column = columns.table[columns.by_name[name][0]]
    if column.dtype == bool:  # (pandas read True/False as a bool column: nothing to check)
        values = column.to_numpy()
        return values if columns.every_row else values[columns.rows]
    lowered = np.array([str(c).strip().lower() for c in columns.text(name)], dtype=object)
    valid = np.isin(lowered, ("1", "1.0", "true"))
    bad = np.flatnonzero(~valid & ~np.isin(lowered, ("0", "0.0", "false")))
    if len(bad):
        raise DataError(f"{columns.path}:{columns.lines[bad[0]]}: column {name!r} must be 1/0 or True/False")
    return valid


def _titta_messages(path: Path) -> pd.DataFrame:
    """Titta's ``msg`` stream from ``<stem>_msg.tsv`` (``system_time_stamp`` in µs, ``msg``), if it is there."""
    msg_path = path.with_name(f"{path.stem}_msg{path.suffix}")
    if not msg_path.is_file():
        return messages_table(np.empty(0), [], np.empty(0, np.int64))
    table = read_table(msg_path, "Titta message TSV")
    columns = TextColumns(table, msg_path, first_line=2)
    columns.require("system_time_stamp", "msg", what="Titta message TSV")
    return messages_table(
        columns.numbers("system_time_stamp", empty_ok=False) / 1000.0, list(columns.text("msg")), columns.lines
    )


class _ArrayUnpickler(pickle.Unpickler):
    """Unpickles a numpy array of Python objects (pandas' text block) and nothing else."""

    ALLOWED = {
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
    }

    def find_class(self, module: str, name: str) -> type:
        if (module, name) not in self.ALLOWED:
            raise pickle.UnpicklingError(f"{module}.{name} is not a numpy array constructor")
        return super().find_class(module, name)


def _fixed_frame(file: h5py.File, key: str, path: Path) -> dict[str, np.ndarray]:
    """A pandas fixed-format frame's columns (name -> values) from its ``block<i>`` datasets."""
    if key not in file:
        raise DataError(f"{path}: not a Titta HDF5 file (no /{key} table)")
    group = file[key]
    columns: dict[str, np.ndarray] = {}
    n_rows = len(group["axis1"])
    for i in range(int(group.attrs.get("nblocks", 0))):
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in group[f"block{i}_items"][()]]
        stored = group[f"block{i}_values"]
        if stored.attrs.get("CLASS") == b"VLARRAY":
            try:
                values = _ArrayUnpickler(io.BytesIO(bytes(stored[0]))).load()
            except (pickle.UnpicklingError, EOFError, ValueError, TypeError) as problem:
                raise DataError(f"{path}: /{key}/block{i}_values cannot be read ({problem})") from None
            values = np.asarray(values, dtype=object).reshape(len(names), n_rows).T
        else:
            values = stored[()].reshape(n_rows, len(names))
        for k, name in enumerate(names):
            columns[name] = values[:, k]
    return columns


def read_titta_hdf5(
    path: str | Path, *, frame_pattern: str | None = None, screen_px: tuple[float, float] = (1920, 1080)
) -> EyeLinkRecording:
    """Read Titta's saved HDF5 file (its ``gaze`` and ``msg`` tables) with h5py.

    Parameters
    ----------
    path : str or Path
        The ``.h5`` file Titta's ``saveData`` wrote (pandas' fixed-format tables).
    frame_pattern, screen_px
        As for :func:`read_titta`.

    Returns
    -------
    EyeLinkRecording
        As :func:`read_titta`; rows are numbered from 1 (``line``).

    Raises
    ------
    DataError
        Not an HDF5 file, no ``gaze`` table or no ``system_time_stamp``, times that do not increase.
    """
    from study.ingest.iohub import open_hdf5

    path = Path(path)
    with open_hdf5(path, "Titta HDF5 file") as file:
        gaze = _fixed_frame(file, "gaze", path)
        msg = _fixed_frame(file, "msg", path) if "msg" in file else {}
    if "system_time_stamp" not in gaze:
        raise DataError(f"{path}: /gaze has no system_time_stamp column")
    time_ms = gaze["system_time_stamp"].astype(np.float64) / 1000.0
    lines = np.arange(1, len(time_ms) + 1)
    check_times(time_ms, lines, Path(f"{path}:/gaze row"), "system_time_stamp")
    eyes = {}
    for side in ("left", "right"):
        if f"{side}_gaze_point_on_display_area_x" not in gaze:
            continue
        valid = gaze[f"{side}_gaze_point_valid"].astype(bool)
        x = np.where(valid, gaze[f"{side}_gaze_point_on_display_area_x"].astype(np.float64) * screen_px[0], np.nan)
        y = np.where(valid, gaze[f"{side}_gaze_point_on_display_area_y"].astype(np.float64) * screen_px[1], np.nan)
        pupil = np.full(len(time_ms), np.nan)
        if f"{side}_pupil_diameter" in gaze:
            pupil_ok = gaze.get(f"{side}_pupil_valid", valid).astype(bool) & valid
            pupil = np.where(pupil_ok, gaze[f"{side}_pupil_diameter"].astype(np.float64), np.nan)
        eyes[side] = Eye(x, y, pupil)
    if not eyes:
        raise DataError(f"{path}: /gaze has no left_ or right_gaze_point_on_display_area_x column")
    if msg:
        order = np.argsort(msg["system_time_stamp"].astype(np.float64), kind="stable")
        messages = messages_table(
            msg["system_time_stamp"].astype(np.float64)[order] / 1000.0,
            [str(t) for t in msg["msg"][order]],
            order + 1,
        )
    else:
        messages = messages_table(np.empty(0), [], np.empty(0, np.int64))
    read = TrackerSamples(time_ms, eyes, lines, messages, header={"TRACKER": "Tobii (Titta)"})
    return tracker_recording(path, read, frame_pattern)
