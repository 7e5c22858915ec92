"""Read SR Research EyeLink ASC files (the text export of an EDF, ``edf2asc``).

The format (EyeLink 1000 Plus User Manual, section 4 "Data files"): a ``**``
preamble, then lines of these kinds, in time order within each recording block:

* sample lines, which start with the timestamp (a digit): ``<time> <x> <y>
  <pupil>`` per recorded eye, optional velocity, resolution and input columns,
  and a status field of 3 (monocular) or 5 (binocular) characters; fields are
  separated by tabs, missing values are ``.``; in remote mode (``SAMPLES ...
  HTARGET``) the head target's x, y, distance and 13 flags after the status;
  at 2000 Hz converted without fractional times each millisecond twice (the
  second read as t + 0.5 ms);
* ``MSG <time> [<offset>] <text>``, ``INPUT <time> <value>``, ``BUTTON <time>
  <button> <state>``;
* ``START <time> <eyes> SAMPLES EVENTS`` ... ``END <time> SAMPLES EVENTS RES
  <xr> <yr>`` around each recording block, with the data-description lines
  ``PRESCALER``, ``VPRESCALER``, ``PUPIL``, ``EVENTS`` and ``SAMPLES`` after
  ``START``;
* event lines ``SFIX``/``EFIX``, ``SSACC``/``ESACC``, ``SBLINK``/``EBLINK``;
* calibration reports: ``>>>>>>> CALIBRATION ...`` headers (alone or as a
  message's text) and indented continuation lines of the preceding message;
  the ``!CAL VALIDATION``, ``VALIDATE`` and ``DRIFTCORRECT`` results and the
  ``RECCFG``/``ELCLCFG`` set-up are messages, read into their tables after;
  empty lines; ``;`` or ``#`` comments; a UTF-8 byte-order mark.

Speed (24 to 32 times MNE-Python's reader on a 10-minute 1000 Hz file, read and framed, see
benchmarks/ingest_eyelink.py): the file is mapped, not copied, and scanned as
bytes with numpy (line starts, first characters), never a Python loop per
line. The sample lines, nearly all of the file, come in a few fixed layouts
(edf2asc pads its columns): those of the commonest layouts are decoded eight
bytes at a time straight from the file (:mod:`study.ingest._fixed_width`), and
pandas' C reader takes only the odd ones; the status field is read from the
bytes too. MSG lines, VFRAME messages and event lines written the usual way are
read in bulk from byte matrices and the positions of their blanks
(:mod:`study.ingest._messages`), the others by regular expression; the rare
lines (block boundaries, descriptions, inputs, calibration headers) are handled
one by one. A line the bulk readers doubt is always left to the general one,
which also finds and reports a malformed line, so that both give the same
result: ``_read_eyelink(..., fast=False)`` reads with the general readers only,
and tests/ingest/test_ingest_eyelink_paths.py compares the two on generated
files of every layout.
"""

from __future__ import annotations

import contextlib
import io
import math
import mmap
import os
import re
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from study.errors import DataError
from study.ingest import _fixed_width, _messages
from study.ingest.recording import (
    DRIFT_CORRECTION_COLUMNS,
    VALIDATION_POINT_COLUMNS,
    EyeLinkRecording,
    frame_sync_from_messages,
)

# "MSG <time> [<offset>] <text>": the offset is a signed integer followed by more text.
_MSG_LINE = re.compile(r"^MSG[ \t]+(\S*)(?:[ \t]+([-+]?\d+)(?=[ \t]+\S))?[ \t]*((?:.*\S)?)[ \t]*$", re.MULTILINE)
# Missing values: "." right-aligned in its field, as edf2asc pads every column.
_MISSING = tuple(" " * k + "." for k in range(9))
_CALIBRATION = re.compile(r"CALIBRATION\s+\((?P<points>[^,)]+),(?P<model>[^)]+)\)\s+FOR\s+(?P<eye>\w+)")
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)"
_VALIDATION = re.compile(
    r"^!CAL\s+VALIDATION\s+(?P<points>\S+)\s+\S+\s+(?P<eye>LEFT|RIGHT)\s+(?P<result>\w+)"
    r"(?:\s+ERROR\s+(?P<avg>[-+.\deE]+)\s+avg\.\s+(?P<max>[-+.\deE]+)\s+max)?"
    rf"(?:\s+OFFSET\s+(?P<deg>{_NUMBER})\s+deg\.\s+(?P<ox>{_NUMBER})\s*,\s*(?P<oy>{_NUMBER})\s+pix\.)?"
)
# "VALIDATE LR POINT 0  LEFT  at 960,540  OFFSET 0.48 deg.  20.7,7.9 pix." (binocular files write the right
# eye's as "4POINT"); "DRIFTCORRECT LR LEFT  at 960,540  OFFSET 0.06 deg.  2.4,1.1 pix.".
_AT_OFFSET = (
    rf"(?P<eye>LEFT|RIGHT)\s+at\s+(?P<tx>{_NUMBER})\s*,\s*(?P<ty>{_NUMBER})\s+"
    rf"OFFSET\s+(?P<deg>{_NUMBER})\s+deg\.\s+(?P<ox>{_NUMBER})\s*,\s*(?P<oy>{_NUMBER})\s+pix\."
)
_VALIDATE_POINT = re.compile(rf"^VALIDATE\s+\S+\s+\w*POINT\s+(?P<point>\d+)\s+{_AT_OFFSET}")
_DRIFT_CORRECT = re.compile(rf"^DRIFTCORRECT\s+\S+\s+{_AT_OFFSET}")
# Mounts whose head is free (ELCLCFG; the others are head-stabilised): desktop and arm-mount remote.
_REMOTE_MOUNTS = frozenset({"RTABLER", "RBTABLER", "ARTABLER", "ABRTABLE", "RBTABLE", "RTABLE"})
_BOM = b"\xef\xbb\xbf"
# Remote mode: the head target's warning characters, and the tracker's value for a missing target.
# 13 characters (manual 4.9.3.2); binocular files may add the second eye's four image-edge flags.
_TARGET_FLAGS = (13, 17)
_MISSING_TARGET = -32768.0
_CAL_RESULT = re.compile(r"^!CAL\s+CALIBRATION\s+(?P<points>\S+)\s+\S+\s+(?P<eye>LEFT|RIGHT)\s+(?P<result>\w+)")
_PREAMBLE = re.compile(r"^\*\*\s*([A-Z][A-Z0-9 _]*?):\s+(.*)$")
# Sample lines read word by word: the layouts of the commonest few lengths.
_FIXED_MAX_LAYOUTS = 32
_DESCRIPTION = ("PRESCALER", "VPRESCALER", "PUPIL", "EVENTS", "SAMPLES")
_EVENT_VALUES = {
    # kind: (event name, value columns after eye/start/end/duration)
    "EFIX": ("fixation", ("x_px", "y_px", "pupil")),
    "ESACC": ("saccade", ("start_x_px", "start_y_px", "end_x_px", "end_y_px", "amplitude_deg", "peak_velocity_deg_s")),
    "EBLINK": ("blink", ()),
}
_EVENT_COLUMNS = (
    "kind",
    "eye",
    "start_ms",
    "end_ms",
    "duration_ms",
    "x_px",
    "y_px",
    "pupil",
    "start_x_px",
    "start_y_px",
    "end_x_px",
    "end_y_px",
    "amplitude_deg",
    "peak_velocity_deg_s",
    "x_resolution_px_deg",
    "y_resolution_px_deg",
    "block",
    "line",
    "complete",
)


@dataclass
class _Block:
    """What the START, data-description and END lines say about one recording block."""

    index: int
    start_ms: float
    start_line: int  # 0-based line index
    eyes: str
    has_samples: bool
    has_events: bool
    end_ms: float = np.nan
    end_line: int = -1
    sample_type: str = ""
    sample_eyes: str = ""
    rate_hz: float = np.nan
    tracking: str = ""
    filter: str = ""
    pupil_type: str = ""
    prescaler: float = np.nan
    vprescaler: float = np.nan
    velocity: bool = False
    resolution: bool = False
    input: bool = False
    events_rate_hz: float = np.nan
    end_x_resolution: float = np.nan
    end_y_resolution: float = np.nan
    samples_line: int = -1
    complete: bool = True
    has_status: bool = False
    n_samples: int = 0
    first_sample_line: int = -1
    remote: bool = False  # HTARGET samples
    mount: str = ""
    recording_config: str = ""


