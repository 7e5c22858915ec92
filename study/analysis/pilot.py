"""Assumed effects from a pilot: cell means, SD and correlation per statement, estimated from a finished run.

``study power --pilot RUN`` powers the next study at the effects a pilot
observed. Per dependent variable, from the respondents who rated it under every
within level (listwise, as the ANOVA): the mean per within level and between
level, the pooled within-cell SD of one rating (G*Power's sigma) and the
pooled within-group correlation between a respondent's ratings under the within
levels (G*Power's "corr among rep measures"; with three or more levels the mean
of the pairwise correlations, the compound-symmetry value). They become the
plan's ``apriori`` assumptions (:class:`study.analysis.apriori_plan.Assumption`
with ``means``, ``sd`` and ``correlation``).

Notes
-----
A pilot's effect sizes are noisy and, once pilots that show no effect are
dropped, biased upwards ("follow-up bias"): a power analysis at a pilot's
effect is on average underpowered (Albers & Lakens 2018, *Journal of
Experimental Social Psychology* 74, 187-195). The numbers say what the pilot
saw, not the smallest effect of interest.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.analysis.apriori_plan import Assumption
from study.analysis.plan import AnalysisPlan
from study.analysis.responses import complete_cases
from study.errors import DataError

__all__ = ["PILOT_COLUMNS", "PilotEstimate", "pilot_assumptions", "pilot_estimates", "pilot_table"]

PILOT_COLUMNS = ("within_level", "between_level", "mean", "n", "sd", "correlation")
"""Columns of :func:`pilot_table` after the dependent-variable column: one row per cell; ``sd`` and
``correlation`` are the statement's pooled values, repeated on each of its cells."""


@dataclass(frozen=True)
class PilotEstimate:
    """One dependent variable's cell means, SD and correlation as a pilot observed them.

    Attributes
    ----------
    item : str
        The dependent variable (statement id).
    means : dict
        Within level -> between level -> mean rating.
    counts : dict
        Between level -> respondents with a rating under every within level.
    sd : float
        The pooled within-cell SD of one rating.
    correlation : float
        The pooled within-group correlation between a respondent's ratings under the within levels.
    """

    item: str
    means: dict[str, dict[str, float]]
    counts: dict[str, int]
    sd: float
    correlation: float

    def assumption(self, epsilon: float = 1.0) -> Assumption:
        """The estimate as the plan's a-priori assumption (``epsilon``: the within effects' nonsphericity)."""
        return Assumption(means=self.means, sd=self.sd, correlation=self.correlation, epsilon=epsilon)


def pilot_estimates(data: pd.DataFrame, plan: AnalysisPlan, items: Sequence[str], source: str) -> list[PilotEstimate]:
    """Per dependent variable, the cell means, pooled SD and correlation of a pilot's responses.

    Parameters
    ----------
    data : DataFrame
        The long responses (:func:`study.analysis.read_responses`, after the plan's exclusions).
    plan : AnalysisPlan
        Names the subject, factor, score and dependent-variable columns.
    items : sequence of str
        The dependent variables to estimate.
    source : str
        The responses file, for messages.

    Returns
    -------
    list of PilotEstimate

    Raises
    ------
    DataError
        If a statement has no responses, a group has fewer than two complete
        respondents, or the ratings do not vary within the cells (no SD or no
        correlation can be estimated).

    Examples
    --------
    Two respondents per group; the second video rated one point higher by everyone but b:

    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two(("screen", "vr"), ("novice", "expert"))
    >>> rows = [("a", "novice", 2, 3), ("b", "novice", 4, 4), ("c", "expert", 3, 4), ("d", "expert", 5, 6)]
    >>> data = pd.DataFrame([{"respondent": r, "knowledge": g, "model": m, "statement": "s1", "score": s}
    ...     for r, g, screen, vr in rows for m, s in (("screen", screen), ("vr", vr))])
    >>> (one,) = pilot_estimates(data, plan, ["s1"], "responses.csv")
    >>> one.means["vr"], round(one.sd, 4), round(one.correlation, 4)
    ({'novice': 3.5, 'expert': 5.0}, 1.2748, 0.9487)
    """
    dv = plan.dependent_variables
    within, between = list(plan.factors.within.levels), list(plan.factors.between.levels)
    complete = complete_cases(data, plan)
    estimates = []
    for item in items:
        rows = complete[complete[dv.by] == item]
        if rows.empty:
            raise DataError(
                f"{source}: no complete responses for {dv.by} {item} (a pilot must rate it under every "
                f"{plan.factors.within.name} level)"
            )
        wide = rows.pivot_table(
            index=[plan.subject, plan.factors.between.name], columns=plan.factors.within.name, values=dv.column
        )[within]
        groups = wide.index.get_level_values(plan.factors.between.name)
        counts = {level: int((groups == level).sum()) for level in between}
        few = [level for level, n in counts.items() if n < 2]
        if few:
            raise DataError(
                f"{source}: {dv.by} {item}: {', '.join(f'{counts[level]} {level}' for level in few)} with a rating "
                f"under every {plan.factors.within.name} level; a pilot needs at least 2 per group for an SD"
            )
        cell_means = wide.groupby(level=plan.factors.between.name).mean()
        residuals = wide.to_numpy() - cell_means.loc[groups].to_numpy()
        sd, correlation = _pooled(residuals, len(between), item, source, dv.by)
        means = {level: {group: float(cell_means.loc[group, level]) for group in between} for level in within}
        estimates.append(PilotEstimate(item, means, counts, sd, correlation))
    return estimates


def _pooled(residuals: np.ndarray, groups: int, item: str, source: str, by: str) -> tuple[float, float]:
    """The pooled within-cell SD and the mean pairwise pooled correlation of (subjects x levels) residuals."""
    subjects, levels = residuals.shape
    squares = (residuals**2).sum(axis=0)  # per within level, over the groups
    sd = float(np.sqrt(squares.sum() / (levels * (subjects - groups))))
    if not np.all(squares > 0):
        raise DataError(f"{source}: {by} {item}: the ratings do not vary within a cell; no SD or correlation")
    pairs = [
        float(residuals[:, i] @ residuals[:, j] / np.sqrt(squares[i] * squares[j]))
        for i in range(levels)
        for j in range(i + 1, levels)
    ]
    correlation = float(np.mean(pairs))
    if not -1 < correlation < 1:
        raise DataError(
            f"{source}: {by} {item}: the ratings' correlation across the within levels is {correlation:g}; "
            "G*Power's design needs it strictly between -1 and 1"
        )
    return sd, correlation


def pilot_table(estimates: Sequence[PilotEstimate], by: str) -> pd.DataFrame:
    """The estimates as one row per dependent variable and cell (:data:`PILOT_COLUMNS`)."""
    rows = [
        {
            by: e.item,
            "within_level": level,
            "between_level": group,
            "mean": mean,
            "n": e.counts[group],
            "sd": e.sd,
            "correlation": e.correlation,
        }
        for e in estimates
        for level, by_group in e.means.items()
        for group, mean in by_group.items()
    ]
    return pd.DataFrame(rows, columns=[by, *PILOT_COLUMNS])


def pilot_assumptions(
    estimates: Sequence[PilotEstimate], epsilons: Mapping[str, float] | None = None
) -> dict[str, Assumption]:
    """Statement id -> its :class:`Assumption` (``epsilons``: the plan's nonsphericity per statement; 1 if absent)."""
    epsilons = epsilons or {}
    return {e.item: e.assumption(epsilons.get(e.item, 1.0)) for e in estimates}
