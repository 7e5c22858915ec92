"""Sample lines of fixed layout parsed on the raw bytes, eight bytes at a time.

edf2asc pads every sample column to a fixed width (``%7.1f`` and the like), so
the lines of one recording come in a handful of layouts: the same length, the
tabs at the same places, the decimal point at the same place in each column
(``2000000\\t 1501.1\\t  -37.3\\t  896.2\\t...``; a missing position is a
shorter ``   .``). For the lines of one layout each column is then a run of
bytes at a fixed offset from the line start, and it is read for all lines at
once as one little-endian 64-bit word per line, decoded with a few
whole-array integer operations ("SIMD within a register"): mark the bytes
that are digits, check the column's shape (spaces, an optional minus, digits,
the point, digits), and fold eight decimal digits into one integer in three
multiply-shift-mask steps. The value is that integer divided by a power of
ten, which rounds correctly, as ``float()`` of the text does.

A line that does not fit its layout exactly (another width, a stray byte, a
number too wide for a word) is left to the caller's general reader, which also
finds and reports the malformed ones; nothing is accepted here that the
general reader would read differently.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import numpy as np

_ONES = 0x0101010101010101
_HIGH = 0x8080808080808080
_NUMBER = re.compile(rb"( *-?)(\d+)(?:\.(\d+))?")
_MISSING = re.compile(rb" *\.")
# The largest integer part a word holds (sign and padding included) and the most digits kept exact in a float64.
_WORD = 8
_MAX_DIGITS = 15


def _lanes(n: int) -> int:
    """A mask of the top ``n`` bytes of a little-endian word (the last ``n`` characters of 8)."""
    return 0 if n == 0 else ((1 << (8 * n)) - 1) << (8 * (_WORD - n))


def _byte(value: int, lane: int) -> int:
    return value << (8 * lane)


@dataclass(frozen=True)
class _Column:
    """One numeric column of a layout: where it ends in the line and how it is written."""

    end: int  # offset of the byte after the column, from the line start
    width: int
    missing: bool  # the layout has "   ." (NaN) here
    int_width: int = 0  # characters before the point (padding and sign included)
    decimals: int = 0
    tab_before: bool = False  # a tab precedes the column (every column but the first)
    # The first column (the time) when its integer part is digits only: a sample line starts with a
    # digit, so a space or a sign in it would make the line malformed anyway; it is checked as digits.
    digits_only: bool = False


@dataclass(frozen=True)
class Layout:
    """Column positions shared by the sample lines of one length (taken from one of them)."""

    length: int
    columns: tuple[_Column, ...]
    status_width: int  # 0 without a status column

    @functools.cached_property
    def margin(self) -> int:
        """How many bytes before the line its words reach (a short first column's word starts in the
        line before; those bytes are masked off): a line must start at least this far into the file."""
        first = min([c.end - _WORD for c in self.columns]
                    + [c.end - c.width - _WORD for c in self.columns if c.tab_before and c.width >= _WORD]
                    + [c.end - c.decimals - 1 - _WORD for c in self.columns if c.width > _WORD])
        return max(0, -first)

    @classmethod
    def of_line(cls, line: bytes, n_numeric: int, status_width: int) -> Layout | None:
        """The layout of ``line`` (without its newline), or None if it cannot be read word by word."""
        fields = line.split(b"\t")
        if len(fields) != n_numeric + (status_width > 0):
            return None
        if status_width and len(fields[-1]) != status_width:
            return None
        columns, offset = [], 0
        for k, text in enumerate(fields[:n_numeric]):
            end = offset + len(text)
            if _MISSING.fullmatch(text):
                if len(text) > _WORD - (k > 0):
                    return None
                columns.append(_Column(end, len(text), True, tab_before=k > 0))
            else:
                found = _NUMBER.fullmatch(text)
                if found is None:
                    return None
                int_width = len(found[1]) + len(found[2])
                decimals = len(found[3]) if found[3] is not None else 0
                if int_width > _WORD or decimals >= _WORD or len(found[2]) + decimals > _MAX_DIGITS:
                    return None
                columns.append(_Column(end, len(text), False, int_width, decimals, tab_before=k > 0,
                                       digits_only=k == 0 and not found[1]))
            offset = end + 1
        return cls(len(line), tuple(columns), status_width)


def words(raw: bytes) -> np.ndarray:
    """Every 8-byte little-endian word of ``raw``, one starting at each byte (a view, no copy)."""
    if len(raw) < _WORD:
        return np.empty(0, dtype="<u8")
    return np.ndarray(shape=(len(raw) - _WORD + 1,), dtype="<u8", buffer=raw, strides=(1,))


def records(data: np.ndarray, width: int) -> np.ndarray:
    """Every ``width`` bytes of ``data`` as one item, one starting at each byte (a view, no copy).

    Indexing it with line starts copies the lines' bytes in one go; viewed as bytes, the result is a
    matrix with a row per line (faster than indexing a sliding-window view, whose rows numpy copies one
    by one through a buffered iterator).
    """
    if len(data) < width:
        return np.empty(0, dtype=f"V{width}")
    return np.ndarray(shape=(len(data) - width + 1,), dtype=f"V{width}", buffer=data, strides=(1,))


def status_codes(all_words: np.ndarray, line_ends: np.ndarray, width: int) -> np.ndarray:
    """The last ``width`` bytes of each line as one integer (first byte lowest), for grouping."""
    word = all_words[line_ends - _WORD]
    word >>= np.uint64(8 * (_WORD - width))
    return word


def read_layout(buf: np.ndarray, line_starts: np.ndarray, line_lengths: np.ndarray,
                layout: Layout) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Decode the numeric columns and the status of the lines that fit ``layout``.

    Parameters
    ----------
    buf : ndarray of uint8
        The file.
    line_starts, line_lengths : ndarray of int64
        Where the lines start and how long they are (without the newline); lines of another
        length are not read.
    layout : Layout

    Returns
    -------
    columns : ndarray of float64, shape (columns, lines)
        One row per numeric column (NaN for a missing one).
    status : ndarray of uint64 or None
        The status bytes as by :func:`status_codes`; None without a status column.
    ok : ndarray of bool
        Lines that fit the layout exactly; the values of the others are meaningless.
    """
    n = len(line_starts)
    columns = np.empty((len(layout.columns), n))
    status = np.empty(n, dtype=np.uint64) if layout.status_width else None
    ok = np.empty(n, dtype=bool)
    # Neighbouring columns written alike (x, y, pupil) are decoded together, as the rows of one array.
    groups = []
    for k, column in enumerate(layout.columns):
        if groups and groups[-1][1] == k and _same_format(layout.columns[groups[-1][0]], column):
            groups[-1][1] = k + 1
        else:
            groups.append([k, k + 1])
    for lo, hi in groups:
        if layout.columns[lo].missing:
            columns[lo:hi] = np.nan
    # In chunks whose dozen scratch arrays stay in the processor's cache, reused by every group and
    # chunk (a fresh array of the whole length would cost its page faults each time).
    work = _Work(max(hi - lo for lo, hi in groups), min(n, _CHUNK))
    margin = layout.margin
    pitch = margin + layout.length
    windows = records(buf, pitch)
    views: dict[int, dict[object, _Work]] = {}
    for lo in range(0, n, _CHUNK):
        hi = min(lo + _CHUNK, n)
        m = hi - lo
        if m not in views:
            views[m] = {(start, stop): work.view(stop - start, m) for start, stop in groups}
            views[m]["status"] = work.view(1, m, flat=True)
        first = line_starts[lo:hi] - margin
        fault = work.fault[:m]
        np.bitwise_xor(line_lengths[lo:hi], layout.length, out=fault.view(np.int64))  # another length: a fault
        # Lines too near either end of the file for a whole row are read elsewhere.
        reach = (first < 0) | (first > len(buf) - pitch)
        if reach.any():
            fault[reach] = 1
            first = np.clip(first, 0, max(len(buf) - pitch, 0))
        rows = windows[first].view(np.uint8).reshape(m, pitch)  # the lines' bytes, one row each
        for start, stop in groups:
            group = views[m][start, stop]
            _read_columns(rows, margin, layout.columns[start:stop], columns[start:stop, lo:hi], group)
            fault |= group.fault[0] if stop - start == 1 else np.bitwise_or.reduce(group.fault, axis=0)
        if status is not None:
            flat = views[m]["status"]
            word = _word(rows, margin + layout.length - _WORD, flat.word)
            np.right_shift(word, np.uint64(8 * (_WORD - layout.status_width)), out=status[lo:hi])
            _status_fault(word, layout.status_width, fault, flat)
        np.equal(fault, 0, out=ok[lo:hi])
    return columns, status, ok


