"""The aligned rank transform ANOVA of the mixed design (Wobbrock, Findlater, Gergle & Higgins, CHI 2011).

ARTool's method, one effect at a time: take each score's residual from its
cell mean (the cell of the within and the between level), add back the
estimated effect of interest alone (for a main effect the level's mean minus
the grand mean; for the interaction the cell mean minus both levels' means
plus the grand mean; means over the observations, as ARTool's), rank these
aligned responses over all observations (average ranks for ties), and run the
full mixed ANOVA on the ranks, keeping only the effect they were aligned for.

The checks ARTool prints go with it: each aligned response sums to 0 over
all observations, and an ANOVA of the aligned (unranked) responses gives F
about 0 to every effect but the one aligned for (exactly 0 in a balanced
design; with unequal groups the other effects pick up a little, which is
why ARTool prints it).

The ANOVA on the ranks is this package's mixed ANOVA with the plan's sums of
squares (Type III by default; always Type III with more than two within
levels). ARTool fitted with an ``Error(subject)`` term
uses R's ``aov``, whose sequential sums of squares equal Type II here, so its
within effect differs from Type III when the groups are unequal; with a
``(1 | subject)`` term it fits a mixed model (Kenward-Roger F), which equals
the split-plot F for complete data.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from study.analysis.anova import anova_arrays
from study.analysis.effects import EFFECTS
from study.analysis.plan import AnalysisPlan
from study.analysis.repeated import repeated_anova
from study.analysis.sphericity import item_scores

ART_COLUMNS = ("source", "effect", "df1", "df2", "f", "p_unc", "aligned_sum", "other_f_max")
"""Columns of :func:`art_anova` after the dependent-variable column: the
ANOVA of the ranks aligned for the row's effect (``df1``, ``df2``, ``f``,
``p_unc``) and ARTool's checks: ``aligned_sum``, the sum of the aligned
responses (should be ~0), and ``other_f_max``, the largest F of the other
effects in the ANOVA of the aligned responses (should be ~0)."""


def align(scores: np.ndarray, group: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The aligned responses and their ranks for each effect of the two-way mixed design.

    Parameters
    ----------
    scores : ndarray, shape (n_subjects, k)
        Each subject's score under each within level (complete cases).
    group : ndarray of int, shape (n_subjects,)
        Each subject's between level, 0 .. g - 1.

    Returns
    -------
    dict
        For each effect of :data:`~study.analysis.effects.EFFECTS`, ``(aligned, ranks)``, both of
        ``scores``' shape; ranks over all observations, average ranks for
        ties, from 1.

    Examples
    --------
    >>> y = np.array([[1.0, 3.0], [2.0, 6.0]])
    >>> align(y, np.array([0, 1]))["within"][0].tolist()
    [[-1.5, 1.5], [-1.5, 1.5]]
    """
    scores = np.asarray(scores, dtype=float)
    group = np.asarray(group, dtype=int)
    g = int(group.max()) + 1
    cell_means = np.array([scores[group == level].mean(0) for level in range(g)])  # (g, k)
    cell = cell_means[group]
    grand = scores.mean()
    mean_w = np.broadcast_to(scores.mean(0), scores.shape)
    # A between level's mean over its observations: its subjects' cells weighted equally (each has k scores).
    mean_b = (cell_means.mean(1))[group][:, None] * np.ones_like(scores)
    residual = scores - cell
    effects = {
        "within": mean_w - grand,
        "between": mean_b - grand,
        "interaction": cell - mean_w - mean_b + grand,
    }
    out = {}
    for name, estimate in effects.items():
        aligned = residual + estimate
        # Rounded before ranking so that aligned values equal up to float error tie, as ARTool's do.
        ranks = stats.rankdata(np.round(aligned, 10).ravel(), method="average").reshape(aligned.shape)
        out[name] = (aligned, ranks)
    return out


def _anova(values: np.ndarray, group: np.ndarray, ss_type: int) -> dict[str, float]:
    """F and p of each effect of the mixed ANOVA of ``values`` (n, k); Type II needs k = 2."""
    if values.shape[1] == 2:
        out = anova_arrays(values, group.astype(bool), ss_type=ss_type)
        return {
            **{f"{e}_f": float(out[f"{e}_f"]) for e in EFFECTS},
            **{f"{e}_p": float(out[f"{e}_p"]) for e in EFFECTS},
            **{f"{e}_df1": 1 for e in EFFECTS},
            **{f"{e}_df2": int(out["df2"]) for e in EFFECTS},
        }
    repeated = repeated_anova(values, group)
    flat: dict[str, float] = {}
    for e in EFFECTS:
        flat.update({f"{e}_{key}": repeated[e][key] for key in ("f", "p", "df1", "df2")})
    return flat


def art_anova(data: pd.DataFrame, plan: AnalysisPlan) -> pd.DataFrame:
    """The aligned rank transform ANOVA of every dependent variable, with ARTool's checks.

    Returns
    -------
    DataFrame
        The plan's ``by`` column then :data:`ART_COLUMNS`, three rows per
        dependent variable. With more than two within levels the ANOVA of the
        ranks is Type III and uncorrected for sphericity.
    """
    by = plan.dependent_variables.by
    within, between = plan.factors.within.name, plan.factors.between.name
    sources = {"within": within, "between": between, "interaction": f"{within} * {between}"}
    ss_type = plan.tests.mixed_anova.ss_type
    rows = []
    for item, scores, group in item_scores(data, plan):
        for effect, (aligned, ranks) in align(scores, group).items():
            ranked = _anova(ranks, group, ss_type)
            on_aligned = _anova(aligned, group, ss_type)
            others = [on_aligned[f"{e}_f"] for e in EFFECTS if e != effect]
            finite = [f for f in others if np.isfinite(f)]
            rows.append(
                {
                    by: item,
                    "source": sources[effect],
                    "effect": effect,
                    "df1": ranked[f"{effect}_df1"],
                    "df2": ranked[f"{effect}_df2"],
                    "f": ranked[f"{effect}_f"],
                    "p_unc": ranked[f"{effect}_p"],
                    "aligned_sum": float(aligned.sum()),
                    "other_f_max": max(finite) if finite else 0.0,
                }
            )
    return pd.DataFrame(rows, columns=[by, *ART_COLUMNS])
