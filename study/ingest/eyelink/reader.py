"""Read SR Research EyeLink ASC files: :func:`read_eyelink`, and the order in which a file is read.

The file's bytes are read (or, from 1 MiB on, mapped) once; the line grammar finds the lines and sorts
them by kind (:mod:`._grammar`), the rare lines are read one by one (:mod:`._other_lines`), then each
table is made of its lines: the samples block by block (:mod:`._samples`, :mod:`._remote`), the
messages (:mod:`._messages`), the events (:mod:`._events`), the blocks (:mod:`._layouts`) and the
calibrations (:mod:`._calibration`). The format and the fast paths are described in
:mod:`study.ingest.eyelink`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import mmap
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study._textio import exact
from study.errors import DataError
from study.ingest.eyelink._calibration import DRIFT_CORRECT, VALIDATE_POINT, at_offset_table, calibrations_table
from study.ingest.eyelink._events import events_table
from study.ingest.eyelink._grammar import AscFile, block_of_lines, classify_lines, scan_file
from study.ingest.eyelink._layouts import Block, blocks_table, sample_layout, with_set_up
from study.ingest.eyelink._messages import frame_sync, messages_table, set_up_messages
from study.ingest.eyelink._other_lines import INPUT_COLUMNS, read_other_lines
from study.ingest.eyelink._remote import absent_target, remote_block_samples
from study.ingest.eyelink._samples import block_samples, sample_error
from study.ingest.recording import DRIFT_CORRECTION_COLUMNS, VALIDATION_POINT_COLUMNS, EyeLinkRecording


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
    return _read_eyelink(
        path, frame_pattern=frame_pattern, encoding=encoding, allow_truncated=allow_truncated, fast=None
    )


def _read_eyelink(
    path: str | Path,
    *,
    frame_pattern: str | None = None,
    encoding: str = "utf-8",
    allow_truncated: bool = False,
    fast: bool | None = True,
) -> EyeLinkRecording:
    """:func:`read_eyelink`; ``fast=False`` reads every line by the general readers only.

    ``fast=None`` (what :func:`read_eyelink` asks for) chooses per kind of line: the bulk readers of the
    MSG and event lines cost a fixed few milliseconds that the general readers only catch up with
    from about a thousand lines (:data:`_BULK_MESSAGES_FROM`, :data:`_BULK_EVENTS_FROM`), so a small
    file's are read by the general readers; its samples always in bulk.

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
        return _parse(scan_file(path, raw, encoding, allow_truncated), frame_pattern, allow_truncated, fast)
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


# From how many lines of a kind the bulk readers are faster than the general ones: measured on the simulated
# participants of benchmarks/ingest_eyelink.py (10 s: 258 MSG and 61 event lines, the bulk readers 4 and 8 ms
# slower; 60 s: 1,500 MSG lines, the two alike; 10 min: 14,400 MSG lines, the bulk readers 5x faster).
_BULK_MESSAGES_FROM = 2000
_BULK_EVENTS_FROM = 1000


def _parse(file: AscFile, frame_pattern: str | None, allow_truncated: bool, fast: bool | None) -> EyeLinkRecording:
    """The recording of a scanned file: the lines sorted by kind, the rare ones read, then each table."""
    kinds = classify_lines(file, allow_truncated)
    other = read_other_lines(file, kinds)
    blocks = _closed_blocks(file, other.blocks, allow_truncated)
    read = _samples(file, kinds.samples, blocks, fast is not False)
    samples, blocks = read.table, list(read.blocks)
    start_lines = np.array([b.start_line for b in blocks], dtype=np.int64)
    end_lines = np.array([b.end_line for b in blocks], dtype=np.int64)
    bulk_messages = fast if fast is not None else len(kinds.messages) >= _BULK_MESSAGES_FROM
    messages = messages_table(
        file, kinds.messages, block_of_lines(start_lines, end_lines, kinds.messages), other.continuations, bulk_messages
    )
    set_up = set_up_messages(messages)
    blocks = with_set_up(blocks, set_up)
    event_blocks = {head: block_of_lines(start_lines, end_lines, lines) for head, lines in kinds.events.items()}
    n_events = sum(len(lines) for lines in kinds.events.values())
    bulk_events = fast if fast is not None else n_events >= _BULK_EVENTS_FROM
    events = events_table(file, kinds.events, event_blocks, blocks, other.blink_starts, bulk_events)
    return EyeLinkRecording(
        path=file.path,
        samples=samples,
        messages=messages.table,
        events=events,
        blocks=blocks_table(blocks),
        frame_sync=frame_sync(messages, other.continuations, frame_pattern, file.path),
        inputs=pd.DataFrame(other.inputs_table(), columns=INPUT_COLUMNS),
        calibrations=calibrations_table(other.calibration_headers, messages.table, set_up),
        header=other.header,
        validation_points=at_offset_table(set_up, "VALIDATE ", VALIDATE_POINT, VALIDATION_POINT_COLUMNS),
        drift_corrections=at_offset_table(set_up, "DRIFTCORRECT ", DRIFT_CORRECT, DRIFT_CORRECTION_COLUMNS),
    )


