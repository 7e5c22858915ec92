"""Running the cross-validation's jobs: the order they start in, the order results come back, torch threads."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from study.progress import Progress
from study.train._parallel import THREADS_PER_RUN, run_jobs
from study.train.crossval import RunData, RunSpec, train_run
from study.train.training import TrainSettings

STARTED: list[str] = []


def _job(name: str, relay=None) -> str:
    STARTED.append(name)
    relay((name, 1, None, None))
    return name.upper()


@pytest.mark.parametrize(
    ("costs", "started"),
    [
        (None, ["a", "b", "c", "d"]),
        ([1.0, 5.0, 0.0, 5.0], ["b", "d", "a", "c"]),  # costliest first, ties in job order
    ],
)
def test_results_come_back_in_job_order_whatever_order_the_jobs_start_in(costs, started):
    STARTED.clear()
    jobs = [(_job, (name,)) for name in "abcd"]
    results = run_jobs(jobs, n_jobs=1, progress=Progress(quiet=True), description="jobs", costs=costs)
    assert results == ["A", "B", "C", "D"]
    assert STARTED == started


def test_no_jobs_start_no_bar():
    assert run_jobs([], n_jobs=2, progress=Progress(quiet=True), description="none", costs=[]) == []


@pytest.fixture(scope="module")
def vr_run(vr_dataset):
    situations = tuple(int(s) for s in np.unique(vr_dataset.situation))
    spec = RunSpec(
        "vr",
        "lstm",
        8,
        0,
        train_situations=situations[:8],
        monitor_situations=situations[8:9],
        test_situations=situations[9:],
        init_seed=3,
        shuffle_seed=4,
        settings=TrainSettings(max_epochs=2, patience=2),
        keep_state=True,
    )
    return spec, RunData.from_dataset(vr_dataset)


def test_a_run_trains_on_its_own_threads_and_gives_the_callers_back(vr_run):
    # The thread count changes a network's weights, so a run must not inherit the caller's (or follow n_jobs).
    spec, data = vr_run
    previous = torch.get_num_threads()
    results = []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            results.append(train_run(spec, data))
            assert torch.get_num_threads() == threads
    finally:
        torch.set_num_threads(previous)
    assert THREADS_PER_RUN == 1
    one, two = results
    assert dataclasses.replace(one, seconds=[], state=None) == dataclasses.replace(two, seconds=[], state=None)
    for name, weights in one.state.weights.items():
        assert torch.equal(weights, two.state.weights[name]), name


def test_importing_the_train_modules_changes_no_environment_variable_and_draws_nothing():
    # joblib sets KMP_INIT_AT_FORK when imported, so it is imported only where jobs run; matplotlib
    # (and its backend choice) only when a figure is drawn.
    modules = sorted(
        f"study.train.{p.stem}"
        for p in (Path(__file__).parents[2] / "study" / "train").glob("*.py")
        if p.stem != "__init__"
    )
    code = (
        "import importlib, json, os, sys\n"
        "before = dict(os.environ)\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "changed = sorted(k for k in set(before) | set(os.environ) if before.get(k) != os.environ.get(k))\n"
        "print(json.dumps({'changed': changed, 'matplotlib': 'matplotlib' in sys.modules}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "KMP_INIT_AT_FORK"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert "study.train.stage" in modules and "study.train.figures" in modules
    assert json.loads(result.stdout.splitlines()[-1]) == {"changed": [], "matplotlib": False}
