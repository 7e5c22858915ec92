"""Fixtures of the robot tests: a stand-in for study.train.GazePredictor and a stage context."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from study.context import StageContext
from study.progress import Progress
from study.schedule import SCREEN_FEATURES, SCREEN_TARGETS, VR_FEATURES, VR_TARGETS
from study.train.files import predictor_file


class FakePredictor:
    """A hand-written gaze rule with GazePredictor's interface.

    Each present person scores 1 + 2 talking + 2 waving/pointing-related activity +
    1 / distance; absent slots score 0; the box (screen) a fixed 0.2. Probabilities are the
    normalised scores, so the chosen person follows the scene's salient events.
    """

    def __init__(self, experiment: str) -> None:
        self.experiment = experiment
        self.window = 4
        self.feature_names = SCREEN_FEATURES if experiment == "screen" else VR_FEATURES
        self.target_names = SCREEN_TARGETS if experiment == "screen" else VR_TARGETS
        self.n_persons = 4 if experiment == "screen" else 3
        self.steps = 0
        self.inputs: list[np.ndarray] = []

    @classmethod
    def load(cls, folder: Path, experiment: str) -> FakePredictor:
        """Stands in for :func:`study.train.files.load_predictor` (the train folder, an experiment)."""
        return cls(experiment)

    def reset(self) -> None:
        self.steps = 0
        self.inputs = []

    def step(self, frame_features: np.ndarray) -> tuple[int, np.ndarray]:
        features = np.asarray(frame_features, dtype=float)
        assert features.shape == (self.n_persons, len(self.feature_names))
        self.inputs.append(features.copy())
        self.steps += 1
        column = {name: k for k, name in enumerate(self.feature_names)}
        present = features[:, column["presence"]] > 0
        score = 1.0 + 2.0 * features[:, column["talking"]]
        if self.experiment == "screen":
            score += 2.0 * features[:, column["waving"]] + 1.5 * features[:, column["pointing"]]
        else:
            score += 1.5 * (features[:, column["characteristic"]] == 4) + 1.5 * features[:, column["pointed_at_by"]]
        score += 1.0 / np.maximum(features[:, column["distance_m"]], 0.5)
        score = np.where(present, score, 0.0)
        if self.experiment == "screen":
            score = np.append(score, 0.2)
        probabilities = score / score.sum()
        return int(np.argmax(probabilities)), probabilities


@pytest.fixture
def fake_predictor_cls() -> type[FakePredictor]:
    return FakePredictor


@pytest.fixture
def stage_context(tmp_path: Path):
    """A StageContext whose train folder holds (empty) screen.pt and vr.pt files."""

    made = []

    def make(conditions=("screen", "vr"), seed: int = 11) -> StageContext:
        made.append(seed)
        train = tmp_path / f"train{len(made)}"
        predictor_file(train, "vr").parent.mkdir(parents=True)
        for condition in conditions:
            predictor_file(train, condition).write_bytes(b"fake")
        output = tmp_path / f"robot{len(made)}"
        output.mkdir()
        return StageContext("robot", seed, {"train": train}, output, Progress(quiet=True), "test")

    return make


@pytest.fixture
def nao():
    """The LibQi stand-in Nao (tests/robot/_robot_qi.py) on 127.0.0.1, closed after the test."""
    from _robot_qi import FakeNao  # qi is imported only by the tests that talk to a robot

    robot = FakeNao()
    yield robot
    robot.close()
