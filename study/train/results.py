"""The train stage's tables: ``metrics.csv``, ``summary.csv``, ``predictions/<e>.csv`` and ``metrics.json``.

:func:`oracle_rows` adds the oracle ceiling to the networks' and baselines'
rows; :func:`metrics_table` orders them all; :func:`summarise` gives their mean
and standard deviation across folds; :func:`prediction_tables` holds the chosen
network's answer on every test window; :func:`metrics_document` gathers the
settings, the folds, every run and both tables; :func:`summary_line` is the
stage's one line. Timings stay out of all of them, so a rerun with the same
inputs writes the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from study.train import files
from study.train.config import TrainConfig
from study.train.crossval import RunData, RunResult
from study.train.deploy import Predictor, choose
from study.train.inputs import experiment_rank
from study.train.metrics import TOP_K, MetricRow, metric_rows, oracle_accuracy, rank_classes
from study.train.plan import Datasets, ExperimentPlan, ids

_SORT = ["experiment", "window", "kind", "model", "fold", "split", "top_k"]
"""metrics.csv's row order (one row per combination)."""


def oracle_rows(
    datasets: Datasets,
    data: Mapping[tuple[str, int], RunData],
    plan: Mapping[str, ExperimentPlan],
    splits: Sequence[str] = ("train", "test"),
    top_k: Sequence[int] = TOP_K,
) -> list[MetricRow]:
    """The oracle ceiling of every dataset and fold, on the situations a network fits and on the test fold.

    ``splits`` and ``top_k`` choose which rows (``study power --gaze`` needs test top-1 only: the
    ceiling merges identical windows, which costs most on the larger training side).
    """
    rows = []
    for (experiment, window), dataset in datasets.items():
        for fold, split in enumerate(plan[experiment].splits):
            for name, situations in (("train", split.fit), ("test", split.test)):
                if name not in splits:
                    continue
                mask = np.isin(dataset.situation, situations)
                view = data[(experiment, window)].windows(mask)
                accuracy = {k: oracle_accuracy(view, dataset.counts[mask], k) for k in top_k}
                rows += metric_rows(experiment, window, "oracle", "oracle", fold, name, accuracy)
    return rows


