"""Protocol section for the gaze models (paper section 3.2).

Owned by the models issue; this is the foundation's first version.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, PositiveFloat, PositiveInt

from study._config import StrictModel


class ModelsConfig(StrictModel):
    """Architectures, training and cross-validation; defaults are the paper's."""

    architectures: list[Literal["lstm", "transformer"]] = Field(default_factory=lambda: ["lstm", "transformer"])
    folds: PositiveInt = 10
    max_epochs: PositiveInt = 100
    batch_size: PositiveInt = 20
    learning_rate: PositiveFloat = 0.001
    patience: PositiveInt = 10
    early_stopping: Literal["validation", "test"] = "validation"
    n_jobs: int = 1
