"""A hand-made completed run and its report, built once per test session."""

from __future__ import annotations

import pytest

from study.commands.report import build_reports

from _report_data import make_run


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """(protocol, path of index.html) of a hand-made run with both experiments."""
    root = tmp_path_factory.mktemp("run")
    protocol = make_run(root)
    return protocol, build_reports([protocol.source])
