"""Protocol section ``models``: the gaze networks, their training and their evaluation.

Every default is the paper's (sections 3.2, 3.2.1, 3.2.2 and 5) where the paper
gives a value; where it does not, the default says why it is what it is.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, PositiveFloat, PositiveInt, field_validator

from study._config import StrictModel

Architecture = Literal["lstm", "transformer"]
Baseline = Literal["mashaghi", "aliasghari", "majority", "nearest"]

ARCHITECTURES: tuple[str, ...] = ("lstm", "transformer")
BASELINES: tuple[str, ...] = ("mashaghi", "aliasghari", "majority", "nearest")


class TrainConfig(StrictModel):
    """Architectures, training, cross-validation, baselines and the exported predictors.

    Notes
    -----
    *Batch and epoch in count-weighted training* (``training: unique``, the
    default). A batch is ``batch_size`` unique windows, each carrying every
    sample (participant x frame) that shares it, weighted by its label counts;
    an epoch is one pass over every unique window, so over every sample
    exactly once, as a Keras epoch is. The loss of a batch is the samples'
    summed cross-entropy divided by the expected number of samples in a batch
    (``batch_size * n_samples / n_windows``), which makes the batch gradient an
    unbiased estimate of the per-sample objective's gradient and the epoch's
    summed loss equal to the per-sample mean loss. The optimiser therefore
    takes ``n_windows / batch_size`` steps per epoch instead of
    ``n_samples / batch_size``: each step sees the full label distribution of
    its 20 windows rather than one label each of 20 samples. Epochs, patience
    and the stopping rule are the same in both modes; ``training: per_sample``
    trains on one row per sample for comparison.
    """

    architectures: Annotated[list[Architecture], Field(min_length=1)] = Field(
        default_factory=lambda: list(ARCHITECTURES),
        description="Networks to train: lstm (two LSTM layers of 64 tanh units, paper 3.2.1) and/or "
        "transformer (two encoder blocks, paper 3.2.2).",
    )
    folds: Annotated[int, Field(ge=2, le=100)] = Field(
        10,
        description="Folds of the cross-validation, partitioned by social situation: every situation "
        "is in exactly one test fold (paper 3.2: 10-fold).",
    )
    max_epochs: Annotated[int, Field(gt=0, le=100_000)] = Field(
        100,
        description="Upper bound on epochs; early stopping ends training first (the paper gives no bound).",
    )
    batch_size: Annotated[int, Field(gt=0, le=1_000_000)] = Field(
        20,
        description="Samples per batch (training: per_sample) or unique windows per batch "
        "(training: unique; see the notes of TrainConfig). Paper: 20.",
    )
    learning_rate: PositiveFloat = Field(0.001, description="Adam's learning rate (paper: 0.001).")
    patience: PositiveInt = Field(
        10, description="Early stopping: epochs without a gain in monitored accuracy before stopping (paper: 10)."
    )
    early_stopping: Literal["validation", "test"] = Field(
        "validation",
        description="What early stopping monitors: 'validation' holds out validation_fraction of each "
        "fold's training situations; 'test' monitors the test fold, as the paper did, which leaks the "
        "test fold into model selection.",
    )
    validation_fraction: Annotated[float, Field(gt=0.0, le=0.5)] = Field(
        0.1,
        description="early_stopping validation: share of each fold's training situations held out for "
        "early stopping (at least one situation).",
    )
    restore_best_weights: bool = Field(
        True,
        description="After early stopping, go back to the weights of the best monitored epoch "
        "(the paper does not say; Keras's default would keep the last epoch's weights).",
    )
    training: Literal["unique", "per_sample"] = Field(
        "unique",
        description="unique: one row per distinct window with a count-weighted loss (the same objective "
        "as one row per sample, far fewer rows); per_sample: one row per participant and frame.",
    )
    baselines: list[Baseline] = Field(
        default_factory=lambda: list(BASELINES),
        description="Baselines evaluated on the same folds: mashaghi (multiplicative attention equation, "
        "paper eq. 1), aliasghari (additive attention equation, eq. 2), majority (the most frequent "
        "training label), nearest (the closest present person).",
    )
    baseline_generations: Annotated[int, Field(gt=0, le=100_000)] = Field(
        100, description="Generations of scipy's differential_evolution when fitting an attention equation."
    )
    baseline_population: Annotated[int, Field(ge=5, le=10_000)] = Field(
        15, description="differential_evolution's popsize (population = popsize x parameters)."
    )
    predictor: Literal["retrain", "best_fold"] = Field(
        "retrain",
        description="The exported model of each experiment (best architecture and window by mean test "
        "top-1): retrain it on every situation, early-stopped on a validation split; or take the fold "
        "model with the highest test top-1 (selected on test data).",
    )
    n_jobs: int = Field(
        -1,
        description="Parallel worker processes for folds and configurations (joblib; -1: one per CPU). "
        "Each run uses one torch thread, so results do not depend on n_jobs.",
    )

    @field_validator("n_jobs")
    @classmethod
    def _check_n_jobs(cls, value: int) -> int:
        if value == 0 or value < -1:
            raise ValueError("must be a positive number of workers or -1 (one per CPU)")
        return value

    @field_validator("architectures", "baselines")
    @classmethod
    def _no_duplicates(cls, value: list[str]) -> list[str]:
        if len(set(value)) != len(value):
            raise ValueError(f"each entry may appear once, got {value}")
        return value
