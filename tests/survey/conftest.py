"""Fixtures of the survey tests: the paper's questionnaire, tiny robot videos, a small protocol."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from study.protocol import Protocol, load_protocol
from study.survey import Questionnaire, load_questionnaire

from _survey_data import QUESTIONNAIRE, make_mp4, write_protocol


@pytest.fixture(scope="session")
def videos_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A robot stage folder with two blinded videos and blinding.json (made once per session)."""
    folder = tmp_path_factory.mktemp("robot")
    make_mp4(folder / "videos" / "k3f9.mp4", (200, 30, 30))
    make_mp4(folder / "videos" / "q7b2.mp4", (30, 30, 200), frames=12)
    (folder / "blinding.json").write_text(json.dumps({"k3f9.mp4": "vr", "q7b2.mp4": "screen"}))
    return folder


@pytest.fixture(scope="session")
def questionnaire() -> Questionnaire:
    """The paper's questionnaire."""
    return load_questionnaire(QUESTIONNAIRE)


@pytest.fixture
def protocol(tmp_path: Path, videos_dir: Path) -> Protocol:
    """A small protocol (2 experts, 4 novices) with the robot videos in its run folder."""
    return load_protocol(write_protocol(tmp_path, robot_dir=videos_dir))
