"""The deployable network of each experiment: which one (:func:`choose`), its weights, and its export.

The chosen network is the architecture and window with the highest mean test
top-1 across folds. Its weights come either from retraining it on every
situation (``predictor: retrain``, :class:`Retrained`) or from its fold with
the highest test top-1 (``predictor: best_fold``, :class:`BestFold`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pandas as pd

from study.dataset import WindowDataset
from study.train.crossval import RunResult, TrainedState
from study.train.networks import build_model
from study.train.predictor import export_predictor


@dataclass(frozen=True)
class Choice:
    """The best network of an experiment by mean test top-1 across folds."""

    architecture: str
    window: int
    test_top1_mean: float
    test_top1_sd: float


@dataclass(frozen=True)
class Retrained:
    """Where a retrained predictor's weights come from: a run on every situation, early-stopped on a validation share.

    Attributes
    ----------
    epochs, best_epoch : int
    validation_top1 : float or None
        Top-1 on the validation situations at the kept epoch.
    train_top1 : float
        Top-1 on the situations it was fitted on.
    """

    source: ClassVar[str] = "retrain"
    epochs: int
    best_epoch: int
    validation_top1: float | None
    train_top1: float

    @classmethod
    def of(cls, run: RunResult) -> Retrained:
        """The provenance of the final run ``run``."""
        return cls(run.epochs, run.best_epoch, run.monitor[1] if run.monitor else None, run.train[1])

    def record(self) -> dict[str, Any]:
        """The fields ``metrics.json`` and the predictor's metadata give for this provenance."""
        return {
            "source": self.source,
            "epochs": self.epochs,
            "best_epoch": self.best_epoch,
            "validation_top1": self.validation_top1,
            "train_top1": self.train_top1,
        }


@dataclass(frozen=True)
class BestFold:
    """Where a best-fold predictor's weights come from: the chosen network's fold with the highest test top-1.

    Attributes
    ----------
    fold : int
        1-based, as in ``metrics.csv``.
    test_top1 : float
    """

    source: ClassVar[str] = "best_fold"
    fold: int
    test_top1: float

    def record(self) -> dict[str, Any]:
        """The fields ``metrics.json`` and the predictor's metadata give for this provenance."""
        return {"source": self.source, "fold": self.fold, "test_top1": self.test_top1}


@dataclass(frozen=True)
class Predictor:
    """The deployable network of one experiment: which network, where its weights come from, and the weights."""

    experiment: str
    choice: Choice
    provenance: Retrained | BestFold
    state: TrainedState

    def record(self) -> dict[str, Any]:
        """The choice and the provenance, as ``metrics.json`` lists them (before the file's path)."""
        return {
            "architecture": self.choice.architecture,
            "window": self.choice.window,
            "test_top1_mean": self.choice.test_top1_mean,
            "test_top1_sd": self.choice.test_top1_sd,
            **self.provenance.record(),
        }


def choose(summary: pd.DataFrame, experiment: str) -> Choice:
    """The network of ``experiment`` with the highest mean test top-1 in ``summary`` (``summary.csv``'s rows).

    Ties go to the smaller window, then the earlier architecture name: cheaper to run on a robot.
    """
    candidates = summary[
        (summary["experiment"] == experiment)
        & (summary["kind"] == "network")
        & (summary["split"] == "test")
        & (summary["top_k"] == 1)
    ]
    best = candidates.sort_values(["mean", "window", "model"], ascending=[False, True, True], kind="stable").iloc[0]
    return Choice(str(best["model"]), int(best["window"]), float(best["mean"]), float(best["sd"]))


def best_fold(experiment: str, choice: Choice, table: pd.DataFrame, runs: Sequence[RunResult]) -> Predictor:
    """The chosen network's fold model with the highest test top-1 (ties: the earlier fold).

    ``table`` holds ``metrics.csv``'s rows; ``runs`` the fold runs, with their weights.
    """
    folds_top1 = table[
        (table["experiment"] == experiment)
        & (table["model"] == choice.architecture)
        & (table["window"] == choice.window)
        & (table["split"] == "test")
        & (table["top_k"] == 1)
    ].sort_values(["accuracy", "fold"], ascending=[False, True])
    fold = int(folds_top1.iloc[0]["fold"]) - 1
    (run,) = (
        r
        for r in runs
        if (r.experiment, r.architecture, r.window, r.fold) == (experiment, choice.architecture, choice.window, fold)
    )
    return Predictor(experiment, choice, BestFold(fold + 1, float(folds_top1.iloc[0]["accuracy"])), run.state)


def export(path: Path, predictor: Predictor, dataset: WindowDataset, training: Mapping[str, Any]) -> Path:
    """Write ``predictor`` as a :class:`~study.train.GazePredictor` file at ``path``; return ``path``.

    Parameters
    ----------
    path : Path
        The file to write (the stage's is :func:`study.train.files.predictor_file`).
    predictor : Predictor
    dataset : WindowDataset
        The dataset of the chosen window (feature and target names, persons).
    training : mapping
        More of the stage's settings for the file's ``training`` metadata
        (early stopping, training mode, protocol).
    """
    choice, state = predictor.choice, predictor.state
    model = build_model(choice.architecture, choice.window, dataset.frames.shape[1], dataset.n_classes)
    model.load_state_dict(state.weights)
    return export_predictor(
        path,
        model,
        experiment=predictor.experiment,
        architecture=choice.architecture,
        window=choice.window,
        mean=state.mean,
        std=state.std,
        low=state.low,
        high=state.high,
        feature_names=dataset.feature_names,
        target_names=dataset.target_names,
        n_persons=dataset.n_persons,
        extra={"training": {**predictor.record(), **training}},
    )
