"""Data quality of the respondents: attention checks, page times, straightlining (``quality.csv``).

The store keeps, per respondent, the seconds spent on each page (from the
previous submission to this one), the seconds of each video the browser
played, and the answers to the questionnaire's attention checks. The survey
stage turns them into one row per respondent with three flags:

- ``attention_failed``: an attention check answered otherwise than instructed;
- ``too_fast``: a video page submitted in less than
  ``survey.quality.min_seconds_per_statement`` seconds per statement (the page
  time includes watching the video, so this is very fast indeed);
- ``straightlined``: on some video page, the longest run of identical answers
  in the order shown reaches ``survey.quality.straightline_run`` (0: every
  statement of the page got the same answer).

The analysis plan's ``exclusions`` name the flags to exclude by
(:mod:`study.analysis.exclusions`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import groupby
from typing import Any

import pandas as pd

from study.survey.config import QualityConfig
from study.survey.instrument import Questionnaire

__all__ = ["FLAGS", "failed_checks", "longest_run", "quality_table"]

FLAGS = ("attention_failed", "too_fast", "straightlined")
"""The careless-responding flags of ``quality.csv``, as the analysis plan's ``exclusions`` name them."""


def failed_checks(questionnaire: Questionnaire, quality: Mapping[str, Any] | None) -> list[str]:
    """The attention checks a respondent answered otherwise than instructed.

    Only the checks answered count: a respondent imported from a form tool
    that did not show them has none, and fails none.
    """
    answers = (quality or {}).get("checks", {})
    return [
        check.id
        for check in questionnaire.attention_checks
        if check.id in answers and answers[check.id] != check.expect
    ]


def longest_run(scores: Sequence[int]) -> int:
    """The longest run of identical consecutive answers (the longstring index).

    Examples
    --------
    >>> longest_run([3, 3, 4, 4, 4, 2])
    3
    >>> longest_run([])
    0
    """
    return max((len(list(run)) for _, run in groupby(scores)), default=0)


def quality_table(
    respondents: Sequence[Any], answers: pd.DataFrame, questionnaire: Questionnaire, config: QualityConfig
) -> pd.DataFrame:
    """One row per respondent: page seconds, seconds watched, checks failed and the flags.

    Respondents who did not complete are rows too (``complete`` False), so
    that the report's respondent flow can count who started; their flags
    concern the pages they submitted.

    Parameters
    ----------
    respondents : sequence of Respondent
        The respondents (with their quality records).
    answers : pandas.DataFrame
        The long table (:meth:`~study.survey.storage.SurveyStore.long_table`), for straightlining.
    questionnaire : Questionnaire
        The attention checks.
    config : QualityConfig
        The thresholds.

    Returns
    -------
    pandas.DataFrame
        Columns ``respondent, knowledge, source, complete, seconds_total``, per video
        position ``p`` ``seconds_video<p>, watched_video<p>, longest_run_video<p>``,
        then ``checks_failed`` (ids, space-separated) and the flags of :data:`FLAGS`.
    """
    runs: dict[tuple[str, int], int] = {}
    counts: dict[tuple[str, int], int] = {}
    if not answers.empty:
        ordered = answers.sort_values(["respondent", "video_position", "statement_position"])
        for (code, position), page in ordered.groupby(["respondent", "video_position"], sort=False):
            runs[(code, int(position))] = longest_run(page["score"].astype(int).tolist())
            counts[(code, int(position))] = len(page)
    records = []
    for r in respondents:
        quality = r.quality or {}
        seconds = quality.get("seconds", {})
        watched = quality.get("watched", {})
        positions = range(1, len(r.conditions or ()) + 1)
        record: dict[str, Any] = {
            "respondent": r.code,
            "knowledge": r.knowledge,
            "source": r.source,
            "complete": r.complete,
            "seconds_total": round(sum(seconds.values()), 1) if seconds else None,
        }
        too_fast = straight = False
        for p in positions:
            page_seconds = seconds.get(f"video{p}")
            run, count = runs.get((r.code, p), 0), counts.get((r.code, p), 0)
            record[f"seconds_video{p}"] = page_seconds
            record[f"watched_video{p}"] = watched.get(str(p))
            record[f"longest_run_video{p}"] = run
            if page_seconds is not None and page_seconds < config.min_seconds_per_statement * count:
                too_fast = True
            if count and run >= (config.straightline_run or count):
                straight = True
        failed = failed_checks(questionnaire, quality)
        record |= {
            "checks_failed": " ".join(failed),
            "attention_failed": bool(failed),
            "too_fast": too_fast,
            "straightlined": straight,
        }
        records.append(record)
    columns = ["respondent", "knowledge", "source", "complete", "seconds_total"]
    width = max((len(r.conditions or ()) for r in respondents), default=0)
    for p in range(1, width + 1):
        columns += [f"seconds_video{p}", f"watched_video{p}", f"longest_run_video{p}"]
    columns += ["checks_failed", *FLAGS]
    return pd.DataFrame.from_records(records, columns=columns)
