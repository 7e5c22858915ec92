"""Training windows: unique windows with per-label counts (paper section 3.2)."""

from study.dataset.build import build_dataset, unique_windows
from study.dataset.stage import run
from study.dataset.windows import WindowDataset, load_datasets

__all__ = ["WindowDataset", "build_dataset", "load_datasets", "run", "unique_windows"]