def read_eyelink(
    path: str | Path, *, frame_pattern: str | None = None, encoding: str = "utf-8", allow_truncated: bool = False
) -> EyeLinkRecording:
    """Read an EyeLink ASC file.

    Parameters
    ----------
    path : str or Path
        The ``.asc`` file (convert an EDF with SR Research's ``edf2asc`` first).
    frame_pattern : str, optional
        A regular expression with a named group ``frame`` (optional ``x``,
        ``y``, ``video``) that a lab's own frame messages match; default Data
        Viewer's ``!V VFRAME <frame> <x> <y> <video>``.
    encoding : str
        Of message texts (edf2asc writes the bytes the experiment sent; UTF-8
        by default, undecodable bytes are replaced).
    allow_truncated : bool
        Read a file that stops inside a recording block (``START`` without
        ``END``, e.g. a crashed session or an excerpt) up to its last complete
        line, instead of refusing it; the block's ``complete`` is then False
        and its ``end_ms`` its last sample's time. Default False, because a
        truncated file usually means a failed copy, and a shorter recording
        must not pass unnoticed.

    Returns
    -------
    EyeLinkRecording
        Samples, messages, events, blocks, frame sync, inputs, calibrations.

    Raises
    ------
    DataError
        With ``<file>:<line>:`` and what was expected, for a file that is not
        ASC text, a truncated file (``START`` without ``END``, a cut last
        line), a malformed line, sample timestamps that go backwards or
        repeat (at 2000 Hz in whole milliseconds: a time a third time), or a
        file with no recording block.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> asc = "\\n".join(["** DATE: Mon Jan  1 00:00:00 2024", "MSG\\t999 !V VFRAME 1 0 0 a.mp4",
    ...     "START\\t1000 \\tLEFT\\tSAMPLES\\tEVENTS",
    ...     "SAMPLES\\tGAZE\\tLEFT\\tRATE\\t1000.00\\tTRACKING\\tCR\\tFILTER\\t2",
    ...     "1000\\t  512.0\\t  384.5\\t  900.0\\t...", "1001\\t   .\\t   .\\t    0.0\\t...",
    ...     "END\\t1002 \\tSAMPLES\\tEVENTS", ""])
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "p01.asc"
    >>> _ = file.write_text(asc)
    >>> rec = read_eyelink(file)
    >>> rec.samples[["time_ms", "x_px", "y_px", "pupil"]].to_numpy().tolist()
    [[1000.0, 512.0, 384.5, 900.0], [1001.0, nan, nan, 0.0]]
    >>> rec.frame_sync[["frame", "time_ms", "video"]].to_numpy().tolist()
    [[1, 999.0, 'a.mp4']]
    """
    return _read_eyelink(path, frame_pattern=frame_pattern, encoding=encoding, allow_truncated=allow_truncated)


def _read_eyelink(
    path: str | Path,
    *,
    frame_pattern: str | None = None,
    encoding: str = "utf-8",
    allow_truncated: bool = False,
    fast: bool = True,
) -> EyeLinkRecording:
    """:func:`read_eyelink`; ``fast=False`` reads every line by the general readers only.

    The general readers are pandas' C reader for the sample lines (their status fields cut out as text),
    the regular expressions for MSG lines and VFRAME messages and ``str.split`` for the event lines. The
    fast readers must give the same result, or the same error, on every file; the differential tests
    (tests/ingest/test_ingest_eyelink_paths.py) compare the two.
    """
    path = Path(path)
    try:
        raw = _read_file(path)
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder, expected an EyeLink ASC file") from None
    try:
        return _AscParser(path, raw, encoding, allow_truncated, fast).parse(frame_pattern)
    finally:
        if isinstance(raw, mmap.mmap):
            with contextlib.suppress(BufferError):  # (a view still held, e.g. by a traceback: the collector closes it)
                raw.close()


# Files from this size on are mapped into memory rather than read: the bytes are then the page cache's,
# not a fresh copy (a read into new memory costs a page fault per 4 KiB, some 20 ms for a 25 MB file).
_MAP_FROM_BYTES = 1 << 20


def _read_file(path: Path) -> bytes | mmap.mmap:
    """The file's bytes: read, or for a large file mapped read-only."""
    with open(path, "rb") as file:
        size = os.fstat(file.fileno()).st_size
        if size < _MAP_FROM_BYTES:
            return file.read()
        try:
            return mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
        except (OSError, ValueError):  # (a file system that cannot map)
            return file.read()


