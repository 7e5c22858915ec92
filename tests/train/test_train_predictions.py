"""The train stage's ``predictions/<e>.csv``: the chosen network's answers on held-out test windows only.

The stage runs on the tiny protocol's datasets (conftest.py) with LSTMs only, no
baselines and the best fold as predictor (no retraining), so that it stays quick;
the predictions are those of the chosen network's fold runs either way. The
schedule stage's folder beside the datasets gives the frame rates.
"""

import dataclasses
import pickle

import numpy as np
import pandas as pd
import pytest

from study.context import StageContext, missing_files, undeclared_files
from study.dataset import WindowDataset
from study.dataset.files import dataset_name
from study.progress import Progress
from study.schedule.files import load_meta
from study.train import TrainConfig
from study.train.crossval import RunResult, TestPredictions
from study.train.files import PREDICTION_COLUMNS, PUBLISHES, load_metrics, load_predictions, predictions_file
from study.train.jobs import JobCache, cache_folder
from study.train.stage import run

CONFIG = TrainConfig(
    folds=3, architectures=["lstm"], baselines=[], max_epochs=2, patience=1, n_jobs=1, predictor="best_fold"
)


def _run(out, datasets, run_dir):
    out.mkdir()
    inputs = {"dataset": datasets, "schedule": datasets.parent / "schedule"}
    ctx = StageContext("train", 99, inputs, out, Progress(quiet=True), "tiny", run_dir)
    with ctx.progress:
        run(CONFIG, ctx)
    return out


@pytest.fixture(scope="module")
def staged(tmp_path_factory, tiny_datasets):
    """(stage folder, run folder) of one train stage run that kept its jobs' results."""
    root = tmp_path_factory.mktemp("predictions")
    return _run(root / "train", tiny_datasets, root / "run"), root / "run"


@pytest.mark.parametrize("experiment", ["screen", "vr"])
def test_every_row_is_a_test_window_of_its_fold(staged, tiny_datasets, experiment):
    out, _ = staged
    table = load_predictions(out, experiment)
    assert list(table.columns) == list(PREDICTION_COLUMNS)
    info = load_metrics(out)["experiments"][experiment]
    window = info["predictor"]["window"]
    dataset = WindowDataset.load(tiny_datasets / dataset_name(experiment, window))
    # Each unique window of the chosen dataset exactly once, in the fold that held its situation out.
    assert sorted(table["end_frame"]) == sorted(dataset.end_frame.tolist())
    index = {int(e): i for i, e in enumerate(dataset.end_frame)}
    rows = [index[int(e)] for e in table["end_frame"]]
    assert table["situation"].tolist() == dataset.situation[rows].tolist()
    for fold, situation in zip(table["fold"], table["situation"], strict=True):
        assert situation in info["folds"][fold - 1]
        trained = {s for k, test in enumerate(info["folds"]) if k != fold - 1 for s in test}
        assert situation not in trained
    rate = load_meta(tiny_datasets.parent / "schedule", experiment).rate_hz
    assert (table["frame"] == table["end_frame"] + 1).all()
    assert np.allclose(table["time_s"], table["frame"] / rate, atol=1e-6)


@pytest.mark.parametrize("experiment", ["screen", "vr"])
def test_answers_give_back_the_folds_test_accuracy(staged, tiny_datasets, experiment):
    out, _ = staged
    table = load_predictions(out, experiment)
    chosen = load_metrics(out)["experiments"][experiment]["predictor"]
    dataset = WindowDataset.load(tiny_datasets / dataset_name(experiment, chosen["window"]))
    names = list(dataset.target_names)
    index = {int(e): i for i, e in enumerate(dataset.end_frame)}
    counts = dataset.counts[[index[int(e)] for e in table["end_frame"]]]
    predicted = np.array([names.index(n) for n in table["predicted"]])
    majority = np.array([names.index(n) for n in table["majority"]])
    assert (table["n_samples"] == counts.sum(axis=1)).all() and (table["n_majority"] == counts.max(axis=1)).all()
    assert (counts[np.arange(len(counts)), majority] == counts.max(axis=1)).all()
    assert (table["correct"] == (predicted == majority)).all()
    # Count-weighted top-1 from the answers is metrics.csv's test top-1 of each fold.
    metrics = pd.read_csv(out / "metrics.csv")
    for fold, part in table.groupby("fold"):
        rows = (table["fold"] == fold).to_numpy()
        mine = counts[rows][np.arange(rows.sum()), predicted[rows]].sum() / counts[rows].sum()
        written = metrics[
            (metrics["experiment"] == experiment)
            & (metrics["model"] == chosen["architecture"])
            & (metrics["window"] == chosen["window"])
            & (metrics["fold"] == fold)
            & (metrics["split"] == "test")
            & (metrics["top_k"] == 1)
        ]["accuracy"]
        assert len(part) and mine == pytest.approx(float(written.iloc[0]), abs=1e-6)


def test_the_stage_declares_the_predictions(staged):
    out, _ = staged
    assert predictions_file(out, "vr").is_file() and predictions_file(out, "screen").is_file()
    assert undeclared_files(out, PUBLISHES) == [] and missing_files(out, PUBLISHES) == []


def test_kept_results_without_predictions_leave_the_file_out_and_the_numbers_alone(staged, tiny_datasets, tmp_path):
    out, run_dir = staged
    cache = JobCache(cache_folder(run_dir, "train"))
    # Rewrite every kept result as a stage without the field wrote it: no test_predictions in the pickle.
    stripped = 0
    for key in cache.keys():
        kept = pickle.loads(cache.path(key).read_bytes())
        result = kept["result"]
        if isinstance(result, RunResult):
            result.__dict__.pop("test_predictions")
            stripped += 1
        cache.path(key).write_bytes(pickle.dumps(kept))
    assert stripped >= 6  # 3 folds of the LSTM per dataset
    again = _run(tmp_path / "again", tiny_datasets, run_dir)
    # No file at all (a rerun job would have brought its answers back): the report leaves Figure 7 out.
    assert load_predictions(again, "screen") is None and load_predictions(again, "vr") is None
    assert not (again / "predictions").exists()
    for name in ("metrics.csv", "summary.csv", "metrics.json"):
        assert (again / name).read_bytes() == (out / name).read_bytes()
    assert undeclared_files(again, PUBLISHES) == [] and missing_files(again, PUBLISHES) == []


def test_a_pickled_result_without_the_field_reads_back_none():
    answers = TestPredictions(np.array([5, 9]), np.array([1, 0], dtype=np.int8))
    result = RunResult("vr", "lstm", 8, 0, 1, 1, [0.5], [1.0], [0.1], {1: 0.5}, None, {1: 0.5}, 3, 9, 4)
    result = dataclasses.replace(result, test_predictions=answers)
    assert pickle.loads(pickle.dumps(result)).test_predictions.predicted.tolist() == [1, 0]
    result.__dict__.pop("test_predictions")
    assert pickle.loads(pickle.dumps(result)).test_predictions is None
