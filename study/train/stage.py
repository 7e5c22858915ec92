"""The train stage: cross-validate the networks and baselines, draw the figures, export the predictors.

Reads the dataset stage's ``<experiment>_w<window>.npz`` files and writes

* ``metrics.csv``: one row per experiment, window, model, fold, split and
  detection attempts (networks, baselines and the oracle ceiling);
* ``summary.csv``: their mean and standard deviation (ddof=1) across folds;
* ``metrics.json``: both tables, the settings (which early stopping was
  used), the folds' situations, every run's epochs and monitored accuracy,
  and the chosen model of each experiment;
* ``figures/<experiment>_accuracy.svg`` (the paper's Figures 5 and 6) and
  ``figures/<experiment>_comparison.svg`` (networks against baselines);
* ``predictors/<experiment>.pt``: the best network of each experiment
  (highest mean test top-1), loadable with :class:`~study.train.GazePredictor`.

Timings are logged and given in the summary line but kept out of the output
files, so a rerun with the same inputs writes the same bytes.
"""

from __future__ import annotations

import json
import logging
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study.dataset import WindowDataset, load_datasets
from study.errors import DataError
from study.train.baselines import evaluate_baseline, make_baseline, scene_from_frames
from study.train.config import TrainConfig
from study.train.crossval import RunData, RunSpec, train_run
from study.train.figures import plot_accuracy, plot_comparison
from study.train.folds import Folds, situation_folds, validation_situations
from study.train.metrics import TOP_K, oracle_accuracy
from study.train.networks import build_model
from study.train.predictor import export_predictor
from study.train.training import TrainSettings
from study.train._parallel import run_jobs, threads_per_worker
from study.seeds import derive_seed, make_rng

log = logging.getLogger("study")

_ORDER = {"screen": 0, "vr": 1}
# Rough cost of one window in a training pass, relative to the LSTM, for scheduling the longest runs first.
_COST = {"lstm": 1.0, "transformer": 2.5}


def _check(dataset: WindowDataset, path: str) -> None:
    n_values = dataset.n_persons * len(dataset.feature_names)
    if dataset.frames.ndim != 2 or dataset.frames.shape[1] != n_values:
        raise DataError(f"{path}: frames have shape {dataset.frames.shape}, expected (n_frames, {n_values})")
    if dataset.counts.shape != (dataset.n_unique, dataset.n_classes):
        raise DataError(f"{path}: counts have shape {dataset.counts.shape}, expected ({dataset.n_unique}, "
                        f"{dataset.n_classes})")
    if dataset.situation.shape != (dataset.n_unique,):
        raise DataError(f"{path}: situation has {dataset.situation.shape[0]} entries for {dataset.n_unique} windows")
    if dataset.n_unique and (dataset.end_frame.min() < dataset.window - 1
                             or dataset.end_frame.max() >= len(dataset.frames)):
        raise DataError(f"{path}: end_frame outside the clip for window {dataset.window}")
    if dataset.counts.sum() == 0:
        raise DataError(f"{path}: no labelled samples")


def _load(folder: Path) -> dict[tuple[str, int], WindowDataset]:
    try:
        datasets = load_datasets(folder)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise DataError(f"{folder}: cannot read the window datasets: {error}") from None
    if not datasets:
        raise DataError(f"{folder}: no window datasets (<experiment>_w<window>.npz) to train on")
    by_experiment: dict[str, WindowDataset] = {}
    for (experiment, window), dataset in datasets.items():
        _check(dataset, str(folder / f"{experiment}_w{window}.npz"))
        first = by_experiment.setdefault(experiment, dataset)
        if (first.feature_names, first.target_names, first.n_persons) != (
            dataset.feature_names, dataset.target_names, dataset.n_persons
        ):
            raise DataError(f"{folder}: the {experiment} datasets disagree on features, targets or persons")
    return dict(sorted(datasets.items(), key=lambda kv: (_ORDER.get(kv[0][0], 9), kv[0][0], kv[0][1])))


