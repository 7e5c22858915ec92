"""Fixtures for the schedule tests: protocols/paper.yaml's schedule stage, run once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from _schedule_files import protocol_slice, read_written, run_stage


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
