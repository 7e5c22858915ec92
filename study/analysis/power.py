"""Simulation-based power of the mixed design (beyond the paper).

How many respondents would have given 80% power at the effects observed? For
each total sample size, simulate many studies with a respondent simulator
(the survey stage's, parameterised by the observed cell means and SDs), run
the plan's ANOVA on each, and count how often p < alpha. The simulated data
sets are analysed in one vectorised pass per sample size
(:func:`study.analysis.anova.anova_arrays`), so a few thousand studies take
seconds.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.analysis.anova import anova_arrays
from study.analysis.plan import AnalysisPlan
from study.analysis.responses import dependent_variable_order
from study.seeds import make_rng


@dataclass(frozen=True)
class SimulatedScores:
    """One simulated study as arrays, the fast alternative to a long response table.

    Attributes
    ----------
    items : list of str
        The dependent variables, in table order.
    scores : ndarray, shape (n_items, n_subjects, 2)
        Each subject's score under the first and second within level (plan order).
    in_second : ndarray of bool, shape (n_subjects,)
        Whether each subject is in the second between level (plan order).
    """

    items: list[str]
    scores: np.ndarray
    in_second: np.ndarray

    def to_frame(self, plan: AnalysisPlan) -> pd.DataFrame:
        """The study as a long response table with the plan's columns."""
        n_items, n_subjects, _ = self.scores.shape
        within, between = list(plan.factors.within.levels), list(plan.factors.between.levels)
        subject = np.repeat(np.arange(n_subjects), n_items * 2)
        return pd.DataFrame(
            {
                plan.subject: subject.astype(str),
                plan.factors.between.name: np.where(self.in_second[subject], between[1], between[0]),
                plan.factors.within.name: np.tile(within, n_subjects * n_items),
                plan.dependent_variables.by: np.tile(np.repeat(self.items, 2), n_subjects),
                plan.dependent_variables.column: self.scores.transpose(1, 0, 2).reshape(-1),
            }
        )


Simulator = Callable[[Mapping[str, int], np.random.Generator], "pd.DataFrame | SimulatedScores"]
"""``simulate(counts, rng) -> study``: ``counts[level]`` subjects in each between
level, drawn with ``rng``, as a long-format response table with the plan's
columns or, faster, as :class:`SimulatedScores`."""

POWER_COLUMNS = ("source", "effect", "n_total", "power", "simulations")
"""Columns of :func:`simulate_power` after the dependent-variable column, with
one ``n_<level>`` column per between level after ``n_total``."""


def split_sizes(sizes: Sequence[int], shares: Mapping[str, float]) -> list[dict[str, int]]:
    """Split total sample sizes between groups in the given shares (at least 2 per group).

    Examples
    --------
    >>> split_sizes([36, 72], {"novice": 24 / 36, "expert": 12 / 36})
    [{'novice': 24, 'expert': 12}, {'novice': 48, 'expert': 24}]
    """
    levels = list(shares)
    out = []
    for size in sizes:
        first = {level: max(2, round(size * shares[level])) for level in levels[:-1]}
        last = max(2, size - sum(first.values()))
        out.append({**first, levels[-1]: last})
    return out