def _plan_folds(config: TrainConfig, seed: int, datasets: dict[tuple[str, int], WindowDataset]) -> dict[str, Any]:
    """Per experiment: the folds and each fold's fit, monitor and test situations (shared by every window and model)."""
    plan: dict[str, Any] = {}
    for experiment in dict.fromkeys(e for e, _ in datasets):
        situations = np.unique(np.concatenate([d.situation for (e, _), d in datasets.items() if e == experiment]))
        folds = situation_folds(situations, config.folds, make_rng(seed, "folds", experiment))
        splits = []
        for fold in range(folds.n_folds):
            train = folds.train_situations(fold)
            test = folds.test_situations[fold]
            if config.early_stopping == "validation":
                val = validation_situations(train, config.validation_fraction,
                                            make_rng(seed, "validation", experiment, fold))
                fit_on, monitor = np.setdiff1d(train, val), val
            else:
                fit_on, monitor = train, test
            splits.append({"train": train, "fit": fit_on, "monitor": monitor, "test": test})
        final_val = validation_situations(situations, config.validation_fraction,
                                          make_rng(seed, "validation", experiment, "final"))
        plan[experiment] = {
            "folds": folds,
            "splits": splits,
            "final": {"fit": np.setdiff1d(situations, final_val), "monitor": final_val},
        }
    return plan


def _ids(values: np.ndarray) -> tuple[int, ...]:
    return tuple(int(v) for v in values)


def _baseline_fold(
    experiment: str,
    window: int,
    fold: int,
    names: tuple[str, ...],
    data: RunData,
    feature_names: tuple[str, ...],
    n_persons: int,
    train_situations: tuple[int, ...],
    test_situations: tuple[int, ...],
    seeds: dict[str, int],
    generations: int,
    population: int,
    relay: Any = None,
) -> list[dict[str, Any]]:
    """Fit and score every baseline on one fold (fitted on all of the fold's training situations)."""
    train = np.isin(data.situation, train_situations)
    test = np.isin(data.situation, test_situations)
    last = data.frames[data.end_frame]
    n_classes = data.counts.shape[1]
    source = f"{experiment}_w{window}"
    scene_train = scene_from_frames(last[train], feature_names, n_persons, n_classes, source)
    scene_test = scene_from_frames(last[test], feature_names, n_persons, n_classes, source)
    rows = []
    for name in names:
        result = evaluate_baseline(make_baseline(name, generations, population), scene_train, data.counts[train],
                                   scene_test, data.counts[test], np.random.default_rng(seeds[name]))
        for split, by_k in result.items():
            for k, accuracy in by_k.items():
                rows.append(_row(experiment, window, name, "baseline", fold, split, k, accuracy))
    if relay is not None:
        message = (f"{experiment} baselines w{window} fold {fold + 1}", 1, None, None)
        relay(message) if callable(relay) else relay.put(message)
    return rows


