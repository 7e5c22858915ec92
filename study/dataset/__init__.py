"""Training windows: unique windows with per-label counts (paper section 3.2)."""

from study.dataset.windows import WindowDataset, load_datasets

__all__ = ["WindowDataset", "load_datasets"]
