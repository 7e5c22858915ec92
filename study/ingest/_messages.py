"""MSG lines and Data Viewer's VFRAME messages parsed in bulk on the raw bytes.

A video study logs a message per frame (``MSG\\t2001500 !V VFRAME 1 0 0
clip.mp4``): some 15 000 in ten minutes, too many for a regular expression
per line. Nearly all are written the one way edf2asc and Experiment Builder
write them, so each line's first bytes are laid out as a row of a small byte
matrix, and the time, the optional offset and where the text starts are found
with whole-matrix operations; the texts are cut out of the file with one
gather and decoded at once. Likewise the VFRAME texts: their frame number,
position and video name come from a matrix of their bytes.

A line written any other way (extra blanks, trailing blanks, non-ASCII bytes
where the layout matters, a number too long) is left to the caller's regular
expression, so that the result is the regular expression's, line for line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

_WINDOW = 32  # bytes of a MSG line that hold its time, offset and the start of its text
_VIDEO = 32  # longest video name read from the byte matrix (longer ones are cut from the text)
_PREFIX = b"!V VFRAME "
_MAX_DIGITS = 15  # exact in a float64
_TAB, _SPACE, _NEWLINE = 9, 32, 10


def _plain(byte: np.ndarray) -> np.ndarray:
    """Printable ASCII other than space: what ``\\S`` matches and no regular expression doubts."""
    return (byte > 32) & (byte < 127)


def _blank(byte: np.ndarray) -> np.ndarray:
    return (byte == _SPACE) | (byte == _TAB)


def _digit(byte: np.ndarray) -> np.ndarray:
    return (byte >= 48) & (byte <= 57)


def _first(mask: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Per row, the first column at or after ``start`` where ``mask`` holds (the width if none)."""
    width = mask.shape[1]
    after = mask & (np.arange(width) >= start[:, None])
    first = np.argmax(after, axis=1)
    # argmax gives 0 where nothing holds: tell that from a true first column.
    return np.where(after[np.arange(len(mask)), first], first, width)


def _take(matrix: np.ndarray, column: np.ndarray) -> np.ndarray:
    """``matrix[row, column[row]]``, 0 where the column lies outside."""
    inside = column < matrix.shape[1]
    values = matrix[np.arange(len(matrix)), np.minimum(column, matrix.shape[1] - 1)]
    return np.where(inside, values, np.zeros((), dtype=matrix.dtype))


