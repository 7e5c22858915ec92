"""The protocol's models section: the paper's defaults, and one clear line for each bad value."""

import textwrap

import pytest

from study.errors import ProtocolError
from study.protocol import load_protocol
from study.train import TrainConfig


def test_defaults_are_the_papers():
    config = TrainConfig()
    assert config.architectures == ["lstm", "transformer"]
    assert (config.folds, config.batch_size, config.learning_rate, config.patience) == (10, 20, 0.001, 10)
    assert config.early_stopping == "validation" and config.training == "unique"
    assert config.baselines == ["mashaghi", "aliasghari", "majority", "nearest"]


def _protocol(tmp_path, models: str):
    path = tmp_path / "p.yaml"
    path.write_text("name: t\nseed: 1\nexperiments:\n  vr: {}\nmodels:\n" + textwrap.indent(models, "  "))
    return path


@pytest.mark.parametrize(
    ("models", "message"),
    [
        ("n_jobs: 0\n", r"p.yaml:6: models.n_jobs: must be a positive number of workers or -1 \(one per CPU\), got 0"),
        ("folds: 1\n", r"p.yaml:6: models.folds: must be >= 2, got 1"),
        ("architectures: [lstm, lstm]\n", r"p.yaml:6: models.architectures: each entry may appear once"),
        ("architectures: []\n", r"p.yaml:6: models.architectures: list should have at least 1 item"),
        (
            "architectures: [gru]\n",
            r"p.yaml:6: models.architectures\[0\]: must be one of 'lstm' or 'transformer', got 'gru'",
        ),
        ("early_stopping: train\n", r"p.yaml:6: models.early_stopping: must be one of 'validation' or 'test'"),
        ("validation_fraction: 0.7\n", r"p.yaml:6: models.validation_fraction: must be <= 0.5, got 0.7"),
        ("baselines: [oracle]\n", r"p.yaml:6: models.baselines\[0\]: must be one of"),
        ("training: batched\n", r"p.yaml:6: models.training: must be one of 'unique' or 'per_sample'"),
        ("learning_rate: -0.5\n", r"p.yaml:6: models.learning_rate: must be a positive number, got -0.5"),
        ("epochs: 3\n", r"p.yaml:6: models.epochs: unknown key"),
    ],
)
def test_bad_values_are_one_line_protocol_errors(tmp_path, models, message):
    with pytest.raises(ProtocolError, match=message):
        load_protocol(_protocol(tmp_path, models))


def test_shipped_protocols_load(repo_root):
    for name in ("paper.yaml", "demo.yaml"):
        assert isinstance(load_protocol(repo_root / "protocols" / name).models, TrainConfig)
