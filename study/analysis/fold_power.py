"""Power of a comparison of two gaze models over cross-validation folds: the corrected resampled t-test.

A lab that compares two networks (or a network and a baseline) on the
situation-grouped k folds tests whether the mean of the k paired fold
differences of test top-1 is zero. The k differences are not independent: each
pair of folds shares (k - 2)/(k - 1) of its training situations, so the plain
paired t-test's variance ``s^2 / k`` is too small and its type-I error too high
(Dietterich 1998, *Neural Computation* 10, 1895-1923). Nadeau & Bengio's
corrected resampled t-test (2003, *Machine Learning* 52, 239-281) inflates the
variance to ``(1/k + n_test/n_train) s^2``; Bouckaert & Frank (2004, *PAKDD*,
LNCS 3056, 3-12) apply it to k-fold cross-validation, where n_test/n_train is
``1/(k - 1)``, and show it keeps its nominal type-I error where the plain test
does not. That is the test whose power this module gives.

Its power at a true mean difference ``delta`` follows from the noncentral t
distribution with k - 1 degrees of freedom and noncentrality
``delta / sqrt((1/k + 1/(k - 1)) sigma_d^2)``, where ``sigma_d`` is the SD of the
paired fold difference (estimated from simulated participants by
:mod:`study.analysis.gaze_power`). More participants shrink ``sigma_d`` only as
far as the situations allow: the folds differ in their situations, not only in
who watched them, so the detectable difference levels off.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import optimize, stats

__all__ = [
    "FOLD_COLUMNS",
    "PAIR_COLUMNS",
    "CorrectedTest",
    "corrected_t_test",
    "detectable_difference",
    "fold_summary",
    "gaze_figure",
    "participants_needed",
    "resampled_variance_factor",
    "t_test_power",
]

FOLD_COLUMNS = ("n_participants", "replication", "experiment", "window", "model", "fold", "accuracy")
"""Columns of the simulated folds' table: one row per test fold's top-1 accuracy."""

PAIR_COLUMNS = (
    "experiment",
    "window",
    "model_a",
    "model_b",
    "n_participants",
    "replications",
    "folds",
    "mean_a",
    "mean_a_mc",
    "mean_b",
    "mean_b_mc",
    "sd_a",
    "sd_a_mc",
    "sd_b",
    "sd_b_mc",
    "mean_diff",
    "sd_diff",
    "sd_diff_mc",
    "detectable_difference",
    "detectable_difference_mc",
)
"""Columns of :func:`fold_summary`: per pair and participant count, the means and fold SDs of both models'
test top-1, the SD of their paired fold difference, each with its Monte Carlo error (``_mc``), and the
smallest mean difference the corrected t-test detects with the target power."""


def resampled_variance_factor(folds: int) -> float:
    """Nadeau & Bengio's factor ``1/k + n_test/n_train`` for k-fold cross-validation (n_test/n_train = 1/(k-1)).

    Examples
    --------
    >>> resampled_variance_factor(10)  # 1/10 + 1/9
    0.2111111111111111
    """
    if folds < 2:
        raise ValueError(f"folds must be at least 2, got {folds}")
    return 1 / folds + 1 / (folds - 1)


@dataclass(frozen=True)
class CorrectedTest:
    """The corrected resampled t-test of k paired fold differences.

    Attributes
    ----------
    mean, sd : float
        The differences' mean and SD (ddof=1).
    t, p : float
        The corrected statistic and its two-sided p-value (t with k - 1 degrees of freedom).
    t_uncorrected : float
        The plain paired t statistic, ``mean / (sd / sqrt(k))``, for comparison.
    """

    mean: float
    sd: float
    t: float
    p: float
    t_uncorrected: float


def corrected_t_test(differences: Sequence[float]) -> CorrectedTest:
    """Nadeau & Bengio's corrected resampled t-test of the fold differences of one k-fold cross-validation.

    Examples
    --------
    Five folds, differences with mean 0.03 and variance 0.0005: ``t = 0.03 / sqrt((1/5 + 1/4) 0.0005) = 2``,
    where the plain paired test says 3:

    >>> test = corrected_t_test([0.02, 0.04, 0.00, 0.06, 0.03])
    >>> round(test.t, 6), round(test.t_uncorrected, 6), round(test.p, 4)
    (2.0, 3.0, 0.1161)
    """
    values = np.asarray(differences, dtype=float)
    k = len(values)
    mean, sd = float(values.mean()), float(values.std(ddof=1))
    t = mean / math.sqrt(resampled_variance_factor(k) * sd**2)
    return CorrectedTest(mean, sd, t, float(2 * stats.t.sf(abs(t), k - 1)), mean / (sd / math.sqrt(k)))


def t_test_power(difference: float, sd_diff: float, folds: int, alpha: float = 0.05) -> float:
    """Power of the two-sided corrected t-test at a true mean fold difference, by the noncentral t.

    Examples
    --------
    >>> round(t_test_power(0.05, 0.04, 10), 4)
    0.6786
    """
    df = folds - 1
    critical = stats.t.isf(alpha / 2, df)
    noncentrality = difference / math.sqrt(resampled_variance_factor(folds) * sd_diff**2)
    # The lower tail as the upper tail of the mirrored noncentrality: nct.cdf is NaN far in its tail.
    return float(stats.nct.sf(critical, df, noncentrality) + stats.nct.sf(critical, df, -noncentrality))


def detectable_difference(sd_diff: float, folds: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest true mean fold difference the corrected t-test detects with ``power`` (NaN for sd_diff 0 or NaN).

    Examples
    --------
    >>> delta = detectable_difference(0.04, 10)
    >>> round(delta, 4), round(t_test_power(delta, 0.04, 10), 6)
    (0.0579, 0.8)
    """
    if not sd_diff > 0:
        return math.nan
    scale = math.sqrt(resampled_variance_factor(folds)) * sd_diff

    def short(noncentrality: float) -> float:
        return t_test_power(noncentrality * scale, sd_diff, folds, alpha) - power

    # Power grows with the noncentrality: double it until the power is reached, then bisect.
    high = 1.0
    while short(high) < 0:
        high *= 2
    return float(optimize.brentq(short, 0.0, high) * scale)


