"""The block and sample layouts: what the START, data-description and END lines say about a block.

A recording block is ``START <time> <eyes> SAMPLES EVENTS``, the data-description lines
(``PRESCALER``, ``VPRESCALER``, ``PUPIL``, ``EVENTS``, ``SAMPLES``), the block's lines, then ``END
<time> SAMPLES EVENTS RES <xr> <yr>``. The ``SAMPLES`` line declares the sample lines' layout (eyes,
velocity, resolution and input columns, remote mode's head target), from which :class:`SampleLayout`
names the columns, in the order the EyeLink 1000 Plus manual (4.9) gives. The tracker's set-up
messages before each ``START`` (``RECCFG``, ``ELCLCFG``) complete the block's row in the blocks table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.ingest.eyelink._grammar import AscFile, keyword_text

DESCRIPTION = ("PRESCALER", "VPRESCALER", "PUPIL", "EVENTS", "SAMPLES")
"""The data-description lines after ``START``."""

# Mounts whose head is free (ELCLCFG; the others are head-stabilised): desktop and arm-mount remote.
_REMOTE_MOUNTS = frozenset({"RTABLER", "RBTABLER", "ARTABLER", "ABRTABLE", "RBTABLE", "RTABLE"})
_EYE_LETTERS = (("LEFT", "L"), ("RIGHT", "R"))


@dataclass(frozen=True)
class Block:
    """What the START, data-description and END lines say about one recording block."""

    index: int
    """The block's number, from 0."""
    start_ms: float
    """``START``'s time."""
    start_line: int
    """``START``'s 0-based line index."""
    eyes: str
    """Named by ``START``: ``L``, ``R`` or ``LR``."""
    has_samples: bool
    has_events: bool
    end_ms: float = np.nan
    """``END``'s time; NaN while the block is open (a truncated block: its last sample's time)."""
    end_line: int = -1
    sample_type: str = ""
    """``GAZE``, ``HREF`` or ``PUPIL``, from the ``SAMPLES`` line."""
    sample_eyes: str = ""
    """The eyes of the sample lines (``SAMPLES``'s, else ``START``'s)."""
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
    """The ``SAMPLES`` line's 0-based index (-1: none)."""
    complete: bool = True
    """False for a block cut off by the end of the file (read with ``allow_truncated``)."""
    has_status: bool = False
    """Whether the sample lines end with a status field (seen on the first)."""
    n_samples: int = 0
    first_sample_line: int = -1
    """The first sample line's 0-based index (-1: none), for the errors."""
    remote: bool = False
    """``SAMPLES ... HTARGET``: the head target's columns after the status."""
    has_target: bool = False
    """Whether the sample lines carry the head target (a remote block's first line says; False for a
    remote block whose lines stop at the status, as EyeLink writes some binocular Remote files)."""
    mount: str = ""
    """The last ``ELCLCFG`` before ``START``."""
    recording_config: str = ""
    """The last ``RECCFG`` before ``START``."""

    @property
    def is_open(self) -> bool:
        """No ``END`` read yet."""
        return bool(np.isnan(self.end_ms))


def _eye_letters(tokens: Sequence[str]) -> str:
    return "".join(letter for word, letter in _EYE_LETTERS if word in tokens)


def start_block(file: AscFile, index: int, tokens: list[str], blocks: Sequence[Block]) -> Block:
    """The block that the ``START`` line ``index`` (split into ``tokens``) opens after ``blocks``."""
    if blocks and blocks[-1].is_open:
        open_line = blocks[-1].start_line + 1
        what = f"START before the END of the block that starts at line {open_line} (truncated block?)"
        raise file.fail(index, what)
    if len(tokens) < 3:
        raise file.fail(index, "START line needs a time and the recorded eyes (LEFT, RIGHT)")
    eyes = _eye_letters(tokens[2:])
    if not eyes:
        raise file.fail(index, "START line names no eye (LEFT, RIGHT)")
    return Block(
        index=len(blocks),
        start_ms=file.number(index, tokens[1], "START time"),
        start_line=index,
        eyes=eyes,
        has_samples="SAMPLES" in tokens[2:],
        has_events="EVENTS" in tokens[2:],
    )


def open_block(file: AscFile, index: int, what: str, blocks: Sequence[Block]) -> Block:
    """The block that line ``index`` (a ``what`` line) lies in: the last, still open."""
    if not blocks or not blocks[-1].is_open:
        raise file.fail(index, f"{what} line outside a recording block (no START before it)")
    return blocks[-1]


def end_block(file: AscFile, index: int, tokens: list[str], block: Block) -> Block:
    """``block`` closed by the ``END`` line ``index``."""
    end_ms = file.number(index, tokens[1], "END time") if len(tokens) > 1 else np.nan
    if np.isnan(end_ms):
        raise file.fail(index, "END line without a time")
    x_resolution, y_resolution = block.end_x_resolution, block.end_y_resolution
    if "RES" in tokens:
        res = tokens[tokens.index("RES") + 1 :]
        if len(res) >= 2:
            x_resolution, y_resolution = file.number(index, res[0], "RES"), file.number(index, res[1], "RES")
    return dataclasses.replace(
        block, end_ms=end_ms, end_line=index, end_x_resolution=x_resolution, end_y_resolution=y_resolution
    )


