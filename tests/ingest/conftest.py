"""Fixtures for the ingest tests: a writer for hand-written ASC snippets."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest


@pytest.fixture
def write_asc(tmp_path: Path) -> Callable[..., Path]:
    """Write lines (joined with newlines, a final newline unless ``end=''``) to ``<name>.asc``."""

    def write(lines: list[str], name: str = "p01", end: str = "\n") -> Path:
        path = tmp_path / f"{name}.asc"
        path.write_text("\n".join(lines) + end, encoding="utf-8")
        return path

    return write
