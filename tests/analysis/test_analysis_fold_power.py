"""The corrected resampled t-test over folds, its power, and the fold table of study power --gaze."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.power import TTestPower

from study.analysis.fold_power import (
    FOLD_COLUMNS,
    corrected_t_test,
    detectable_difference,
    fold_summary,
    participants_needed,
    resampled_variance_factor,
    t_test_power,
)


def test_the_corrected_t_test_of_a_hand_computed_example():
    # Ten folds. Differences 0.01 ... 0.10 (mean 0.055; squares about the mean sum to 0.00825, variance
    # 0.00825 / 9); Nadeau & Bengio's variance (1/10 + 1/9) x 0.00825/9 = 0.000193519, so
    # t = 0.055 / 0.0139111 = 3.95368; the plain paired test's standard error is sqrt(0.00825/90).
    differences = np.arange(1, 11) / 100
    test = corrected_t_test(differences)
    assert test.mean == pytest.approx(0.055)
    assert test.sd**2 == pytest.approx(0.00825 / 9)
    assert test.t == pytest.approx(0.055 / math.sqrt((1 / 10 + 1 / 9) * 0.00825 / 9))
    assert test.t == pytest.approx(3.95368, abs=1e-5)
    assert test.t_uncorrected == pytest.approx(0.055 / math.sqrt(0.00825 / 90))
    # two-sided, 9 degrees of freedom: R 4.2.2: 2 * pt(3.953679, 9, lower.tail = FALSE) = 0.003336060
    assert test.p == pytest.approx(0.003336060, abs=1e-9)
    assert resampled_variance_factor(10) == pytest.approx(0.1 + 1 / 9)


def test_the_correction_is_what_makes_the_test_more_cautious():
    differences = [0.02, 0.04, 0.00, 0.06, 0.03]  # mean 0.03, variance 0.0005, k = 5
    test = corrected_t_test(differences)
    assert test.t == pytest.approx(2.0) and test.t_uncorrected == pytest.approx(3.0)
    assert test.p > 0.05  # 0.116: the plain test would have said p = 0.040


@pytest.mark.parametrize(("difference", "sd", "folds", "alpha"), [(0.05, 0.04, 10, 0.05), (0.1, 0.05, 5, 0.01)])
def test_power_is_the_noncentral_t_of_statsmodels_at_the_corrected_standard_error(difference, sd, folds, alpha):
    # statsmodels' one-sample t power has noncentrality d sqrt(nobs): d = delta / (sd sqrt(k x factor)).
    effect = difference / (sd * math.sqrt(folds * resampled_variance_factor(folds)))
    expected = TTestPower().power(effect_size=effect, nobs=folds, alpha=alpha, alternative="two-sided")
    assert t_test_power(difference, sd, folds, alpha) == pytest.approx(expected, abs=1e-9)


def test_the_detectable_difference_reaches_the_power_and_grows_with_the_sd():
    smaller, larger = detectable_difference(0.02, 10), detectable_difference(0.04, 10)
    assert t_test_power(smaller, 0.02, 10) == pytest.approx(0.8, abs=1e-6)
    assert larger == pytest.approx(2 * smaller)  # the noncentrality is linear in delta / sd
    assert detectable_difference(0.02, 10, power=0.9) > smaller
    assert math.isnan(detectable_difference(0.0, 10))


def _folds(counts, replications, folds, noise_sd, seed=0):
    """Test top-1 of models a and b per fold, with fold effects shared by both and per-N noise in b only."""
    rng = np.random.default_rng(seed)
    rows = []
    for r in range(replications):
        fold_effect = rng.normal(0, 0.05, folds)
        for n in counts:
            noise = rng.normal(0, noise_sd / math.sqrt(n), folds)
            for f in range(folds):
                rows.append((n, r, "vr", 8, "a", f + 1, 0.6 + fold_effect[f]))
                rows.append((n, r, "vr", 8, "b", f + 1, 0.5 + fold_effect[f] + noise[f]))
    return pd.DataFrame(rows, columns=FOLD_COLUMNS)


def test_the_paired_sd_shrinks_with_participants_where_their_noise_is_all_that_differs():
    # The fold effects are shared, so a - b varies only by b's noise, whose SD is 0.2 / sqrt(N).
    summary = fold_summary(_folds([4, 16, 64], replications=20, folds=10, noise_sd=0.2), [("a", "b")])
    assert summary["n_participants"].tolist() == [4, 16, 64]
    assert summary["replications"].eq(20).all() and summary["folds"].eq(10).all()
    sd = summary["sd_diff"].to_numpy()
    assert np.all(np.diff(sd) < 0)
    # E[s] is about 0.97 sigma for 10 folds; within 3 Monte Carlo errors of 0.2 / sqrt(N) x 0.9727
    expected = 0.2 / np.sqrt([4, 16, 64]) * 0.9727
    assert np.all(np.abs(sd - expected) < 3 * summary["sd_diff_mc"].to_numpy())
    # the shared fold effects stay in each model's own SD, whatever N
    assert summary["sd_a"].iloc[0] == pytest.approx(summary["sd_a"].iloc[-1])
    assert np.all(np.diff(summary["detectable_difference"].to_numpy()) < 0)
    needed = participants_needed(summary, float(summary["detectable_difference"].iloc[1]) + 1e-9)
    assert needed["n_required"].tolist() == [16.0]
    assert math.isnan(participants_needed(summary, 1e-6)["n_required"].iloc[0])


def test_a_pair_with_a_model_not_run_is_left_out():
    summary = fold_summary(_folds([4], replications=2, folds=3, noise_sd=0.1), [("a", "b"), ("a", "lstm")])
    assert summary[["model_a", "model_b"]].values.tolist() == [["a", "b"]]
