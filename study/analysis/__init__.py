"""The statistics of the questionnaire (paper section 4.4, Table 2), and the extras a reviewer asks for.

Stage function :func:`run` reads the survey stage's ``responses.csv``, runs the
analysis plan the protocol names and writes its tables as CSV:

``anova.csv``
    The two-way mixed ANOVA per statement (:data:`ANOVA_COLUMNS`).
``cells.csv``
    Mean, SD and n per statement x within level x between level.
``table2.csv``, ``table2.html``
    The paper's Table 2 layout.
``<method>.csv`` (``holm.csv``)
    Each correction the plan names, across the statements, per effect.
``nonparametric.csv``
    Wilcoxon signed-rank (within) and Mann-Whitney U (between) per statement.
``subscale_scores.csv``, ``subscale_cells.csv``, ``subscale_anova.csv``, ``reliability.csv``
    Subscale scores, their cell means, their ANOVA, and Cronbach's alpha with its CI.
``power.csv``, ``power_summary.csv``
    Simulated power per sample size, and the sample size reaching the target.
``analysis.json``
    What was run: the plan, the sums-of-squares type, the subjects per group,
    whether the responses were simulated or recorded, and which files hold what.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from study.analysis.anova import ANOVA_COLUMNS, anova_arrays, mixed_anova
from study.analysis.config import PAPER_PLAN, AnalysisConfig
from study.analysis.extras import (
    correct_pvalues,
    nonparametric_tests,
    reliability,
    subscale_scores,
)
from study.analysis.plan import AnalysisPlan, load_plan
from study.analysis.power import (
    SimulatedScores,
    required_sizes,
    responses_to_arrays,
    simulate_power,
    split_sizes,
)
from study.analysis.responses import (
    complete_cases,
    dependent_variable_order,
    natural_key,
    read_responses,
)
from study.analysis.simulator import (
    bootstrap_simulator,
    respondent_share,
    survey_simulator,
)
from study.analysis.tables import (
    anova_by,
    describe_cells,
    format_p,
    table2,
    table2_html,
)

__all__ = [
    "ANOVA_COLUMNS",
    "PAPER_PLAN",
    "AnalysisConfig",
    "AnalysisPlan",
    "SimulatedScores",
    "analyse",
    "anova_arrays",
    "anova_by",
    "bootstrap_simulator",
    "complete_cases",
    "correct_pvalues",
    "dependent_variable_order",
    "describe_cells",
    "format_p",
    "load_plan",
    "mixed_anova",
    "natural_key",
    "nonparametric_tests",
    "read_responses",
    "reliability",
    "required_sizes",
    "respondent_share",
    "responses_to_arrays",
    "run",
    "simulate_power",
    "split_sizes",
    "subscale_scores",
    "survey_simulator",
    "table2",
    "table2_html",
]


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
        scores = scores.rename(columns={"subscale": plan.dependent_variables.by})
        tables["subscale_cells"] = describe_cells(scores, sub_plan).rename(columns={plan.dependent_variables.by: "subscale"})
        tables["subscale_anova"] = anova_by(scores, sub_plan).rename(columns={plan.dependent_variables.by: "subscale"})
        tables["reliability"] = reliability(data, plan)
    return tables


def _subscale_plan(plan: AnalysisPlan) -> AnalysisPlan:
    dv = plan.dependent_variables.model_copy(
        update={"include": list(plan.tests.reliability.subscales), "label": "Subscale"}
    )
    return plan.model_copy(update={"dependent_variables": dv, "tests": plan.tests.model_copy(update={"reliability": None})})


def run(config: AnalysisConfig, ctx: Any) -> str:
    """The analysis stage: the plan's tables from the survey's responses.

    Parameters
    ----------
    config : AnalysisConfig
        The protocol's ``analysis`` section.
    ctx : study.runner.StageContext
        ``ctx.inputs["survey"]`` holds ``responses.csv``; tables go to ``ctx.output``.

    Returns
    -------
    str
        One summary line: respondents per group, statements, and how many
        p-values fell below alpha per effect.
    """
    from study.analysis._stage import run_stage

    return run_stage(config, ctx)
