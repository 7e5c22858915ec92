"""The files the survey stage publishes, and their loaders.

The stage writes one printable form per planned respondent and their
``manifest.csv``, the response database and its long export. The analysis
stage reads the export through :func:`responses_file`, the report through
:func:`load_responses`; nothing else spells these names.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from study.context import Published
from study.errors import DataError

__all__ = [
    "FORMS",
    "MANIFEST",
    "PUBLISHES",
    "QUALITY",
    "RESPONSES",
    "RESPONSES_DB",
    "load_quality",
    "load_responses",
    "quality_file",
    "responses_file",
]

FORMS = "forms"
MANIFEST = "manifest.csv"
RESPONSES_DB = "responses.sqlite"
RESPONSES = "responses.csv"
QUALITY = "quality.csv"

ANSWER_KEYS = ("respondent", "source", "knowledge")
"""The leading columns of responses.csv; the questionnaire's other demographics follow them."""
ANSWER_COLUMNS = (
    "sequence",
    "video_position",
    "video",
    "model",
    "statement",
    "subscale",
    "statement_position",
    "score",
    "score_coded",
)
"""The columns of responses.csv after the demographics, before the three timestamps."""
ANSWER_TIMES = ("started_at", "answered_at", "submitted_at")

PUBLISHES = (
    Published(f"{FORMS}/<code>.html", "one printable form per planned respondent (videos by position only)"),
    Published(
        MANIFEST,
        "per respondent code: planned group, sequence, each video position's model, blinded file and statement order",
    ),
    Published(
        RESPONSES_DB,
        "the response database (SQLite): respondents, assignments, answers, the video pages' playback events",
    ),
    Published(
        RESPONSES,
        "one row per answer: respondent, knowledge, sequence, model, video_position, "
        "statement, statement_position, score, timestamps",
    ),
    Published(
        QUALITY,
        "one row per respondent (complete or not): seconds per video page and watched, longest run of equal "
        "answers, failed attention checks, and the flags attention_failed, too_fast, straightlined",
    ),
)


def responses_file(folder: Path) -> Path:
    """The long response table (``responses.csv``) in the survey stage's folder, whether or not it exists."""
    return Path(folder) / RESPONSES


def load_responses(folder: Path) -> pd.DataFrame:
    """The survey stage's long response table, every column as text (an empty cell stays ``""``).

    Parameters
    ----------
    folder : Path
        The survey stage's folder.

    Returns
    -------
    pandas.DataFrame
        One row per answer (columns as :data:`PUBLISHES` describes them).

    Raises
    ------
    DataError
        If the folder has no ``responses.csv``.
    """
    path = responses_file(folder)
    if not path.is_file():
        raise DataError(f"{path}: not found; rerun the survey stage")
    return pd.read_csv(path, dtype=str, keep_default_na=False)


def quality_file(folder: Path) -> Path:
    """The quality table (``quality.csv``) in the survey stage's folder, whether or not it exists."""
    return Path(folder) / QUALITY


def load_quality(folder: Path) -> pd.DataFrame | None:
    """The survey stage's quality table (flags as booleans), or None from a stage run before it existed."""
    path = quality_file(folder)
    if not path.is_file():
        return None
    table = pd.read_csv(path, dtype={"respondent": str, "checks_failed": str}, keep_default_na=False)
    for flag in ("complete", "attention_failed", "too_fast", "straightlined"):
        if flag in table:
            table[flag] = table[flag].astype(str).str.lower() == "true"
    return table
