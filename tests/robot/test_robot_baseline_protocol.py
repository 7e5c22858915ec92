"""protocols/paper-with-baseline.yaml: the paper plus the awareness baseline, and a demo-sized run of it end to end."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pandas as pd
import pytest
import yaml

from study.analysis.plan import load_plan
from study.protocol import load_protocol
from study.runner import run_protocol
from study.survey.counterbalance import plan_assignments, williams_design

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "protocols" / "paper-with-baseline.yaml"
PAPER = ROOT / "protocols" / "paper.yaml"
DEMO = ROOT / "protocols" / "demo.yaml"


def test_the_baseline_protocol_is_the_paper_plus_a_third_blinded_condition():
    baseline, paper = load_protocol(BASELINE), load_protocol(PAPER)
    assert baseline.robot.conditions == ["screen", "vr", "awareness"]
    assert paper.robot.conditions is None  # the paper's two, whatever the train stage exported
    assert baseline.survey.conditions == ["screen", "vr", "awareness"] and paper.survey.conditions == ["screen", "vr"]
    # Everything the paper fixes is the paper's.
    for section in ("experiments", "models"):
        assert getattr(baseline, section) == getattr(paper, section), section
    assert baseline.robot.duration_s == paper.robot.duration_s == 120
    assert baseline.robot.perception == paper.robot.perception
    # The paper's Kinect 2 and its own microphone array (section 3.2.3).
    assert paper.robot.perception.sensors.sensor == paper.robot.perception.sensors.sound.array == "kinect_v2"
    assert baseline.survey.respondents == paper.survey.respondents
    # 36 respondents over the 6 orders of the Williams design for 3: each order 2 experts and 4 novices.
    assert len(williams_design(3)) == 6
    counts = baseline.survey.respondents.counts()
    assignments = plan_assignments(counts, baseline.survey.conditions, ["s1"], seed=1)
    assert len(assignments) == 36
    by_group = Counter((a.group, a.sequence) for a in assignments)
    assert set(by_group.values()) == {2, 4} and len(by_group) == 12
    assert all(by_group[("expert", s)] == 2 and by_group[("novice", s)] == 4 for s in {a.sequence for a in assignments})
    # Every ordered pair of videos is adjacent equally often (Williams's carry-over balance).
    pairs = Counter(p for a in assignments for p in zip(a.conditions, a.conditions[1:], strict=False))
    assert len(pairs) == 6 and set(pairs.values()) == {12}
    # The simulated respondents keep the paper's Table 2 for the two models.
    paper_cells = paper.survey.simulate.cells
    for statement, models in baseline.survey.simulate.cells.items():
        assert set(models) == {"screen", "vr", "awareness"}
        assert models["screen"] == paper_cells[statement]["screen"] and models["vr"] == paper_cells[statement]["vr"]
    plan = load_plan(ROOT / "analysis" / "paper-with-baseline.yaml")
    assert list(plan.factors.within.levels) == ["screen", "vr", "awareness"]
    assert plan.tests.sphericity.correction == "GG" and plan.tests.pairwise.adjust == "holm"


def _demo_with_baseline(tmp_path: Path) -> Path:
    """The demo protocol with the baseline protocol's third condition, survey and analysis; paths absolute."""
    demo = yaml.safe_load(DEMO.read_text())
    baseline = yaml.safe_load(BASELINE.read_text())
    demo["name"] = "demo-with-baseline"
    demo["paths"] = {"runs": str(tmp_path / "runs")}
    demo["robot"] = {**demo["robot"], "conditions": baseline["robot"]["conditions"], "width_px": 320, "height_px": 240}
    survey = {**baseline["survey"], "respondents": demo["survey"]["respondents"]}
    survey["questionnaire"] = str((BASELINE.parent / survey["questionnaire"]).resolve())
    demo["survey"] = survey
    plan = yaml.safe_load((ROOT / "analysis" / "paper-with-baseline.yaml").read_text())
    plan["outputs"]["exports"] = {"r_script": False, "spss": False}  # not what this test is about
    plan["tests"].pop("clmm")  # the slowest part, and checked on three levels by the analysis tests
    (tmp_path / "plan.yaml").write_text(yaml.safe_dump(plan))
    demo["analysis"] = {"plan": str(tmp_path / "plan.yaml")}
    path = tmp_path / "demo-with-baseline.yaml"
    path.write_text(yaml.safe_dump(demo))
    return path


@pytest.mark.slow
def test_a_demo_sized_baseline_protocol_runs_end_to_end(tmp_path):
    protocol = load_protocol(_demo_with_baseline(tmp_path))
    reports = run_protocol(protocol, until="analysis")
    assert [r.stage for r in reports][-3:] == ["robot", "survey", "analysis"]
    run = tmp_path / "runs" / "demo-with-baseline"
    robot = run / "robot"
    blinding = json.loads((robot / "blinding.json").read_text())
    assert sorted(blinding.values()) == ["awareness", "screen", "vr"]
    assert sorted(p.name for p in (robot / "videos").iterdir()) == sorted(blinding)
    robot_summary = next(r.summary for r in reports if r.stage == "robot")
    switches = dict(
        (part.split()[0], int(part.split()[1])) for part in robot_summary.split("target switches: ")[1].split(", ")
    )
    assert set(switches) == {"screen", "vr", "awareness"} and min(switches.values()) >= 3, robot_summary
    responses = pd.read_csv(run / "survey" / "responses.csv")
    assert set(responses["model"]) == {"screen", "vr", "awareness"}
    # Every respondent rated every video, in one of the Williams design's six orders.
    per_respondent = responses.groupby("respondent")["model"].nunique()
    assert (per_respondent == 3).all() and len(per_respondent) == 12
    assert responses.groupby("respondent")["sequence"].first().nunique() == 6
    analysis = run / "analysis"
    anova = pd.read_csv(analysis / "anova.csv")
    within = anova[anova["effect"] == "within"]
    assert len(within) == 10 and (within["df1"] == 2).all()
    sphericity = pd.read_csv(analysis / "sphericity.csv")
    assert len(sphericity) == 20 and sphericity["gg_eps"].between(0.5, 1.0).all()
    pairwise = pd.read_csv(analysis / "pairwise.csv")
    assert len(pairwise) == 30
