"""Folds partition the social situations: each is tested exactly once and never trained on when tested."""

import numpy as np
import pytest

from study.errors import ProtocolError
from study.seeds import make_rng
from study.train.folds import situation_folds, validation_situations


def test_every_situation_is_in_exactly_one_test_fold():
    situations = np.repeat(np.arange(128), 7)  # windows of 128 situations
    folds = situation_folds(situations, 10, make_rng(3, "folds", "screen"))
    tested = np.concatenate(folds.test_situations)
    assert sorted(tested.tolist()) == list(range(128))
    assert sorted(len(ids) for ids in folds.test_situations) == [12] * 2 + [13] * 8
    for fold in range(10):
        train = folds.train_situations(fold)
        assert np.intersect1d(train, folds.test_situations[fold]).size == 0
        assert len(train) + len(folds.test_situations[fold]) == 128
    # Windows follow their situation.
    fold_of_window = folds.fold_of(situations)
    for fold in range(10):
        assert set(situations[fold_of_window == fold]) == set(folds.test_situations[fold].tolist())


def test_folds_are_reproducible_from_the_seed():
    a = situation_folds(np.arange(50), 5, make_rng(1, "folds", "vr"))
    b = situation_folds(np.arange(50), 5, make_rng(1, "folds", "vr"))
    c = situation_folds(np.arange(50), 5, make_rng(2, "folds", "vr"))
    assert all(np.array_equal(x, y) for x, y in zip(a.test_situations, b.test_situations, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a.test_situations, c.test_situations, strict=True))


def test_validation_split_comes_from_the_training_situations():
    folds = situation_folds(np.arange(120), 10, make_rng(0, "folds", "vr"))
    train = folds.train_situations(4)
    val = validation_situations(train, 0.1, make_rng(0, "validation", "vr", 4))
    assert len(val) == round(0.1 * 108)
    assert np.isin(val, train).all()
    assert np.intersect1d(val, folds.test_situations[4]).size == 0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: situation_folds(np.arange(4), 10, make_rng(0)),
            "models.folds: 10 folds need at least 10 social situations, the dataset has 4",
        ),
        (
            lambda: validation_situations(np.array([3]), 0.1, make_rng(0)),
            "models.validation_fraction: a validation split needs at least 2",
        ),
    ],
)
def test_impossible_splits_are_protocol_errors(call, message):
    with pytest.raises(ProtocolError, match=message):
        call()
