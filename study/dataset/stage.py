"""The dataset stage: training windows for every experiment and window size."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from study.dataset.build import build_dataset
from study.errors import DataError
from study.schedule.model import load_schedules

if TYPE_CHECKING:
    from study.runner import StageContext


def _read_participants(folder, experiment: str) -> tuple[np.ndarray, list[str]]:
    labels_path = folder / experiment / "labels.npy"
    table_path = folder / experiment / "participants.csv"
    if not labels_path.is_file() or not table_path.is_file():
        raise DataError(f"{folder / experiment}: no labels.npy and participants.csv; rerun the participants stage")
    labels = np.load(labels_path, allow_pickle=False)
    ids = pd.read_csv(table_path, dtype={"id": str}, keep_default_na=False)["id"].tolist()
    return labels, ids


def run(config: Mapping[str, Mapping[str, Any]], ctx: "StageContext") -> str:
    """Write ``<e>_w<m>.npz`` for every experiment ``e`` and window size ``m``.

    Parameters
    ----------
    config : mapping
        ``{experiment: {"window_sizes": [m, ...]}}``.
    ctx : StageContext
        Reads ``ctx.inputs["schedule"]`` and ``ctx.inputs["participants"]``.

    Returns
    -------
    str
        One line: samples, unique windows and the compression ratio per dataset.
    """
    schedules = load_schedules(ctx.inputs["schedule"])
    parts = []
    jobs = [(name, int(m)) for name, section in config.items() for m in section["window_sizes"]]
    with ctx.progress.task("dataset: windows", total=len(jobs)) as task:
        for name, window in jobs:
            if name not in schedules:
                raise DataError(f"{ctx.inputs['schedule']}: no {name} schedule; rerun the schedule stage")
            labels, ids = _read_participants(ctx.inputs["participants"], name)
            dataset = build_dataset(schedules[name], labels, window, ids)
            dataset.save(ctx.output / f"{name}_w{window}.npz")
            parts.append(
                f"{name} w{window}: {dataset.n_samples:,} samples in {dataset.n_unique:,} unique windows "
                f"({dataset.compression_ratio:.1f}x)"
            )
            task.advance()
    return "; ".join(parts)
