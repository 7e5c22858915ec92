"""The paper's two gaze networks, parameterised and initialised as Keras builds them.

Both take a window of shape ``(batch, window, n_features)`` (normalised
features, person-major per frame) and return class logits of shape
``(batch, n_classes)``; the softmax of the paper's output layer is applied by the
loss and by the exported predictor.

Keras and PyTorch differ in two places that change parameter counts:

* Keras's LSTM has one bias per gate, PyTorch's ``nn.LSTM`` two (``b_ih`` and
  ``b_hh``). :class:`GazeLSTM` keeps ``nn.LSTM`` (its fused oneDNN kernels are
  the fastest LSTM on a CPU) and zeroes and freezes ``b_hh``, so the trainable
  parameters are exactly Keras's: ``4 * (units * (inputs + units) + units)`` per
  layer.
* Keras's ``MultiHeadAttention(num_heads=2, key_dim=F)`` projects queries, keys
  and values to ``num_heads * key_dim`` and back to F with its own output
  projection; ``nn.MultiheadAttention`` splits F between the heads instead.
  :class:`KerasMultiHeadAttention` follows Keras.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from study.errors import ProtocolError

LSTM_UNITS = 64
"""Units of each LSTM layer (paper 3.2.1)."""

TRANSFORMER_HEADS = 2
TRANSFORMER_FF_UNITS = 1024
TRANSFORMER_BLOCKS = 2
LAYER_NORM_EPS = 1e-6
"""Layer-norm epsilon of the Keras time-series Transformer example the paper's encoder follows."""


def _glorot_(weight: torch.Tensor) -> None:
    # Keras's default kernel initialiser; torch's (out, in) layout gives the same fans.
    nn.init.xavier_uniform_(weight)


def _keras_dense(layer: nn.Linear) -> nn.Linear:
    _glorot_(layer.weight)
    nn.init.zeros_(layer.bias)
    return layer


