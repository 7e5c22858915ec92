"""Gaze models (paper sections 3.2, 4.1, 4.2 and 5): the paper's LSTM and Transformer,
situation-grouped cross-validation, the attention-equation baselines, and the
deployable :class:`GazePredictor`.

The train stage is :func:`run` (:mod:`study.models.stage`); ``study models
PROTOCOL`` prints the configured networks with their parameter counts
(:func:`study.models.cli.print_models`). Names are imported on first use, so
that loading a protocol (which imports :mod:`study.models.config`) does not
import torch.
"""

from __future__ import annotations

from study._lazy import lazy_exports

_EXPORTS = {
    "AdditiveAttention": "study.models.baselines",
    "Folds": "study.models.folds",
    "GazeLSTM": "study.models.networks",
    "GazePredictor": "study.models.predictor",
    "GazeTransformer": "study.models.networks",
    "MajorityClass": "study.models.baselines",
    "ModelsConfig": "study.models.config",
    "MultiplicativeAttention": "study.models.baselines",
    "NearestPerson": "study.models.baselines",
    "TrainSettings": "study.models.training",
    "build_model": "study.models.networks",
    "count_parameters": "study.models.networks",
    "count_weighted_loss": "study.models.training",
    "export_predictor": "study.models.predictor",
    "fit": "study.models.training",
    "make_baseline": "study.models.baselines",
    "oracle_accuracy": "study.models.metrics",
    "per_sample_loss": "study.models.training",
    "print_models": "study.models.cli",
    "run": "study.models.stage",
    "situation_folds": "study.models.folds",
    "top_k_accuracy": "study.models.metrics",
    "validation_situations": "study.models.folds",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
