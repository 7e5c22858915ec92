"""The gaze models' folds by simulated participants (study power --gaze) on the tiny protocol."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from study.analysis.apriori_plan import GazePower
from study.analysis.fold_power import fold_summary
from study.analysis.gaze_power import check_models, default_models, simulated_folds
from study.commands.gaze_power import gaze_study
from study.errors import ProtocolError
from study.progress import Progress
from study.protocol import load_protocol

MODELS = ["nearest", "oracle"]


@pytest.fixture(scope="module")
def study(tiny_run):
    """The tiny run's stimulus and slices, on one worker process (no pool to start for a few cheap jobs)."""
    found = gaze_study(load_protocol(tiny_run / "tiny.yaml"))
    return dataclasses.replace(found, train=found.train.model_copy(update={"n_jobs": 1}))


@pytest.fixture(scope="module")
def folds(study):
    return simulated_folds(study, GazePower(participants=[1, 3], replications=2), MODELS, Progress(quiet=True))


def test_every_fold_of_every_count_replication_dataset_and_model(folds):
    # 2 counts x 2 replications x 3 datasets (screen w6, w10, vr w8) x 2 models x 3 folds
    assert len(folds) == 2 * 2 * 3 * 2 * 3
    assert sorted(folds["n_participants"].unique()) == [1, 3] and sorted(folds["fold"].unique()) == [1, 2, 3]
    assert folds["accuracy"].between(0, 1).all()
    # the oracle ceiling is above the nearest person on every fold
    wide = folds.pivot_table(index=["n_participants", "replication", "experiment", "window", "fold"], columns="model")
    assert (wide["accuracy"]["oracle"] >= wide["accuracy"]["nearest"]).all()


def test_the_folds_are_reproducible_with_the_seed(study, folds):
    power = GazePower(participants=[1, 3], replications=2)
    again = simulated_folds(study, power, MODELS, Progress(quiet=True))
    pd.testing.assert_frame_equal(folds, again)
    other = simulated_folds(dataclasses.replace(study, seed=study.seed + 1), power, MODELS, Progress(quiet=True))
    assert not np.allclose(folds["accuracy"], other["accuracy"])


def test_the_paired_sd_does_not_grow_beyond_its_monte_carlo_error_with_participants(folds):
    summary = fold_summary(folds, [("nearest", "oracle")])
    for _, rows in summary.groupby(["experiment", "window"]):
        few, many = rows.iloc[0], rows.iloc[-1]
        assert (few["n_participants"], many["n_participants"]) == (1, 3)
        assert many["sd_diff"] <= few["sd_diff"] + 2 * np.hypot(few["sd_diff_mc"], many["sd_diff_mc"])


def test_the_default_models_and_the_checks_of_named_ones(study):
    assert default_models(study.train) == ["majority", "nearest", "oracle"]
    assert check_models(["lstm", "transformer"]) == ["lstm", "transformer"]
    with pytest.raises(ProtocolError, match="--models: unknown gru"):
        check_models(["lstm", "gru"])
    with pytest.raises(ProtocolError, match="name at least two different models"):
        check_models(["lstm", "lstm"])


@pytest.mark.slow  # 72 one-epoch network runs: about 40 s
def test_the_networks_run_on_the_folds_when_named(study):
    quick = dataclasses.replace(study, train=study.train.model_copy(update={"max_epochs": 1, "patience": 1}))
    power = GazePower(participants=[1, 2], replications=2)
    folds = simulated_folds(quick, power, ["lstm", "transformer"], Progress(quiet=True))
    assert set(folds["model"]) == {"lstm", "transformer"}
    assert len(folds) == 2 * 2 * 3 * 2 * 3 and folds["accuracy"].between(0, 1).all()
    summary = fold_summary(folds, [("lstm", "transformer")])
    assert len(summary) == 2 * 3 and (summary["sd_diff"] > 0).all()