def responses_to_arrays(data: pd.DataFrame, plan: AnalysisPlan, order: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """A complete long response table as (scores (n_items, n_subjects, 2), in_second (n_subjects,)).

    One scatter into an array, faster than a pandas pivot for thousands of
    simulated studies. Subjects are in sorted order.

    Raises
    ------
    ValueError
        If a subject lacks a score (simulated studies are complete).
    """
    within, between = plan.factors.within, plan.factors.between
    subjects, subject_index = np.unique(data[plan.subject].to_numpy(), return_inverse=True)
    item_index = _codes(data[plan.dependent_variables.by], order)
    level_index = _codes(data[within.name], list(within.levels))
    scores = np.full((len(order), len(subjects), 2), np.nan)
    keep = (item_index >= 0) & (level_index >= 0)
    values = data[plan.dependent_variables.column].to_numpy(float)
    scores[item_index[keep], subject_index[keep], level_index[keep]] = values[keep]
    group = np.zeros(len(subjects), dtype=bool)
    group[subject_index] = _codes(data[between.name], list(between.levels)) == 1
    if np.isnan(scores).any():
        raise ValueError("the simulator returned an incomplete data set (every subject needs every score)")
    return scores, group


def _codes(values: pd.Series, categories: Sequence[str]) -> np.ndarray:
    if isinstance(values.dtype, pd.CategoricalDtype) and list(values.cat.categories) == list(categories):
        return values.cat.codes.to_numpy()
    return pd.Categorical(values.astype(str), categories=list(categories)).codes


def simulate_power(
    simulate: Simulator,
    plan: AnalysisPlan,
    counts: Sequence[Mapping[str, int]],
    simulations: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
) -> pd.DataFrame:
    """Power of each effect of each dependent variable, per sample size.

    Parameters
    ----------
    simulate : callable
        ``simulate(counts, rng) -> DataFrame`` (:data:`Simulator`).
    plan : AnalysisPlan
        Names the columns and levels, the alpha and the ANOVA's sums of squares.
    counts : sequence of mapping
        Subjects per between level for each sample size (:func:`split_sizes`).
    simulations : int
        Studies simulated per sample size.
    seed : int
        The stage's seed; study ``s`` of size ``n`` uses
        ``make_rng(seed, "power", n_total, s)``, so results do not depend on
        the order sizes are run in.
    progress : callable, optional
        Called with the number of studies just finished.

    Returns
    -------
    DataFrame
        The ``by`` column, then ``source``, ``effect``, ``n_total``, one
        ``n_<level>`` per between level, ``power`` (share of studies with
        p < alpha; studies whose F is undefined count as not significant) and
        ``simulations``.

    Examples
    --------
    A simulator whose second level is one point higher, in 20 studies of 12:

    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two()
    >>> def simulate(counts, rng):
    ...     rows = []
    ...     for level, k in counts.items():
    ...         for i in range(k):
    ...             base = rng.normal()
    ...             rows += [{"respondent": f"{level}{i}", "knowledge": level, "model": m,
    ...                       "statement": "s1", "score": base + shift + rng.normal(0, 0.5)}
    ...                      for m, shift in (("a", 0.0), ("b", 1.0))]
    ...     return pd.DataFrame(rows)
    >>> power = simulate_power(simulate, plan, [{"n": 6, "e": 6}], simulations=20, seed=1)
    >>> float(power.loc[power.effect == "within", "power"].iloc[0]) > 0.9
    True
    """
    ss_type = plan.tests.mixed_anova.ss_type
    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    sources = {"within": within.name, "between": between.name, "interaction": f"{within.name} * {between.name}"}
    rows = []
    for count in counts:
        n_total = int(sum(count.values()))
        batch_scores, batch_groups = [], []
        order: list[str] = []  # the first simulated study's dependent variables
        for s in range(simulations):
            study = simulate(dict(count), make_rng(seed, "power", n_total, s))
            if isinstance(study, SimulatedScores):
                order = order or list(study.items)
                scores, group = study.scores, study.in_second
            else:
                order = order or dependent_variable_order(study, plan)
                scores, group = responses_to_arrays(study, plan, order)
            batch_scores.append(scores)
            batch_groups.append(group)
            if progress is not None:
                progress(1)
        out = anova_arrays(np.stack(batch_scores), np.stack(batch_groups)[:, None, :], ss_type=ss_type)
        for effect, source in sources.items():
            p = out[f"{effect}_p"]  # (simulations, n_dv)
            power = np.where(np.isfinite(p), p < plan.alpha, False).mean(axis=0)
            for item, value in zip(order, power, strict=True):
                rows.append(
                    {
                        by: item,
                        "source": source,
                        "effect": effect,
                        "n_total": n_total,
                        **{f"n_{level}": int(count[level]) for level in between.levels},
                        "power": float(value),
                        "simulations": simulations,
                    }
                )
    table = pd.DataFrame(rows)
    effects = {e: i for i, e in enumerate(sources)}
    items = {item: i for i, item in enumerate(order or [])}
    ranks = {by: items, "effect": effects}
    return table.sort_values(
        [by, "effect", "n_total"], key=lambda s: s.map(ranks[s.name]) if s.name in ranks else s, kind="stable"
    ).reset_index(drop=True)


def required_sizes(power: pd.DataFrame, plan: AnalysisPlan, target: float) -> pd.DataFrame:
    """The smallest simulated sample size reaching the target power, per dependent variable and effect.

    Returns
    -------
    DataFrame
        The ``by`` column, ``source``, ``effect``, ``n_required`` (NaN when no
        simulated size reached the target), ``power_at_n_required``,
        ``largest_n`` (the largest size simulated) and ``power_at_largest_n``.
        A power curve is not monotone under simulation noise; the smallest
        size at or above the target is reported as simulated.
    """
    by = plan.dependent_variables.by
    rows = []
    for (item, effect), curve in power.groupby([by, "effect"], sort=False):
        curve = curve.sort_values("n_total")
        reached = curve[curve["power"] >= target]
        rows.append(
            {
                by: item,
                "source": curve["source"].iloc[0],
                "effect": effect,
                "n_required": float(reached["n_total"].iloc[0]) if len(reached) else np.nan,
                "power_at_n_required": float(reached["power"].iloc[0]) if len(reached) else np.nan,
                "largest_n": int(curve["n_total"].iloc[-1]),
                "power_at_largest_n": float(curve["power"].iloc[-1]),
                "target": target,
            }
        )
    return pd.DataFrame(rows)
