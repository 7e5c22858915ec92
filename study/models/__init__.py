"""Gaze models (paper sections 3.2, 4.1, 4.2 and 5): the paper's LSTM and Transformer,
situation-grouped cross-validation, the attention-equation baselines, and the
deployable :class:`GazePredictor`.

The train stage is :func:`run`; ``study models PROTOCOL`` prints the configured
networks with their parameter counts (:func:`study.models.cli.print_models`).
"""

from study.models.baselines import (
    AdditiveAttention,
    MajorityClass,
    MultiplicativeAttention,
    NearestPerson,
    make_baseline,
)
from study.models.config import ModelsConfig
from study.models.folds import Folds, situation_folds, validation_situations
from study.models.metrics import oracle_accuracy, top_k_accuracy
from study.models.networks import GazeLSTM, GazeTransformer, build_model, count_parameters
from study.models.predictor import GazePredictor, export_predictor
from study.models.stage import run
from study.models.training import TrainSettings, count_weighted_loss, fit, per_sample_loss

__all__ = [
    "AdditiveAttention",
    "Folds",
    "GazeLSTM",
    "GazePredictor",
    "GazeTransformer",
    "MajorityClass",
    "ModelsConfig",
    "MultiplicativeAttention",
    "NearestPerson",
    "TrainSettings",
    "build_model",
    "count_parameters",
    "count_weighted_loss",
    "export_predictor",
    "fit",
    "make_baseline",
    "oracle_accuracy",
    "per_sample_loss",
    "run",
    "situation_folds",
    "top_k_accuracy",
    "validation_situations",
]
