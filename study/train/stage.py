"""The train stage: cross-validate the networks and baselines, draw the figures, export the predictors.

Reads the dataset stage's ``<experiment>_w<window>.npz`` files and writes
(names in :mod:`study.train.files`)

* ``metrics.csv``: one row per experiment, window, model, fold, split and
  detection attempts (networks, baselines and the oracle ceiling);
* ``summary.csv``: their mean and standard deviation (ddof=1) across folds;
* ``metrics.json``: both tables, the settings (which early stopping was
  used), the folds' situations, every run's epochs and monitored accuracy,
  and the chosen model of each experiment;
* ``figures/<experiment>_accuracy.svg`` (the paper's Figures 5 and 6) and
  ``figures/<experiment>_comparison.svg`` (networks against baselines);
* ``predictors/<experiment>.pt``: the best network of each experiment
  (highest mean test top-1), loadable with :class:`~study.train.GazePredictor`;
* ``predictions/<experiment>.csv``: that network's answer on every test window
  of each fold, beside the participants' majority target (the report's
  Figure 7), left out where the runs were kept from a stage that did not
  record them.

The steps, in :func:`run`'s order: load and check the datasets; plan the
folds (:mod:`study.train.plan`); cross-validate the networks and the
baselines in one pool of jobs (:func:`cross_validate`); add the oracle
ceiling and summarise across folds; choose and train the deployable
predictors (:mod:`study.train.deploy`); write the tables, figures, predictors,
test predictions and ``metrics.json``. Timings are logged and given in the summary line but
kept out of the output files, so a rerun with the same inputs writes the same
bytes.
"""

from __future__ import annotations

import json
import logging
import math
import time
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from study._provenance import note
from study.context import StageContext
from study.dataset import WindowDataset, load_datasets
from study.dataset.files import dataset_name
from study.errors import DataError, ProtocolError
from study.schedule.files import load_meta
from study.train import files
from study.train.config import TrainConfig
from study.train.crossval import RunData, RunResult, RunSpec, baseline_fold, train_run
from study.train.deploy import Predictor, Retrained, best_fold, choose, export
from study.train.figures import plot_accuracy, plot_comparison
from study.train.jobs import Job, JobCache, JobRecorder, cache_folder, data_digest, run_cached
from study.train.metrics import TOP_K, MetricRow, metric_rows, oracle_accuracy, rank_classes
from study.train.plan import Datasets, ExperimentPlan, baseline_specs, final_spec, ids, network_specs, plan_folds
from study.train.training import TrainSettings

log = logging.getLogger("study")

_ORDER = {"screen": 0, "vr": 1}
_SORT = ["experiment", "window", "kind", "model", "fold", "split", "top_k"]
"""metrics.csv's row order (one row per combination)."""


def _check(dataset: WindowDataset, path: str) -> None:
    """A DataError naming ``path`` where a dataset's arrays do not fit together or hold no samples."""
    n_values = dataset.n_persons * len(dataset.feature_names)
    if dataset.frames.ndim != 2 or dataset.frames.shape[1] != n_values:
        raise DataError(f"{path}: frames have shape {dataset.frames.shape}, expected (n_frames, {n_values})")
    if dataset.counts.shape != (dataset.n_unique, dataset.n_classes):
        raise DataError(
            f"{path}: counts have shape {dataset.counts.shape}, expected ({dataset.n_unique}, {dataset.n_classes})"
        )
    if dataset.situation.shape != (dataset.n_unique,):
        raise DataError(f"{path}: situation has {dataset.situation.shape[0]} entries for {dataset.n_unique} windows")
    if dataset.n_unique and (
        dataset.end_frame.min() < dataset.window - 1 or dataset.end_frame.max() >= len(dataset.frames)
    ):
        raise DataError(f"{path}: end_frame outside the clip for window {dataset.window}")
    if dataset.counts.sum() == 0:
        raise DataError(f"{path}: no labelled samples")


def _load(folder: Path) -> dict[tuple[str, int], WindowDataset]:
    """The dataset stage's window datasets, checked, screen before VR and by window size."""
    try:
        datasets = load_datasets(folder)
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise DataError(f"{folder}: cannot read the window datasets: {error}") from None
    if not datasets:
        raise DataError(f"{folder}: no window datasets (<experiment>_w<window>.npz) to train on")
    by_experiment: dict[str, WindowDataset] = {}
    for (experiment, window), dataset in datasets.items():
        _check(dataset, str(folder / dataset_name(experiment, window)))
        first = by_experiment.setdefault(experiment, dataset)
        if (first.feature_names, first.target_names, first.n_persons) != (
            dataset.feature_names,
            dataset.target_names,
            dataset.n_persons,
        ):
            raise DataError(f"{folder}: the {experiment} datasets disagree on features, targets or persons")
    return dict(sorted(datasets.items(), key=lambda kv: (_ORDER.get(kv[0][0], 9), kv[0][0], kv[0][1])))


