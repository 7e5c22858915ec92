"""Seconds per pass over the training samples: one row per sample vs unique windows with counts.

The issue's reference (screen LSTM, window 24, batch 20, one epoch over 160k
samples, measured on this 2-core machine): PyTorch nn.LSTM one row per sample
about 40 s; Keras 3 on TensorFlow CPU 57 to 103 s. Target: a pass at least 20x
faster than Keras's epoch, both modes reaching the same test accuracy within
1 point, with the same early stopping (patience 10).

Run::

    .venv/bin/python benchmarks/train_speed.py            # timing and training to early stopping
    .venv/bin/python benchmarks/train_speed.py --quick    # timing only

Data: the paper protocol's dataset stage output (``runs/paper/dataset``) when
it exists, else a synthetic dataset of the paper's size (128 scenarios of 5 s
at 24 fps, 15 participants). One fold of the situation-grouped CV: the same
windows, normalisation, initial weights and early-stopping split for both
modes. Passes are timed alternately (per-sample, unique, per-sample, ...) so
that a busy machine slows both alike; every run uses one torch thread, as the
train stage's workers do.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from study.train.folds import situation_folds, validation_situations  # noqa: E402
from study.train.metrics import TOP_K, top_k_accuracy  # noqa: E402
from study.train.networks import build_model  # noqa: E402
from study.train.training import TrainSettings, fit, normalisation, normalise, predict_proba  # noqa: E402
from study.seeds import make_rng  # noqa: E402

KERAS_EPOCH_S = (57.0, 103.0)  # the measurement on this machine
TORCH_PER_SAMPLE_EPOCH_S = 40.0


def _dataset(experiment: str, window: int):
    from study.dataset import WindowDataset

    path = ROOT / "runs" / "paper" / "dataset" / f"{experiment}_w{window}.npz"
    if path.is_file():
        return WindowDataset.load(path), f"{path.relative_to(ROOT)}"
    from study.train._synthetic import synthetic_dataset

    return synthetic_dataset(experiment, window, seed=0), "synthetic, paper-sized (runs/paper/dataset not built)"


def _one_pass(model: torch.nn.Module, x, counts, mode: str, seed: int) -> float:
    settings = TrainSettings(max_epochs=1, mode=mode)
    result = fit(model, x, counts, settings, seed=seed)
    return result.seconds[0]


def _keras_epoch(x_train: np.ndarray, counts: np.ndarray, n_features: int, n_classes: int) -> float | None:
    try:
        os.environ.setdefault("KERAS_BACKEND", "tensorflow")
        import keras  # noqa: F401
    except Exception:
        return None
    from study.train.training import expand_counts

    window_index, label = expand_counts(counts)
    model = keras.Sequential([
        keras.Input(shape=x_train.shape[1:]),
        keras.layers.LSTM(64, return_sequences=True),
        keras.layers.LSTM(64),
        keras.layers.Dense(n_classes, activation="softmax"),
    ])
    model.compile(optimizer=keras.optimizers.Adam(0.001), loss="sparse_categorical_crossentropy")
    xs = x_train[window_index]
    start = time.perf_counter()
    model.fit(xs, label, batch_size=20, epochs=1, verbose=0)
    return time.perf_counter() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--architecture", default="lstm", choices=["lstm", "transformer"])
    parser.add_argument("--experiment", default="screen", choices=["screen", "vr"])
    parser.add_argument("--window", type=int, default=24)
    parser.add_argument("--fold", type=int, default=0)
    parser.add_argument("--passes", type=int, default=3, help="timed passes per mode")
    parser.add_argument("--quick", action="store_true", help="time passes only, no training to early stopping")
    args = parser.parse_args()
    torch.set_num_threads(1)

    dataset, source = _dataset(args.experiment, args.window)
    folds = situation_folds(dataset.situation, 10, make_rng(0, "folds", args.experiment))
    train_situations = folds.train_situations(args.fold)
    val = validation_situations(train_situations, 0.1, make_rng(0, "validation", args.experiment, args.fold))
    test_mask = np.isin(dataset.situation, folds.test_situations[args.fold])
    val_mask = np.isin(dataset.situation, val)
    train_mask = ~test_mask & ~val_mask
    windows = dataset.windows()
    mean, std = normalisation(windows[train_mask], dataset.counts[train_mask])
    x_train, x_val, x_test = (normalise(windows[m], mean, std) for m in (train_mask, val_mask, test_mask))
    c_train, c_val, c_test = (dataset.counts[m] for m in (train_mask, val_mask, test_mask))
    n_samples = int(c_train.sum())
    torch.manual_seed(1)
    initial = build_model(args.architecture, args.window, windows.shape[2], dataset.n_classes)

    print(f"data: {source}")
    print(f"{args.experiment} {args.architecture} window {args.window}, fold {args.fold + 1} of 10: "
          f"{n_samples} training samples in {len(c_train)} unique windows "
          f"({n_samples / len(c_train):.1f} samples per window); batch 20, one torch thread")

    times: dict[str, list[float]] = {"per_sample": [], "unique": []}
    for p in range(args.passes):
        for mode in times:
            times[mode].append(_one_pass(copy.deepcopy(initial), x_train, c_train, mode, seed=100 + p))
    per_sample_s = statistics.median(times["per_sample"])
    unique_s = statistics.median(times["unique"])
    keras_s = _keras_epoch(windows[train_mask], c_train, windows.shape[2], dataset.n_classes) \
        if args.architecture == "lstm" else None

    rows = {}
    if not args.quick:
        for mode in times:
            model = copy.deepcopy(initial)
            start = time.perf_counter()
            result = fit(model, x_train, c_train, TrainSettings(mode=mode), seed=7, monitor=(x_val, c_val))
            total = time.perf_counter() - start
            probabilities = predict_proba(model, x_test)
            rows[mode] = {
                "epochs": result.epochs,
                "best": result.best_epoch,
                "total_s": total,
                "test": [top_k_accuracy(probabilities, c_test, k) for k in TOP_K],
            }

    print()
    print(f"{'':34}{'per-sample':>14}{'unique windows':>16}{'Keras (issue)':>16}")
    keras_ref = f"{KERAS_EPOCH_S[0]:.0f}-{KERAS_EPOCH_S[1]:.0f}"
    print(f"{'seconds per pass (median of %d)' % args.passes:34}{per_sample_s:14.2f}{unique_s:16.2f}{keras_ref:>16}")
    if keras_s is not None:
        print(f"{'seconds per pass, Keras here':34}{'':14}{'':16}{keras_s:16.2f}")
    else:
        print("  (Keras column from the issue: keras/tensorflow are not installed here, so not rerun)")
    print(f"{'speed-up over per-sample':34}{'1.0x':>14}{per_sample_s / unique_s:15.1f}x")
    print(f"{'speed-up over Keras epoch (issue)':34}{'':14}{KERAS_EPOCH_S[0] / unique_s:9.0f}-{KERAS_EPOCH_S[1] / unique_s:.0f}x"
          f"{'target >= 20x':>16}")
    if keras_s is not None:
        print(f"{'speed-up over Keras epoch (here)':34}{keras_s / per_sample_s:13.1f}x{keras_s / unique_s:15.1f}x"
              f"{'target >= 20x':>16}")
    if per_sample_s > 0:
        scale = n_samples / 160_000
        print(f"{'per-sample pass vs issue (40 s)':34}{per_sample_s / scale:14.1f}  (scaled to 160k samples)")
    if rows:
        for label, key in (("epochs (best epoch)", None), ("total training time, s", "total_s")):
            values = [f"{rows[m]['epochs']} ({rows[m]['best']})" if key is None else f"{rows[m][key]:.1f}"
                      for m in times]
            print(f"{label:34}{values[0]:>14}{values[1]:>16}")
        for i, k in enumerate(TOP_K):
            a, b = rows["per_sample"]["test"][i], rows["unique"]["test"][i]
            print(f"{'test top-%d accuracy' % k:34}{100 * a:13.1f}%{100 * b:15.1f}%   difference {100 * (b - a):+.1f} pt")
        diff = abs(rows["per_sample"]["test"][0] - rows["unique"]["test"][0])
        print(f"\ntop-1 agreement within 1 point: {'yes' if diff <= 0.01 else 'NO'} ({100 * diff:.2f} pt)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
