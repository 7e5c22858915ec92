"""Shared test set-up: the repository root is known.

MuJoCo's backend is chosen by study._mujoco, as under ``study`` itself
(OSMesa here; EGL where libOSMesa is missing).
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo_root() -> Path:
    """The repository root (where protocols/, questionnaires/ and analysis/ live)."""
    return ROOT
