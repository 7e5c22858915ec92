"""The respondent flow of the report: who started, completed, was excluded by each rule, and was analysed.

Read through the stages' loaders: the analysis stage's meta (``respondent_flow``, written
by :mod:`study.analysis.exclusions`, :func:`study.analysis.files.load_meta`) and the survey
stage's quality table (:func:`study.survey.files.load_quality`)
(how many each careless-responding flag caught, excluded or not).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from study.analysis.exclusions import GroupCount, RespondentFlow
from study.analysis.files import load_meta
from study.report.sections import Section
from study.report.tables import TableWriter
from study.survey.files import load_quality

__all__ = ["add_respondent_flow", "flow_table"]

_RULES = {
    "attention_failed": "failed an attention check",
    "too_fast": "answered a video page too fast",
    "straightlined": "gave one answer to a whole page (straightlining)",
}


def flow_table(flow: RespondentFlow, levels: list[str]) -> pd.DataFrame:
    """The flow as a table: one row per step, a column per between level and the total.

    Examples
    --------
    >>> from study.analysis.exclusions import GroupCount
    >>> flow = RespondentFlow(rules=["too_fast"], started=None,
    ...     completed=GroupCount(3, {"novice": 2, "expert": 1}),
    ...     excluded={"too_fast": GroupCount(1, {"novice": 1, "expert": 0})},
    ...     excluded_total=GroupCount(1, {"novice": 1, "expert": 0}),
    ...     analysed=GroupCount(2, {"novice": 1, "expert": 1}))
    >>> flow_table(flow, ["novice", "expert"])["step"].tolist()
    ['completed', 'excluded: answered a video page too fast', 'excluded in all', 'analysed']
    """

    def row(step: str, counts: GroupCount) -> dict[str, object]:
        return {"step": step, **{level: counts.by_group.get(level, 0) for level in levels}, "total": counts.total}

    rows = []
    if flow.started is not None:
        rows.append(row("started", flow.started))
    rows.append(row("completed", flow.completed))
    for rule in flow.rules:
        rows.append(row(f"excluded: {_RULES.get(rule, rule)}", flow.excluded[rule]))
    if flow.rules:
        rows.append(row("excluded in all", flow.excluded_total))
    rows.append(row("analysed", flow.analysed))
    return pd.DataFrame(rows, columns=["step", *levels, "total"])


def add_respondent_flow(section: Section, survey: Path, analysis: Path, tables: TableWriter) -> None:
    """Add the respondent flow (and the quality flags' counts) to the report's questionnaire section.

    Parameters
    ----------
    section : Section
        The questionnaire respondents' section (:func:`study.report.sections.survey_section`).
    survey, analysis : Path
        The survey and analysis stages' folders.
    tables : TableWriter
        Where the table's CSV goes.
    """
    flow = load_meta(analysis).respondent_flow
    frame = flow_table(flow, list(flow.completed.by_group))
    rules = flow.rules
    note = (
        "Exclusion rules of the analysis plan: " + ", ".join(_RULES.get(r, r) for r in rules) + "."
        if rules
        else "The analysis plan declares no exclusion rules: every complete respondent is analysed."
    )
    section.tables.append(
        tables.add("respondent_flow", frame, "Respondent flow: started, completed, excluded, analysed.", note=note)
    )
    quality = load_quality(survey)
    if quality is not None and "complete" in quality:
        complete = quality[quality["complete"]]
        counts = ", ".join(f"{int(complete[flag].sum())} {text}" for flag, text in _RULES.items() if flag in complete)
        section.paragraphs.append(f"Of {len(complete)} complete respondents, {counts}.")