# Lines per chunk: its scratch arrays (about a dozen of 8 bytes a line) stay in a 1-2 MiB cache.
_CHUNK = 32768


def _same_format(a: _Column, b: _Column) -> bool:
    return ((a.width, a.missing, a.int_width, a.decimals, a.tab_before, a.digits_only)
            == (b.width, b.missing, b.int_width, b.decimals, b.tab_before, b.digits_only))


class _Work:
    """Scratch arrays for up to ``k`` columns of ``n`` lines, or views of their corner."""

    def __init__(self, k: int, n: int, arrays: dict[str, np.ndarray] | None = None) -> None:
        if arrays is None:
            arrays = {name: np.empty((k, n), dtype=np.uint64) for name in ("word", "a", "b", "c", "d")}
            arrays["negative"] = np.empty((k, n), dtype=bool)
            arrays["group_fault"] = np.empty((k, n), dtype=np.uint64)
            arrays["fault"] = np.empty(n, dtype=np.uint64)
        self.arrays = arrays
        for name, array in arrays.items():
            setattr(self, name, array)

    def view(self, k: int, n: int, flat: bool = False) -> _Work:
        """The first ``k`` rows and ``n`` columns of each array (``flat``: the first row, one-dimensional)."""
        views = {name: (array[:n] if array.ndim == 1 else array[0, :n] if flat else array[:k, :n])
                 for name, array in self.arrays.items() if name != "fault"}
        views["fault"] = views.pop("group_fault")
        return _Work(k, n, views)


