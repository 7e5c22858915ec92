"""Count-weighted training: the same objective as one row per sample."""

import numpy as np
import pytest
import torch

from study.train.networks import build_model
from study.train.training import (
    TrainSettings,
    count_weighted_loss,
    expand_counts,
    fit,
    normalisation,
    normalise,
    per_sample_loss,
)


@pytest.fixture
def windows_and_counts():
    rng = np.random.default_rng(0)
    windows = rng.normal(size=(40, 12, 28)).astype(np.float32)
    counts = rng.integers(0, 6, size=(40, 5)).astype(np.int64)
    counts[3] = 0
    counts[3, 2] = 9  # a window everyone agrees on
    return windows, counts


@pytest.mark.parametrize("architecture", ["lstm", "transformer"])
def test_count_weighted_loss_equals_per_sample_loss(windows_and_counts, architecture):
    windows, counts = windows_and_counts
    torch.manual_seed(1)
    model = build_model(architecture, 12, 28, 5).eval()
    x = torch.from_numpy(windows)
    # Unique windows with counts ...
    unique_loss = count_weighted_loss(model(x), torch.from_numpy(counts).float(), float(counts.sum()))
    # ... and one row per sample, the textbook way.
    window, label = expand_counts(counts)
    assert len(window) == counts.sum()
    sample_loss = per_sample_loss(model(x[torch.from_numpy(window)]), torch.from_numpy(label))
    assert unique_loss.item() == pytest.approx(sample_loss.item(), rel=1e-5)
    # The same gradients as well, so an optimiser sees the same objective.
    unique_grads = torch.autograd.grad(unique_loss, [p for p in model.parameters() if p.requires_grad])
    model.zero_grad()
    sample_loss = per_sample_loss(model(x[torch.from_numpy(window)]), torch.from_numpy(label))
    sample_grads = torch.autograd.grad(sample_loss, [p for p in model.parameters() if p.requires_grad])
    for a, b in zip(unique_grads, sample_grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_expand_counts_by_hand():
    window, label = expand_counts(np.array([[2, 0, 1], [0, 0, 0], [0, 3, 0]]))
    assert window.tolist() == [0, 0, 0, 2, 2, 2]
    assert label.tolist() == [0, 0, 2, 1, 1, 1]


def test_normalisation_is_the_per_sample_statistic(windows_and_counts):
    windows, counts = windows_and_counts
    mean, std = normalisation(windows, counts)
    per_sample = windows[expand_counts(counts)[0]]  # (n_samples, window, features)
    np.testing.assert_allclose(mean, per_sample.mean(axis=(0, 1)), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(std, per_sample.std(axis=(0, 1)), rtol=1e-5, atol=1e-6)


def test_constant_feature_gets_unit_std():
    windows = np.ones((3, 4, 2), dtype=np.float32)
    windows[:, :, 1] = np.arange(4)
    mean, std = normalisation(windows, np.ones((3, 2), dtype=int))
    assert std[0] == 1.0 and mean[0] == 1.0


def _train(mode, seed=5, max_epochs=3, patience=10, monitor=True):
    rng = np.random.default_rng(2)
    windows = rng.normal(size=(60, 6, 4)).astype(np.float32)
    # Labels follow the sign of the last frame's first feature: learnable.
    counts = np.zeros((60, 2), dtype=np.int64)
    counts[np.arange(60), (windows[:, -1, 0] > 0).astype(int)] = rng.integers(1, 5, 60)
    x = normalise(windows, *normalisation(windows, counts))
    torch.manual_seed(seed)
    model = build_model("lstm", 6, 4, 2)
    settings = TrainSettings(batch_size=8, max_epochs=max_epochs, patience=patience, mode=mode)
    result = fit(model, x, counts, settings, seed=seed, monitor=(x, counts) if monitor else None)
    return model, result


@pytest.mark.parametrize("mode", ["unique", "per_sample"])
def test_training_is_reproducible(mode):
    a, result_a = _train(mode)
    b, result_b = _train(mode)
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)
    assert result_a.monitored == result_b.monitored
    c, _ = _train(mode, seed=6)
    assert not torch.equal(a.head.weight, c.head.weight)


def test_early_stopping_stops_patience_epochs_after_the_best():
    _, result = _train("unique", max_epochs=60, patience=2)
    assert result.epochs < 60
    assert result.epochs - result.best_epoch == 2
    assert result.monitored[result.best_epoch - 1] == max(result.monitored)
    # Strict improvement: no later epoch reached the best accuracy.
    assert all(a < max(result.monitored) for a in result.monitored[result.best_epoch :])


def test_without_monitor_all_epochs_run():
    _, result = _train("unique", max_epochs=4, monitor=False)
    assert result.epochs == 4 and result.monitored == [] and len(result.train_loss) == 4


def test_training_learns_a_learnable_rule():
    _, result = _train("unique", max_epochs=40, patience=40)
    assert max(result.monitored) > 0.9
    assert result.train_loss[-1] < result.train_loss[0]
