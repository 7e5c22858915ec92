"""Shared test set-up: MuJoCo renders offscreen, and the repository root is known."""

import os
from pathlib import Path

import pytest

# MuJoCo picks its OpenGL backend when it is first imported.
os.environ.setdefault("MUJOCO_GL", "osmesa")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo_root() -> Path:
    """The repository root (where protocols/, questionnaires/ and analysis/ live)."""
    return ROOT