def run(config: TrainConfig, ctx: StageContext) -> str:
    """The train stage (see the module docstring for what it writes).

    Parameters
    ----------
    config : TrainConfig
        The protocol's ``models`` section.
    ctx : StageContext
        ``ctx.inputs["dataset"]`` holds the window datasets.

    Returns
    -------
    str
        One line per experiment: the best model's test top-1 with the oracle
        ceiling and the best baseline, and which early stopping was used.
    """
    started = time.perf_counter()
    datasets = _load(Path(ctx.inputs["dataset"]))
    plan = plan_folds(config, ctx.seed, datasets)
    data = {key: RunData.from_dataset(d) for key, d in datasets.items()}
    jobs = _Jobs(config, ctx, data)
    runs, baseline_rows, finals = cross_validate(config, ctx, datasets, plan, data, jobs)
    network_rows = [row for result in runs for row in result.metric_rows()]
    table = metrics_table(network_rows + baseline_rows + oracle_rows(datasets, data, plan))
    summary = summarise(table)
    predictors = _predictors(config, plan, table, summary, runs, finals)
    predictions = prediction_tables(datasets, plan, summary, runs, _rates(ctx, plan))
    jobs.finish()

    out = Path(ctx.output)
    paths = _write_predictors(out, predictors, datasets, config, ctx.protocol_name)
    for experiment, answers in predictions.items():
        if answers is None:
            log.warning(
                "train: no predictions/%s.csv: its network runs were kept from a version of the stage that did not "
                "record test predictions (study run --force train records them)",
                experiment,
            )
            continue
        path = files.predictions_file(out, experiment)
        path.parent.mkdir(parents=True, exist_ok=True)
        answers.to_csv(path, index=False, float_format="%.6f")
    table.to_csv(out / files.METRICS_CSV, index=False, float_format="%.6f")
    summary.to_csv(out / files.SUMMARY_CSV, index=False, float_format="%.6f")
    for experiment in plan:
        plot_accuracy(summary, experiment, files.figure_file(out, experiment, "accuracy"))
        plot_comparison(summary, experiment, files.figure_file(out, experiment, "comparison"))
    document = _metrics_document(config, datasets, plan, predictors, paths, runs, summary, table)
    (out / files.METRICS_JSON).write_text(json.dumps(document, indent=1, default=_json_default) + "\n")
    minutes = (time.perf_counter() - started) / 60
    how = f"early stopping on {_monitored(config)}, {len(runs)} runs in {minutes:.1f} min"
    return f"{_summary_line(predictors, summary)}; {how}"


class _Jobs:
    """The stage's jobs: run through the job cache of the run folder, their timings noted for the manifest."""

    def __init__(self, config: TrainConfig, ctx: StageContext, data: Mapping[tuple[str, int], RunData]) -> None:
        if config.device == "cuda" and config.engine.kind == "local" and not _cuda_available():
            raise ProtocolError(
                "models.device: cuda, but torch sees no CUDA device on this machine "
                f"(torch {_torch_version()}); use auto or cpu"
            )
        self.config = config
        self.ctx = ctx
        self.digests = {key: data_digest(d) for key, d in data.items()}
        self.cache = JobCache(cache_folder(ctx.run_dir, ctx.stage)) if ctx.run_dir is not None else None
        self.recorder = JobRecorder()
        self.plan: dict[str, str] = {}

    def job(self, function: Any, spec: Any, data: RunData, cost: float = 0.0) -> Job:
        label = getattr(spec, "label", None) or f"{spec.experiment} baselines w{spec.window} fold {spec.fold + 1}"
        return Job(label, function, spec, data, self.digests[(data.experiment, data.window)], cost)

    def run(self, jobs: Sequence[Job], description: str, monitored: str, follow: Any = None) -> list[Any]:
        return run_cached(
            jobs,
            engine=self.config.engine,
            n_jobs=self.config.n_jobs,
            cache=self.cache,
            recorder=self.recorder,
            progress=self.ctx.progress,
            description=description,
            monitored=monitored,
            plan=self.plan,
            follow=follow,
        )

    def finish(self) -> None:
        """Note the engine and every job's timing, and drop kept results this run did not use."""
        ran = [row for row in self.recorder.rows if not row["cached"]]
        note("engine", self.recorder.engine or {"kind": self.config.engine.kind, "workers": 0})
        note("device", TrainSettings.from_config(self.config).device)
        note(
            "jobs",
            {
                "total": len(self.recorder.rows),
                "ran": len(ran),
                "kept": len(self.recorder.rows) - len(ran),
                "wall_s": round(sum(row["wall_s"] for row in ran), 3),
                "cpu_s": round(sum(row["cpu_s"] for row in ran), 3),
                "each": self.recorder.rows,
            },
        )
        if self.cache is not None:
            removed = self.cache.prune(set(self.plan))
            if removed:
                log.info("train: %d kept job results of earlier protocols removed", removed)