def _word(rows: np.ndarray, offset: int, out: np.ndarray) -> np.ndarray:
    """The 8 bytes at ``offset`` of each row, as one little-endian word each."""
    view = np.ndarray((rows.shape[0],), dtype="<u8", buffer=rows, offset=offset, strides=(rows.shape[1],))
    np.copyto(out, view)
    return out


def _words(rows: np.ndarray, offsets: list[int], out: np.ndarray) -> np.ndarray:
    """:func:`_word` at several offsets, one row of ``out`` each."""
    for k, offset in enumerate(offsets):
        _word(rows, offset, out[k])
    return out


def _read_columns(rows: np.ndarray, margin: int, columns: tuple[_Column, ...], out: np.ndarray, work: _Work) -> None:
    """Columns written alike, decoded into the rows of ``out``; ``work.fault`` nonzero for lines that do not fit."""
    u = np.uint64
    column = columns[0]
    fault = work.fault
    word = _words(rows, [margin + c.end - _WORD for c in columns], work.word)  # the 8 bytes that end each column
    if column.missing:
        width = column.width + column.tab_before
        expected = (_byte(0x09, _WORD - width) if column.tab_before else 0) | sum(
            _byte(0x20, lane) for lane in range(_WORD - column.width, _WORD - 1)) | _byte(0x2E, _WORD - 1)
        word &= u(_lanes(width))
        np.bitwise_xor(word, u(expected), out=fault)
        return
    decimals = column.decimals
    fraction_width = decimals + (decimals > 0)  # the point and the digits after it
    a = work.a
    # Fixed bytes of the word: the point, and the tab before the column when it lies in the word.
    fixed_mask, fixed = 0, 0
    if decimals:
        fixed_mask |= _byte(0xFF, _WORD - 1 - decimals)
        fixed |= _byte(0x2E, _WORD - 1 - decimals)
    tab_in_word = column.tab_before and column.width < _WORD
    if tab_in_word:
        fixed_mask |= _byte(0xFF, _WORD - 1 - column.width)
        fixed |= _byte(0x09, _WORD - 1 - column.width)
    if fixed_mask:  # (the first fault found: written, not added)
        np.bitwise_and(word, u(fixed_mask), out=fault)
        fault ^= u(fixed)
    else:
        fault.fill(0)
    if column.tab_before and not tab_in_word:  # a wide column: its tab is read on its own
        tab = _words(rows, [margin + c.end - c.width - _WORD for c in columns], a)
        tab >>= u(56)
        tab ^= u(0x09)
        fault |= tab

    # The digits after the point, into work.c (first digit in the lowest byte).
    fraction = work.c
    if decimals:
        np.right_shift(word, u(8 * (_WORD - decimals)), out=fraction)
        fraction ^= u(0x30 * (_ONES >> (8 * (_WORD - decimals))))
        if decimals == 1:
            np.add(fraction, u(256 - 10), out=a)  # bit 8 set for a byte that is not a digit
            a &= u(0x100)
            fault |= a
        else:
            high = u(_HIGH >> (8 * (_WORD - decimals)))
            np.bitwise_or(fraction, high, out=a)
            a -= u(0x0A * (_ONES >> (8 * (_WORD - decimals))))
            a |= fraction
            a &= high
            fault |= a
            fraction <<= u(8 * (_WORD - decimals))  # leading zero digits do not change the number
            _fold_digits(fraction)

    # The integer part: padding, an optional minus and digits, right-aligned in a word.
    if column.width > _WORD:
        x = _words(rows, [margin + c.end - fraction_width - _WORD for c in columns], word)
    else:
        x = word
        if fraction_width:
            x <<= u(8 * fraction_width)
    if column.digits_only:
        _digits_part(x, column.int_width, fault, work)
    else:
        _integer_part(x, column.int_width, fault, work)
    if decimals:
        x *= u(10**decimals)
        x += fraction
    # To float64 by the exponent trick (exact below 2**52, and vectorised, unlike a cast from uint64).
    x |= u(0x4330000000000000)
    np.subtract(x.view(np.float64), 2.0**52, out=out)
    if not column.digits_only:
        np.negative(out, out=out, where=work.negative)
    if decimals:
        out /= 10.0**decimals  # an exact integer over a power of ten: rounded as float() rounds the text