class _AscParser:
    """One file's lines, scanned as bytes, and the tables made of them (:meth:`parse`)."""

    def __init__(self, path: Path, raw: bytes | mmap.mmap, encoding: str, allow_truncated: bool, fast: bool) -> None:
        self.path = path
        self.fast = fast  # False: the general readers only (see _read_eyelink)
        self.allow_truncated = allow_truncated
        self.raw = raw
        self.buf = np.frombuffer(raw, dtype=np.uint8)
        self.encoding = encoding
        self.starts = self.ends = np.empty(0, np.int64)  # of every line, without its newline or carriage return
        self.blocks: list[_Block] = []
        self.msg_lines = np.empty(0, np.int64)
        self.continuations: list[tuple[int, str]] = []  # (message number, indented line)
        self.blink_starts: list[tuple[int, str, float, int]] = []  # block, eye, time, line index
        self.event_lines: dict[str, np.ndarray] = {}
        self.inputs: list[tuple[float, str, float, float, float]] = []
        self.calibrations: list[dict[str, object]] = []
        self.header: dict[str, str] = {}
        self.preamble: list[str] = []  # the "**" lines, "** " taken off

    def fail(self, line_index: int | None, what: str) -> DataError:
        where = f"{self.path}:{line_index + 1}" if line_index is not None else f"{self.path}"
        return DataError(f"{where}: {what}")

    def parse(self, frame_pattern: str | None) -> EyeLinkRecording:
        self._check_text()
        self._find_lines()
        sample_lines = self._classify_lines()
        if self.blocks and np.isnan(self.blocks[-1].end_ms):
            block = self.blocks[-1]
            if not self.allow_truncated:
                what = "START without END: the recording block is not closed (truncated file?)"
                raise self.fail(block.start_line, what)
            block.complete = False
            block.end_line = len(self.starts) - 1
        if not self.blocks:
            raise self.fail(None, "no recording block (START ... END) in the file")

        samples = self._samples(sample_lines)
        for block in self.blocks:
            if not block.complete:
                in_block = samples["time_ms"].to_numpy()[samples["block"].to_numpy() == block.index]
                block.end_ms = float(in_block[-1]) if len(in_block) else block.start_ms
        messages, bulk = self._messages_table()
        set_up = _set_up_messages(messages, bulk)
        self._configurations(set_up)
        continued = np.array([number for number, _ in self.continuations], dtype=np.int64)
        return EyeLinkRecording(
            path=self.path,
            samples=samples,
            messages=messages,
            events=self._events_table(),
            blocks=self._blocks_table(),
            frame_sync=_frame_sync(messages, bulk, continued, frame_pattern, self.path),
            inputs=pd.DataFrame(self.inputs, columns=["time_ms", "kind", "value", "button", "pressed"]),
            calibrations=self._calibrations_table(messages, set_up),
            header=MappingProxyType(self._header()),
            validation_points=_at_offset_table(set_up, "VALIDATE ", _VALIDATE_POINT, VALIDATION_POINT_COLUMNS),
            drift_corrections=_at_offset_table(set_up, "DRIFTCORRECT ", _DRIFT_CORRECT, DRIFT_CORRECTION_COLUMNS),
        )

    # -- the byte-level scan ------------------------------------------------------------------------------
    def _check_text(self) -> None:
        """Refuse an empty file, a binary one (an EDF) and text that is not ASC."""
        raw = self.raw
        head = raw[:65536]
        if head.startswith(_BOM):  # (a UTF-8 byte-order mark, as Windows editors write: skipped)
            head = head[len(_BOM) :]
        if not head.strip() and not raw[len(_BOM) if raw[:3] == _BOM else 0 :].strip():
            raise self.fail(None, "empty file, expected EyeLink ASC text")
        if b"\x00" in head:
            raise self.fail(None, "binary file, not EyeLink ASC text (convert an EDF with SR Research's edf2asc)")
        if not (re.match(rb"\s*\*\*", head) or re.search(rb"(?m)^START[ \t]", raw)):
            first = head.lstrip().split(b"\n", 1)[0][:60].decode(self.encoding, "replace").strip()
            what = f"not an EyeLink ASC file: no '**' preamble and no START line (first line: {first!r})"
            raise self.fail(None, what)

    def _find_lines(self) -> None:
        """Where every line starts and ends (``self.starts``, ``self.ends``), without its newline or carriage return."""
        buf = self.buf
        newlines = np.flatnonzero(buf == 10)
        starts = np.empty(len(newlines) + 1, dtype=np.int64)
        starts[0] = 0
        np.add(newlines, 1, out=starts[1:])
        if starts[-1] == len(buf):  # the file ends with a newline: no empty last line
            starts = starts[:-1]
            ends = newlines
        else:
            ends = np.append(newlines, len(buf))
        if self.raw[:3] == _BOM:
            starts[0] = min(len(_BOM), int(ends[0]))
        if self.raw.find(b"\r") >= 0:  # (a fast byte search; most files have none)
            ends -= (ends > starts) & (buf[np.maximum(ends - 1, 0)] == 13)
        if self.raw[-1:] != b"\n" and self.allow_truncated:
            ends[-1] = starts[-1]  # drop the cut last line, whatever it is
        self.starts, self.ends = starts, ends

    def _classify_lines(self) -> np.ndarray:
        """Sort the lines by their first bytes; returns the sample lines' indices.

        Samples start with a digit. Of the others, MSG lines (``self.msg_lines``) and end-of-event lines
        (``self.event_lines``) are kept for the tables, start-of-event lines and empty lines are skipped
        (the end-of-event line repeats the start), and the rare rest is read one by one.
        """
        buf, starts, ends = self.buf, self.starts, self.ends
        length = ends - starts
        b0 = buf[starts]  # (an empty line's is its newline or carriage return)
        ends_with_newline = self.raw[-1:] == b"\n"
        if not ends_with_newline and self.allow_truncated:
            b0[-1] = 10  # (the cut last line, emptied)
        is_sample = (b0 >= 48) & (b0 <= 57)
        if is_sample[-1] and not ends_with_newline:
            raise self.fail(len(starts) - 1, "the file ends in the middle of a sample line (truncated file?)")
        other = np.flatnonzero(~is_sample)
        o0, n = b0[other], length[other]
        last = len(buf) - 1
        o1, o2, o3 = (np.where(n > k, buf[np.minimum(starts[other] + k, last)], 10) for k in (1, 2, 3))
        is_msg = (o0 == ord("M")) & (o1 == ord("S")) & (o2 == ord("G")) & ((o3 == 9) | (o3 == 32)) & (n > 3)
        is_skip = (o0 == ord("S")) & (((o1 == ord("F")) & (o2 == ord("I"))) | ((o1 == ord("S")) & (o2 == ord("A"))))
        is_skip |= n == 0
        is_event = (o0 == ord("E")) & ((o1 == ord("F")) | (o1 == ord("S")) | (o1 == ord("B")))
        self.event_lines = {head: other[is_event & (o1 == ord(head[1]))] for head in _EVENT_VALUES}
        self.msg_lines = other[is_msg]
        for index in other[~(is_msg | is_skip | is_event)].tolist():
            self._other_line(index)
        return np.flatnonzero(is_sample)

    def _block_of_lines(self, lines: np.ndarray) -> np.ndarray:
        """The block each line lies in (between its START and END, inclusive), -1 outside all."""
        block_starts = np.array([b.start_line for b in self.blocks], dtype=np.int64)
        block_ends = np.array([b.end_line for b in self.blocks], dtype=np.int64)
        block = np.searchsorted(block_starts, lines, side="right") - 1
        if len(block_starts):
            block[(block >= 0) & (lines > block_ends[np.maximum(block, 0)])] = -1
        return block

    # -- the rare lines (blocks, descriptions, inputs, calibration, preamble), one at a time --------------
    def _other_line(self, index: int) -> None:
        text = self.raw[self.starts[index] : self.ends[index]].decode(self.encoding, "replace")
        if not text.strip():
            return
        head = text.split(None, 1)[0]
        if text[0] in " \t":
            # An indented line continues the message before it (calibration coefficients, eye-check boxes).
            before = int(np.searchsorted(self.msg_lines, index)) - 1
            if before >= 0:
                self.continuations.append((before, text.strip()))
        elif head == "MSG":
            raise self.fail(index, f"MSG line without a timestamp: {text[:60]!r}")
        elif head in ("SFIX", "SSACC", "SBLINK"):
            self._event_start(index, text.split())
        elif head == "START":
            self._start(index, text.split())
        elif head == "END":
            self._end(index, text.split())
        elif head in _DESCRIPTION:
            self._description(index, head, text.split())
        elif head == "INPUT":
            tokens = text.split()
            if len(tokens) != 3:
                raise self.fail(index, f"INPUT line has {len(tokens) - 1} values, expected 2 (time, value)")
            time, value = self._number(index, tokens[1], "time"), self._number(index, tokens[2], "value")
            self.inputs.append((time, "input", value, np.nan, np.nan))
        elif head == "BUTTON":
            tokens = text.split()
            if len(tokens) != 4:
                raise self.fail(index, f"BUTTON line has {len(tokens) - 1} values, expected 3 (time, button, state)")
            t, button, state = (self._number(index, token, "value") for token in tokens[1:])
            self.inputs.append((t, "button", np.nan, button, state))
        elif text.startswith(">>>>>>>"):
            found = _CALIBRATION.search(text)
            self.calibrations.append(
                {
                    "message": int(np.searchsorted(self.msg_lines, index)) - 1,
                    "kind": "calibration",
                    "eye": found["eye"] if found else "",
                    "points": found["points"] if found else "",
                    "model": found["model"] if found else "",
                    "line": index + 1,
                }
            )
        elif text.startswith("**"):
            line = text[2:].strip()
            if line:
                self.preamble.append(line)
            found = _PREAMBLE.match(text.strip())
            if found:
                self.header[found[1].strip()] = found[2].strip()
        elif text[0] in ";#":
            return
        else:
            raise self.fail(index, f"not an EyeLink ASC line: {text[:60]!r}")

    def _header(self) -> dict[str, str]:
        """The preamble's ``KEY: value`` pairs, all of its lines (``PREAMBLE``) and the tracker's name (``TRACKER``)."""
        header = dict(self.header)
        named = [line for line in self.preamble if line.upper().startswith("EYELINK") and ":" not in line]
        header.setdefault("PREAMBLE", "\n".join(self.preamble))
        header.setdefault("TRACKER", named[0] if named else header.get("VERSION", ""))
        return header

    def _configurations(self, messages: pd.DataFrame) -> None:
        """Each block's last ``RECCFG`` and ``ELCLCFG`` messages before its ``START`` (the tracker's set-up)."""
        if not len(messages):
            return
        chosen = messages["text"].str.startswith(("RECCFG ", "ELCLCFG "), na=False).to_numpy()
        if not chosen.any():
            return
        texts = messages["text"][chosen].tolist()
        lines = messages["line"].to_numpy()[chosen] - 1
        for head, attribute in (("RECCFG", "recording_config"), ("ELCLCFG", "mount")):
            mine = np.array([text.startswith(head) for text in texts], dtype=bool)
            values = [text[len(head) :].strip() for text, keep in zip(texts, mine, strict=True) if keep]
            for block in self.blocks:
                before = int(np.searchsorted(lines[mine], block.start_line)) - 1
                if before >= 0:
                    setattr(block, attribute, values[before])

    def _number(self, index: int, token: str, what: str) -> float:
        if token == ".":
            return np.nan
        try:
            return float(token)
        except ValueError:
            raise self.fail(index, f"{what} {token!r} is not a number") from None

    def _start(self, index: int, tokens: list[str]) -> None:
        if self.blocks and np.isnan(self.blocks[-1].end_ms):
            open_line = self.blocks[-1].start_line + 1
            what = f"START before the END of the block that starts at line {open_line} (truncated block?)"
            raise self.fail(index, what)
        if len(tokens) < 3:
            raise self.fail(index, "START line needs a time and the recorded eyes (LEFT, RIGHT)")
        eyes = "".join(letter for word, letter in (("LEFT", "L"), ("RIGHT", "R")) if word in tokens[2:])
        if not eyes:
            raise self.fail(index, "START line names no eye (LEFT, RIGHT)")
        self.blocks.append(
            _Block(
                index=len(self.blocks),
                start_ms=self._number(index, tokens[1], "START time"),
                start_line=index,
                eyes=eyes,
                has_samples="SAMPLES" in tokens[2:],
                has_events="EVENTS" in tokens[2:],
            )
        )

    def _end(self, index: int, tokens: list[str]) -> None:
        block = self._open_block(index, "END")
        block.end_ms = self._number(index, tokens[1], "END time") if len(tokens) > 1 else np.nan
        if np.isnan(block.end_ms):
            raise self.fail(index, "END line without a time")
        block.end_line = index
        if "RES" in tokens:
            res = tokens[tokens.index("RES") + 1 :]
            if len(res) >= 2:
                block.end_x_resolution = self._number(index, res[0], "RES")
                block.end_y_resolution = self._number(index, res[1], "RES")

    def _open_block(self, index: int, what: str) -> _Block:
        if not self.blocks or not np.isnan(self.blocks[-1].end_ms):
            raise self.fail(index, f"{what} line outside a recording block (no START before it)")
        return self.blocks[-1]

    def _description(self, index: int, head: str, tokens: list[str]) -> None:
        block = self._open_block(index, head)
        if head in ("PRESCALER", "VPRESCALER"):
            if len(tokens) != 2:
                raise self.fail(index, f"{head} line needs one value")
            setattr(block, head.lower(), self._number(index, tokens[1], head))
            return
        if head == "PUPIL":
            block.pupil_type = tokens[1] if len(tokens) > 1 else ""
            return
        rest = tokens[1:]
        rate = self._keyword_value(index, rest, "RATE", head)
        if head == "EVENTS":
            block.events_rate_hz = rate
            return
        block.remote = "HTARGET" in rest
        block.samples_line = index
        block.sample_type = rest[0] if rest and rest[0] in ("GAZE", "HREF", "PUPIL") else "GAZE"
        named = "".join(letter for word, letter in (("LEFT", "L"), ("RIGHT", "R")) if word in rest)
        block.sample_eyes = named or block.eyes
        block.rate_hz = rate
        block.tracking = self._keyword_text(rest, "TRACKING")
        block.filter = self._keyword_text(rest, "FILTER")
        block.velocity = "VEL" in rest
        block.resolution = "RES" in rest
        block.input = "INPUT" in rest
        if np.isnan(rate) or rate <= 0:
            raise self.fail(index, "SAMPLES line needs RATE <Hz>")

    def _keyword_value(self, index: int, tokens: list[str], keyword: str, head: str) -> float:
        if keyword not in tokens or tokens.index(keyword) + 1 >= len(tokens):
            return np.nan
        return self._number(index, tokens[tokens.index(keyword) + 1], f"{head} {keyword}")

    @staticmethod
    def _keyword_text(tokens: list[str], keyword: str) -> str:
        if keyword not in tokens or tokens.index(keyword) + 1 >= len(tokens):
            return ""
        return tokens[tokens.index(keyword) + 1]

    def _event_start(self, index: int, tokens: list[str]) -> None:
        if len(tokens) != 3 or tokens[1] not in ("L", "R"):
            raise self.fail(index, f"{tokens[0]} line needs an eye (L or R) and a time")
        block = self._open_block(index, tokens[0])
        if tokens[0] == "SBLINK":
            self.blink_starts.append((block.index, tokens[1], self._number(index, tokens[2], "time"), index))

    def _check_event_line(self, index: int, tokens: list[str]) -> None:
        """Raise the error for a malformed EFIX/ESACC/EBLINK line (the bulk reader found one)."""
        if tokens[0] not in _EVENT_VALUES:  # e.g. "EFIXL ...": a line of no known kind
            text = self.raw[self.starts[index] : self.ends[index]].decode(self.encoding, "replace")
            raise self.fail(index, f"not an EyeLink ASC line: {text[:60]!r}")
        _, names = _EVENT_VALUES[tokens[0]]
        expected = 5 + len(names)
        with_res = expected + 2 if names else expected
        if len(tokens) not in (expected, with_res) or tokens[1] not in ("L", "R"):
            raise self.fail(
                index,
                f"{tokens[0]} line has {len(tokens) - 1} values, expected {expected - 1} "
                f"(eye, start, end, duration{', ' if names else ''}{', '.join(names)})",
            )
        for token in tokens[2:]:
            self._number(index, token, tokens[0])

    # -- the sample lines, all at once --------------------------------------------------------------------
    def _samples(self, lines: np.ndarray) -> pd.DataFrame:
        # Each block's sample lines are a run of the sorted line numbers: find its ends, not each line's block.
        bounds = [np.searchsorted(lines, [block.start_line, block.end_line], side="right") for block in self.blocks]
        if sum(int(hi - lo) for lo, hi in bounds) != len(lines):
            outside = self._block_of_lines(lines) < 0
            raise self.fail(int(lines[np.argmax(outside)]), "sample line outside a recording block (START ... END)")

        frames = []
        for block, (lo, hi) in zip(self.blocks, bounds, strict=True):
            block.n_samples = int(hi - lo)
            if hi == lo:
                continue
            frames.append(self._block_samples(block, lines[lo:hi]))
        if not frames:
            return pd.DataFrame({"time_ms": np.empty(0), "block": np.empty(0, np.int32)})
        samples = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
        if "target_flags" in samples and len(frames) > 1:  # (blocks without a head target: no flags)
            flags = samples["target_flags"]
            samples["target_flags"] = pd.Categorical(flags.astype(object).where(flags.notna(), ""))

        time_ms = samples["time_ms"].to_numpy()
        if not (time_ms[1:] > time_ms[:-1]).all():
            i = int(np.flatnonzero(~(np.diff(time_ms) > 0))[0]) + 1
            what = "repeats" if time_ms[i] == time_ms[i - 1] else "goes back from"
            raise self.fail(
                int(lines[i]),
                f"sample time {time_ms[i]:g} ms {what} the previous sample's {time_ms[i - 1]:g} ms "
                f"(line {int(lines[i - 1]) + 1}); sample timestamps must increase",
            )
        return samples

    def _block_samples(self, block: _Block, lines: np.ndarray) -> pd.DataFrame:
        """One block's sample lines: the fixed-width decoder takes those of its layouts, pandas the rest."""
        if block.samples_line < 0:
            what = f"sample line but no SAMPLES line after the START at line {block.start_line + 1}"
            raise self.fail(int(lines[0]), what)
        names = _sample_columns(block)
        n_numeric = len(names)
        block.first_sample_line = int(lines[0])
        if block.remote:
            return self._remote_block_samples(block, names, lines)
        first_fields = self.raw[self.starts[lines[0]] : self.ends[lines[0]]].count(b"\t") + 1
        block.has_status = first_fields == n_numeric + 1
        if first_fields not in (n_numeric, n_numeric + 1):
            raise self._sample_error(block, names, lines)
        status_width = (5 if len(block.sample_eyes) == 2 else 3) if block.has_status else 0

        if self.fast:
            columns, status, rest = self._fixed_width_samples(
                self.starts[lines], self.ends[lines], n_numeric, status_width
            )
        else:
            columns, status, rest = np.empty((n_numeric, len(lines))), None, np.arange(len(lines))
        if len(rest):
            columns[:, rest] = self._csv_samples(block, names, lines[rest]).to_numpy(np.float64).T
        self._split_times(block, columns[0], lines)
        # One block of floats, as pandas keeps them (a row per column), then the block and status columns.
        table = pd.DataFrame(columns.T, columns=names, copy=False)
        table.insert(1, "block", np.full(len(lines), block.index, dtype=np.int32))
        if status is not None:
            if len(rest):
                words = _fixed_width.words(self.raw)
                status[rest] = _fixed_width.status_codes(words, self.ends[lines[rest]], status_width)
            table["status"] = _status_categorical(status, status_width)
        elif status_width:  # the general path: the last bytes of each line as text
            table["status"] = pd.Categorical(
                [self.raw[end - status_width : end].decode("ascii", "replace") for end in self.ends[lines].tolist()]
            )
        return table

    def _split_times(self, block: _Block, time_ms: np.ndarray, lines: np.ndarray) -> None:
        """A 2000 Hz block's whole-millisecond times split into pairs (:func:`_split_repeated_times`)."""
        if block.rate_hz < 2000:
            return
        third = _split_repeated_times(time_ms)
        if third >= 0:
            what = (
                f"sample time {time_ms[third]:g} ms appears a third time (a {block.rate_hz:g} Hz block "
                "written in whole milliseconds has each time twice); sample timestamps must increase"
            )
            raise self.fail(int(lines[third]), what)

    def _remote_block_samples(self, block: _Block, names: list[str], lines: np.ndarray) -> pd.DataFrame:
        """A remote-mode block (``SAMPLES ... HTARGET``): the eye's columns, the status, then the head target.

        The EyeLink 1000 Plus manual (4.9.3.2, "Samples recorded with the EyeLink Remote") puts after the
        status field the target's x and y (camera units), its distance (mm) and 13 warning characters;
        edf2asc writes ``<time>\t<x>\t<y>\t<pupil>\t<status> \t<tx>\t<ty>\t<distance> <flags>``. Each line
        is cut at its tabs into the eye's part, the status, the target's three numbers and the flags; the
        numbers are read word by word like any sample line (:mod:`study.ingest._fixed_width`), the lines
        that do not fit by pandas' C reader split at blanks.
        """
        buf, starts, ends = self.buf, self.starts[lines], self.ends[lines]
        n_numeric = len(names)
        eyes = "binocular" if len(block.sample_eyes) == 2 else "monocular"
        status_width = 5 if len(block.sample_eyes) == 2 else 3
        first_line = self.raw[starts[0] : ends[0]]
        flags_width = len(first_line) - max(first_line.rfind(b" "), first_line.rfind(b"\t")) - 1
        if flags_width not in _TARGET_FLAGS:
            flags_width = _TARGET_FLAGS[0]  # (the line is refused below, with what was expected)
        expected = (
            f"{eyes} remote-mode sample: {n_numeric} numbers, a {status_width}-character status, the target's x, y"
            f" and distance and its {flags_width}-character flags, as the SAMPLES line at line"
            f" {block.samples_line + 1} declares"
        )
        # Where each line's tabs are: after the eye's numbers (status_at) and after the status (target_at).
        lo, hi = int(starts[0]), int(ends[-1])
        tabs = np.flatnonzero(buf[lo:hi] == 9) + lo
        first = np.searchsorted(tabs, starts)
        n_tabs = np.searchsorted(tabs, ends) - first
        bad = (n_tabs != n_numeric + 3) & (n_tabs != n_numeric + 4)
        if bad.any():
            i = int(np.argmax(bad))
            what = f"sample line has {int(n_tabs[i]) + 1} tab-separated columns, expected {n_numeric + 4} ({expected})"
            raise self.fail(int(lines[i]), what)
        tabs = np.append(tabs, hi)  # (a guard for the index below)
        status_at = tabs[first + n_numeric - 1] + 1
        target_at = tabs[first + n_numeric] + 1
        status_end = target_at - 1
        status_end -= buf[status_end - 1] == 32  # edf2asc's blank after the status
        flags_at = ends - flags_width
        blank = buf[np.maximum(flags_at - 1, 0)]
        bad = (status_end - status_at != status_width) | ((blank != 32) & (blank != 9)) | (flags_at <= target_at)
        if bad.any():
            i = int(np.argmax(bad))
            text = self.raw[starts[i] : ends[i]].decode(self.encoding, "replace")
            raise self.fail(int(lines[i]), f"sample line is not a {expected}: {text[:80]!r}")

        if self.fast:
            columns, _, rest = self._fixed_width_samples(starts, status_at - 1, n_numeric, 0)
            target, _, target_rest = self._fixed_width_samples(target_at, flags_at - 1, 3, 0)
            rest = np.union1d(rest, target_rest)
        else:
            columns, target, rest = np.empty((n_numeric, len(lines))), np.empty((3, len(lines))), np.arange(len(lines))
        if len(rest):
            table = self._remote_csv_samples(block, names, lines[rest], expected)
            columns[:, rest] = table[names].to_numpy(np.float64).T
            target[:, rest] = table[["target_x", "target_y", "target_distance_mm"]].to_numpy(np.float64).T
        self._split_times(block, columns[0], lines)
        target[target == _MISSING_TARGET] = np.nan
        table = pd.DataFrame(columns.T, columns=names, copy=False)
        table.insert(1, "block", np.full(len(lines), block.index, dtype=np.int32))
        words = _fixed_width.words(self.raw)
        table["status"] = _status_categorical(_fixed_width.status_codes(words, status_end, status_width), status_width)
        table["target_x"], table["target_y"], table["target_distance_mm"] = target
        table["target_flags"] = _flags_categorical(buf, flags_at, flags_width)
        return table

    def _remote_csv_samples(self, block: _Block, names: list[str], lines: np.ndarray, expected: str) -> pd.DataFrame:
        """Remote-mode sample lines by pandas' C reader split at blanks (the lines the word decoder left)."""
        raw, starts, ends = self.raw, self.starts[lines].tolist(), self.ends[lines].tolist()
        data = b"\n".join([raw[a:b] for a, b in zip(starts, ends, strict=True)]) + b"\n"
        target = ["target_x", "target_y", "target_distance_mm"]
        try:
            table = pd.read_csv(
                io.BytesIO(data),
                sep=r"\s+",
                header=None,
                names=[*names, "status", *target, "flags"],
                usecols=[*names, *target],
                dtype=dict.fromkeys([*names, *target], np.float64),
                na_values=["."],
                keep_default_na=False,
                engine="c",
            )
        except (ValueError, pd.errors.ParserError):
            table = None
        if table is None or len(table) != len(lines):
            n = len(names)
            for line in lines.tolist():
                text = self.raw[self.starts[line] : self.ends[line]].decode(self.encoding, "replace")
                tokens = text.split()
                numbers = [*tokens[:n], *tokens[n + 1 : n + 4]]
                if len(tokens) != n + 5 or not all(t == "." or _is_number(t) for t in numbers):
                    raise self.fail(line, f"sample line is not a {expected}: {text[:80]!r}")
            raise self.fail(int(lines[0]), f"sample lines could not be read as numbers ({expected})")
        return table

    def _fixed_width_samples(
        self, starts: np.ndarray, ends: np.ndarray, n_numeric: int, status_width: int
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """The numeric columns and status codes of the lines (from ``starts`` to ``ends``) that fit the layout of
        their length.

        Returns the columns (a row each), the status codes (None without status) and the positions of
        the lines left to read.
        """
        buf = self.buf
        length = ends - starts

        def layout_of(position: int) -> _fixed_width.Layout | None:
            return _fixed_width.Layout.of_line(self.raw[starts[position] : ends[position]], n_numeric, status_width)

        # The commonest length's layout is tried on all lines (one of another length does not fit it),
        # so that its results are the columns without a copy.
        _, first = _commonest_length(length)
        layout = layout_of(first)
        if layout is None:
            columns = np.full((n_numeric, len(starts)), np.nan)
            status = np.zeros(len(starts), dtype=np.uint64) if status_width else None
            unread = np.ones(len(starts), dtype=bool)
        else:
            columns, status, ok = _fixed_width.read_layout(buf, starts, length, layout)
            unread = ~ok
        # The other lengths' layouts, commonest first, on the lines left (also those of a length whose
        # layout read none of them: another length may yet read its lines).
        left = np.flatnonzero(unread)
        for _ in range(_FIXED_MAX_LAYOUTS - 1):
            if len(left) == 0:
                break
            value, _ = _commonest_length(length[left])
            same = left[length[left] == value]
            left = left[length[left] != value]
            layout = layout_of(same[0])
            if layout is None:
                continue
            values, codes, ok = _fixed_width.read_layout(buf, starts[same], length[same], layout)
            read = same[ok]
            columns[:, read] = values[:, ok]
            if status is not None:
                status[read] = codes[ok]
            unread[read] = False
        return columns, status, np.flatnonzero(unread)

    def _csv_samples(self, block: _Block, names: list[str], lines: np.ndarray) -> pd.DataFrame:
        """Sample lines by pandas' C reader, with the checks that find a malformed line."""
        n_numeric = len(names)
        status_width = 5 if len(block.sample_eyes) == 2 else 3
        raw, buf, starts, ends = self.raw, self.buf, self.starts[lines], self.ends[lines]
        data = b"\n".join([raw[a:b] for a, b in zip(starts.tolist(), ends.tolist(), strict=True)]) + b"\n"
        # Fast checks; anything odd goes to _sample_error, which finds the line and says what is wrong.
        if block.has_status and not (buf[ends - status_width - 1] == 9).all():
            raise self._sample_error(block, names, lines)
        if not block.has_status and not (self._field_counts(lines) == n_numeric).all():
            raise self._sample_error(block, names, lines)
        # A line with a column too few fails conversion below (its status lands in a number column), so
        # the right total of tabs means no line has a column too many either.
        if data.count(b"\t") != len(lines) * (n_numeric + block.has_status - 1):
            raise self._sample_error(block, names, lines)
        try:
            table = pd.read_csv(
                io.BytesIO(data),
                sep="\t",
                header=None,
                names=[*names, "status"][: n_numeric + block.has_status],
                usecols=range(n_numeric),
                dtype=np.float64,
                na_values=list(_MISSING),
                keep_default_na=False,
                engine="c",
                lineterminator="\n",  # (a stray carriage return is a byte like any other)
            )
        except (ValueError, pd.errors.ParserError):
            raise self._sample_error(block, names, lines) from None
        if len(table) != len(lines):
            raise self._sample_error(block, names, lines)
        return table

    def _field_counts(self, lines: np.ndarray) -> np.ndarray:
        tabs = np.flatnonzero(self.buf == 9)
        return np.searchsorted(tabs, self.ends[lines]) - np.searchsorted(tabs, self.starts[lines]) + 1

    def _sample_error(self, block: _Block, names: list[str], lines: np.ndarray) -> DataError:
        """Find the first bad sample line of a block and say what is wrong with it (error path only)."""
        n_numeric = len(names)
        n_eyes = len(block.sample_eyes)
        eyes = "binocular" if n_eyes == 2 else "monocular"
        status_width = 5 if n_eyes == 2 else 3
        extras = names[1 + 3 * n_eyes :]
        n_fields = self._field_counts(lines)
        expected = n_numeric + block.has_status
        described = (
            f"{eyes}{', ' + ', '.join(extras) if extras else ''}"
            f"{', with status' if block.has_status else ''}, "
            f"as the SAMPLES line at line {block.samples_line + 1} declares"
        )
        wrong = np.flatnonzero(n_fields != expected)
        if len(wrong):
            i = int(wrong[0])
            what = f"sample line has {int(n_fields[i])} tab-separated columns, expected {expected} ({described})"
            return self.fail(int(lines[i]), what)
        if block.has_status:
            tabs = np.flatnonzero(self.buf == 9)
            last_tab = tabs[np.searchsorted(tabs, self.ends[lines]) - 1]
            width = self.ends[lines] - last_tab - 1
            bad = np.flatnonzero(width != status_width)
            if len(bad):
                i = int(bad[0])
                what = f"status field has {int(width[i])} characters, expected {status_width} ({eyes})"
                return self.fail(int(lines[i]), what)
        for line in lines.tolist():
            fields = self.raw[self.starts[line] : self.ends[line]].decode(self.encoding, "replace").split("\t")
            for column, (name, value) in enumerate(zip(names, fields, strict=False)):
                if value.strip() != "." and not _is_number(value):
                    what = f"sample column {column + 1} ({name}) {value.strip()!r} is not a number or '.'"
                    return self.fail(line, what)
        return self.fail(block.first_sample_line, "sample lines could not be read as numbers")

    # -- tables -------------------------------------------------------------------------------------------
    def _messages_table(self) -> tuple[pd.DataFrame, _messages.Messages | None]:
        """All MSG lines at once: in bulk on the bytes, a regular expression for the lines written otherwise.

        Returns the table and what the bulk reader read (None on the general path), for the frame sync.
        """
        lines = self.msg_lines
        if self.fast:
            bulk = _messages.read_messages(self.buf, self.starts[lines], self.ends[lines], self.encoding)
            time_ms, offset, texts = bulk.time_ms, bulk.offset, bulk.texts
            others = np.flatnonzero(bulk.regex)
        else:
            bulk = None
            time_ms, offset = np.zeros(len(lines)), np.zeros(len(lines), dtype=np.int64)
            texts = np.full(len(lines), None, dtype=object)
            others = np.arange(len(lines))
        found = []  # (a malformed line is reported before a bad time, wherever each is)
        for k in others.tolist():
            text = self.raw[self.starts[lines[k]] : self.ends[lines[k]]].decode(self.encoding, "replace")
            match = _MSG_LINE.fullmatch(text)
            if not match:
                raise self.fail(int(lines[k]), f"MSG line is not 'MSG <time> [<offset>] <text>': {text[:60]!r}")
            found.append(match.groups())
        for k, (time, shift, text) in zip(others.tolist(), found, strict=True):
            if not _is_number(time):
                what = f"MSG time {time!r} is not a number" if time else "MSG line without a timestamp"
                raise self.fail(int(lines[k]), what)
            time_ms[k] = float(time)
            offset[k] = int(shift) if shift else 0
            texts[k] = text
        for number, extra in self.continuations:
            texts[number] = texts[number] + "\n" + extra
        table = pd.DataFrame(
            {
                "time_ms": time_ms,
                "offset": offset,
                "onset_ms": time_ms - offset,
                "text": texts,
                "block": self._block_of_lines(lines).astype(np.int32),
                "line": lines.astype(np.int64) + 1,
            }
        )
        return table, bulk

    def _events_table(self) -> pd.DataFrame:
        """EFIX, ESACC and EBLINK lines, all of a kind at once; blinks left open at END closed there."""
        parts: list[dict[str, np.ndarray]] = []
        eblinks: list[tuple[int, str, int]] = []  # block, eye, line index
        for head, lines in self.event_lines.items():
            if len(lines) == 0:
                continue
            eyes, block, tables = self._events_of_kind(head, lines)
            parts += tables
            if head == "EBLINK":
                eblinks = list(zip(block.tolist(), eyes.tolist(), lines.tolist(), strict=True))
        parts += [{name: np.asarray([value]) for name, value in blink.items()} for blink in self._open_blinks(eblinks)]
        return _events_frame(parts)

    def _events_of_kind(
        self, head: str, lines: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, list[dict[str, np.ndarray]]]:
        """The eyes and blocks of one kind's end lines, and their columns (a table per number of values)."""
        kind, names = _EVENT_VALUES[head]
        expected = 5 + len(names)
        allowed = {expected, expected + 2} if names else {expected}
        bulk = self._uniform_tokens(lines, head, allowed) if self.fast else None
        rows = None
        if bulk is not None:  # every line has the same number of tokens, all as expected: read in bulk
            n_tokens, eyes, bulk_values = bulk
            lengths = np.full(len(lines), n_tokens)
        else:
            rows = [text.split() for text in self._texts(lines)]
            lengths = np.array([len(r) for r in rows])
            eyes = np.array([r[1] if len(r) > 1 else "" for r in rows], dtype=object)
            if (
                not set(lengths.tolist()) <= allowed
                or not np.isin(eyes, ("L", "R")).all()
                or any(row[0] != head for row in rows)
            ):
                for index, row in zip(lines.tolist(), rows, strict=True):
                    self._check_event_line(index, row)  # raises on the first bad line
        block = self._block_of_lines(lines)
        if (block < 0).any():
            what = f"{head} line outside a recording block (no START before it)"
            raise self.fail(int(lines[np.argmax(block < 0)]), what)
        tables = []
        for n_tokens in sorted(set(lengths.tolist())):
            chosen = np.flatnonzero(lengths == n_tokens)
            if rows is None:
                values = bulk_values
            else:
                values = _messages.floats(["nan" if t == "." else t for j in chosen.tolist() for t in rows[j][2:]])
                if values is None:
                    for j in chosen.tolist():
                        self._check_event_line(int(lines[j]), rows[j])  # raises on the first bad value
            values = values.reshape(len(chosen), n_tokens - 2)
            table = {
                "kind": np.full(len(chosen), kind, dtype=object),
                "eye": eyes[chosen],
                "start_ms": values[:, 0],
                "end_ms": values[:, 1],
                "duration_ms": values[:, 2],
                "block": block[chosen],
                "line": lines[chosen] + 1,
                "complete": np.ones(len(chosen), dtype=bool),
            }
            table.update({name: values[:, 3 + k] for k, name in enumerate(names)})
            if n_tokens == expected + 2:
                table["x_resolution_px_deg"], table["y_resolution_px_deg"] = values[:, -2], values[:, -1]
            tables.append(table)
        return eyes, block, tables

    def _uniform_tokens(
        self, lines: np.ndarray, head: str, allowed: set[int]
    ) -> tuple[int, np.ndarray, np.ndarray] | None:
        """Eyes and values of event lines that all have the same allowed number of blank-separated tokens.

        Read on the bytes: the tokens from where blanks start and stop, the numbers by
        :func:`_messages.numbers` (or ``float()`` for the odd one written otherwise). None (the caller
        splits each line) for other lines: a different count, bytes that str.split might also take for
        blanks (non-ASCII, control characters), an eye that is not L or R, a value that is not a number.
        """
        raw, starts, ends = self.raw, self.starts[lines].tolist(), self.ends[lines].tolist()
        data = b"\n".join([raw[a:b] for a, b in zip(starts, ends, strict=True)])
        b = np.frombuffer(data, dtype=np.uint8)
        if not len(b) or ((b >= 0x80) | ((b >= 0x0B) & (b <= 0x0C)) | ((b >= 0x1C) & (b <= 0x1F))).any():
            return None
        blank = (b == 32) | (b == 9) | (b == 10) | (b == 13)
        begins = ~blank
        begins[1:] &= blank[:-1]
        stops = ~blank
        stops[:-1] &= blank[1:]
        token_start = np.flatnonzero(begins)
        token_stop = np.flatnonzero(stops) + 1
        n_tokens, rest = divmod(len(token_start), len(lines))
        if rest or n_tokens not in allowed:
            return None
        # Each line's tokens: its first must begin where the line does (no line with more, none with fewer).
        line_starts = np.concatenate(([0], np.cumsum(np.subtract(ends, starts) + 1)[:-1]))
        if not (token_start[::n_tokens] == line_starts).all():
            return None
        token_start, token_stop = token_start.reshape(-1, n_tokens), token_stop.reshape(-1, n_tokens)
        # The first token is the line's kind (the line classification only looked at its first bytes).
        padded = np.concatenate([b, np.zeros(_messages.TOKEN, dtype=np.uint8)])
        kind = _fixed_width.records(padded, len(head))[token_start[:, 0]].view(np.uint8).reshape(-1, len(head))
        if not (
            (token_stop[:, 0] - token_start[:, 0] == len(head)).all()
            and (kind == np.frombuffer(head.encode(), dtype=np.uint8)).all()
        ):
            return None
        eye = b[token_start[:, 1]]
        if not ((token_stop[:, 1] - token_start[:, 1] == 1) & ((eye == ord("L")) | (eye == ord("R")))).all():
            return None
        eyes = np.where(eye == ord("L"), "L", "R").astype(object)
        value_start, value_stop = token_start[:, 2:].ravel(), token_stop[:, 2:].ravel()
        rows = _fixed_width.records(padded, _messages.TOKEN)[value_start].view(np.uint8).reshape(-1, _messages.TOKEN)
        values, ok = _messages.numbers(rows, np.zeros(len(value_start), dtype=np.int64), value_stop - value_start)
        missing = (value_stop - value_start == 1) & (b[value_start] == ord("."))
        values[missing] = np.nan
        for k in np.flatnonzero(~ok & ~missing).tolist():  # written otherwise ("1e3"): as float() reads it
            try:
                values[k] = float(data[value_start[k] : value_stop[k]])
            except ValueError:
                return None
        return n_tokens, eyes, values.reshape(len(lines), n_tokens - 2)

    def _open_blinks(self, eblinks: list[tuple[int, str, int]]) -> list[dict[str, object]]:
        """Blinks whose SBLINK has no EBLINK before the block's END: closed at the END, marked incomplete.

        Their samples are blink samples all the same (a blink at the end of a recording).
        """
        out = []
        marks = sorted(
            [(b, eye, line, "start", t) for b, eye, t, line in self.blink_starts]
            + [(b, eye, line, "end", np.nan) for b, eye, line in eblinks]
        )
        open_at: dict[tuple[int, str], tuple[float, int]] = {}
        for b, eye, line, what, t in marks:
            if what == "start":
                open_at[(b, eye)] = (t, line)
            else:
                open_at.pop((b, eye), None)
        for (b, eye), (start_ms, line) in sorted(open_at.items()):
            end_ms = max(self.blocks[b].end_ms, start_ms)
            out.append(
                {
                    "kind": "blink",
                    "eye": eye,
                    "start_ms": start_ms,
                    "end_ms": end_ms,
                    "duration_ms": end_ms - start_ms,
                    "block": b,
                    "line": line + 1,
                    "complete": False,
                }
            )
        return out

    def _texts(self, lines: np.ndarray) -> list[str]:
        raw, starts, ends = self.raw, self.starts[lines].tolist(), self.ends[lines].tolist()
        data = b"\n".join([raw[a:b] for a, b in zip(starts, ends, strict=True)])
        return data.decode(self.encoding, "replace").split("\n")

    def _blocks_table(self) -> pd.DataFrame:
        rows = []
        for b in self.blocks:
            rows.append(
                {
                    "block": b.index,
                    "start_ms": b.start_ms,
                    "end_ms": b.end_ms,
                    "eyes": b.sample_eyes or b.eyes,
                    "has_samples": b.has_samples,
                    "has_events": b.has_events,
                    "sample_type": b.sample_type,
                    "rate_hz": b.rate_hz,
                    "tracking": b.tracking,
                    "filter": b.filter,
                    "pupil_type": b.pupil_type,
                    "prescaler": b.prescaler,
                    "vprescaler": b.vprescaler,
                    "velocity": b.velocity,
                    "resolution": b.resolution,
                    "input": b.input,
                    "has_status": b.has_status,
                    "events_rate_hz": b.events_rate_hz,
                    "end_x_resolution": b.end_x_resolution,
                    "end_y_resolution": b.end_y_resolution,
                    "n_samples": b.n_samples,
                    "complete": b.complete,
                    "start_line": b.start_line + 1,
                    "end_line": b.end_line + 1,
                    "mode": "remote" if b.remote or b.mount in _REMOTE_MOUNTS else "head-stabilised",
                    "mount": b.mount,
                    "recording_config": b.recording_config,
                }
            )
        return pd.DataFrame(rows)

    def _calibrations_table(self, messages: pd.DataFrame, set_up: pd.DataFrame) -> pd.DataFrame:
        times = messages["time_ms"].to_numpy()
        rows = [
            {**row, "time_ms": times[row.pop("message")] if row["message"] >= 0 else np.nan}
            for row in (dict(r) for r in self.calibrations)
        ]
        # Results come in later messages: "!CAL CALIBRATION HV9 L LEFT GOOD",
        # "!CAL VALIDATION ... ERROR 0.27 avg. 0.83 max".
        cal = messages[messages["text"].str.startswith("!CAL ", na=False)] if len(messages) else messages
        # The Windows EDF2ASC writes the calibration headers as messages: "MSG 2135819 >>>>>>> CALIBRATION ...".
        headers = set_up[set_up["text"].str.startswith(">>>>>>>", na=False)] if len(set_up) else set_up
        if len(headers):
            cal = pd.concat([cal, headers]).sort_values("line", kind="stable")
        for time_ms, text, line in zip(cal.get("time_ms", []), cal.get("text", []), cal.get("line", []), strict=True):
            if text.startswith(">"):
                found = _CALIBRATION.search(text)
                rows.append(
                    {
                        "time_ms": time_ms,
                        "kind": "calibration",
                        "eye": found["eye"] if found else "",
                        "points": found["points"] if found else "",
                        "model": found["model"] if found else "",
                        "line": line,
                    }
                )
                continue
            found = _VALIDATION.match(text)
            if found:
                rows.append(
                    {
                        "time_ms": time_ms,
                        "kind": "validation",
                        "eye": found["eye"],
                        "points": found["points"],
                        "result": found["result"],
                        "error_avg_deg": float(found["avg"]) if found["avg"] else np.nan,
                        "error_max_deg": float(found["max"]) if found["max"] else np.nan,
                        "offset_deg": float(found["deg"]) if found["deg"] else np.nan,
                        "offset_x_px": float(found["ox"]) if found["ox"] else np.nan,
                        "offset_y_px": float(found["oy"]) if found["oy"] else np.nan,
                        "line": line,
                    }
                )
                continue
            found = _CAL_RESULT.match(text)
            if found:
                for row in reversed(rows):
                    if row["kind"] == "calibration" and row["eye"] == found["eye"] and "result" not in row:
                        row["result"] = found["result"]
                        break
        numbers = ["time_ms", "error_avg_deg", "error_max_deg", "offset_deg", "offset_x_px", "offset_y_px"]
        columns = ["time_ms", "kind", "eye", "points", "model", "result", *numbers[1:], "line"]
        if not rows:
            table = pd.DataFrame(rows, columns=columns)
            table[numbers] = table[numbers].astype(float)
            return table
        # (Built column by column: a table of a few rows, whose pandas overhead is what it costs.)
        rows.sort(key=lambda row: row["line"])
        return pd.DataFrame(
            {
                name: np.array([row.get(name, np.nan) for row in rows], dtype=np.float64)
                if name in numbers
                else [row.get(name, np.nan) for row in rows]
                for name in columns
            }
        )


def _set_up_messages(messages: pd.DataFrame, bulk: _messages.Messages | None) -> pd.DataFrame:
    """The few messages that may be set-up or quality lines: texts that begin with V, D, R, E or ``>``.

    (``VALIDATE``, ``DRIFTCORRECT``, ``RECCFG``, ``ELCLCFG``, a calibration header.) Chosen on the first
    byte of the bulk-read texts, so that the many others (frame messages) are not looked at again.
    """
    if bulk is None or not len(messages):
        return messages
    data = bulk.text_bytes
    if len(data) == 0:
        return messages.iloc[np.flatnonzero(bulk.regex)]
    first = data[np.clip(bulk.text_starts, 0, len(data) - 1)]
    keep = np.isin(first, np.frombuffer(b"VDRE>", dtype=np.uint8)) & (bulk.text_lengths > 0)
    keep |= bulk.regex  # (texts read by the regular expression: no first byte here)
    return messages.iloc[np.flatnonzero(keep)]


def _at_offset_table(
    messages: pd.DataFrame, head: str, pattern: re.Pattern[str], columns: tuple[str, ...]
) -> pd.DataFrame:
    """The ``VALIDATE`` or ``DRIFTCORRECT`` messages (``head``) that ``pattern`` reads, as a table of ``columns``.

    A message of that kind written otherwise (``DRIFTCORRECT ... ABORTED``, say) has no result to keep.
    """
    found, times, lines = [], [], []
    if len(messages):
        chosen = messages["text"].str.startswith(head, na=False).to_numpy()
        if chosen.any():
            for time_ms, text, line in zip(
                messages["time_ms"].to_numpy()[chosen].tolist(),
                messages["text"][chosen].tolist(),
                messages["line"].to_numpy()[chosen].tolist(),
                strict=True,
            ):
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


def _frame_sync(
    messages: pd.DataFrame,
    bulk: _messages.Messages | None,
    continued: np.ndarray,
    frame_pattern: str | None,
    source: Path,
) -> pd.DataFrame:
    """The frame-sync table: Data Viewer's VFRAME messages in bulk where they are written the usual way.

    ``bulk`` is what :func:`_messages.read_messages` read of the MSG lines (None: nothing), ``continued``
    the messages whose text has continuation lines after it (their bulk-read text is not all of it).
    Every message whose text may match and is not read here goes to :func:`frame_sync_from_messages`,
    as do all with a lab's own ``frame_pattern``.
    """
    if frame_pattern is not None or bulk is None or len(messages) == 0:
        return frame_sync_from_messages(messages, frame_pattern, source=source)
    whole = ~bulk.regex
    whole[continued] = False
    # Candidates: the whole bulk-read texts that begin with "!V" (the pattern's start).
    data, last = bulk.text_bytes, max(len(bulk.text_bytes) - 1, 0)
    at = np.where(whole, bulk.text_starts, 0)
    whole &= bulk.text_lengths >= 2
    if len(data):
        whole &= (data[np.minimum(at, last)] == ord("!")) & (data[np.minimum(at + 1, last)] == ord("V"))
    candidates = np.flatnonzero(whole)
    read, values = _messages.vframes(bulk, candidates)
    rows = candidates[read]
    fast = pd.DataFrame(
        {
            "frame": values["frame"],
            "time_ms": messages["onset_ms"].to_numpy(np.float64)[rows],
            "x": values["x"],
            "y": values["y"],
            "video": values["video"],
            "line": messages["line"].to_numpy(np.int64)[rows],
        }
    )
    # The rest for the regular expression: the texts not read in bulk or continued, and the "!V" ones
    # not read here.
    rest = bulk.regex.copy()
    rest[continued] = True
    rest[candidates] = True
    rest[rows] = False
    if not rest.any():
        return fast
    slow = frame_sync_from_messages(messages.iloc[np.flatnonzero(rest)], None, source=source)
    if len(slow) == 0:
        return fast
    if len(fast) == 0:
        return slow
    both = pd.concat([fast, slow], ignore_index=True)
    return both.iloc[np.argsort(both["line"].to_numpy(), kind="stable")].reset_index(drop=True)


def _events_frame(parts: list[dict[str, np.ndarray]]) -> pd.DataFrame:
    """The events table of its parts (columns of rows of one kind and number of values), by start and line."""

    def column(name: str, part: dict[str, np.ndarray]) -> np.ndarray:
        if name in part:
            return np.asarray(part[name])
        n = len(part["line"])
        return np.full(n, "", dtype=object) if name in ("kind", "eye") else np.full(n, np.nan)

    joined = {
        name: np.concatenate([column(name, part) for part in parts]) if parts else np.empty(0)
        for name in _EVENT_COLUMNS
    }
    order = np.lexsort((joined["line"], joined["start_ms"])) if len(joined["line"]) else np.empty(0, np.int64)
    dtypes = {
        "block": np.int32,
        "line": np.int64,
        "complete": bool,
        "start_ms": np.float64,
        "end_ms": np.float64,
        "duration_ms": np.float64,
    }
    return pd.DataFrame(
        {
            name: values[order].astype(dtypes[name], copy=False) if name in dtypes else values[order]
            for name, values in joined.items()
        }
    )


def _split_repeated_times(time_ms: np.ndarray) -> int:
    """A 2000 Hz block written with whole-millisecond times: the second sample of each pair at t + 0.5 ms.

    edf2asc without fractional times prints every millisecond twice (``8258957``, ``8258957``,
    ``8258958``...); MNE-Python, pymovements and EEGLAB's EYE-EEG read the second of each pair as half a
    millisecond later, and so does this. Only a block whose times are all whole is changed, and only at
    a repeat. Returns the position of the first sample whose time is the third of its kind (-1: none),
    which is refused.
    """
    if len(time_ms) < 2 or not (time_ms == np.floor(time_ms)).all():
        return -1
    repeat = np.flatnonzero(time_ms[1:] == time_ms[:-1]) + 1
    if len(repeat) == 0:
        return -1
    third = np.flatnonzero(repeat[1:] == repeat[:-1] + 1)
    if len(third):
        return int(repeat[third[0] + 1])
    time_ms[repeat] += 0.5
    return -1


def _commonest_length(length: np.ndarray) -> tuple[int, int]:
    """The commonest of the line lengths and the position of its first line."""
    # One count per length (sample lines are short; an odd long one joins the longest bin and fits nothing).
    value = int(np.argmax(np.bincount(np.minimum(length, 4096))))
    return value, int(np.argmax(length == value))


def _flags_categorical(buf: np.ndarray, starts: np.ndarray, width: int) -> pd.Categorical:
    """The ``width`` bytes from each of ``starts`` (remote mode's flags) as a categorical of their few values."""
    # Runs of equal flags are long: compare each line's two (overlapping) words with the line before's,
    # and factorize only the runs' first flags.
    words = _fixed_width.words(buf)
    first, last = words[starts], words[starts + width - 8]
    change = np.flatnonzero((first[1:] != first[:-1]) | (last[1:] != last[:-1])) + 1
    run_starts = np.concatenate(([0], change))
    texts = _fixed_width.records(buf, width)[starts[run_starts]].view(f"S{width}")
    uniques, run_codes = np.unique(texts, return_inverse=True)
    codes = np.repeat(run_codes.astype(np.int32), np.diff(np.append(run_starts, len(starts))))
    return pd.Categorical.from_codes(codes, [u.decode("ascii", "replace") for u in uniques])


def _status_categorical(code: np.ndarray, width: int) -> pd.Categorical:
    """The status field from its codes (:func:`_fixed_width.status_codes`), as a categorical of its few values."""
    # Runs of equal flags are long (they change at blinks and losses of track): factorize the runs.
    change = np.flatnonzero(code[1:] != code[:-1]) + 1
    run_starts = np.concatenate(([0], change))
    uniques, run_codes = np.unique(code[run_starts], return_inverse=True)
    labels = [int(u).to_bytes(width, "little").decode("ascii", "replace") for u in uniques]
    order = np.argsort(labels, kind="stable")
    rank = np.empty(len(order), dtype=np.int32)
    rank[order] = np.arange(len(order), dtype=np.int32)
    codes = np.repeat(rank[run_codes], np.diff(np.append(run_starts, len(code))))
    return pd.Categorical.from_codes(codes, [labels[i] for i in order])


def _is_number(token: str) -> bool:
    """Whether the token is a finite number."""
    try:
        return math.isfinite(float(token))
    except ValueError:
        return False


def _sample_columns(block: _Block) -> list[str]:
    """The numeric columns of a block's sample lines, in the order the manual gives."""
    unit = "_px" if block.sample_type == "GAZE" else ""
    velocity_unit = "_deg_s" if block.sample_type == "GAZE" else ""
    names = ["time_ms"]
    if len(block.sample_eyes) == 2:
        for side in ("left", "right"):
            names += [f"x_{side}{unit}", f"y_{side}{unit}", f"pupil_{side}"]
        if block.velocity:
            names += [f"{axis}_velocity_{side}{velocity_unit}" for side in ("left", "right") for axis in ("x", "y")]
    else:
        names += [f"x{unit}", f"y{unit}", "pupil"]
        if block.velocity:
            names += [f"x_velocity{velocity_unit}", f"y_velocity{velocity_unit}"]
    if block.resolution:
        names += ["x_resolution_px_deg", "y_resolution_px_deg"]
    if block.input:
        names.append("input")
    return names