def _cuda_available() -> bool:
    import torch

    return torch.cuda.is_available()


def _torch_version() -> str:
    import torch

    return torch.__version__


def _monitored(config: TrainConfig) -> str:
    """What early stopping watches, as the progress bar and the summary line say it."""
    return "val" if config.early_stopping == "validation" else "test"


def cross_validate(
    config: TrainConfig,
    ctx: StageContext,
    datasets: Datasets,
    plan: Mapping[str, ExperimentPlan],
    data: Mapping[tuple[str, int], RunData],
    jobs: _Jobs,
) -> tuple[list[RunResult], list[MetricRow], dict[str, tuple[RunSpec, RunResult]]]:
    """Every network run and every baseline fold in one pool of jobs, the costliest first, and the retrained predictors.

    With ``predictor: retrain`` an experiment's predictor is chosen and its
    retraining joins the pool as soon as that experiment's last network run is
    in, ahead of every job still waiting: it is usually the longest job, and it
    then runs beside the other experiment's folds instead of alone at the end.

    Returns
    -------
    runs : list of RunResult
        By dataset, architecture and fold.
    baseline_rows : list of MetricRow
        The baselines' rows of ``metrics.csv``.
    finals : dict of str to (RunSpec, RunResult)
        The retrained predictor of each experiment (empty with ``predictor: best_fold``).
    """
    networks = network_specs(config, ctx.seed, datasets, plan)
    baselines = baseline_specs(config, ctx.seed, datasets, plan)
    # Baselines are cheap next to a network: they go last (cost 0), to fill the gaps.
    units = [jobs.job(train_run, spec, data[(spec.experiment, spec.window)], cost) for spec, cost in networks]
    units += [jobs.job(baseline_fold, spec, data[(spec.experiment, spec.window)]) for spec in baselines]
    left = {
        experiment: {i for i, (spec, _) in enumerate(networks) if spec.experiment == experiment} for experiment in plan
    }
    done: dict[int, RunResult] = {}
    made: list[RunSpec] = []

    def retrain(index: int, result: Any) -> list[Job]:
        """The retrained predictor of an experiment, once its last network run is in."""
        if config.predictor != "retrain" or index >= len(networks):
            return []
        experiment = networks[index][0].experiment
        done[index] = result
        left[experiment].discard(index)
        if left[experiment]:
            return []
        rows = [row for i in sorted(done) if networks[i][0].experiment == experiment for row in done[i].metric_rows()]
        choice = choose(summarise(metrics_table(rows)), experiment)
        spec = final_spec(config, ctx.seed, experiment, choice.architecture, choice.window, plan[experiment].final)
        made.append(spec)
        return [jobs.job(train_run, spec, data[(experiment, spec.window)], math.inf)]

    results = jobs.run(units, f"train: {len(units)} runs", _monitored(config), follow=retrain)
    runs: list[RunResult] = results[: len(networks)]
    for result in runs:
        log.info(
            "train: %s %s w%d fold %d: %d epochs (best %d), %.2f s per pass",
            result.experiment,
            result.architecture,
            result.window,
            result.fold + 1,
            result.epochs,
            result.best_epoch,
            float(np.median(result.seconds)) if result.seconds else 0.0,
        )
    finals = {spec.experiment: (spec, final) for spec, final in zip(made, results[len(units) :], strict=True)}
    return runs, [row for rows in results[len(networks) : len(units)] for row in rows], finals