def _digits_part(x: np.ndarray, width: int, fault: np.ndarray, work: _Work) -> None:
    """The number in the top ``width`` bytes of each word, all digits, in place."""
    u = np.uint64
    lanes = _lanes(width)
    x &= u(lanes)
    x ^= u(0x30 * _ONES & lanes)  # bytes outside the field are 0: leading zeros
    not_digit = work.a
    np.bitwise_or(x, u(_HIGH), out=not_digit)
    not_digit -= u(0x0A * _ONES)
    not_digit |= x
    not_digit &= u(_HIGH & lanes)
    fault |= not_digit
    _fold_digits(x)


def _integer_part(x: np.ndarray, width: int, fault: np.ndarray, work: _Work) -> None:
    """The number in the top ``width`` bytes of each word (`` *-?\\d+``), in place; its sign in work.negative."""
    u = np.uint64
    not_digit, b, top = work.a, work.b, work.d
    # Bytes outside the field become spaces; then digits map to 0..9, a space to 0x10, a minus to 0x1D.
    x &= u(_lanes(width))
    x ^= u((0x20 * _ONES) & ~_lanes(width) ^ (0x30 * _ONES))
    # A byte is not a digit when it is 10 or more (or has its high bit): its 0x80 bit survives the subtraction.
    np.bitwise_or(x, u(_HIGH), out=not_digit)
    not_digit -= u(0x0A * _ONES)
    not_digit |= x
    not_digit &= u(_HIGH)
    not_digit >>= u(7)
    not_digit *= u(0xFF)  # 0xFF on each byte that is not a digit
    # Those must be a prefix of the word (padding then sign) leaving at least the last byte a digit:
    # the mask plus one is then a power of two, at most 2**56.
    np.add(not_digit, u(1), out=b)
    b &= not_digit
    fault |= b
    np.right_shift(not_digit, u(56), out=b)
    fault |= b
    # In the prefix, spaces but for an optional minus in its last byte.
    np.bitwise_xor(x, u(0x10 * _ONES), out=b)
    b &= not_digit  # 0 for a space, 0x0D for a minus
    np.not_equal(b, u(0), out=work.negative)
    np.right_shift(not_digit, u(8), out=top)
    top ^= not_digit  # 0xFF on the last byte of the prefix
    top &= u(0x0D * _ONES)  # ...and a minus there
    top ^= b
    np.minimum(b, top, out=b)  # nonzero unless no sign or the one expected
    fault |= b
    np.invert(not_digit, out=not_digit)
    x &= not_digit
    _fold_digits(x)


def _fold_digits(x: np.ndarray) -> None:
    """Eight decimal digits (0..9 per byte, first in the lowest) into their integer, in place.

    Each step multiplies every group by its neighbour's weight and adds it in one product
    (``x * (1 + 10 << 8)`` puts ``10 * d0 + d1`` in the second byte), then keeps every other group.
    """
    u = np.uint64
    x *= u(1 + (10 << 8))
    x >>= u(8)
    x &= u(0x00FF00FF00FF00FF)
    x *= u(1 + (100 << 16))
    x >>= u(16)
    x &= u(0x0000FFFF0000FFFF)
    x *= u(1 + (10000 << 32))
    x >>= u(32)


def _status_fault(word: np.ndarray, width: int, fault: np.ndarray, work: _Work) -> None:
    """Mark lines whose word does not end with a tab and ``width`` status bytes none of which is a tab."""
    u = np.uint64
    word ^= u(0x09 * _ONES)  # a zero byte where the word has a tab
    lanes = _lanes(width)
    a = work.a
    # A zero byte among the status bytes: the classic "has zero byte" test, on those bytes only.
    np.bitwise_and(word, u(lanes), out=a)
    a -= u(_ONES & lanes)
    np.invert(word, out=work.b)
    a &= work.b
    a &= u(_HIGH & lanes)
    fault |= a
    word >>= u(8 * (_WORD - 1 - width))
    word &= u(0xFF)
    fault |= word