class GazeLSTM(nn.Module):
    """Two stacked LSTM layers of 64 tanh units and a dense output layer (paper 3.2.1, Figure 3).

    Parameters
    ----------
    n_features : int
        Values per frame: 28 on the screen (4 people x 7 features), 18 in VR (3 x 6).
    n_classes : int
        Targets: 5 on the screen (4 people and the box), 3 in VR.
    units : int
        Units per LSTM layer (the paper's 64).

    Notes
    -----
    Initialised as Keras initialises ``LSTM`` and ``Dense``: Glorot-uniform
    input kernels, orthogonal recurrent kernels, zero biases with the forget
    gate's set to 1 (``unit_forget_bias``); gate order i, f, g, o is the same in
    both libraries. ``b_hh`` is zero and frozen (see the module docstring).

    Examples
    --------
    >>> count_parameters(GazeLSTM(28, 5))
    57157
    >>> count_parameters(GazeLSTM(18, 3))
    54467
    """

    def __init__(self, n_features: int, n_classes: int, units: int = LSTM_UNITS) -> None:
        super().__init__()
        self.lstm = nn.LSTM(n_features, units, num_layers=2, batch_first=True)
        self.head = _keras_dense(nn.Linear(units, n_classes))
        for layer in range(self.lstm.num_layers):
            _glorot_(getattr(self.lstm, f"weight_ih_l{layer}"))
            # Orthogonal on torch's (4H, H) gives orthonormal columns, i.e. Keras's (H, 4H) with orthonormal rows.
            nn.init.orthogonal_(getattr(self.lstm, f"weight_hh_l{layer}"))
            bias = getattr(self.lstm, f"bias_ih_l{layer}")
            with torch.no_grad():
                bias.zero_()
                bias[units : 2 * units] = 1.0
            second = getattr(self.lstm, f"bias_hh_l{layer}")
            with torch.no_grad():
                second.zero_()
            second.requires_grad_(False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(x)
        return self.head(out[:, -1])


class KerasMultiHeadAttention(nn.Module):
    """Self-attention as Keras's ``MultiHeadAttention(num_heads, key_dim)`` computes it.

    Queries, keys and values are each projected from ``d_model`` to
    ``num_heads * key_dim`` (with biases), attention is scaled by
    ``1 / sqrt(key_dim)``, and an output projection maps ``num_heads * key_dim``
    back to ``d_model``: ``4 * d * h * k + 3 * h * k + d`` parameters.
    """

    def __init__(self, d_model: int, num_heads: int, key_dim: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.key_dim = key_dim
        inner = num_heads * key_dim
        self.query = _keras_dense(nn.Linear(d_model, inner))
        self.key = _keras_dense(nn.Linear(d_model, inner))
        self.value = _keras_dense(nn.Linear(d_model, inner))
        self.output = _keras_dense(nn.Linear(inner, d_model))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, steps, _ = x.shape

        def heads(t: torch.Tensor) -> torch.Tensor:
            return t.view(batch, steps, self.num_heads, self.key_dim).transpose(1, 2)

        attended = F.scaled_dot_product_attention(heads(self.query(x)), heads(self.key(x)), heads(self.value(x)))
        return self.output(attended.transpose(1, 2).reshape(batch, steps, self.num_heads * self.key_dim))


class EncoderBlock(nn.Module):
    """One encoder block of the paper's Transformer (3.2.2).

    ``x = LayerNorm(MHA(inputs)); res = x + inputs;
    y = LayerNorm(Dense_F(swish(Dense_1024(res)))); return y + res``: the
    block of Keras's time-series Transformer example with the paper's Dense
    layers and swish.

    Notes
    -----
    The parameter counts (130,433 and 81,989) fix the layers, not their
    order or activations: layer norms and activations have the same
    parameters wherever they sit. The placement above (normalise each
    sub-layer's output, then add the residual) is the Keras example's; the
    second dense layer is linear, as in that example and as the issue states
    ("1024 units with swish, then number of features"); the paper's sentence
    can also be read as swish on both.
    """

    def __init__(self, d_model: int, num_heads: int = TRANSFORMER_HEADS, ff_units: int = TRANSFORMER_FF_UNITS) -> None:
        super().__init__()
        self.attention = KerasMultiHeadAttention(d_model, num_heads, key_dim=d_model)
        self.norm_attention = nn.LayerNorm(d_model, eps=LAYER_NORM_EPS)
        self.ff_in = _keras_dense(nn.Linear(d_model, ff_units))
        self.ff_out = _keras_dense(nn.Linear(ff_units, d_model))
        self.norm_ff = nn.LayerNorm(d_model, eps=LAYER_NORM_EPS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        res = self.norm_attention(self.attention(x)) + x
        return self.norm_ff(self.ff_out(F.silu(self.ff_in(res)))) + res


class GazeTransformer(nn.Module):
    """The paper's Transformer (3.2.2, Figure 4): no input embedding, learned positions, 2 blocks, max pooling.

    Parameters
    ----------
    window : int
        Frames per window; the positional embedding has one row per frame.
    n_features, n_classes : int
        As for :class:`GazeLSTM`.

    Examples
    --------
    >>> count_parameters(GazeTransformer(12, 28, 5))
    130433
    >>> count_parameters(GazeTransformer(30, 18, 3))
    81989
    """

    def __init__(self, window: int, n_features: int, n_classes: int) -> None:
        super().__init__()
        # Keras Embedding(input_dim=window, output_dim=F): uniform(-0.05, 0.05) initialisation.
        self.position = nn.Parameter(torch.empty(window, n_features).uniform_(-0.05, 0.05))
        self.blocks = nn.Sequential(*(EncoderBlock(n_features) for _ in range(TRANSFORMER_BLOCKS)))
        self.head = _keras_dense(nn.Linear(n_features, n_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        encoded = self.blocks(x + self.position)
        return self.head(encoded.amax(dim=1))


def build_model(architecture: str, window: int, n_features: int, n_classes: int) -> nn.Module:
    """A fresh, Keras-initialised network (seed torch first for reproducible weights).

    Parameters
    ----------
    architecture : {"lstm", "transformer"}
    window : int
        Frames per window.
    n_features : int
        Values per frame (persons x per-person features).
    n_classes : int
        Number of gaze targets.

    Examples
    --------
    >>> count_parameters(build_model("lstm", 24, 28, 5))
    57157
    """
    if architecture == "lstm":
        return GazeLSTM(n_features, n_classes)
    if architecture == "transformer":
        return GazeTransformer(window, n_features, n_classes)
    raise ProtocolError(f"models.architectures: unknown architecture {architecture!r} (expected lstm or transformer)")


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters, as Keras's ``model.summary()`` counts them."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