def metrics_table(rows: Sequence[MetricRow]) -> pd.DataFrame:
    """``metrics.csv``: the rows sorted by experiment (screen first), window, kind, model, fold, split, top-k."""
    return (
        pd.DataFrame(rows)
        .sort_values(_SORT, key=lambda s: s.map(experiment_rank) if s.name == "experiment" else s, kind="stable")
        .reset_index(drop=True)
    )


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard deviation (ddof=1) across folds of each experiment, window, model, split and top-k."""
    keys = ["experiment", "window", "model", "kind", "split", "top_k"]
    grouped = rows.groupby(keys, sort=False)["accuracy"]
    return grouped.agg(mean="mean", sd="std", folds="count").reset_index()


def prediction_tables(
    datasets: Datasets,
    plan: Mapping[str, ExperimentPlan],
    summary: pd.DataFrame,
    runs: Sequence[RunResult],
    rates: Mapping[str, float],
) -> dict[str, pd.DataFrame | None]:
    """``predictions/<e>.csv`` of each experiment: the chosen network's answer on each fold's test windows.

    The network is the one :func:`~study.train.deploy.choose` picks (highest
    mean test top-1), whichever way the predictor is then made. Every row is a
    test window of its fold: the fold's network never fitted or monitored a
    window of that situation (with ``early_stopping: test`` it was stopped on
    them, as the paper did).

    Parameters
    ----------
    datasets, plan
        The window datasets and each experiment's folds.
    summary : DataFrame
        ``summary.csv``'s rows (what the choice reads).
    runs : sequence of RunResult
        Every fold run.
    rates : mapping of str to float
        Frames per second by experiment; an experiment without one gets an empty ``time_s``.

    Returns
    -------
    dict of str to DataFrame or None
        By experiment, columns :data:`~study.train.files.PREDICTION_COLUMNS`;
        None where a fold's run holds no predictions (kept from an earlier
        version of the stage).
    """
    tables: dict[str, pd.DataFrame | None] = {}
    for experiment, info in plan.items():
        choice = choose(summary, experiment)
        dataset = datasets[(experiment, choice.window)]
        by_fold = {
            r.fold: r.test_predictions
            for r in runs
            if (r.experiment, r.architecture, r.window) == (experiment, choice.architecture, choice.window)
        }
        recorded = [answers for fold in range(len(info.splits)) if (answers := by_fold.get(fold)) is not None]
        if len(recorded) < len(info.splits):
            tables[experiment] = None
            continue
        parts = []
        for fold, (split, answers) in enumerate(zip(info.splits, recorded, strict=True)):
            test = np.isin(dataset.situation, split.test)
            # A job's key holds its data's digest and its test situations: a kept result answers these windows.
            assert np.array_equal(answers.end_frame, dataset.end_frame[test]), (experiment, fold)
            counts = dataset.counts[test]
            predicted = answers.predicted.astype(np.int64)
            on_predicted = np.take_along_axis(counts, predicted[:, None], axis=1)[:, 0]
            most = counts.max(axis=1)
            # Of tied most-looked targets, the predicted one: it is as right as any of them.
            majority = np.where(on_predicted == most, predicted, rank_classes(counts)[:, 0])
            frame = dataset.end_frame[test] + 1
            rate = rates.get(experiment)
            parts.append(
                pd.DataFrame(
                    {
                        "fold": fold + 1,
                        "situation": dataset.situation[test].astype(np.int64),
                        "end_frame": dataset.end_frame[test].astype(np.int64),
                        "frame": frame.astype(np.int64),
                        "time_s": frame / rate if rate else np.full(len(frame), np.nan),
                        "predicted": np.asarray(dataset.target_names, dtype=object)[predicted],
                        "majority": np.asarray(dataset.target_names, dtype=object)[majority],
                        "correct": (majority == predicted).astype(np.int64),
                        "n_samples": counts.sum(axis=1).astype(np.int64),
                        "n_majority": most.astype(np.int64),
                    },
                    columns=list(files.PREDICTION_COLUMNS),
                )
            )
        tables[experiment] = pd.concat(parts, ignore_index=True)
    return tables


def metrics_document(
    config: TrainConfig,
    datasets: Datasets,
    plan: Mapping[str, ExperimentPlan],
    predictors: Mapping[str, Predictor],
    paths: Mapping[str, str],
    runs: Sequence[RunResult],
    summary: pd.DataFrame,
    table: pd.DataFrame,
) -> dict[str, object]:
    """``metrics.json``: settings, each experiment's folds, datasets and predictor, every run, both tables."""
    validation = config.early_stopping == "validation"
    experiments = {
        experiment: {
            "n_situations": int(len(info.folds.situations)),
            "folds": [ids(test) for test in info.folds.test_situations],
            "validation": [ids(split.monitor) for split in info.splits] if validation else None,
            "datasets": {
                str(d.window): {
                    "n_windows": d.n_unique,
                    "n_samples": d.n_samples,
                    "compression_ratio": round(d.compression_ratio, 3),
                }
                for (e, _), d in datasets.items()
                if e == experiment
            },
            "predictor": {**predictors[experiment].record(), "path": paths[experiment]},
        }
        for experiment, info in plan.items()
    }
    return {
        "early_stopping": config.early_stopping,
        "early_stopping_note": (
            "stopped on a validation split of each fold's training situations"
            if validation
            else "stopped on the test fold, as the paper did: test accuracy is optimistically biased"
        ),
        "training": config.training,
        # Not the engine: where the jobs ran is provenance (the manifest), and the results do not depend on it.
        "settings": config.model_dump(mode="json", exclude={"engine"}),
        "experiments": experiments,
        "runs": [result.record() for result in runs],
        "summary": summary.replace({np.nan: None}).to_dict(orient="records"),
        "metrics": table.to_dict(orient="records"),
    }


def json_default(value: object) -> object:
    """numpy scalars and arrays as JSON (the accuracies and seeds some records hold)."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-able: {type(value).__name__}")


def summary_line(predictors: Mapping[str, Predictor], summary: pd.DataFrame) -> str:
    """Per experiment: the chosen network's test top-1, with the oracle ceiling and the best baseline of its window."""
    parts = []
    for experiment, predictor in predictors.items():
        choice = predictor.choice
        here = summary[
            (summary["experiment"] == experiment)
            & (summary["window"] == choice.window)
            & (summary["split"] == "test")
            & (summary["top_k"] == 1)
        ]
        oracle = here[here["kind"] == "oracle"]["mean"]
        baselines = here[here["kind"] == "baseline"].sort_values("mean", ascending=False)
        text = (
            f"{experiment}: {choice.architecture} w{choice.window} test top-1 "
            f"{100 * choice.test_top1_mean:.1f}±{100 * np.nan_to_num(choice.test_top1_sd):.1f}%"
        )
        if len(oracle):
            text += f" (oracle {100 * float(oracle.iloc[0]):.1f}%"
            if len(baselines):
                text += f", {baselines.iloc[0]['model']} {100 * float(baselines.iloc[0]['mean']):.1f}%"
            text += ")"
        parts.append(text)
    return "; ".join(parts)
