"""Respondent simulators for the power analysis, at the effects observed in the data."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from study.analysis.plan import AnalysisPlan
from study.analysis.power import Simulator
from study.analysis.responses import complete_cases


def bootstrap_simulator(data: pd.DataFrame, plan: AnalysisPlan) -> Simulator:
    """Simulate studies by drawing whole respondents, with replacement, within their group.

    Each simulated subject is a copy of one observed subject's complete set
    of scores (every dependent variable under both within levels), so the
    effects, the score distributions and the correlation between a subject's
    scores are the observed ones.

    Parameters
    ----------
    data : DataFrame
        Long-format responses.
    plan : AnalysisPlan

    Returns
    -------
    callable
        ``simulate(counts, rng) -> DataFrame``.
    """
    by = plan.dependent_variables.by
    between = plan.factors.between
    complete = complete_cases(data, plan)
    items = complete[by].nunique()
    per_subject = complete.groupby(plan.subject)[by].transform("nunique")
    complete = complete[per_subject == items]
    columns = [plan.subject, between.name, plan.factors.within.name, by, plan.dependent_variables.column]
    complete = complete[columns].sort_values([plan.subject, plan.factors.within.name, by], kind="stable")
    rows_per_subject = 2 * items
    pools = {}
    for level, rows in complete.groupby(between.name):
        # One block of rows per subject: drawing a subject is drawing a block.
        pools[level] = rows.drop(columns=plan.subject).to_numpy(dtype=object).reshape(-1, rows_per_subject, len(columns) - 1)
    value_columns = columns[1:]

    def simulate(counts: Mapping[str, int], rng: np.random.Generator) -> pd.DataFrame:
        blocks, names = [], []
        for level, count in counts.items():
            pool = pools[level]
            drawn = rng.integers(0, len(pool), size=count)
            blocks.append(pool[drawn].reshape(-1, len(value_columns)))
            names.append(np.repeat([f"{level}-{k}" for k in range(count)], rows_per_subject))
        table = pd.DataFrame(np.concatenate(blocks), columns=value_columns)
        table.insert(0, plan.subject, np.concatenate(names))
        table[plan.dependent_variables.column] = table[plan.dependent_variables.column].astype(float)
        return table

    return simulate


def observed_simulator(data: pd.DataFrame, plan: AnalysisPlan) -> tuple[Simulator, str]:
    """The simulator the power analysis uses, and a sentence saying what it does."""
    return bootstrap_simulator(data, plan), "respondents resampled with replacement within their group"
