"""The train stage end to end on tiny synthetic datasets."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from study.errors import DataError
from study.train import GazePredictor, TrainConfig, run
from study.train._synthetic import synthetic_dataset
from study.progress import Progress
from study.runner import StageContext

DATASETS = (("screen", 6), ("screen", 10), ("vr", 8))


def _datasets(folder):
    folder.mkdir()
    for experiment, window in DATASETS:
        dataset = synthetic_dataset(experiment, window, n_situations=9, situation_frames=30, n_participants=3, seed=4)
        dataset.save(folder / f"{experiment}_w{window}.npz")
    return folder


def _run(tmp_path, config, datasets):
    out = tmp_path / "out"
    out.mkdir()
    ctx = StageContext("train", 99, {"dataset": datasets}, out, Progress(quiet=True), "tiny")
    with ctx.progress:
        summary = run(config, ctx)
    return out, summary


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("stage")
    config = TrainConfig(folds=3, max_epochs=2, patience=1, n_jobs=2, baseline_generations=5,
                          baseline_population=5)
    out, summary = _run(tmp_path, config, _datasets(tmp_path / "dataset"))
    return config, out, summary


def test_writes_every_output(stage):
    _, out, summary = stage
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == [
        "figures/screen_accuracy.svg", "figures/screen_comparison.svg", "figures/vr_accuracy.svg",
        "figures/vr_comparison.svg", "metrics.csv", "metrics.json", "predictors/screen.pt", "predictors/vr.pt",
        "summary.csv",
    ]
    assert summary.startswith("screen: ") and "; vr: " in summary and "early stopping on val" in summary
    assert "<svg" in (out / "figures/screen_accuracy.svg").read_text()


def test_metrics_cover_every_model_fold_split_and_attempt(stage):
    _, out, _ = stage
    table = pd.read_csv(out / "metrics.csv")
    # Per dataset: 2 networks + 4 baselines + the oracle, x 3 folds x 2 splits x 3 attempts.
    assert len(table) == len(DATASETS) * 7 * 3 * 2 * 3
    per_model = table.groupby(["experiment", "window", "model"]).size()
    assert set(per_model) == {18}
    assert set(table["model"]) == {"lstm", "transformer", "mashaghi", "aliasghari", "majority", "nearest", "oracle"}
    wide = table.pivot_table(index=["experiment", "window", "model", "fold", "split"], columns="top_k",
                             values="accuracy")
    assert ((wide[1] <= wide[2] + 1e-12) & (wide[2] <= wide[3] + 1e-12)).all()
    # Nothing beats the oracle ceiling on the same test fold.
    test1 = table[(table["split"] == "test") & (table["top_k"] == 1)]
    oracle = test1[test1["model"] == "oracle"].set_index(["experiment", "window", "fold"])["accuracy"]
    for row in test1[test1["model"] != "oracle"].itertuples():
        assert row.accuracy <= oracle[(row.experiment, row.window, row.fold)] + 1e-9
    summary = pd.read_csv(out / "summary.csv")
    mean = table.groupby(["experiment", "window", "model", "split", "top_k"])["accuracy"].mean()
    for row in summary.itertuples():
        assert row.mean == pytest.approx(mean[(row.experiment, row.window, row.model, row.split, row.top_k)], abs=1e-6)
        assert row.folds == 3


def test_folds_and_runs_in_metrics_json(stage):
    config, out, _ = stage
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["early_stopping"] == "validation" and metrics["training"] == "unique"
    for experiment in ("screen", "vr"):
        info = metrics["experiments"][experiment]
        tested = sorted(s for fold in info["folds"] for s in fold)
        assert tested == list(range(9))  # each situation in exactly one test fold
        for fold, validation in zip(info["folds"], info["validation"]):
            assert not set(fold) & set(validation)  # validation comes from training situations
    runs = metrics["runs"]
    assert len(runs) == 3 * 2 * 3
    assert all(1 <= r["epochs"] <= config.max_epochs and len(r["monitored"]) == r["epochs"] for r in runs)


def test_exported_predictors_are_the_best_models(stage):
    _, out, _ = stage
    metrics = json.loads((out / "metrics.json").read_text())
    summary = pd.read_csv(out / "summary.csv")
    for experiment in ("screen", "vr"):
        chosen = metrics["experiments"][experiment]["predictor"]
        networks = summary[(summary["experiment"] == experiment) & (summary["kind"] == "network")
                           & (summary["split"] == "test") & (summary["top_k"] == 1)]
        assert chosen["test_top1_mean"] == pytest.approx(networks["mean"].max(), abs=1e-6)
        predictor = GazePredictor.load(out / chosen["path"])
        assert (predictor.experiment, predictor.architecture, predictor.window) == (
            experiment, chosen["architecture"], chosen["window"])
        assert predictor.metadata["training"]["source"] == "retrain"
        # The training range travels with the model: every feature bounded, presence within 0..1.
        low, high = (np.array(predictor.metadata[k], dtype=float) for k in ("input_low", "input_high"))
        assert np.isfinite(low).all() and (low <= high).all()
        presence = list(predictor.feature_names).index("presence")
        assert set(low[presence::predictor.n_features]) <= {0.0, 1.0} and set(high[presence::predictor.n_features]) == {1.0}
        target, probabilities = predictor.step(np.zeros((predictor.n_persons, predictor.n_features)))
        assert 0 <= target < len(predictor.target_names) == len(probabilities)


def test_paper_mode_stops_on_the_test_fold(tmp_path):
    config = TrainConfig(architectures=["lstm"], folds=3, max_epochs=2, patience=1, early_stopping="test",
                          baselines=[])
    datasets = tmp_path / "dataset"
    datasets.mkdir()
    synthetic_dataset("vr", 8, n_situations=9, situation_frames=30, n_participants=3, seed=4).save(
        datasets / "vr_w8.npz")
    out, summary = _run(tmp_path, config, datasets)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["early_stopping"] == "test" and "early stopping on test" in summary
    assert metrics["experiments"]["vr"]["validation"] is None
    for r in metrics["runs"]:
        assert r["monitor"] == r["test"]  # what early stopping watched is the test fold
    assert set(pd.read_csv(out / "metrics.csv")["model"]) == {"lstm", "oracle"}


def _counts_mismatch(folder):
    dataset = synthetic_dataset("vr", 8, n_situations=9, situation_frames=30, n_participants=3, seed=4)
    dataclasses.replace(dataset, counts=dataset.counts[:, :2]).save(folder / "vr_w8.npz")


def _no_samples(folder):
    dataset = synthetic_dataset("vr", 8, n_situations=9, situation_frames=30, n_participants=3, seed=4)
    dataclasses.replace(dataset, counts=np.zeros_like(dataset.counts)).save(folder / "vr_w8.npz")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda folder: None, r"dataset: no window datasets \(<experiment>_w<window>.npz\) to train on"),
        (_counts_mismatch, r"vr_w8.npz: counts have shape \(\d+, 2\), expected \(\d+, 3\)"),
        (_no_samples, r"vr_w8.npz: no labelled samples"),
        (lambda folder: (folder / "vr_w8.npz").write_bytes(b"PK\x03\x04 truncated"),
         r"dataset: cannot read the window datasets"),
    ],
)
def test_bad_datasets_are_data_errors(tmp_path, make, message):
    folder = tmp_path / "dataset"
    folder.mkdir()
    make(folder)
    with pytest.raises(DataError, match=message):
        _run(tmp_path, TrainConfig(folds=3), folder)


def test_results_do_not_depend_on_the_number_of_workers(stage):
    from study.train._parallel import run_jobs
    from study.train.crossval import RunData, RunSpec, train_run
    from study.train.training import TrainSettings

    dataset = synthetic_dataset("vr", 8, n_situations=9, situation_frames=30, n_participants=3, seed=4)
    data = RunData.from_dataset(dataset)
    specs = [
        RunSpec("vr", architecture, 8, 0, train_situations=(0, 1, 2, 3, 4, 5), monitor_situations=(6,),
                test_situations=(7, 8), init_seed=11, shuffle_seed=12,
                settings=TrainSettings(max_epochs=2, patience=1))
        for architecture in ("lstm", "transformer")
    ]
    parallel = run_jobs([(train_run, (s, data)) for s in specs], n_jobs=2, progress=Progress(quiet=True),
                        description="parallel")
    serial = [train_run(s, data) for s in specs]
    for a, b in zip(parallel, serial):
        a.pop("seconds"), b.pop("seconds")
        assert a == b
