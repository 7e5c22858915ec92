"""What the train stage will run: each experiment's folds and splits, and the jobs of the cross-validation.

The folds are of social situations and are shared by every window size and
architecture of an experiment (:func:`plan_folds`); every job is named by
value with seeds derived from stable keys (:func:`network_specs`,
:func:`baseline_specs`, :func:`final_spec`), so the results do not depend on
the order jobs run in or on how many workers run them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from study.dataset import WindowDataset
from study.seeds import derive_seed, make_rng
from study.train.config import TrainConfig
from study.train.crossval import BaselineSpec, RunSpec
from study.train.folds import Folds, situation_folds, validation_situations
from study.train.training import TrainSettings

Datasets = Mapping[tuple[str, int], WindowDataset]
"""The dataset stage's window datasets by (experiment, window size)."""

# Rough cost of one window in a training pass, relative to the LSTM, for scheduling the longest runs first.
_COST = {"lstm": 1.0, "transformer": 2.5}


@dataclass(frozen=True)
class Split:
    """The situations of one fold (or of the final model), by what they are used for.

    Attributes
    ----------
    train : ndarray
        Every situation the fold does not test (what a baseline is fitted on).
    fit : ndarray
        What a network is fitted on: ``train`` less the validation situations.
    monitor : ndarray
        What early stopping watches: the validation situations, or the test
        fold with ``early_stopping: test``.
    test : ndarray
        The test fold (empty for the final model).
    """

    train: np.ndarray
    fit: np.ndarray
    monitor: np.ndarray
    test: np.ndarray


@dataclass(frozen=True)
class ExperimentPlan:
    """One experiment's folds, each fold's :class:`Split`, and the final model's.

    Attributes
    ----------
    folds : Folds
    splits : tuple of Split
        One per fold, in fold order.
    final : Split
        For the model retrained on every situation: fitted on all but a
        validation share, which it is early-stopped on.
    """

    folds: Folds
    splits: tuple[Split, ...]
    final: Split


def ids(values: np.ndarray) -> tuple[int, ...]:
    """Situation ids as plain ints (what a job spec and ``metrics.json`` hold)."""
    return tuple(int(v) for v in values)


def _fold_split(config: TrainConfig, seed: int, experiment: str, folds: Folds, fold: int) -> Split:
    train = folds.train_situations(fold)
    test = folds.test_situations[fold]
    if config.early_stopping == "validation":
        validation = validation_situations(
            train, config.validation_fraction, make_rng(seed, "validation", experiment, fold)
        )
        return Split(train, np.setdiff1d(train, validation), validation, test)
    return Split(train, train, test, test)


def plan_folds(config: TrainConfig, seed: int, datasets: Datasets) -> dict[str, ExperimentPlan]:
    """Per experiment (in the datasets' order): the folds and each fold's fit, monitor and test situations."""
    plan: dict[str, ExperimentPlan] = {}
    for experiment in dict.fromkeys(e for e, _ in datasets):
        situations = np.unique(np.concatenate([d.situation for (e, _), d in datasets.items() if e == experiment]))
        folds = situation_folds(situations, config.folds, make_rng(seed, "folds", experiment))
        splits = tuple(_fold_split(config, seed, experiment, folds, fold) for fold in range(folds.n_folds))
        final_validation = validation_situations(
            situations, config.validation_fraction, make_rng(seed, "validation", experiment, "final")
        )
        final = Split(situations, np.setdiff1d(situations, final_validation), final_validation, situations[:0])
        plan[experiment] = ExperimentPlan(folds, splits, final)
    return plan


def network_specs(
    config: TrainConfig, seed: int, datasets: Datasets, plan: Mapping[str, ExperimentPlan]
) -> list[tuple[RunSpec, float]]:
    """Every network run of the cross-validation with its rough cost, by dataset, architecture and fold.

    The fold models keep their weights only when one of them is exported
    (``predictor: best_fold``).
    """
    settings = TrainSettings.from_config(config)
    specs = []
    for (experiment, window), dataset in datasets.items():
        for architecture in config.architectures:
            for fold, split in enumerate(plan[experiment].splits):
                spec = RunSpec(
                    experiment,
                    architecture,
                    window,
                    fold,
                    train_situations=ids(split.fit),
                    monitor_situations=ids(split.monitor),
                    test_situations=ids(split.test),
                    init_seed=derive_seed(seed, "init", experiment, window, architecture, fold),
                    shuffle_seed=derive_seed(seed, "shuffle", experiment, window, architecture, fold),
                    settings=settings,
                    keep_state=config.predictor == "best_fold",
                )
                specs.append((spec, dataset.n_unique * window * _COST[architecture]))
    return specs


def baseline_specs(
    config: TrainConfig, seed: int, datasets: Datasets, plan: Mapping[str, ExperimentPlan]
) -> list[BaselineSpec]:
    """One job per dataset and fold fitting every configured baseline (none without baselines)."""
    if not config.baselines:
        return []
    return [
        BaselineSpec(
            experiment,
            window,
            fold,
            tuple(config.baselines),
            dataset.feature_names,
            dataset.n_persons,
            train_situations=ids(split.train),
            test_situations=ids(split.test),
            seeds={name: derive_seed(seed, "baseline", name, experiment, window, fold) for name in config.baselines},
            generations=config.baseline_generations,
            population=config.baseline_population,
        )
        for (experiment, window), dataset in datasets.items()
        for fold, split in enumerate(plan[experiment].splits)
    ]


def final_spec(
    config: TrainConfig, seed: int, experiment: str, architecture: str, window: int, final: Split
) -> RunSpec:
    """The chosen network of ``experiment`` retrained on every situation, early-stopped on the final split."""
    return RunSpec(
        experiment,
        architecture,
        window,
        -1,
        train_situations=ids(final.fit),
        monitor_situations=ids(final.monitor),
        test_situations=(),
        init_seed=derive_seed(seed, "init", experiment, "final"),
        shuffle_seed=derive_seed(seed, "shuffle", experiment, "final"),
        settings=TrainSettings.from_config(config),
        keep_state=True,
    )
