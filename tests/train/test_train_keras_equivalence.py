"""Golden check against Keras 3 itself: the paper's stack, when the optional `keras` extra is installed.

Builds each network in Keras as the paper describes it, copies Keras's weights
into the PyTorch network and compares the outputs. Slow (TensorFlow's import)
and optional: run with ``pytest -m slow`` after ``pip install keras tensorflow-cpu``.
"""

import os

import numpy as np
import pytest
import torch

from study.train.networks import GazeLSTM, GazeTransformer, count_parameters

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def keras():
    os.environ.setdefault("KERAS_BACKEND", "tensorflow")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    return pytest.importorskip("keras")


def _t(array):
    return torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32))


@pytest.mark.parametrize(("window", "n_features", "n_classes"), [(24, 28, 5), (30, 18, 3)])
def test_lstm_matches_keras(keras, window, n_features, n_classes):
    layers = keras.layers
    inputs = keras.Input((window, n_features))
    first = layers.LSTM(64, return_sequences=True)
    second = layers.LSTM(64)
    dense = layers.Dense(n_classes, activation="softmax")
    model = keras.Model(inputs, dense(second(first(inputs))))
    net = GazeLSTM(n_features, n_classes)
    assert count_parameters(net) == model.count_params()
    with torch.no_grad():
        for index, layer in enumerate((first, second)):
            kernel, recurrent, bias = (w.numpy() for w in layer.weights)
            getattr(net.lstm, f"weight_ih_l{index}").copy_(_t(kernel.T))
            getattr(net.lstm, f"weight_hh_l{index}").copy_(_t(recurrent.T))
            getattr(net.lstm, f"bias_ih_l{index}").copy_(_t(bias))
        net.head.weight.copy_(_t(dense.weights[0].numpy().T))
        net.head.bias.copy_(_t(dense.weights[1].numpy()))
    x = np.random.default_rng(0).normal(size=(6, window, n_features)).astype(np.float32)
    expected = model.predict(x, verbose=0)
    np.testing.assert_allclose(torch.softmax(net.eval()(_t(x)), dim=1).detach().numpy(), expected, atol=2e-5)


@pytest.mark.parametrize(("window", "n_features", "n_classes"), [(12, 28, 5), (30, 18, 3)])
def test_transformer_matches_keras(keras, window, n_features, n_classes):
    layers, ops = keras.layers, keras.ops

    class LearnedPosition(layers.Layer):
        # Embedding(input_dim=window, output_dim=features) added to the input (paper 3.2.2).
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.embedding = layers.Embedding(window, n_features)

        def call(self, x):
            return x + self.embedding(ops.arange(window))

    position = LearnedPosition()
    inputs = keras.Input((window, n_features))
    x = position(inputs)
    blocks = []
    for _ in range(2):
        parts = (
            layers.MultiHeadAttention(num_heads=2, key_dim=n_features),
            layers.LayerNormalization(epsilon=1e-6),
            layers.Dense(1024, activation="swish"),
            layers.Dense(n_features),
            layers.LayerNormalization(epsilon=1e-6),
        )
        attention, norm_attention, ff_in, ff_out, norm_ff = parts
        res = norm_attention(attention(x, x)) + x
        x = norm_ff(ff_out(ff_in(res))) + res
        blocks.append(parts)
    head = layers.Dense(n_classes, activation="softmax")
    model = keras.Model(inputs, head(layers.GlobalMaxPooling1D()(x)))
    net = GazeTransformer(window, n_features, n_classes)
    assert count_parameters(net) == model.count_params()

    with torch.no_grad():
        net.position.copy_(_t(position.embedding.weights[0].numpy()))
        for block, (attention, norm_attention, ff_in, ff_out, norm_ff) in zip(net.blocks, blocks, strict=True):
            for mine, theirs in (
                (block.attention.query, attention._query_dense),
                (block.attention.key, attention._key_dense),
                (block.attention.value, attention._value_dense),
            ):
                kernel, bias = (w.numpy() for w in theirs.weights)  # (d, heads, key_dim), (heads, key_dim)
                mine.weight.copy_(_t(kernel.reshape(kernel.shape[0], -1).T))
                mine.bias.copy_(_t(bias.reshape(-1)))
            kernel, bias = (w.numpy() for w in attention._output_dense.weights)  # (heads, key_dim, d), (d,)
            block.attention.output.weight.copy_(_t(kernel.reshape(-1, kernel.shape[-1]).T))
            block.attention.output.bias.copy_(_t(bias))
            for mine, theirs in ((block.norm_attention, norm_attention), (block.norm_ff, norm_ff)):
                mine.weight.copy_(_t(theirs.weights[0].numpy()))
                mine.bias.copy_(_t(theirs.weights[1].numpy()))
            for mine, theirs in ((block.ff_in, ff_in), (block.ff_out, ff_out)):
                mine.weight.copy_(_t(theirs.weights[0].numpy().T))
                mine.bias.copy_(_t(theirs.weights[1].numpy()))
        net.head.weight.copy_(_t(head.weights[0].numpy().T))
        net.head.bias.copy_(_t(head.weights[1].numpy()))
    x = np.random.default_rng(1).normal(size=(5, window, n_features)).astype(np.float32)
    expected = model.predict(x, verbose=0)
    np.testing.assert_allclose(torch.softmax(net.eval()(_t(x)), dim=1).detach().numpy(), expected, atol=2e-5)
