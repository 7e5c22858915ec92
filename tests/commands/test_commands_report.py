"""``study report``: which protocols it takes, and what it refuses before writing anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from study.commands.report import build_reports
from study.errors import StudyError


def _protocol(folder: Path, file: str, name: str) -> Path:
    path = folder / file
    path.write_text(f"name: {name}\nseed: 1\npaths: {{runs: runs, reports: reports}}\nexperiments:\n  screen: {{}}\n")
    return path


def test_at_least_one_protocol():
    with pytest.raises(StudyError, match="study report: name at least one protocol"):
        build_reports([])


def test_a_protocol_named_twice_is_refused(tmp_path):
    first, second = _protocol(tmp_path, "a.yaml", "same"), _protocol(tmp_path, "b.yaml", "same")
    with pytest.raises(StudyError, match="study report: protocol same named twice"):
        build_reports([first, second])


def test_a_comparison_needs_every_run_trained_and_analysed(tmp_path):
    first, second = _protocol(tmp_path, "a.yaml", "one"), _protocol(tmp_path, "b.yaml", "two")
    with pytest.raises(
        StudyError,
        match=r"protocol one: stage train has not completed; run `study run .*a\.yaml "
        r"--until train` first",
    ):
        build_reports([first, second])
    assert not (tmp_path / "reports").exists()  # nothing written, not even a partial folder


def test_one_protocol_without_a_run_names_the_stage_it_lacks(tmp_path):
    with pytest.raises(StudyError, match="stage report needs the output of stage schedule, which has not completed"):
        build_reports([_protocol(tmp_path, "a.yaml", "one")])
