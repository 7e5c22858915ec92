"""The train stage end to end on the window datasets of a tiny protocol (see conftest.py)."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from study.context import StageContext, missing_files, undeclared_files
from study.dataset import load_datasets
from study.dataset.files import dataset_name
from study.errors import DataError
from study.progress import Progress
from study.train import GazePredictor, TrainConfig
from study.train.files import METRICS_CSV, PUBLISHES, figure_files, load_metrics, load_predictor, load_summary
from study.train.inputs import load_window_datasets
from study.train.pool import baseline_metrics
from study.train.results import metrics_table
from study.train.stage import run


def _run(tmp_path, config, datasets, name="out"):
    out = tmp_path / name
    out.mkdir()
    ctx = StageContext("train", 99, {"dataset": datasets}, out, Progress(quiet=True), "tiny")
    with ctx.progress:
        summary = run(config, ctx)
    return out, summary


def _files(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def stage(tmp_path_factory, tiny_datasets):
    tmp_path = tmp_path_factory.mktemp("stage")
    config = TrainConfig(folds=3, max_epochs=2, patience=1, n_jobs=2, baseline_generations=5, baseline_population=5)
    out, summary = _run(tmp_path, config, tiny_datasets)
    return config, out, summary


def test_writes_every_output(stage):
    _, out, summary = stage
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert names == [
        "figures/screen_accuracy.svg",
        "figures/screen_comparison.svg",
        "figures/vr_accuracy.svg",
        "figures/vr_comparison.svg",
        "metrics.csv",
        "metrics.json",
        "predictions/screen.csv",
        "predictions/vr.csv",
        "predictors/screen.pt",
        "predictors/vr.pt",
        "summary.csv",
    ]
    assert summary.startswith("screen: ") and "; vr: " in summary and "early stopping on val" in summary
    assert "<svg" in (out / "figures/screen_accuracy.svg").read_text()
    # What it writes is what train/files.py declares, and all of it.
    assert undeclared_files(out, PUBLISHES) == [] and missing_files(out, PUBLISHES) == []


def test_the_loaders_read_what_the_stage_wrote(stage):
    _, out, _ = stage
    assert load_summary(out).equals(pd.read_csv(out / "summary.csv"))
    assert load_metrics(out) == json.loads((out / "metrics.json").read_text())
    assert [p.name for p in figure_files(out)] == [
        "screen_accuracy.svg",
        "screen_comparison.svg",
        "vr_accuracy.svg",
        "vr_comparison.svg",
    ]
    for experiment in ("screen", "vr"):
        predictor = load_predictor(out, experiment)
        chosen = load_metrics(out)["experiments"][experiment]["predictor"]
        assert (predictor.experiment, predictor.architecture, predictor.window) == (
            experiment,
            chosen["architecture"],
            chosen["window"],
        )


def test_metrics_cover_every_model_fold_split_and_attempt(stage, tiny_datasets):
    _, out, _ = stage
    table = pd.read_csv(out / "metrics.csv")
    # Per dataset (screen w6 and w10, VR w8): 2 networks + 4 baselines + the oracle, x 3 folds x 2 splits x 3 attempts.
    n_datasets = len(load_datasets(tiny_datasets))
    assert n_datasets == 3 and len(table) == n_datasets * 7 * 3 * 2 * 3
    per_model = table.groupby(["experiment", "window", "model"]).size()
    assert set(per_model) == {18}
    assert set(table["model"]) == {"lstm", "transformer", "mashaghi", "aliasghari", "majority", "nearest", "oracle"}
    wide = table.pivot_table(
        index=["experiment", "window", "model", "fold", "split"], columns="top_k", values="accuracy"
    )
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


def test_baselines_without_networks_give_the_stages_baseline_and_oracle_rows(stage, tiny_datasets):
    config, out, _ = stage
    rows = metrics_table(baseline_metrics(config, 99, load_window_datasets(tiny_datasets)))
    written = pd.read_csv(out / METRICS_CSV)
    expected = written[written["kind"].isin(["baseline", "oracle"])].reset_index(drop=True)
    assert set(expected["model"]) == {*config.baselines, "oracle"}
    pd.testing.assert_frame_equal(rows[list(expected.columns)], expected, check_dtype=False, atol=1e-6, rtol=0)


def test_folds_and_runs_in_metrics_json(stage, tiny_datasets):
    config, out, _ = stage
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["early_stopping"] == "validation" and metrics["training"] == "unique"
    datasets = load_datasets(tiny_datasets)
    for experiment in ("screen", "vr"):
        situations = sorted({int(s) for (e, _), d in datasets.items() if e == experiment for s in d.situation})
        info = metrics["experiments"][experiment]
        assert info["n_situations"] == len(situations) >= 8
        tested = sorted(s for fold in info["folds"] for s in fold)
        assert tested == situations  # each situation in exactly one test fold
        for fold, validation in zip(info["folds"], info["validation"], strict=True):
            assert validation and not set(fold) & set(validation)  # validation comes from training situations
    runs = metrics["runs"]
    assert len(runs) == 3 * 2 * 3
    assert all(1 <= r["epochs"] <= config.max_epochs and len(r["monitored"]) == r["epochs"] for r in runs)
    assert all("seconds" not in r for r in runs)  # timings stay out of the files


def test_exported_predictors_are_the_best_models(stage):
    _, out, _ = stage
    metrics = json.loads((out / "metrics.json").read_text())
    summary = pd.read_csv(out / "summary.csv")
    for experiment in ("screen", "vr"):
        chosen = metrics["experiments"][experiment]["predictor"]
        networks = summary[
            (summary["experiment"] == experiment)
            & (summary["kind"] == "network")
            & (summary["split"] == "test")
            & (summary["top_k"] == 1)
        ]
        assert chosen["test_top1_mean"] == pytest.approx(networks["mean"].max(), abs=1e-6)
        predictor = GazePredictor.load(out / chosen["path"])
        assert (predictor.experiment, predictor.architecture, predictor.window) == (
            experiment,
            chosen["architecture"],
            chosen["window"],
        )
        assert predictor.metadata["training"]["source"] == "retrain"
        assert {k: predictor.metadata["training"][k] for k in chosen if k != "path"} == {
            k: v for k, v in chosen.items() if k != "path"
        }
        # The training range travels with the model: every feature bounded, presence within 0..1.
        low, high = (np.array(predictor.metadata[k], dtype=float) for k in ("input_low", "input_high"))
        assert np.isfinite(low).all() and (low <= high).all()
        presence = list(predictor.feature_names).index("presence")
        assert set(low[presence :: predictor.n_features]) <= {0.0, 1.0}
        assert set(high[presence :: predictor.n_features]) == {1.0}
        target, probabilities = predictor.step(np.zeros((predictor.n_persons, predictor.n_features)))
        assert 0 <= target < len(predictor.target_names) == len(probabilities)


def _vr_only(tmp_path, vr_dataset):
    folder = tmp_path / "dataset"
    folder.mkdir()
    vr_dataset.save(folder / dataset_name("vr", 8))
    return folder


def test_paper_mode_stops_on_the_test_fold(tmp_path, vr_dataset):
    config = TrainConfig(architectures=["lstm"], folds=3, max_epochs=2, patience=1, early_stopping="test", baselines=[])
    out, summary = _run(tmp_path, config, _vr_only(tmp_path, vr_dataset))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["early_stopping"] == "test" and "early stopping on test" in summary
    assert metrics["experiments"]["vr"]["validation"] is None
    for r in metrics["runs"]:
        assert r["monitor"] == r["test"]  # what early stopping watched is the test fold
    assert set(pd.read_csv(out / "metrics.csv")["model"]) == {"lstm", "oracle"}


def test_best_fold_exports_the_chosen_networks_best_fold_model(tmp_path, vr_dataset):
    config = TrainConfig(
        architectures=["lstm"],
        folds=3,
        max_epochs=2,
        patience=1,
        predictor="best_fold",
        baselines=["nearest"],
        n_jobs=1,
    )
    out, _ = _run(tmp_path, config, _vr_only(tmp_path, vr_dataset))
    chosen = load_metrics(out)["experiments"]["vr"]["predictor"]
    table = pd.read_csv(out / "metrics.csv")
    folds = table[(table["model"] == "lstm") & (table["split"] == "test") & (table["top_k"] == 1)]
    best = folds.sort_values(["accuracy", "fold"], ascending=[False, True]).iloc[0]
    assert chosen["source"] == "best_fold" and chosen["fold"] == best["fold"]
    assert chosen["test_top1"] == pytest.approx(best["accuracy"], abs=1e-6)
    assert load_predictor(out, "vr").metadata["training"]["fold"] == best["fold"]


def test_same_inputs_give_the_same_bytes_whatever_the_number_of_workers(tmp_path, vr_dataset):
    config = TrainConfig(architectures=["lstm"], folds=3, max_epochs=2, patience=1, baselines=["majority", "nearest"])
    datasets = _vr_only(tmp_path, vr_dataset)
    serial, _ = _run(tmp_path, config.model_copy(update={"n_jobs": 1}), datasets, "serial")
    parallel, _ = _run(tmp_path, config.model_copy(update={"n_jobs": 2}), datasets, "parallel")
    first, second = _files(serial), _files(parallel)
    assert sorted(first) == sorted(second) and len(first) == 7
    for name in first:
        if name != "metrics.json":  # it records the settings, n_jobs among them
            assert first[name] == second[name], name
    documents = [json.loads(files["metrics.json"]) for files in (first, second)]
    for document in documents:
        document["settings"].pop("n_jobs")
    assert documents[0] == documents[1]


def _counts_mismatch(folder, dataset):
    dataclasses.replace(dataset, counts=dataset.counts[:, :2]).save(folder / "vr_w8.npz")


def _no_samples(folder, dataset):
    dataclasses.replace(dataset, counts=np.zeros_like(dataset.counts)).save(folder / "vr_w8.npz")


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda folder, dataset: None, r"dataset: no window datasets \(<experiment>_w<window>.npz\) to train on"),
        (_counts_mismatch, r"vr_w8.npz: counts have shape \(\d+, 2\), expected \(\d+, 3\)"),
        (_no_samples, r"vr_w8.npz: no labelled samples"),
        (
            lambda folder, dataset: (folder / "vr_w8.npz").write_bytes(b"PK\x03\x04 truncated"),
            r"dataset: cannot read the window datasets",
        ),
    ],
)
def test_bad_datasets_are_data_errors(tmp_path, vr_dataset, make, message):
    folder = tmp_path / "dataset"
    folder.mkdir()
    make(folder, vr_dataset)
    with pytest.raises(DataError, match=message):
        _run(tmp_path, TrainConfig(folds=3), folder)