def oracle_rows(
    datasets: Datasets, data: Mapping[tuple[str, int], RunData], plan: Mapping[str, ExperimentPlan]
) -> list[MetricRow]:
    """The oracle ceiling of every dataset and fold, on the situations a network fits and on the test fold."""
    rows = []
    for (experiment, window), dataset in datasets.items():
        for fold, split in enumerate(plan[experiment].splits):
            for name, situations in (("train", split.fit), ("test", split.test)):
                mask = np.isin(dataset.situation, situations)
                view = data[(experiment, window)].windows(mask)
                accuracy = {k: oracle_accuracy(view, dataset.counts[mask], k) for k in TOP_K}
                rows += metric_rows(experiment, window, "oracle", "oracle", fold, name, accuracy)
    return rows


def metrics_table(rows: Sequence[MetricRow]) -> pd.DataFrame:
    """``metrics.csv``: the rows sorted by experiment (screen first), window, kind, model, fold, split, top-k."""
    return (
        pd.DataFrame(rows)
        .sort_values(
            _SORT,
            key=lambda s: s.map(_ORDER).fillna(9) if s.name == "experiment" else s,
            kind="stable",
        )
        .reset_index(drop=True)
    )


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean and standard deviation (ddof=1) across folds of each experiment, window, model, split and top-k."""
    keys = ["experiment", "window", "model", "kind", "split", "top_k"]
    grouped = rows.groupby(keys, sort=False)["accuracy"]
    return grouped.agg(mean="mean", sd="std", folds="count").reset_index()


def _predictors(
    config: TrainConfig,
    plan: Mapping[str, ExperimentPlan],
    table: pd.DataFrame,
    summary: pd.DataFrame,
    runs: Sequence[RunResult],
    finals: Mapping[str, tuple[RunSpec, RunResult]],
) -> dict[str, Predictor]:
    """Each experiment's deployable network: its best fold model, or the best network retrained on everything."""
    choices = {experiment: choose(summary, experiment) for experiment in plan}
    if config.predictor == "best_fold":
        return {experiment: best_fold(experiment, choice, table, runs) for experiment, choice in choices.items()}
    predictors = {}
    for experiment, choice in choices.items():
        spec, final = finals[experiment]
        # Chosen from the experiment's network runs alone when they were in: the same choice as the whole table's.
        assert (spec.architecture, spec.window) == (choice.architecture, choice.window), (spec, choice)
        predictors[experiment] = Predictor(experiment, choice, Retrained.of(final), final.state)
    return predictors


def _rates(ctx: StageContext, plan: Mapping[str, ExperimentPlan]) -> dict[str, float]:
    """Each experiment's frame rate, from the schedule stage's folder when the stage was given it."""
    folder = ctx.inputs.get("schedule")
    if folder is None:
        return {}
    rates = {}
    for experiment in plan:
        try:
            rates[experiment] = float(load_meta(Path(folder), experiment)["rate_hz"])
        except (OSError, KeyError, ValueError) as error:
            raise DataError(
                f"{folder}/{experiment}/meta.json: no frame rate (rate_hz) to time the predictions ({error})"
            ) from None
    return rates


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
        if any(by_fold.get(fold) is None for fold in range(len(info.splits))):
            tables[experiment] = None
            continue
        parts = []
        for fold, split in enumerate(info.splits):
            answers = by_fold[fold]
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


def _write_predictors(
    out: Path, predictors: Mapping[str, Predictor], datasets: Datasets, config: TrainConfig, protocol_name: str
) -> dict[str, str]:
    """Export each predictor; their paths relative to ``out``, by experiment."""
    training = {"early_stopping": config.early_stopping, "mode": config.training, "protocol": protocol_name}
    paths = {}
    for experiment, predictor in predictors.items():
        dataset = datasets[(experiment, predictor.choice.window)]
        path = export(files.predictor_file(out, experiment), predictor, dataset, training)
        paths[experiment] = str(path.relative_to(out))
    return paths


def _metrics_document(
    config: TrainConfig,
    datasets: Datasets,
    plan: Mapping[str, ExperimentPlan],
    predictors: Mapping[str, Predictor],
    paths: Mapping[str, str],
    runs: Sequence[RunResult],
    summary: pd.DataFrame,
    table: pd.DataFrame,
) -> dict[str, Any]:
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


def _summary_line(predictors: Mapping[str, Predictor], summary: pd.DataFrame) -> str:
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


def _json_default(value: Any) -> Any:
    """numpy scalars and arrays as JSON (the accuracies and seeds some records hold)."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-able: {type(value).__name__}")
