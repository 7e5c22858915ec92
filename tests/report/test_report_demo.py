"""The report of the bundled demo protocol, run end to end (slow: a few minutes on 2 cores)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from study.progress import Progress
from study.protocol import load_protocol
from study.runner import run_protocol

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_demo_run_ends_in_a_complete_report(tmp_path):
    data = yaml.safe_load((ROOT / "protocols" / "demo.yaml").read_text())
    # the demo protocol, run into this test's folder; the files it names stay the repository's
    data["paths"] = {"runs": str(tmp_path / "runs"), "reports": str(tmp_path / "reports")}
    data.setdefault("survey", {})["questionnaire"] = str(ROOT / "questionnaires" / "nao_gaze_evaluation.yaml")
    data.setdefault("analysis", {})["plan"] = str(ROOT / "analysis" / "paper.yaml")
    path = tmp_path / "demo.yaml"
    path.write_text(yaml.safe_dump(data))
    protocol = load_protocol(path)
    reports = run_protocol(protocol, progress=Progress(quiet=True))
    assert [r.stage for r in reports][-2:] == ["analysis", "report"]
    index = protocol.report_dir / "index.html"
    # the runner knows where the report went; the stage's line says what the page holds
    assert reports[-1].output / "index.html" == index
    assert re.fullmatch(r"index\.html: 6 sections, \d+ tables, 2 videos", reports[-1].summary)
    page = index.read_text()
    for link in re.findall(r'(?:src|href)="([^"#][^"]*)"', page):
        assert (index.parent / link).is_file(), link
    assert page.count("<video") == 2 and '<table class="table2">' in page
    assert len(list((index.parent / "assets" / "videos").glob("*.mp4"))) == 2
    assert len(list((index.parent / "tables").glob("*.csv"))) >= 20
