"""The files the train stage publishes, and their loaders.

The robot stage loads each experiment's deployable network with
:func:`load_predictor`; the report and the analysis read :func:`load_summary`,
:func:`load_metrics` and :func:`figure_files`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from study.context import Published

if TYPE_CHECKING:  # torch is imported only when a predictor is loaded
    from study.train.predictor import GazePredictor

__all__ = [
    "FIGURE_KINDS",
    "PUBLISHES",
    "figure_file",
    "figure_files",
    "load_metrics",
    "load_predictor",
    "load_summary",
    "predictor_file",
]

METRICS_CSV = "metrics.csv"
SUMMARY_CSV = "summary.csv"
METRICS_JSON = "metrics.json"
FIGURES = "figures"
PREDICTORS = "predictors"
FIGURE_KINDS = ("accuracy", "comparison")
"""Each experiment's figures: accuracy by detection attempts, and the networks against the baselines."""

PUBLISHES = (
    Published(METRICS_CSV, "one row per experiment, window, model, fold, split and detection attempts"),
    Published(SUMMARY_CSV, "mean and sd (ddof=1) of metrics.csv across folds"),
    Published(METRICS_JSON, "both tables, the settings, the folds' situations, every run's epochs, the chosen models"),
    Published(f"{FIGURES}/<e>_accuracy.svg", "accuracy against detection attempts (the paper's Figures 5 and 6)"),
    Published(f"{FIGURES}/<e>_comparison.svg", "networks against the baselines"),
    Published(f"{PREDICTORS}/<e>.pt", "the best network of each experiment (GazePredictor.load)"),
)


def load_summary(folder: Path) -> pd.DataFrame:
    """``summary.csv``: mean and sd of every metric across folds."""
    return pd.read_csv(folder / SUMMARY_CSV)


def load_metrics(folder: Path) -> dict[str, Any]:
    """``metrics.json``: settings, folds, runs and the chosen model of each experiment."""
    return json.loads((folder / METRICS_JSON).read_text())


def figure_files(folder: Path) -> list[Path]:
    """The stage's SVG figures, sorted by name."""
    return sorted((folder / FIGURES).glob("*.svg"))


def figure_file(folder: Path, experiment: str, kind: str) -> Path:
    """Where the figure of ``kind`` (one of :data:`FIGURE_KINDS`) for ``experiment`` is."""
    if kind not in FIGURE_KINDS:
        raise ValueError(f"no {kind!r} figure (figures: {', '.join(FIGURE_KINDS)})")
    return folder / FIGURES / f"{experiment}_{kind}.svg"


def predictor_file(folder: Path, experiment: str) -> Path:
    """Where the deployable predictor of ``experiment`` is (whether or not it exists)."""
    return folder / PREDICTORS / f"{experiment}.pt"


def load_predictor(folder: Path, experiment: str) -> GazePredictor:
    """The deployable predictor trained on ``experiment`` (see :class:`study.train.GazePredictor`).

    Raises
    ------
    DataError
        If the file is missing or is not a predictor.
    """
    from study.train.predictor import GazePredictor

    return GazePredictor.load(predictor_file(folder, experiment))