def _closed_blocks(file: AscFile, blocks: Sequence[Block], allow_truncated: bool) -> list[Block]:
    """The blocks, a last one left open by a truncated file closed at the last line (or refused)."""
    if not blocks:
        raise file.fail(None, "no recording block (START ... END) in the file")
    closed = list(blocks)
    if closed[-1].is_open:
        if not allow_truncated:
            what = "START without END: the recording block is not closed (truncated file?)"
            raise file.fail(closed[-1].start_line, what)
        closed[-1] = dataclasses.replace(closed[-1], complete=False, end_line=file.n_lines - 1)
    return closed


@dataclass(frozen=True)
class _Samples:
    """The samples table of some blocks, and the blocks with what their sample lines say."""

    table: pd.DataFrame
    blocks: tuple[Block, ...]
    """With their sample counts, whether their lines have a status, and (if truncated) their end times."""


def _samples(file: AscFile, lines: np.ndarray, blocks: list[Block], fast: bool) -> _Samples:
    """The samples table of all blocks (``lines`` the sample lines), the times checked."""
    # Each block's sample lines are a run of the sorted line numbers: find its ends, not each line's block.
    bounds = [np.searchsorted(lines, [block.start_line, block.end_line], side="right") for block in blocks]
    if sum(int(hi - lo) for lo, hi in bounds) != len(lines):
        start_lines = np.array([b.start_line for b in blocks], dtype=np.int64)
        end_lines = np.array([b.end_line for b in blocks], dtype=np.int64)
        outside = block_of_lines(start_lines, end_lines, lines) < 0
        raise file.fail(int(lines[np.argmax(outside)]), "sample line outside a recording block (START ... END)")

    frames, read = [], []
    for given, (lo, hi) in zip(blocks, bounds, strict=True):
        block = dataclasses.replace(given, n_samples=int(hi - lo))
        if hi > lo:
            one = _block_samples(file, block, lines[lo:hi], fast)
            frames.append(one.table)
            (block,) = one.blocks
        read.append(block)
    if not frames:
        samples = pd.DataFrame({"time_ms": np.empty(0), "block": np.empty(0, np.int32)})
    else:
        samples = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
        if "target_flags" in samples and len(frames) > 1:  # (blocks without a head target: no flags)
            flags = samples["target_flags"]
            samples["target_flags"] = pd.Categorical(flags.astype(object).where(flags.notna(), ""))
        _check_increasing(file, samples["time_ms"].to_numpy(), lines)
    time_ms, block_of = samples["time_ms"].to_numpy(), samples["block"].to_numpy()
    for k, block in enumerate(read):
        if not block.complete:
            in_block = time_ms[block_of == block.index]
            read[k] = dataclasses.replace(block, end_ms=float(in_block[-1]) if len(in_block) else block.start_ms)
    return _Samples(samples, tuple(read))


def _block_samples(file: AscFile, block: Block, lines: np.ndarray, fast: bool) -> _Samples:
    """One block's sample ``lines`` (the block with what its first line says), head-stabilised or remote."""
    if block.samples_line < 0:
        what = f"sample line but no SAMPLES line after the START at line {block.start_line + 1}"
        raise file.fail(int(lines[0]), what)
    layout = sample_layout(block)
    block = dataclasses.replace(block, first_sample_line=int(lines[0]))
    first_fields = file.raw[file.starts[lines[0]] : file.ends[lines[0]]].count(b"\t") + 1
    if block.remote and first_fields != layout.n_numeric + 1:
        block = dataclasses.replace(block, has_target=True)
        return _Samples(remote_block_samples(file, block, layout, lines, fast), (block,))
    block = dataclasses.replace(block, has_status=first_fields == layout.n_numeric + 1)
    if first_fields not in (layout.n_numeric, layout.n_numeric + 1):
        raise sample_error(file, block, layout, lines)
    table = block_samples(file, block, layout, lines, fast)
    if block.remote:  # HTARGET declared, but the lines stop at the status: the target is unknown, not missing
        table = absent_target(table)
    return _Samples(table, (block,))


def _check_increasing(file: AscFile, time_ms: np.ndarray, lines: np.ndarray) -> None:
    """Refuse sample times that go backwards or repeat, naming the line."""
    if not (time_ms[1:] > time_ms[:-1]).all():
        i = int(np.flatnonzero(~(np.diff(time_ms) > 0))[0]) + 1
        what = "repeats" if time_ms[i] == time_ms[i - 1] else "goes back from"
        raise file.fail(
            int(lines[i]),
            f"sample time {exact(time_ms[i])} ms {what} the previous sample's {exact(time_ms[i - 1])} ms "
            f"(line {int(lines[i - 1]) + 1}); sample timestamps must increase",
        )