def describe_block(file: AscFile, index: int, head: str, tokens: list[str], block: Block) -> Block:
    """``block`` with what the data-description line ``index`` (a ``head`` line) declares."""
    if head in ("PRESCALER", "VPRESCALER"):
        if len(tokens) != 2:
            raise file.fail(index, f"{head} line needs one value")
        value = file.number(index, tokens[1], head)
        if head == "PRESCALER":
            return dataclasses.replace(block, prescaler=value)
        return dataclasses.replace(block, vprescaler=value)
    if head == "PUPIL":
        return dataclasses.replace(block, pupil_type=tokens[1] if len(tokens) > 1 else "")
    rest = tokens[1:]
    rate_text = keyword_text(rest, "RATE")
    rate = file.number(index, rate_text, f"{head} RATE") if rate_text else np.nan
    if head == "EVENTS":
        return dataclasses.replace(block, events_rate_hz=rate)
    if np.isnan(rate) or rate <= 0:
        raise file.fail(index, "SAMPLES line needs RATE <Hz>")
    return dataclasses.replace(
        block,
        remote="HTARGET" in rest,
        samples_line=index,
        sample_type=rest[0] if rest and rest[0] in ("GAZE", "HREF", "PUPIL") else "GAZE",
        sample_eyes=_eye_letters(rest) or block.eyes,
        rate_hz=rate,
        tracking=keyword_text(rest, "TRACKING"),
        filter=keyword_text(rest, "FILTER"),
        velocity="VEL" in rest,
        resolution="RES" in rest,
        input="INPUT" in rest,
    )


@dataclass(frozen=True)
class SampleLayout:
    """The columns of a block's sample lines, as its ``SAMPLES`` line declares them."""

    names: tuple[str, ...]
    """The numeric columns, from ``time_ms`` on."""
    status_width: int
    """Characters of the status field: 3 (monocular) or 5 (binocular)."""
    eyes: str
    """``monocular`` or ``binocular``, for the errors."""

    @property
    def columns(self) -> list[str]:
        """:attr:`names` as a list (a tuple would index a table as one key)."""
        return list(self.names)

    @property
    def n_numeric(self) -> int:
        """How many numeric columns a line has."""
        return len(self.names)


def sample_layout(block: Block) -> SampleLayout:
    """The layout of ``block``'s sample lines: its numeric columns in the manual's order, its status width.

    Parameters
    ----------
    block : Block
        With what its ``SAMPLES`` line declares.

    Returns
    -------
    SampleLayout
    """
    unit = "_px" if block.sample_type == "GAZE" else ""
    velocity_unit = "_deg_s" if block.sample_type == "GAZE" else ""
    names = ["time_ms"]
    binocular = len(block.sample_eyes) == 2
    if binocular:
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
    return SampleLayout(tuple(names), 5 if binocular else 3, "binocular" if binocular else "monocular")


def with_set_up(blocks: Sequence[Block], messages: pd.DataFrame) -> list[Block]:
    """The blocks with their last ``RECCFG`` and ``ELCLCFG`` messages before ``START`` (the tracker's set-up).

    Parameters
    ----------
    blocks : sequence of Block
    messages : DataFrame
        Messages that may be set-up lines (``text``, ``line``).

    Returns
    -------
    list of Block
        New blocks; ``blocks`` are left as they are.
    """
    if not len(messages):
        return list(blocks)
    chosen = messages["text"].str.startswith(("RECCFG ", "ELCLCFG "), na=False).to_numpy()
    if not chosen.any():
        return list(blocks)
    texts = messages["text"][chosen].tolist()
    lines = messages["line"].to_numpy()[chosen] - 1

    def last_before(head: str, block: Block, otherwise: str) -> str:
        mine = np.array([text.startswith(head) for text in texts], dtype=bool)
        values = [text[len(head) :].strip() for text, keep in zip(texts, mine, strict=True) if keep]
        before = int(np.searchsorted(lines[mine], block.start_line)) - 1
        return values[before] if before >= 0 else otherwise

    return [
        dataclasses.replace(
            block,
            recording_config=last_before("RECCFG", block, block.recording_config),
            mount=last_before("ELCLCFG", block, block.mount),
        )
        for block in blocks
    ]


def blocks_table(blocks: Sequence[Block]) -> pd.DataFrame:
    """The recording's blocks table, a row per block."""
    rows = []
    for b in blocks:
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
                "has_target": b.has_target,
                "mount": b.mount,
                "recording_config": b.recording_config,
            }
        )
    # (Column by column: pandas makes a table of a list of dicts through an object matrix, slower on the few rows.)
    return pd.DataFrame({name: [row[name] for row in rows] for name in rows[0]}) if rows else pd.DataFrame(rows)
