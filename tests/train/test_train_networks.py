"""The paper's networks: Keras parameter counts and the Keras layer structure."""

import pytest
import torch

from study.errors import ProtocolError
from study.train.networks import (
    GazeLSTM,
    GazeTransformer,
    KerasMultiHeadAttention,
    build_model,
    count_parameters,
)


@pytest.mark.parametrize(
    ("architecture", "window", "n_features", "n_classes", "expected"),
    [
        # Paper 3.2.1: 57,157 (screen, 4 x 7 features, 5 targets) and 54,467 (VR, 3 x 6, 3 targets).
        ("lstm", 24, 28, 5, 57157),
        ("lstm", 30, 18, 3, 54467),
        # Paper 3.2.2: 130,433 (screen, window 12) and 81,989 (VR, window 30).
        ("transformer", 12, 28, 5, 130433),
        ("transformer", 30, 18, 3, 81989),
    ],
)
def test_parameter_counts_match_the_paper(architecture, window, n_features, n_classes, expected):
    assert count_parameters(build_model(architecture, window, n_features, n_classes)) == expected


def test_lstm_count_by_keras_formula():
    # Keras: 4 * (units * (inputs + units) + units) per layer, one bias per gate.
    units, inputs, classes = 64, 28, 5
    keras = 4 * (units * (inputs + units) + units) + 4 * (units * (2 * units) + units) + units * classes + classes
    model = GazeLSTM(inputs, classes)
    assert count_parameters(model) == keras
    # PyTorch's second bias is there but zero and frozen.
    for layer in range(2):
        second = getattr(model.lstm, f"bias_hh_l{layer}")
        assert not second.requires_grad and float(second.abs().sum()) == 0.0
        first = getattr(model.lstm, f"bias_ih_l{layer}")
        # Keras's unit_forget_bias: forget gate (second quarter) starts at 1, the rest at 0.
        assert torch.equal(first[units : 2 * units], torch.ones(units))
        assert float(first.detach()[:units].abs().sum() + first.detach()[2 * units :].abs().sum()) == 0.0


def test_frozen_bias_stays_zero_through_training():
    torch.manual_seed(0)
    model = GazeLSTM(6, 3)
    optimiser = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=0.1)
    for _ in range(3):
        loss = model(torch.randn(4, 5, 6)).square().sum()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    assert float(model.lstm.bias_hh_l0.abs().sum() + model.lstm.bias_hh_l1.abs().sum()) == 0.0


def test_keras_attention_projects_each_head_to_key_dim():
    attention = KerasMultiHeadAttention(d_model=28, num_heads=2, key_dim=28)
    # Keras MultiHeadAttention(num_heads=2, key_dim=28) on 28 features: 3 * (28*56 + 56) + 56*28 + 28.
    assert count_parameters(attention) == 3 * (28 * 56 + 56) + 56 * 28 + 28 == 6468
    assert attention(torch.randn(3, 12, 28)).shape == (3, 12, 28)


def test_transformer_positional_embedding_is_window_by_features():
    model = GazeTransformer(30, 18, 3)
    assert tuple(model.position.shape) == (30, 18)
    # Everything else does not depend on the window: the counts differ by the embedding only.
    assert count_parameters(GazeTransformer(48, 28, 5)) - count_parameters(GazeTransformer(12, 28, 5)) == 36 * 28


@pytest.mark.parametrize("architecture", ["lstm", "transformer"])
def test_outputs_are_logits_per_class(architecture):
    torch.manual_seed(0)
    model = build_model(architecture, 12, 28, 5)
    assert model(torch.randn(7, 12, 28)).shape == (7, 5)


def test_unknown_architecture_is_a_protocol_error():
    with pytest.raises(ProtocolError, match="models.architectures: unknown architecture 'gru'"):
        build_model("gru", 12, 28, 5)
