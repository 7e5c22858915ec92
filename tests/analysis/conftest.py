"""Fixtures for the analysis tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.analysis import load_plan

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def paper_plan():
    """The paper's plan, analysis/paper.yaml."""
    return load_plan(ROOT / "analysis" / "paper.yaml")