def _row(experiment: str, window: int, model: str, kind: str, fold: int, split: str, k: int,
         accuracy: float) -> dict[str, Any]:
    return {"experiment": experiment, "window": int(window), "model": model, "kind": kind, "fold": int(fold) + 1,
            "split": split, "top_k": int(k), "accuracy": float(accuracy)}


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard deviation (ddof=1) across folds of each experiment, window, model, split and top-k."""
    keys = ["experiment", "window", "model", "kind", "split", "top_k"]
    grouped = rows.groupby(keys, sort=False)["accuracy"]
    out = grouped.agg(mean="mean", sd="std", folds="count").reset_index()
    return out


def _best(summary: pd.DataFrame, experiment: str) -> pd.Series:
    candidates = summary[(summary["experiment"] == experiment) & (summary["kind"] == "network")
                         & (summary["split"] == "test") & (summary["top_k"] == 1)]
    # Ties go to the smaller window, then the earlier architecture name: cheaper to run on a robot.
    ordered = candidates.sort_values(["mean", "window", "model"], ascending=[False, True, True], kind="stable")
    return ordered.iloc[0]


def run(config: TrainConfig, ctx) -> str:
    """The train stage (see the module docstring for what it writes).

    Parameters
    ----------
    config : TrainConfig
        The protocol's ``models`` section.
    ctx : study.runner.StageContext
        ``ctx.inputs["dataset"]`` holds the window datasets.

    Returns
    -------
    str
        One line per experiment: the best model's test top-1 with the oracle
        ceiling and the best baseline, and which early stopping was used.
    """
    started = time.perf_counter()
    datasets = _load(Path(ctx.inputs["dataset"]))
    settings = TrainSettings.from_config(config)
    threads = threads_per_worker(config.n_jobs)
    plan = _plan_folds(config, ctx.seed, datasets)
    data = {key: RunData.from_dataset(d) for key, d in datasets.items()}
    keep_fold_states = config.predictor == "best_fold"

    jobs: list[tuple[Any, tuple]] = []
    costs: list[float] = []
    for (experiment, window), dataset in datasets.items():
        for architecture in config.architectures:
            for fold, split in enumerate(plan[experiment]["splits"]):
                spec = RunSpec(
                    experiment, architecture, window, fold,
                    train_situations=_ids(split["fit"]),
                    monitor_situations=_ids(split["monitor"]),
                    test_situations=_ids(split["test"]),
                    init_seed=derive_seed(ctx.seed, "init", experiment, window, architecture, fold),
                    shuffle_seed=derive_seed(ctx.seed, "shuffle", experiment, window, architecture, fold),
                    settings=settings, threads=threads, keep_state=keep_fold_states,
                )
                jobs.append((train_run, (spec, data[(experiment, window)])))
                costs.append(dataset.n_unique * window * _COST[architecture])
        if config.baselines:
            for fold, split in enumerate(plan[experiment]["splits"]):
                seeds = {name: derive_seed(ctx.seed, "baseline", name, experiment, window, fold)
                         for name in config.baselines}
                args = (experiment, window, fold, tuple(config.baselines), data[(experiment, window)],
                        dataset.feature_names, dataset.n_persons, _ids(split["train"]), _ids(split["test"]), seeds,
                        config.baseline_generations, config.baseline_population)
                jobs.append((_baseline_fold, args))
                costs.append(0.0)
    # Longest runs first, so that the last to finish are the short ones (better use of the workers).
    order = sorted(range(len(jobs)), key=lambda i: -costs[i])
    monitored = "val" if config.early_stopping == "validation" else "test"
    n_runs = len(jobs)
    outputs = run_jobs([jobs[i] for i in order], n_jobs=config.n_jobs, progress=ctx.progress,
                       description=f"train: {n_runs} runs", monitored=monitored)
    results: list[Any] = [None] * len(jobs)
    for position, index in enumerate(order):
        results[index] = outputs[position]

    rows: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    states: dict[tuple, dict[str, Any]] = {}
    for result in results:
        if isinstance(result, list):  # a baseline fold
            rows.extend(result)
            continue
        key = (result["experiment"], result["window"], result["architecture"], result["fold"])
        if keep_fold_states:
            states[key] = {k: result.pop(k) for k in ("state", "mean", "std", "low", "high")}
        for split in ("train", "test"):
            for k, accuracy in result[split].items():
                rows.append(_row(result["experiment"], result["window"], result["architecture"], "network",
                                 result["fold"], split, k, accuracy))
        runs.append({k: v for k, v in result.items() if k != "seconds"})
        seconds = result["seconds"]
        log.info("train: %s %s w%d fold %d: %d epochs (best %d), %.2f s per pass", result["experiment"],
                 result["architecture"], result["window"], result["fold"] + 1, result["epochs"],
                 result["best_epoch"], float(np.median(seconds)) if seconds else 0.0)

    for (experiment, window), dataset in datasets.items():
        windows = data[(experiment, window)]
        for fold, split in enumerate(plan[experiment]["splits"]):
            for name, situations in (("train", split["fit"]), ("test", split["test"])):
                mask = np.isin(dataset.situation, situations)
                view = windows.windows(mask)
                for k in TOP_K:
                    rows.append(_row(experiment, window, "oracle", "oracle", fold, name, k,
                                     oracle_accuracy(view, dataset.counts[mask], k)))

    table = pd.DataFrame(rows).sort_values(
        ["experiment", "window", "kind", "model", "fold", "split", "top_k"],
        key=lambda s: s.map(_ORDER).fillna(9) if s.name == "experiment" else s, kind="stable",
    ).reset_index(drop=True)
    summary = summarise(table)

    # The deployable model of each experiment.
    chosen: dict[str, dict[str, Any]] = {}
    final_jobs = []
    for experiment in plan:
        best = _best(summary, experiment)
        chosen[experiment] = {"architecture": str(best["model"]), "window": int(best["window"]),
                              "test_top1_mean": float(best["mean"]), "test_top1_sd": float(best["sd"])}
        if config.predictor == "retrain":
            final = plan[experiment]["final"]
            spec = RunSpec(
                experiment, chosen[experiment]["architecture"], chosen[experiment]["window"], -1,
                train_situations=_ids(final["fit"]), monitor_situations=_ids(final["monitor"]),
                test_situations=(),
                init_seed=derive_seed(ctx.seed, "init", experiment, "final"),
                shuffle_seed=derive_seed(ctx.seed, "shuffle", experiment, "final"),
                settings=settings, threads=threads, keep_state=True,
            )
            final_jobs.append((train_run, (spec, data[(experiment, spec.window)])))
    finals = run_jobs(final_jobs, n_jobs=config.n_jobs, progress=ctx.progress,
                      description="train: final models", monitored="val")
    for experiment, final in zip([e for e in plan if config.predictor == "retrain"], finals):
        chosen[experiment].update(source="retrain", epochs=final["epochs"], best_epoch=final["best_epoch"],
                                  validation_top1=final["monitor"][1] if final["monitor"] else None,
                                  train_top1=final["train"][1])
        states[(experiment, "final")] = {k: final[k] for k in ("state", "mean", "std", "low", "high")}
    if config.predictor == "best_fold":
        for experiment, info in chosen.items():
            folds_top1 = table[(table["experiment"] == experiment) & (table["model"] == info["architecture"])
                               & (table["window"] == info["window"]) & (table["split"] == "test")
                               & (table["top_k"] == 1)].sort_values(["accuracy", "fold"], ascending=[False, True])
            fold = int(folds_top1.iloc[0]["fold"]) - 1
            info.update(source="best_fold", fold=fold + 1, test_top1=float(folds_top1.iloc[0]["accuracy"]))
            states[(experiment, "final")] = states[(experiment, info["window"], info["architecture"], fold)]

    out = Path(ctx.output)
    for experiment, info in chosen.items():
        dataset = datasets[(experiment, info["window"])]
        state = states[(experiment, "final")]
        model = build_model(info["architecture"], info["window"], dataset.frames.shape[1], dataset.n_classes)
        model.load_state_dict(state["state"])
        path = export_predictor(
            out / "predictors" / f"{experiment}.pt", model,
            experiment=experiment, architecture=info["architecture"], window=info["window"],
            mean=state["mean"], std=state["std"], low=state["low"], high=state["high"],
            feature_names=dataset.feature_names,
            target_names=dataset.target_names, n_persons=dataset.n_persons,
            extra={"training": {**info, "early_stopping": config.early_stopping, "mode": config.training,
                                "protocol": ctx.protocol_name}},
        )
        info["path"] = str(path.relative_to(out))

    table.to_csv(out / "metrics.csv", index=False, float_format="%.6f")
    summary.to_csv(out / "summary.csv", index=False, float_format="%.6f")
    for experiment in plan:
        plot_accuracy(summary, experiment, out / "figures" / f"{experiment}_accuracy.svg")
        plot_comparison(summary, experiment, out / "figures" / f"{experiment}_comparison.svg")
    metrics = {
        "early_stopping": config.early_stopping,
        "early_stopping_note": (
            "stopped on a validation split of each fold's training situations"
            if config.early_stopping == "validation"
            else "stopped on the test fold, as the paper did: test accuracy is optimistically biased"
        ),
        "training": config.training,
        "settings": config.model_dump(mode="json"),
        "experiments": {
            experiment: {
                "n_situations": int(len(info["folds"].situations)),
                "folds": [_ids(ids) for ids in info["folds"].test_situations],
                "validation": [_ids(s["monitor"]) for s in info["splits"]] if config.early_stopping == "validation"
                else None,
                "datasets": {
                    str(d.window): {"n_windows": d.n_unique, "n_samples": d.n_samples,
                                    "compression_ratio": round(d.compression_ratio, 3)}
                    for (e, _), d in datasets.items() if e == experiment
                },
                "predictor": chosen[experiment],
            }
            for experiment, info in plan.items()
        },
        "runs": runs,
        "summary": summary.replace({np.nan: None}).to_dict(orient="records"),
        "metrics": table.to_dict(orient="records"),
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1, default=_json_default) + "\n")

    parts = []
    for experiment, info in chosen.items():
        here = summary[(summary["experiment"] == experiment) & (summary["window"] == info["window"])
                       & (summary["split"] == "test") & (summary["top_k"] == 1)]
        oracle = here[here["kind"] == "oracle"]["mean"]
        baselines = here[here["kind"] == "baseline"].sort_values("mean", ascending=False)
        text = (f"{experiment}: {info['architecture']} w{info['window']} test top-1 "
                f"{100 * info['test_top1_mean']:.1f}±{100 * np.nan_to_num(info['test_top1_sd']):.1f}%")
        if len(oracle):
            text += f" (oracle {100 * float(oracle.iloc[0]):.1f}%"
            if len(baselines):
                text += f", {baselines.iloc[0]['model']} {100 * float(baselines.iloc[0]['mean']):.1f}%"
            text += ")"
        parts.append(text)
    minutes = (time.perf_counter() - started) / 60
    return "; ".join(parts) + f"; early stopping on {monitored}, {len(runs)} runs in {minutes:.1f} min"


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Folds):
        return [list(map(int, ids)) for ids in value.test_situations]
    raise TypeError(f"not JSON-able: {type(value).__name__}")
