"""One training run of the cross-validation (a fold, or the final retraining), runnable in a worker process.

A :class:`RunSpec` names everything a run needs by value (situation ids,
seeds, settings), so a run gives the same result wherever and in whatever
order it executes. :func:`train_run` is what joblib workers call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from study.train.metrics import TOP_K, top_k_accuracy
from study.train.networks import build_model
from study.train.training import FitResult, TrainSettings, fit, normalisation, normalise, predict_proba


@dataclass(frozen=True)
class RunData:
    """The arrays of one :class:`~study.dataset.WindowDataset` a training run needs (picklable, small)."""

    experiment: str
    window: int
    frames: np.ndarray
    end_frame: np.ndarray
    situation: np.ndarray
    counts: np.ndarray

    @classmethod
    def from_dataset(cls, dataset) -> "RunData":
        return cls(dataset.experiment, dataset.window, dataset.frames, dataset.end_frame, dataset.situation,
                   dataset.counts)

    def windows(self, mask: np.ndarray) -> np.ndarray:
        """Windows of the selected unique windows, shape (n, window, n_values)."""
        view = np.lib.stride_tricks.sliding_window_view(self.frames, self.window, axis=0).transpose(0, 2, 1)
        return view[self.end_frame[mask] - self.window + 1]


@dataclass(frozen=True)
class RunSpec:
    """One network to train and evaluate.

    Attributes
    ----------
    experiment, architecture : str
    window : int
    fold : int
        Test fold, or -1 for the final model trained on every situation.
    train_situations, monitor_situations, test_situations : tuple of int
        Situations it fits, watches for early stopping (empty: no early
        stopping) and is tested on (empty for the final model). With
        ``early_stopping: test`` the monitored situations are the test ones.
    init_seed, shuffle_seed : int
    settings : TrainSettings
    threads : int
        torch threads inside the run.
    keep_state : bool
        Return the trained weights (for export).
    """

    experiment: str
    architecture: str
    window: int
    fold: int
    train_situations: tuple[int, ...]
    monitor_situations: tuple[int, ...]
    test_situations: tuple[int, ...]
    init_seed: int
    shuffle_seed: int
    settings: TrainSettings
    threads: int = 1
    keep_state: bool = False

    @property
    def label(self) -> str:
        fold = "final" if self.fold < 0 else f"fold {self.fold + 1}"
        return f"{self.experiment} {self.architecture} w{self.window} {fold}"


def _mask(data: RunData, situations: tuple[int, ...]) -> np.ndarray:
    return np.isin(data.situation, np.asarray(situations, dtype=data.situation.dtype))


def train_run(spec: RunSpec, data: RunData, relay: Any = None) -> dict[str, Any]:
    """Train one network as ``spec`` says and evaluate it.

    Parameters
    ----------
    spec : RunSpec
    data : RunData
    relay : callable or queue, optional
        Receives ``(label, epoch, monitored accuracy, best)`` after each epoch:
        called if callable, else ``put`` on it (a multiprocessing queue).

    Returns
    -------
    dict
        ``spec`` fields, ``epochs``, ``best_epoch``, ``monitored`` and
        ``train_loss`` per epoch, ``seconds`` (training passes), top-k accuracy
        on ``train``/``monitor``/``test``, the sample counts, and with
        ``keep_state`` the weights, the normalisation and the
        training range of each feature (``low``, ``high``).
    """
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(spec.threads)
    try:
        return _train_run(spec, data, relay)
    finally:
        torch.set_num_threads(previous_threads)


def _train_run(spec: RunSpec, data: RunData, relay: Any) -> dict[str, Any]:
    train = _mask(data, spec.train_situations)
    monitor = _mask(data, spec.monitor_situations)
    test = _mask(data, spec.test_situations)
    train_windows = data.windows(train)
    mean, std = normalisation(train_windows, data.counts[train])
    x_train = normalise(train_windows, mean, std)
    x_monitor = normalise(data.windows(monitor), mean, std) if monitor.any() else None
    torch.manual_seed(spec.init_seed)
    model = build_model(spec.architecture, spec.window, data.frames.shape[1], data.counts.shape[1])

    def on_epoch(epoch: int, accuracy: float | None, best: float | None) -> None:
        if relay is None:
            return
        message = (spec.label, epoch, accuracy, best)
        relay(message) if callable(relay) else relay.put(message)

    result: FitResult = fit(
        model,
        x_train,
        data.counts[train],
        spec.settings,
        seed=spec.shuffle_seed,
        monitor=None if x_monitor is None else (x_monitor, data.counts[monitor]),
        on_epoch=on_epoch,
    )

    def scores(mask: np.ndarray, x: torch.Tensor | None = None) -> dict[int, float] | None:
        if not mask.any():
            return None
        x = normalise(data.windows(mask), mean, std) if x is None else x
        probabilities = predict_proba(model, x)
        return {k: top_k_accuracy(probabilities, data.counts[mask], k) for k in TOP_K}

    out: dict[str, Any] = {
        "experiment": spec.experiment,
        "architecture": spec.architecture,
        "window": spec.window,
        "fold": spec.fold,
        "epochs": result.epochs,
        "best_epoch": result.best_epoch,
        "monitored": result.monitored,
        "train_loss": result.train_loss,
        "seconds": result.seconds,
        "train": scores(train, x_train),
        "monitor": scores(monitor, x_monitor),
        "test": scores(test),
        "n_train_windows": int(train.sum()),
        "n_train_samples": int(data.counts[train].sum()),
        "n_test_samples": int(data.counts[test].sum()),
    }
    if spec.keep_state:
        out["state"] = {k: v.detach().clone() for k, v in model.state_dict().items()}
        out["mean"] = mean
        out["std"] = std
        out["low"] = train_windows.min(axis=(0, 1))
        out["high"] = train_windows.max(axis=(0, 1))
    return out
