"""Count-weighted top-k accuracy and the oracle ceiling on hand-made examples."""

import numpy as np
import pytest

from study.train.metrics import oracle_accuracy, rank_classes, top_k_accuracy

# Three unique windows standing for 10 + 5 + 5 = 20 samples over 4 classes.
SCORES = np.array(
    [
        [0.50, 0.30, 0.15, 0.05],  # ranks 0, 1, 2, 3
        [0.10, 0.20, 0.30, 0.40],  # ranks 3, 2, 1, 0
        [0.25, 0.25, 0.40, 0.10],  # ranks 2, then the tie 0 before 1, then 3
    ]
)
COUNTS = np.array(
    [
        [6, 2, 1, 1],
        [0, 1, 1, 3],
        [2, 3, 0, 0],
    ]
)


@pytest.mark.parametrize(
    ("k", "hits"),
    [
        (1, 6 + 3 + 0),  # class 0 of window 1, class 3 of window 2, class 2 of window 3
        (2, 6 + 2 + 3 + 1 + 0 + 2),  # adds class 1, class 2, class 0
        (3, 6 + 2 + 1 + 3 + 1 + 1 + 0 + 2 + 3),
        (4, 20),
    ],
)
def test_top_k_accuracy_by_hand(k, hits):
    assert top_k_accuracy(SCORES, COUNTS, k) == pytest.approx(hits / 20)


def test_top_k_equals_per_sample_accuracy():
    # Expanding to one row per sample gives the same number.
    rng = np.random.default_rng(0)
    scores = rng.random((30, 5))
    counts = rng.integers(0, 4, (30, 5))
    window = np.repeat(np.repeat(np.arange(30), 5), counts.ravel())
    label = np.repeat(np.tile(np.arange(5), 30), counts.ravel())
    ranks = rank_classes(scores)[window]
    for k in (1, 2, 3):
        per_sample = np.mean([label[i] in ranks[i, :k] for i in range(len(label))])
        assert top_k_accuracy(scores, counts, k) == pytest.approx(per_sample)


def test_ties_go_to_the_lower_class():
    assert rank_classes(np.array([[0.2, 0.4, 0.4]])).tolist() == [[1, 2, 0]]


def test_oracle_merges_identical_windows():
    windows = np.array([[[0.0, 1.0]], [[0.0, 1.0]], [[2.0, 2.0]]])
    counts = np.array([[3, 1, 0], [0, 3, 0], [1, 1, 2]])
    # Windows 1 and 2 are one input: merged (3, 4, 0) -> 4; window 3 -> 2. Of 11 samples: 6.
    assert oracle_accuracy(windows, counts, 1) == pytest.approx(6 / 11)
    # Top-2: (4 + 3) + (2 + 1) = 10 of 11.
    assert oracle_accuracy(windows, counts, 2) == pytest.approx(10 / 11)


def test_oracle_bounds_any_model():
    rng = np.random.default_rng(1)
    windows = rng.integers(0, 3, (40, 2, 1)).astype(float)  # many repeats
    counts = rng.integers(0, 5, (40, 3))
    for _ in range(20):
        assert top_k_accuracy(rng.random((40, 3)), counts, 1) <= oracle_accuracy(windows, counts, 1) + 1e-12


def test_no_samples_is_nan():
    assert np.isnan(top_k_accuracy(np.zeros((1, 2)), np.zeros((1, 2), dtype=int), 1))