def _integers(matrix: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """The decimal digits ``matrix[row, start:stop]`` of each row as a float64 integer (exact up to 15 digits).

    Horner's rule over the few columns that hold digits of some row.
    """
    value = np.zeros(len(matrix))
    if len(matrix) == 0:
        return value
    for column in range(int(start.min()), int(stop.max())):
        digits = matrix[:, column] - 48.0
        step = value * 10.0
        step += digits
        np.copyto(value, step, where=(start <= column) & (column < stop))
    return value


def _rows(buf: np.ndarray, starts: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``width`` bytes from each start, as a matrix, and which rows lie wholly in ``buf``."""
    if len(buf) < width:
        return np.zeros((len(starts), width), dtype=np.uint8), np.zeros(len(starts), dtype=bool)
    fits = starts <= len(buf) - width
    return sliding_window_view(buf, width)[np.minimum(starts, len(buf) - width)], fits


@dataclass
class Messages:
    """The MSG lines read in bulk; ``regex`` marks the lines left to the regular expression."""

    time_ms: np.ndarray
    offset: np.ndarray
    texts: list[str | None]  # None for the lines left to the regular expression
    regex: np.ndarray
    text_bytes: np.ndarray  # the bulk-read texts, each followed by a newline
    text_starts: np.ndarray  # where each bulk-read text starts in text_bytes (-1 for the others)
    text_lengths: np.ndarray


def read_messages(buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, encoding: str) -> Messages:
    """Time, offset and text of MSG lines (``MSG<blank><time> [<offset>] <text>``).

    Parameters
    ----------
    buf : ndarray of uint8
        The file.
    starts, ends : ndarray of int64
        The MSG lines (without newline or carriage return); each begins with ``MSG`` and a blank.
    encoding : str
        Of the texts.
    """
    m = len(starts)
    rows, fast = _rows(buf, starts, _WINDOW)
    length = ends - starts
    column = np.arange(_WINDOW)
    digit = _digit(rows)
    blank = _blank(rows) | (column >= length[:, None])  # the line's end counts as a blank

    # The time: digits from the fifth byte, optionally a point and more digits, then a blank or the end.
    fast &= digit[:, 4]
    point = _first(~digit, np.full(m, 4))
    has_point = _take(rows, point) == ord(".")
    time_end = np.where(has_point, _first(~digit, point + 1), point)
    fast &= _take(blank, time_end) & (time_end < _WINDOW)
    fast &= np.where(has_point, time_end - 5, time_end - 4) <= _MAX_DIGITS
    # The text (or an offset) starts at the first byte after the blanks.
    text = _first(~blank, time_end)
    fast &= (text < _WINDOW) | (text >= length)
    first = _take(rows, text)
    sign = (first == ord("-")) | (first == ord("+"))
    number = np.where(sign, text + 1, text)
    number_end = _first(~digit, number)
    # "[-+]<digits><blanks><non-blank>" is an offset (the regular expression's lookahead); a text that
    # merely starts with a digit is not. Settle it here only when the bytes that decide are in view.
    numeric = (sign | _digit(first)) & (text < length)
    fast &= ~numeric | (number_end < _WINDOW)
    numeric &= (number_end > number) & (number_end < length) & _take(blank, number_end)
    after = _first(~blank, number_end)
    is_offset = numeric & (after < length)
    fast &= ~is_offset | ((after < _WINDOW) & _plain(_take(rows, after)) & (number_end - number <= _MAX_DIGITS))
    text = np.where(is_offset, after, text)
    # No trailing blanks (the regular expression strips them), and a plain last byte.
    last = buf[np.maximum(ends - 1, 0)]
    fast &= (text >= length) | _plain(last)

    time_ms = np.zeros(m)
    offset = np.zeros(m, dtype=np.int64)
    if fast.any():
        f = np.flatnonzero(fast)
        r = rows[f]
        whole = np.where(has_point[f], point[f], time_end[f])
        value = _integers(r, np.full(len(f), 4), whole)
        if has_point[f].any():
            decimals = np.where(has_point[f], time_end[f] - point[f] - 1, 0)
            fraction = _integers(r, point[f] + 1, time_end[f])
            value = (value * 10.0**decimals + fraction) / 10.0**decimals
        time_ms[f] = value
        with_offset = np.flatnonzero(is_offset[f])
        if len(with_offset):
            g = f[with_offset]
            magnitude = _integers(rows[g], number[g], number_end[g]).astype(np.int64)
            offset[g] = np.where(first[g] == ord("-"), -magnitude, magnitude)

    # The texts: one gather of their bytes, each followed by its line's terminator (made a newline).
    f = np.flatnonzero(fast)
    text_start = starts[f] + np.minimum(text[f], length[f])
    text_length = ends[f] - text_start
    span = text_length + 1
    out_start = np.cumsum(span) - span
    index = np.repeat(text_start - out_start, span)
    index += np.arange(len(index))
    text_bytes = buf[np.minimum(index, len(buf) - 1)] if len(index) else np.empty(0, dtype=np.uint8)
    text_bytes[out_start + text_length] = _NEWLINE
    decoded = text_bytes[:-1].tobytes().decode(encoding, "replace").split("\n") if len(f) else []
    texts: list[str | None] = [None] * m
    for k, value in zip(f.tolist(), decoded):
        texts[k] = value
    starts_out = np.full(m, -1, dtype=np.int64)
    starts_out[f] = out_start
    lengths_out = np.zeros(m, dtype=np.int64)
    lengths_out[f] = text_length
    return Messages(time_ms, offset, texts, ~fast, text_bytes, starts_out, lengths_out)


def vframes(messages: Messages, candidates: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """VFRAME messages among the bulk-read texts ``candidates``, written ``!V VFRAME <f> <x> <y> <video>``.

    Returns
    -------
    read : ndarray of int
        Positions in ``candidates`` of the texts read here (VFRAME messages with one blank between
        their fields); the others are for the regular expression (VFRAME messages written otherwise,
        or other texts).
    values : dict
        ``frame`` (int64), ``x``, ``y`` (float64), ``video`` (object) of the ones read.
    """
    data = messages.text_bytes
    start = messages.text_starts[candidates]
    length = messages.text_lengths[candidates] - len(_PREFIX)  # after the prefix
    n = len(candidates)
    padded = np.concatenate([data, np.zeros(len(_PREFIX) + _WINDOW + _VIDEO, dtype=np.uint8)])
    head = sliding_window_view(padded, len(_PREFIX))[start]
    ok = (head == np.frombuffer(_PREFIX, dtype=np.uint8)).all(axis=1) & (length > 0)
    rows = sliding_window_view(padded, _WINDOW)[start + len(_PREFIX)]
    inside = np.arange(_WINDOW) < length[:, None]
    digit = _digit(rows) & inside
    blank = _blank(rows) | ~inside
    # <frame> <x> <y> <video>: a single blank after each of the first three.
    token_starts, token_ends = [np.zeros(n, dtype=np.int64)], []
    for _ in range(3):
        end = _first(blank, token_starts[-1])
        ok &= (end > token_starts[-1]) & (end < _WINDOW) & _take(inside, end) & ~_take(blank, end + 1)
        token_ends.append(end)
        token_starts.append(end + 1)
    ok &= token_starts[3] < _WINDOW

    def number(k: int, signs: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """Token k as <sign?><digits>[.<digits>]: validity, minus, digits start, point, has point, end."""
        s, e = token_starts[k], token_ends[k]
        first = _take(rows, s)
        signed = np.isin(first, signs)
        begin = np.where(signed, s + 1, s)
        point = _first(~digit, begin)
        has_point = (_take(rows, point) == ord(".")) & (point < e)
        end = np.where(has_point, _first(~digit, point + 1), point)
        valid = (point > begin) & (end == e) & (e - begin <= _MAX_DIGITS)
        return valid, signed & (first == ord("-")), begin, point, has_point, end

    frame_parts = number(0, (ord("-"),))
    ok &= frame_parts[0] & ~frame_parts[4]
    x_parts, y_parts = number(1, (ord("-"), ord("+"))), number(2, (ord("-"), ord("+")))
    ok &= x_parts[0] & y_parts[0]
    # The video name: plain bytes up to a blank or the text's end (no other kind of blank, nothing
    # a decoder could join), all in view.
    video_start = np.minimum(token_starts[3], _WINDOW)
    video_rows = sliding_window_view(padded, _VIDEO)[start + len(_PREFIX) + video_start]
    video_inside = np.arange(_VIDEO) < (length - video_start)[:, None]
    video_end = _first(_blank(video_rows) | ~video_inside, np.zeros(n, dtype=np.int64))
    in_video = np.arange(_VIDEO) < video_end[:, None]
    ok &= (video_end > 0) & (video_end < _VIDEO) & (_plain(video_rows) | ~in_video).all(axis=1)

    read = np.flatnonzero(ok)
    rows, video_rows, in_video = rows[read], video_rows[read], in_video[read]

    def value(parts: tuple[np.ndarray, ...]) -> np.ndarray:
        _, negative, begin, point, has_point, end = (p[read] for p in parts)
        whole = _integers(rows, begin, point)
        decimals = np.where(has_point, end - point - 1, 0)
        if (decimals > 0).any():
            fraction = _integers(rows, point + 1, end)
            whole = (whole * 10.0**decimals + fraction) / 10.0**decimals
        return np.where(negative, -whole, whole)

    frame = value(frame_parts).astype(np.int64)
    # Video names: runs of equal names are long, so decode each run's first only.
    masked = np.where(in_video, video_rows, 0)
    same = np.zeros(len(read), dtype=bool)
    same[1:] = (masked[1:] == masked[:-1]).all(axis=1)
    run_starts = np.flatnonzero(~same)
    names = [bytes(masked[i][in_video[i]]).decode("ascii") for i in run_starts.tolist()]
    video = np.repeat(np.array(names, dtype=object), np.diff(np.append(run_starts, len(read))))
    return read, {"frame": frame, "x": value(x_parts), "y": value(y_parts), "video": video}
