"""Messages: the MSG lines as the messages table, the set-up messages among them, and the frame sync.

``MSG <time> [<offset>] <text>``; the offset (a signed integer followed by more text) says how many
milliseconds before the logged time the event happened, so the onset is ``time - offset``. Indented
lines after a message continue its text. Frame sync comes from Data Viewer's ``!V VFRAME <frame>
<x> <y> <video>`` messages (or a lab's own ``frame_pattern``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.ingest.eyelink import _bulk_messages, _fast
from study.ingest.eyelink._grammar import AscFile, is_number
from study.ingest.eyelink._other_lines import Continuation
from study.ingest.recording import frame_sync_from_messages

MSG_LINE = re.compile(r"^MSG[ \t]+(\S*)(?:[ \t]+([-+]?\d+)(?=[ \t]+\S))?[ \t]*((?:.*\S)?)[ \t]*$", re.MULTILINE)
"""The general reader's grammar of a MSG line: time, optional offset, text."""


@dataclass(frozen=True)
class MessageTables:
    """The messages table and what the bulk reader read of it (for the frame sync and the set-up)."""

    table: pd.DataFrame
    """``time_ms``, ``offset``, ``onset_ms``, ``text``, ``block``, ``line`` (1-based)."""
    bulk: _bulk_messages.Messages | None
    """None on the general path."""


def messages_table(
    file: AscFile,
    lines: np.ndarray,
    blocks: np.ndarray,
    continuations: Sequence[Continuation],
    fast: bool,
) -> MessageTables:
    """All MSG ``lines`` at once: in bulk on the bytes (where ``fast``), the regular expression for the rest.

    Parameters
    ----------
    file : AscFile
    lines : ndarray of int
        The MSG lines.
    blocks : ndarray of int
        The block of each line (-1 outside all).
    continuations : sequence of Continuation
        The indented lines that continue them.
    fast : bool
        Whether to read in bulk (False: the regular expression for every line).

    Returns
    -------
    MessageTables

    Raises
    ------
    DataError
        For the first MSG line the regular expression cannot read, then for the first bad time.
    """
    bulk: _bulk_messages.Messages | None
    if fast:
        bulk = _bulk_messages.read_messages(file.buf, file.starts[lines], file.ends[lines], file.encoding)
        time_ms, offset, texts = bulk.time_ms, bulk.offset, bulk.texts
        others = np.flatnonzero(bulk.regex)
    else:
        bulk = None
        time_ms, offset = np.zeros(len(lines)), np.zeros(len(lines), dtype=np.int64)
        texts = np.full(len(lines), None, dtype=object)
        others = np.arange(len(lines))
    found = []  # (a malformed line is reported before a bad time, wherever each is)
    for k in others.tolist():
        text = file.text(int(lines[k]))
        match = MSG_LINE.fullmatch(text)
        if not match:
            raise file.fail(int(lines[k]), f"MSG line is not 'MSG <time> [<offset>] <text>': {text[:60]!r}")
        found.append(match.groups())
    for k, (time, shift, text) in zip(others.tolist(), found, strict=True):
        if not is_number(time):
            what = f"MSG time {time!r} is not a number" if time else "MSG line without a timestamp"
            raise file.fail(int(lines[k]), what)
        time_ms[k] = float(time)
        offset[k] = int(shift) if shift else 0
        texts[k] = text
    for continuation in continuations:
        texts[continuation.message] = texts[continuation.message] + "\n" + continuation.text
    table = pd.DataFrame(
        {
            "time_ms": time_ms,
            "offset": offset,
            "onset_ms": time_ms - offset,
            "text": texts,
            "block": blocks.astype(np.int32),
            "line": lines.astype(np.int64) + 1,
        }
    )
    return MessageTables(table, bulk)


_SET_UP_FIRST = "VDRE>"
"""The first characters of the set-up and quality messages (:func:`set_up_messages`)."""


def set_up_messages(messages: MessageTables) -> pd.DataFrame:
    """The few messages that may be set-up or quality lines: texts that begin with V, D, R, E or ``>``.

    (``VALIDATE``, ``DRIFTCORRECT``, ``RECCFG``, ``ELCLCFG``, a calibration header.) Chosen on the first
    byte of the bulk-read texts, so that the many others (frame messages) are not looked at again.
    """
    table, bulk = messages.table, messages.bulk
    if not len(table):
        return table
    if bulk is None:  # (read by the regular expression: the same choice on the first character)
        first = [text[:1] if isinstance(text, str) else "" for text in table["text"].tolist()]
        return table.iloc[[k for k, char in enumerate(first) if char in _SET_UP_FIRST]]
    data = bulk.text_bytes
    if len(data) == 0:
        return table.iloc[np.flatnonzero(bulk.regex)]
    first = data[np.clip(bulk.text_starts, 0, len(data) - 1)]
    keep = np.isin(first, np.frombuffer(_SET_UP_FIRST.encode(), dtype=np.uint8)) & (bulk.text_lengths > 0)
    keep |= bulk.regex  # (texts read by the regular expression: no first byte here)
    return table.iloc[np.flatnonzero(keep)]


def frame_sync(
    messages: MessageTables, continuations: Sequence[Continuation], frame_pattern: str | None, source: Path
) -> pd.DataFrame:
    """The frame-sync table: Data Viewer's VFRAME messages in bulk where they are written the usual way.

    Every message whose text may match and is not read in bulk (:func:`._fast.bulk_vframes`) goes to
    :func:`study.ingest.recording.frame_sync_from_messages`, as do all with a lab's own ``frame_pattern``.
    """
    table, bulk = messages.table, messages.bulk
    if frame_pattern is not None or bulk is None or len(table) == 0:
        return frame_sync_from_messages(table, frame_pattern, source=source)
    continued = np.array([continuation.message for continuation in continuations], dtype=np.int64)
    fast = _fast.bulk_vframes(table, bulk, continued)
    if not fast.rest.any():
        return fast.table
    slow = frame_sync_from_messages(table.iloc[np.flatnonzero(fast.rest)], None, source=source)
    if len(slow) == 0:
        return fast.table
    if len(fast.table) == 0:
        return slow
    both = pd.concat([fast.table, slow], ignore_index=True)
    return both.iloc[np.argsort(both["line"].to_numpy(), kind="stable")].reset_index(drop=True)
