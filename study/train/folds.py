"""Cross-validation folds partitioned by social situation (paper 3.2).

"During each iteration of cross-validation, nine-tenths of the social
situations were used for training, while one-tenth was reserved for testing
[...] each set included all social situations as test data exactly once."
The split is of situations, not of windows: every window of a situation goes
to the same fold, so a model is never tested on a situation it was trained on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.errors import ProtocolError


@dataclass(frozen=True)
class Folds:
    """A partition of situation ids into test folds.

    Attributes
    ----------
    test_situations : tuple of ndarray
        Fold ``f`` tests the situations ``test_situations[f]`` (sorted ids).
    """

    test_situations: tuple[np.ndarray, ...]

    @property
    def n_folds(self) -> int:
        return len(self.test_situations)

    @property
    def situations(self) -> np.ndarray:
        """Every situation id, sorted."""
        return np.sort(np.concatenate(self.test_situations))

    def fold_of(self, situation: np.ndarray) -> np.ndarray:
        """The test fold of each situation id (-1 for an id in no fold)."""
        lookup = {int(s): f for f, ids in enumerate(self.test_situations) for s in ids}
        return np.array([lookup.get(int(s), -1) for s in np.asarray(situation).ravel()], dtype=np.int64).reshape(
            np.shape(situation)
        )

    def train_situations(self, fold: int) -> np.ndarray:
        """Every situation not tested by ``fold``."""
        return np.sort(np.concatenate([ids for f, ids in enumerate(self.test_situations) if f != fold]))


def situation_folds(situations: np.ndarray, n_folds: int, rng: np.random.Generator) -> Folds:
    """Shuffle the situations and deal them into ``n_folds`` folds of near-equal size.

    Parameters
    ----------
    situations : array of int
        Situation ids (repeats are fine: the distinct ids are partitioned).
    n_folds : int
        Number of folds (the protocol's ``models.folds``).
    rng : numpy.random.Generator
        From :func:`study.seeds.make_rng` with stable keys (the experiment), so
        every window size and architecture of an experiment shares its folds.

    Raises
    ------
    ProtocolError
        If there are fewer situations than folds.

    Examples
    --------
    >>> folds = situation_folds(np.arange(10), 3, np.random.default_rng(0))
    >>> sorted(len(ids) for ids in folds.test_situations)
    [3, 3, 4]
    >>> bool(np.array_equal(folds.situations, np.arange(10)))
    True
    """
    ids = np.unique(np.asarray(situations))
    if len(ids) < n_folds:
        raise ProtocolError(
            f"models.folds: {n_folds} folds need at least {n_folds} social situations, the dataset has {len(ids)}"
        )
    shuffled = rng.permutation(ids)
    return Folds(tuple(np.sort(part) for part in np.array_split(shuffled, n_folds)))


def validation_situations(train: np.ndarray, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """Hold out ``fraction`` of the training situations (rounded, at least one) for early stopping.

    Raises
    ------
    ProtocolError
        If fewer than two training situations are left to split.
    """
    train = np.unique(np.asarray(train))
    if len(train) < 2:
        raise ProtocolError(
            f"models.validation_fraction: a validation split needs at least 2 training situations, got {len(train)}"
        )
    n_val = min(len(train) - 1, max(1, int(round(fraction * len(train)))))
    return np.sort(rng.choice(train, size=n_val, replace=False))
