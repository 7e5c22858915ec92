"""Count-weighted top-k accuracy and the oracle ceiling.

All metrics are computed on unique windows with per-label sample counts, which
gives exactly the per-sample values: a window with counts ``(7, 2, 0)`` stands
for nine samples, seven of which a model answering class 0 gets right.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

TOP_K = (1, 2, 3)
"""The paper's 'detection attempts' (Figures 5 and 6)."""


@dataclass(frozen=True)
class MetricRow:
    """One row of the train stage's ``metrics.csv`` (its columns, in order).

    Attributes
    ----------
    experiment : str
    window : int
    model : str
        An architecture, a baseline's name, or ``oracle``.
    kind : str
        ``network``, ``baseline`` or ``oracle``.
    fold : int
        The test fold, 1-based.
    split : str
        ``train`` or ``test``.
    top_k : int
        Detection attempts.
    accuracy : float
    """

    experiment: str
    window: int
    model: str
    kind: str
    fold: int
    split: str
    top_k: int
    accuracy: float


def metric_rows(
    experiment: str, window: int, model: str, kind: str, fold: int, split: str, scores: Mapping[int, float]
) -> list[MetricRow]:
    """One :class:`MetricRow` per detection attempt of ``scores`` (top-k accuracy by k); ``fold`` is 0-based.

    Examples
    --------
    >>> metric_rows("vr", 30, "lstm", "network", 0, "test", {1: 0.5})
    [MetricRow(experiment='vr', window=30, model='lstm', kind='network', fold=1, split='test', top_k=1, accuracy=0.5)]
    """
    return [
        MetricRow(experiment, int(window), model, kind, int(fold) + 1, split, int(k), float(accuracy))
        for k, accuracy in scores.items()
    ]


def rank_classes(scores: np.ndarray) -> np.ndarray:
    """Classes of each row from the highest score down; ties go to the lower class index.

    Parameters
    ----------
    scores : ndarray, shape (n, n_classes)
        Probabilities, logits or any score where higher means more likely.

    Returns
    -------
    ndarray of int, shape (n, n_classes)
    """
    return np.argsort(-np.asarray(scores, dtype=np.float64), axis=1, kind="stable")


def top_k_accuracy(scores: np.ndarray, counts: np.ndarray, k: int) -> float:
    """Share of samples whose label is among the ``k`` highest-scored classes of their window.

    Parameters
    ----------
    scores : ndarray, shape (n_windows, n_classes)
        One row per unique window.
    counts : ndarray, shape (n_windows, n_classes)
        Samples of each label per window.
    k : int
        Detection attempts.

    Returns
    -------
    float
        ``sum of counts of the top-k classes / total count`` (NaN for no samples).

    Examples
    --------
    Two windows: the first stands for 9 samples (7 looked at class 0, 2 at
    class 1), the second for 4 (all class 2).

    >>> scores = np.array([[0.6, 0.3, 0.1], [0.5, 0.1, 0.4]])
    >>> counts = np.array([[7, 2, 0], [0, 0, 4]])
    >>> top_k_accuracy(scores, counts, 1)  # 7 of 13
    0.5384615384615384
    >>> top_k_accuracy(scores, counts, 2)  # 9 + 4 of 13
    1.0
    """
    counts = np.asarray(counts)
    total = counts.sum()
    if total == 0:
        return float("nan")
    top = rank_classes(scores)[:, :k]
    return float(np.take_along_axis(counts, top, axis=1).sum() / total)


def oracle_accuracy(windows: np.ndarray, counts: np.ndarray, k: int) -> float:
    """The best top-k accuracy any model of these inputs can reach: always answer each window's k most frequent labels.

    Identical windows (the same input values, in whatever situation) are
    merged first, because no model can tell them apart.

    Parameters
    ----------
    windows : ndarray, shape (n_windows, ...)
        The model inputs of each unique window.
    counts : ndarray, shape (n_windows, n_classes)
    k : int

    Examples
    --------
    >>> w = np.array([[0.0], [0.0], [1.0]])
    >>> c = np.array([[3, 1], [0, 3], [2, 2]])  # the first two windows are the same input
    >>> oracle_accuracy(w, c, 1)  # merged (3, 4) -> 4, then 2: 6 of 11
    0.5454545454545454
    """
    counts = np.asarray(counts)
    total = counts.sum()
    if total == 0:
        return float("nan")
    flat = np.ascontiguousarray(np.asarray(windows).reshape(len(counts), -1))
    _, group = np.unique(flat, axis=0, return_inverse=True)
    merged = np.zeros((int(group.max()) + 1, counts.shape[1]), dtype=np.int64)
    np.add.at(merged, group.ravel(), counts)
    best = -np.sort(-merged, axis=1)[:, :k]
    return float(best.sum() / total)
