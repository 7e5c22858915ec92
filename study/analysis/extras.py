"""Analyses beyond the paper: corrections, rank-based checks, subscales and reliability.

The paper reports uncorrected p-values of ten ANOVAs (Table 2). These add
what a reviewer asks for next, and the report labels them as going beyond
the paper.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pingouin as pg
from statsmodels.stats.multitest import multipletests

from study.analysis.plan import AnalysisPlan
from study.analysis.responses import complete_cases, dependent_variable_order
from study.errors import DataError

NONPARAMETRIC_COLUMNS = ("source", "effect", "test", "statistic", "p_unc", "rbc", "cles", "n")
"""Columns of :func:`nonparametric_tests` after the dependent-variable column.

``test``: ``wilcoxon`` (signed-rank, the within factor, paired scores) or
``mann_whitney`` (U, the between factor, on each subject's mean over the
within levels); ``statistic``: W or U; ``rbc``: rank-biserial correlation,
positive when the second level (plan order) scores higher; ``cles``: common
language effect size; ``n``: subjects.
"""

RELIABILITY_COLUMNS = ("subscale", "within", "items", "n_items", "n", "alpha", "ci_low", "ci_high", "ci")
"""Columns of :func:`reliability`: Cronbach's alpha of each subscale under each
within level (``items``: the dependent variables, comma-separated; ``n``:
subjects who rated every item; ``ci_low``, ``ci_high``: the interval at
confidence ``ci``, pingouin's F-based one)."""


def correct_pvalues(anova: pd.DataFrame, plan: AnalysisPlan, method: str = "holm") -> pd.DataFrame:
    """Correct the ANOVA p-values across the dependent variables, each effect a family.

    Parameters
    ----------
    anova : DataFrame
        :func:`study.analysis.anova_by`'s table.
    plan : AnalysisPlan
    method : str
        A statsmodels ``multipletests`` method (``holm``, ``bonferroni``,
        ``fdr_bh``, ...); Holm controls the family-wise error rate and is
        uniformly more powerful than Bonferroni.

    Returns
    -------
    DataFrame
        The ``by`` column, ``source``, ``effect``, ``p_unc``, ``p_corr``,
        ``reject`` (p_corr < alpha), ``method`` and ``m`` (family size).

    Examples
    --------
    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two()
    >>> anova = pd.DataFrame({"statement": ["s1", "s2", "s3"], "source": "model",
    ...                       "effect": "within", "p_unc": [0.01, 0.04, 0.03]})
    >>> correct_pvalues(anova, plan)["p_corr"].round(3).tolist()
    [0.03, 0.06, 0.06]
    """
    by = plan.dependent_variables.by
    parts = []
    for effect, family in anova.groupby("effect", sort=False):
        p = family["p_unc"].to_numpy(dtype=float)
        finite = np.isfinite(p)
        corrected = np.full_like(p, np.nan)
        if finite.any():
            corrected[finite] = multipletests(p[finite], alpha=plan.alpha, method=method)[1]
        parts.append(
            pd.DataFrame(
                {
                    by: family[by].to_numpy(),
                    "source": family["source"].to_numpy(),
                    "effect": effect,
                    "p_unc": p,
                    "p_corr": corrected,
                    "reject": corrected < plan.alpha,
                    "method": method,
                    "m": int(finite.sum()),
                }
            )
        )
    table = pd.concat(parts, ignore_index=True)
    order = {item: i for i, item in enumerate(dict.fromkeys(anova[by]))}
    effects = {e: i for i, e in enumerate(("within", "between", "interaction"))}
    return table.sort_values(
        [by, "effect"], key=lambda s: s.map(order if s.name == by else effects), kind="stable"
    ).reset_index(drop=True)


def nonparametric_tests(data: pd.DataFrame, plan: AnalysisPlan) -> pd.DataFrame:
    """Wilcoxon signed-rank for the within factor and Mann-Whitney U for the between factor.

    Parameters
    ----------
    data : DataFrame
        Long-format responses.
    plan : AnalysisPlan

    Returns
    -------
    DataFrame
        The ``by`` column then :data:`NONPARAMETRIC_COLUMNS`, two rows per
        dependent variable. Both tests are two-sided; Wilcoxon drops zero
        differences (Wilcoxon's original method, scipy's default); as R's
        ``wilcox.test`` does, its p-value is exact below 50 pairs without ties
        or zeros, and otherwise from the normal approximation with tie and
        continuity corrections (Likert scores are nearly always tied).
        Where that approximation's variance is 0 (every difference zero, or
        every respondent's mean score the same) p is NaN, as R gives it.
    """
    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    w1, w2 = list(within.levels)
    b1, b2 = list(between.levels)
    complete = complete_cases(data, plan)
    rows = []
    for item in dependent_variable_order(data, plan):
        wide = complete[complete[by] == item].pivot(
            index=plan.subject, columns=within.name, values=plan.dependent_variables.column
        )
        group = complete.drop_duplicates(plan.subject).set_index(plan.subject)[between.name].reindex(wide.index)
        with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
            # All-zero differences give 0/0 inside scipy and pingouin: reported as NaN, not warned.
            warnings.simplefilter("ignore", RuntimeWarning)
            second, first_scores = wide[w2].to_numpy(), wide[w1].to_numpy()
            paired = pg.wilcoxon(second, first_scores, method=_wilcoxon_method(second - first_scores)).iloc[0]
            mean = wide.mean(axis=1)
            ranks = pg.mwu(mean[group == b2].to_numpy(), mean[group == b1].to_numpy()).iloc[0].copy()
            if mean.nunique() < 2:
                # every score tied: the normal approximation's variance is 0 and R's wilcox.test gives
                # p = NaN (0 / 0), where pingouin gives 1
                ranks["p_val"] = np.nan
        # pingouin's result rows, and the column of each test's statistic (W, U)
        for source, effect, test, result, statistic in (
            (within.name, "within", "wilcoxon", paired, "W_val"),
            (between.name, "between", "mann_whitney", ranks, "U_val"),
        ):
            rows.append(
                {
                    by: item,
                    "source": source,
                    "effect": effect,
                    "test": test,
                    "statistic": float(result[statistic]),
                    "p_unc": float(result["p_val"]),
                    "rbc": float(result["RBC"]),
                    "cles": float(result["CLES"]),
                    "n": len(wide),
                }
            )
    return pd.DataFrame(rows, columns=[by, *NONPARAMETRIC_COLUMNS])


def _wilcoxon_method(differences: np.ndarray) -> str:
    # scipy's "auto" falls back to a permutation test with ties, seconds per statement;
    # R's rule: exact for small untied samples, else the normal approximation.
    nonzero = differences[differences != 0]
    tied = len(np.unique(np.abs(nonzero))) < len(nonzero)
    return "exact" if len(nonzero) == len(differences) and not tied and len(differences) < 50 else "approx"


def _check_subscales(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, list[str]]:
    if plan.tests.reliability is None:
        raise ValueError("the plan has no tests.reliability")
    by = plan.dependent_variables.by
    present = set(data[by])
    for name, items in plan.tests.reliability.subscales.items():
        unknown = [item for item in items if item not in present]
        if unknown:
            have = ", ".join(dependent_variable_order(data, plan))
            raise DataError(
                f"analysis plan {plan.name}: tests.reliability.subscales.{name}: no responses for "
                f"{by} {', '.join(unknown)} (the responses have {have})"
            )
    return plan.tests.reliability.subscales


def subscale_scores(data: pd.DataFrame, plan: AnalysisPlan) -> pd.DataFrame:
    """Each subject's subscale score (the mean of its items) under each within level.

    Returns
    -------
    DataFrame
        Long format with the plan's subject, within and between columns, a
        ``subscale`` column (in the place of the ``by`` column) and the score
        column. A subject who skipped an item of a subscale has no score for
        it under that level.
    """
    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    column = plan.dependent_variables.column
    parts = []
    for name, items in _check_subscales(data, plan).items():
        rows = data[data[by].isin(items)]
        grouped = rows.groupby([plan.subject, between.name, within.name])[column]
        # mean over the items, but only where every item was rated
        score = grouped.mean().where(grouped.count() == len(items))
        part = score.rename(column).reset_index()
        part.insert(0, "subscale", name)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def reliability(data: pd.DataFrame, plan: AnalysisPlan) -> pd.DataFrame:
    """Cronbach's alpha with its confidence interval, per subscale and within level.

    Returns
    -------
    DataFrame
        :data:`RELIABILITY_COLUMNS`. Alpha is NaN where the items have no
        variance (every subject gave every item the same score).
    """
    config = plan.tests.reliability
    if config is None:
        raise ValueError("the plan has no tests.reliability")
    by = plan.dependent_variables.by
    within = plan.factors.within
    rows = []
    for name, items in _check_subscales(data, plan).items():
        for level in within.levels:
            rows_level = data[(data[by].isin(items)) & (data[within.name] == level)]
            wide = rows_level.pivot(index=plan.subject, columns=by, values=plan.dependent_variables.column)
            wide = wide.reindex(columns=items).dropna()
            with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                alpha, interval = (
                    pg.cronbach_alpha(data=wide, ci=config.ci) if len(wide) > 1 else (np.nan, [np.nan, np.nan])
                )
            rows.append(
                {
                    "subscale": name,
                    "within": level,
                    "items": ",".join(items),
                    "n_items": len(items),
                    "n": len(wide),
                    "alpha": float(alpha),
                    "ci_low": float(interval[0]),
                    "ci_high": float(interval[1]),
                    "ci": config.ci,
                }
            )
    return pd.DataFrame(rows, columns=list(RELIABILITY_COLUMNS))