def _mc(values: pd.Series) -> float:
    """Monte Carlo error of a mean over replications: their SD / sqrt(R) (NaN with one replication)."""
    return float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan


def fold_summary(
    folds: pd.DataFrame, pairs: Sequence[tuple[str, str]], alpha: float = 0.05, power: float = 0.8
) -> pd.DataFrame:
    """Per model pair, dataset and participant count: means, fold SDs, the paired SD and the detectable difference.

    Parameters
    ----------
    folds : DataFrame
        :data:`FOLD_COLUMNS`: each replication's test top-1 per fold and model.
    pairs : sequence of (str, str)
        The models compared; the difference is ``model_a - model_b``.
    alpha, power : float
        The two-sided test's level and the power sought.

    Returns
    -------
    DataFrame
        :data:`PAIR_COLUMNS`. Each SD is computed across the k folds within one replication (ddof=1) and
        averaged over the replications; each ``_mc`` is the SD of that value across replications over
        sqrt(R). ``detectable_difference`` is :func:`detectable_difference` at each replication's paired SD,
        averaged the same way.

    Examples
    --------
    Two replications of three folds at one count; model a is 0.1 better on every fold of the first, 0.1, 0.13
    and 0.16 better on those of the second (paired SDs 0 and 0.03):

    >>> folds = pd.DataFrame([(4, r, "vr", 8, m, f, acc) for r, shift in ((0, 0.0), (1, 0.03))
    ...     for f, base in enumerate((0.5, 0.6, 0.7)) for m, acc in (("a", base + 0.1), ("b", base - shift * f))],
    ...     columns=FOLD_COLUMNS)
    >>> row = fold_summary(folds, [("a", "b")]).iloc[0]
    >>> [round(float(row[c]), 3) for c in ("mean_diff", "sd_diff", "sd_diff_mc")]
    [0.115, 0.015, 0.015]
    """
    rows = []
    keys = ["experiment", "window", "n_participants"]
    for (experiment, window, n), group in folds.groupby(keys, sort=True):
        wide = group.pivot_table(index=["replication", "fold"], columns="model", values="accuracy")
        k = int(wide.index.get_level_values("fold").nunique())
        replications = wide.index.get_level_values("replication").nunique()
        for a, b in pairs:
            if a not in wide.columns or b not in wide.columns:
                continue
            by_run = wide.groupby(level="replication")
            sd_a, sd_b = by_run[a].std(ddof=1), by_run[b].std(ddof=1)
            difference = wide[a] - wide[b]
            sd_diff = difference.groupby(level="replication").std(ddof=1)
            detectable = pd.Series([detectable_difference(s, k, alpha, power) for s in sd_diff], dtype=float)
            means_a, means_b = by_run[a].mean(), by_run[b].mean()
            rows.append(
                {
                    "experiment": experiment,
                    "window": int(window),
                    "model_a": a,
                    "model_b": b,
                    "n_participants": int(n),
                    "replications": int(replications),
                    "folds": k,
                    "mean_a": float(means_a.mean()),
                    "mean_a_mc": _mc(means_a),
                    "mean_b": float(means_b.mean()),
                    "mean_b_mc": _mc(means_b),
                    "sd_a": float(sd_a.mean()),
                    "sd_a_mc": _mc(sd_a),
                    "sd_b": float(sd_b.mean()),
                    "sd_b_mc": _mc(sd_b),
                    "mean_diff": float(difference.mean()),
                    "sd_diff": float(sd_diff.mean()),
                    "sd_diff_mc": _mc(sd_diff),
                    "detectable_difference": float(detectable.mean()),
                    "detectable_difference_mc": _mc(detectable),
                }
            )
    return pd.DataFrame(rows, columns=list(PAIR_COLUMNS))


