"""Every table of an analysis plan except power, from long-format responses."""

from __future__ import annotations

import pandas as pd

from study.analysis.extras import correct_pvalues, nonparametric_tests, reliability, subscale_scores
from study.analysis.plan import AnalysisPlan
from study.analysis.tables import anova_by, describe_cells, table2


def analyse(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, pd.DataFrame]:
    """Every table of a plan except power, from long-format responses.

    Parameters
    ----------
    data : DataFrame
        Responses as :func:`read_responses` returns them.
    plan : AnalysisPlan

    Returns
    -------
    dict of str to DataFrame
        ``anova``, ``cells``, ``table2``, one table per correction method (by
        the method's name), and where the plan asks for them
        ``nonparametric``, ``subscale_scores``, ``subscale_cells``,
        ``subscale_anova`` and ``reliability``.
    """
    tables: dict[str, pd.DataFrame] = {}
    tables["anova"] = anova_by(data, plan)
    tables["cells"] = describe_cells(data, plan)
    tables["table2"] = table2(tables["cells"], tables["anova"], plan)
    for method in plan.corrections:
        tables[method] = correct_pvalues(tables["anova"], plan, method)
    if plan.tests.nonparametric is not None:
        tables["nonparametric"] = nonparametric_tests(data, plan)
    if plan.tests.reliability is not None:
        scores = subscale_scores(data, plan)
        tables["subscale_scores"] = scores
        # The subscales are dependent variables of their own: the same cells and ANOVA.
        sub_plan = _subscale_plan(plan)
        by = plan.dependent_variables.by
        scores = scores.rename(columns={"subscale": by})
        tables["subscale_cells"] = describe_cells(scores, sub_plan).rename(columns={by: "subscale"})
        tables["subscale_anova"] = anova_by(scores, sub_plan).rename(columns={by: "subscale"})
        tables["reliability"] = reliability(data, plan)
    return tables


def _subscale_plan(plan: AnalysisPlan) -> AnalysisPlan:
    dv = plan.dependent_variables.model_copy(
        update={"include": list(plan.tests.reliability.subscales), "label": "Subscale"}
    )
    tests = plan.tests.model_copy(update={"reliability": None})
    return plan.model_copy(update={"dependent_variables": dv, "tests": tests})
