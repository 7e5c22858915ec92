"""Test set-up for the train stage: one torch thread, and window datasets made by the real first three stages.

The networks here are tiny; with several torch threads on a busy 2-core
machine the threads mostly wait for each other, so one thread is faster.

The datasets come from a tiny protocol run through ``schedule``,
``participants`` and ``dataset`` (:func:`study.runner.run_protocol` with
``until="dataset"``), once per test session: 8 screen scenarios and 12 VR
situations, two simulated participants each, windows of 6 and 10 frames
(screen) and 8 steps (VR). A test that needs a broken dataset changes one of
these (``dataclasses.replace``) rather than making its own.
"""

from pathlib import Path

import pytest
import torch

from study.dataset import WindowDataset, load_datasets
from study.dataset.files import dataset_name
from study.protocol import load_protocol
from study.runner import run_protocol

TINY = """\
name: tiny
seed: 5
paths: {{runs: {runs}}}
experiments:
  screen:
    schedule: {{scenarios_by_people: {{2: 2, 3: 4, 4: 2}}}}
    stimuli: {{render: false, voices: false}}
    participants: {{count: 2}}
    window_sizes: [6, 10]
  vr:
    schedule: {{permutations: 2}}
    stimuli: {{render: false, voices: false}}
    participants: {{count: 2}}
    window_sizes: [8]
models: {{folds: 3}}
"""

DATASETS = (("screen", 6), ("screen", 10), ("vr", 8))
"""The (experiment, window) of every dataset in :func:`tiny_datasets`."""


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="session")
def tiny_datasets(tmp_path_factory) -> Path:
    """The dataset stage's folder of the tiny protocol (read-only: copy a file before changing it)."""
    folder = tmp_path_factory.mktemp("tiny")
    path = folder / "tiny.yaml"
    path.write_text(TINY.format(runs=folder / "runs"))
    reports = run_protocol(load_protocol(path), until="dataset")
    assert [r.stage for r in reports] == ["schedule", "stimuli", "participants", "dataset"]
    dataset = folder / "runs" / "tiny" / "dataset"
    assert sorted(load_datasets(dataset)) == sorted(DATASETS)
    return dataset


@pytest.fixture(scope="session")
def vr_dataset(tiny_datasets) -> WindowDataset:
    """The tiny protocol's VR dataset (8-step windows)."""
    return WindowDataset.load(tiny_datasets / dataset_name("vr", 8))