def participants_needed(summary: pd.DataFrame, difference: float) -> pd.DataFrame:
    """Per pair and dataset, the smallest simulated participant count whose detectable difference is ``difference``.

    NaN where no count of the grid reaches it (the comparison needs more participants than simulated, or
    the folds' situations alone vary more than that).

    Examples
    --------
    >>> summary = pd.DataFrame({"experiment": "vr", "window": 8, "model_a": "a", "model_b": "b",
    ...     "n_participants": [4, 8, 16], "detectable_difference": [0.2, 0.09, 0.06]})
    >>> participants_needed(summary, 0.1)["n_required"].tolist()
    [8.0]
    """
    keys = ["experiment", "window", "model_a", "model_b"]
    rows = []
    for key, group in summary.groupby(keys, sort=False):
        reached = group[group["detectable_difference"] <= difference]["n_participants"]
        rows.append(
            {**dict(zip(keys, key, strict=True)), "n_required": float(reached.min()) if len(reached) else math.nan}
        )
    return pd.DataFrame(rows, columns=[*keys, "n_required"])


def gaze_figure(summary: pd.DataFrame, difference: float, path: Path) -> Path:
    """The detectable difference against participants, one panel per dataset, one line per model pair; an SVG.

    The error bars are the Monte Carlo errors; the dashed line is the declared difference.
    """
    import matplotlib.pyplot as plt  # deferred: pyplot, which only a figure needs

    from study._svg import label_panels, save_svg, svg_style

    datasets = list(dict.fromkeys(zip(summary["experiment"], summary["window"], strict=True)))
    with svg_style():
        figure, axes = plt.subplots(1, max(1, len(datasets)), figsize=(3.0 * max(1, len(datasets)), 2.8), squeeze=False)
        for ax, (experiment, window) in zip(axes.flat, datasets, strict=False):
            rows = summary[(summary["experiment"] == experiment) & (summary["window"] == window)]
            for (a, b), pair in rows.groupby(["model_a", "model_b"], sort=False):
                ax.errorbar(
                    pair["n_participants"],
                    pair["detectable_difference"],
                    yerr=pair["detectable_difference_mc"].fillna(0),
                    linewidth=1.2,
                    capsize=2,
                    label=f"{a} - {b}",
                )
            ax.axhline(difference, color="#888888", linestyle="--", linewidth=0.8)
            ax.set_ylim(bottom=0)
        titles = [f"{experiment} w{window}" for experiment, window in datasets]
        label_panels(figure, axes, titles, "participants per experiment", "detectable difference in top-1")
    return save_svg(figure, path)
