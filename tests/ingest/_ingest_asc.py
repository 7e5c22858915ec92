"""Building blocks of hand-written ASC snippets for the ingest tests."""

from __future__ import annotations

from pathlib import Path

FIXTURES = Path(__file__).parent / "fixtures" / "eyelink"

HEADER = [
    "** CONVERTED FROM P01.EDF using edfapi 4.2.1 Linux",
    "** DATE: Mon Jan  1 09:00:00 2024",
    "**",
    "",
]
MONO_START = [
    "START\t1000 \tLEFT\tSAMPLES\tEVENTS",
    "PRESCALER\t1",
    "VPRESCALER\t1",
    "PUPIL\tAREA",
    "EVENTS\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
    "SAMPLES\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
]


def sample(t: float, x: float | None, y: float | None, pupil: float, status: str = "...") -> str:
    """A monocular sample line as edf2asc writes it (``.`` for a missing position)."""

    def fmt(v: float | None) -> str:
        return "   ." if v is None else f"{v:7.1f}"

    return f"{timestamp(t)}\t{fmt(x)}\t{fmt(y)}\t{pupil:7.1f}\t{status}"


def timestamp(t: float) -> str:
    """A timestamp as edf2asc prints it: whole milliseconds, or one decimal at 2000 Hz."""
    return str(int(t)) if float(t).is_integer() else f"{t:.1f}"
