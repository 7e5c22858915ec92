"""A run's ``analysis.json`` record (:class:`study.analysis.meta.AnalysisMeta`) from its plan, data and tables.

The stage's summary line reads it too.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from study.analysis.effects import EFFECTS
from study.analysis.exclusions import RespondentFlow
from study.analysis.files import table_file
from study.analysis.meta import AnalysisMeta, BeyondSettings, PlanRecord, PowerSettings
from study.analysis.plan import AnalysisPlan
from study.analysis.responses import dependent_variable_order

# How the survey's export names the origin of each respondent (storage: simulate, web, import).
_SOURCES = {
    "simulate": "simulated",
    "simulated": "simulated",
    "web": "recorded",
    "import": "recorded",
    "recorded": "recorded",
}


def beyond_settings(plan: AnalysisPlan, files: list[str]) -> BeyondSettings:
    """What ``analysis.json`` records of the analyses beyond the paper: their settings and ``files``."""
    tests = plan.tests
    return BeyondSettings(
        effect_sizes_ci=tests.effect_sizes.ci if tests.effect_sizes is not None else None,
        sphericity_correction=tests.sphericity.correction if len(plan.factors.within.levels) > 2 else None,
        pairwise_adjust=tests.pairwise.adjust if tests.pairwise is not None else None,
        art=tests.art is not None,
        crossover=tests.crossover.model_dump() if tests.crossover is not None else None,
        bayes_r=tests.bayes.r if tests.bayes is not None else None,
        assumptions=tests.assumptions.model_dump() if tests.assumptions is not None else None,
        files=files,
    )


def subjects_per_group(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, int]:
    """Subjects per between level, in the plan's order."""
    between = plan.factors.between
    subjects = data.drop_duplicates(plan.subject)[between.name].value_counts()
    return {level: int(subjects.get(level, 0)) for level in between.levels}


def analysis_meta(
    plan: AnalysisPlan,
    plan_path: Path,
    responses: Path,
    data: pd.DataFrame,
    tables: Mapping[str, pd.DataFrame],
    power: PowerSettings | None,
    beyond: BeyondSettings,
    flow: RespondentFlow,
) -> AnalysisMeta:
    """The record of a run: ``plan`` read from ``plan_path`` on ``responses``, ``data`` analysed into ``tables``."""
    anova = tables["anova"]
    counts = subjects_per_group(data, plan)
    names = [*tables, *(("power", "power_summary") if power else ())]
    return AnalysisMeta(
        plan=PlanRecord(plan.name, str(plan_path), plan.description),
        ss_type=plan.tests.mixed_anova.ss_type,
        alpha=plan.alpha,
        responses=str(responses),
        source=response_source(data),
        subjects=counts,
        n_subjects=int(sum(counts.values())),
        dependent_variables=dependent_variable_order(data, plan),
        significant={e: int((anova.loc[anova["effect"] == e, "p_unc"] < plan.alpha).sum()) for e in EFFECTS},
        corrections=list(plan.corrections),
        tables=sorted(table_file(name) for name in names),
        power=power,
        factors={"within": plan.factors.within.model_dump(), "between": plan.factors.between.model_dump()},
        by=plan.dependent_variables.by,
        beyond=beyond,
        respondent_flow=flow,
    )


def summary_line(plan: AnalysisPlan, meta: AnalysisMeta) -> str:
    """The stage's one line: respondents per group, dependent variables, and the effects reaching p < alpha."""
    within, between = plan.factors.within, plan.factors.between
    significant = meta.significant
    group_text = ", ".join(f"{n} {level}" for level, n in meta.subjects.items())
    return (
        f"{meta.n_subjects} respondents ({group_text}), {len(meta.dependent_variables)} "
        f"{plan.dependent_variables.by}s, Type {'III' if meta.ss_type == 3 else 'II'}: p < {plan.alpha:g} for "
        f"{within.name} {significant['within']}, {between.name} {significant['between']}, "
        f"interaction {significant['interaction']}"
    )


def response_source(data: pd.DataFrame) -> str:
    """``simulated``, ``recorded``, ``mixed`` or ``unknown``, from the responses' ``source`` column.

    The survey's export says per respondent whether it was simulated, entered
    in the web app or imported; a table without the column (one written by
    hand) is ``unknown``.

    Examples
    --------
    >>> response_source(pd.DataFrame({"source": ["simulate", "web"]}))
    'mixed'
    """
    if "source" not in data.columns:
        return "unknown"
    values = {_SOURCES.get(v, v) for v in data["source"].astype(str).str.strip() if v}
    if not values:
        return "unknown"
    return values.pop() if len(values) == 1 else "mixed"
