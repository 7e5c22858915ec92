"""Fixtures for the analysis tests."""

from __future__ import annotations

import pytest

from study.analysis import PAPER_PLAN, load_plan


@pytest.fixture
def paper_plan():
    """The paper's plan (study.analysis.PAPER_PLAN)."""
    return load_plan(PAPER_PLAN)
