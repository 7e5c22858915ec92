"""Fixtures for the schedule tests: the stage run into a temporary folder, files read back raw."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study.progress import Progress
from study.protocol import load_protocol
from study.runner import StageContext
from study.schedule import run
from study.seeds import derive_seed

ROOT = Path(__file__).resolve().parents[2]


def run_stage(config: dict, folder: Path, seed: int) -> str:
    """Run the schedule stage as the runner would, into ``folder``; return its summary line."""
    folder.mkdir(parents=True, exist_ok=True)
    ctx = StageContext("schedule", seed, {}, folder, Progress(quiet=True), "test")
    return run(config, ctx)


def protocol_slice(name: str) -> tuple[dict, int]:
    """The schedule stage's slice of protocols/<name>.yaml and its stage seed, as the runner derives them."""
    protocol = load_protocol(ROOT / "protocols" / f"{name}.yaml")
    config = {exp: section.schedule for exp, section in protocol.experiments.items()}
    return config, derive_seed(protocol.seed, "schedule")


def read_written(folder: Path) -> dict:
    """Everything an experiment folder holds, read straight from the files."""
    return {
        "features": np.load(folder / "features.npy"),
        "situation": np.load(folder / "situation.npy"),
        "positions": pd.read_csv(folder / "positions.csv"),
        "events": pd.read_csv(folder / "events.csv", keep_default_na=False),
        "meta": json.loads((folder / "meta.json").read_text()),
    }


@pytest.fixture(scope="session")
def paper_stage(tmp_path_factory) -> tuple[Path, dict, str]:
    """protocols/paper.yaml's schedule stage run once: (folder, config slice, summary)."""
    config, seed = protocol_slice("paper")
    folder = tmp_path_factory.mktemp("paper_schedule")
    summary = run_stage(config, folder, seed)
    return folder, config, summary


@pytest.fixture(scope="session")
def paper_screen(paper_stage) -> dict:
    folder, config, _ = paper_stage
    return {**read_written(folder / "screen"), "config": config["screen"]}


@pytest.fixture(scope="session")
def paper_vr(paper_stage) -> dict:
    folder, config, _ = paper_stage
    return {**read_written(folder / "vr"), "config": config["vr"]}
