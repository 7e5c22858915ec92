"""What the train stage reads: the dataset stage's window datasets, checked, and the schedule's frame rates."""

from __future__ import annotations

import zipfile
from collections.abc import Iterable
from pathlib import Path

from study.dataset import WindowDataset, load_datasets
from study.dataset.files import dataset_name
from study.errors import DataError
from study.schedule.files import load_meta

EXPERIMENT_ORDER = {"screen": 0, "vr": 1}
"""Where each experiment goes in the stage's tables and datasets (any other after them, by name)."""


def experiment_rank(experiment: str) -> int:
    """The experiment's place in the stage's order (:data:`EXPERIMENT_ORDER`; 9 for any other)."""
    return EXPERIMENT_ORDER.get(experiment, 9)


def check_dataset(dataset: WindowDataset, path: str) -> None:
    """A DataError naming ``path`` where a dataset's arrays do not fit together or hold no samples."""
    n_values = dataset.n_persons * len(dataset.feature_names)
    if dataset.frames.ndim != 2 or dataset.frames.shape[1] != n_values:
        raise DataError(f"{path}: frames have shape {dataset.frames.shape}, expected (n_frames, {n_values})")
    if dataset.counts.shape != (dataset.n_unique, dataset.n_classes):
        raise DataError(
            f"{path}: counts have shape {dataset.counts.shape}, expected ({dataset.n_unique}, {dataset.n_classes})"
        )
    if dataset.situation.shape != (dataset.n_unique,):
        raise DataError(f"{path}: situation has {dataset.situation.shape[0]} entries for {dataset.n_unique} windows")
    if dataset.n_unique and (
        dataset.end_frame.min() < dataset.window - 1 or dataset.end_frame.max() >= len(dataset.frames)
    ):
        raise DataError(f"{path}: end_frame outside the clip for window {dataset.window}")
    if dataset.counts.sum() == 0:
        raise DataError(f"{path}: no labelled samples")


def load_window_datasets(folder: Path) -> dict[tuple[str, int], WindowDataset]:
    """The dataset stage's window datasets, checked, screen before VR and by window size.

    Raises
    ------
    DataError
        Naming the folder or the file: none to read, one unreadable or
        inconsistent, or an experiment's datasets disagreeing on features,
        targets or persons.
    """
    try:
        datasets = load_datasets(folder)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise DataError(f"{folder}: cannot read the window datasets: {error}") from None
    if not datasets:
        raise DataError(f"{folder}: no window datasets (<experiment>_w<window>.npz) to train on")
    by_experiment: dict[str, WindowDataset] = {}
    for (experiment, window), dataset in datasets.items():
        check_dataset(dataset, str(folder / dataset_name(experiment, window)))
        first = by_experiment.setdefault(experiment, dataset)
        if (first.feature_names, first.target_names, first.n_persons) != (
            dataset.feature_names,
            dataset.target_names,
            dataset.n_persons,
        ):
            raise DataError(f"{folder}: the {experiment} datasets disagree on features, targets or persons")
    return dict(sorted(datasets.items(), key=lambda kv: (experiment_rank(kv[0][0]), kv[0][0], kv[0][1])))


def frame_rates(schedule: Path | None, experiments: Iterable[str]) -> dict[str, float]:
    """Each experiment's frame rate, from the schedule stage's folder (none without the folder).

    Raises
    ------
    DataError
        Naming the experiment's ``meta.json`` (and its first bad key) when it is missing or gives no rate.
    """
    if schedule is None:
        return {}
    return {experiment: load_meta(Path(schedule), experiment).rate_hz for experiment in experiments}
