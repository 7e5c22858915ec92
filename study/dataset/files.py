"""The files the dataset stage publishes, and their loaders."""

from __future__ import annotations

from study.context import Published
from study.dataset.windows import WindowDataset, load_datasets

__all__ = ["PUBLISHES", "WindowDataset", "dataset_name", "load_datasets"]

PUBLISHES = (
    Published(
        "<e>_w<m>.npz",
        "unique training windows of experiment e and size m, with per-label counts and "
        "situation ids (WindowDataset.load)",
    ),
)


def dataset_name(experiment: str, window: int) -> str:
    """The file name of an experiment's dataset of windows of ``window`` frames."""
    return f"{experiment}_w{window}.npz"
