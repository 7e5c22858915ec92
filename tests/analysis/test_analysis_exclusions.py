"""Exclusion rules of the analysis plan: the flagged respondents left out, the respondent flow counted."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from study.analysis import PAPER_PLAN, AnalysisConfig, load_meta, load_plan
from study.analysis.exclusions import GroupCount, apply_exclusions
from study.analysis.stage import run
from study.context import StageContext
from study.errors import DataError, ProtocolError
from study.progress import Progress
from study.survey.files import QUALITY, responses_file

from _analysis_data import make_responses


def quality_for(responses: pd.DataFrame, flags: dict[str, set[str]], incomplete: int = 0) -> pd.DataFrame:
    people = responses.drop_duplicates("respondent")[["respondent", "knowledge"]]
    rows = [
        {
            "respondent": code,
            "knowledge": group,
            "complete": True,
            **{flag: code in flags.get(flag, set()) for flag in ("attention_failed", "too_fast", "straightlined")},
        }
        for code, group in people.itertuples(index=False)
    ]
    rows += [
        {"respondent": f"X{i}", "knowledge": "novice", "complete": False} | dict.fromkeys(flags or ["too_fast"], False)
        for i in range(incomplete)
    ]
    return pd.DataFrame(rows)


def plan_with(tmp_path, exclusions):
    text = PAPER_PLAN.read_text()
    text = text[: text.index("  # Beyond the paper: rank-based")] + "corrections: []\n"
    text += f"exclusions: {json.dumps(exclusions)}\n"
    path = tmp_path / "plan.yaml"
    path.write_text(text)
    return path


def test_flagged_respondents_are_left_out_and_counted(tmp_path):
    responses = make_responses({"expert": 4, "novice": 8}, statements=10, seed=3)
    survey = tmp_path / "survey"
    survey.mkdir()
    flags = {"attention_failed": {"E00", "N01"}, "too_fast": {"N01", "N02"}, "straightlined": {"N03"}}
    quality_for(responses, flags, incomplete=3).to_csv(survey / QUALITY, index=False)
    plan = load_plan(plan_with(tmp_path, ["attention_failed", "too_fast"]))
    kept, flow = apply_exclusions(responses, plan, survey)
    # N03 only straightlined, which this plan does not exclude by.
    assert sorted(set(responses.respondent) - set(kept.respondent)) == ["E00", "N01", "N02"]
    assert len(kept) == len(responses) - 3 * 20
    assert flow.started == GroupCount(15, {"novice": 11, "expert": 4})
    assert flow.completed == GroupCount(12, {"novice": 8, "expert": 4})
    assert flow.excluded["attention_failed"] == GroupCount(2, {"novice": 1, "expert": 1})
    assert flow.excluded["too_fast"] == GroupCount(2, {"novice": 2, "expert": 0})
    # N01 failed both: counted under each rule, once in the total.
    assert flow.excluded_total == GroupCount(3, {"novice": 2, "expert": 1})
    assert flow.analysed == GroupCount(9, {"novice": 6, "expert": 3})


def test_the_stage_analyses_without_the_excluded_and_records_the_flow(tmp_path):
    responses = make_responses({"expert": 4, "novice": 8}, statements=10, seed=3)
    survey = tmp_path / "survey"
    survey.mkdir()
    responses.to_csv(responses_file(survey), index=False)
    quality_for(responses, {"straightlined": {"N04", "N05"}}).to_csv(survey / QUALITY, index=False)
    plan = plan_with(tmp_path, ["straightlined"])
    out = tmp_path / "out"
    out.mkdir()
    config = AnalysisConfig.model_validate({"plan": plan.name}, context={"base_dir": tmp_path})
    ctx = StageContext("analysis", 11, {"survey": survey, "train": tmp_path / "train"}, out, Progress(quiet=True), "t")
    summary = run(config, ctx)
    assert summary.startswith("10 respondents (6 novice, 4 expert)")
    meta = load_meta(out)
    assert meta.subjects == {"novice": 6, "expert": 4}
    assert meta.respondent_flow.excluded_total == GroupCount(2, {"novice": 2, "expert": 0})
    assert set(pd.read_csv(out / "anova.csv")["n"]) == {10}


def test_rules_without_a_quality_table_are_refused(tmp_path):
    responses = make_responses({"expert": 2, "novice": 2}, statements=2)
    survey = tmp_path / "survey"
    survey.mkdir()
    plan = load_plan(plan_with(tmp_path, ["too_fast"]))
    with pytest.raises(DataError, match=r"quality\.csv: not found, but the analysis plan excludes by too_fast"):
        apply_exclusions(responses, plan, survey)
    # Without rules nothing is needed, and nothing is left out.
    kept, flow = apply_exclusions(responses, load_plan(plan_with(tmp_path, [])), survey)
    assert len(kept) == len(responses) and flow.started is None and flow.analysed.total == 4


def test_an_unknown_rule_is_refused_when_the_plan_loads(tmp_path):
    with pytest.raises(ProtocolError, match=r"plan\.yaml:\d+: exclusions\[0\]: must be one of .*got .slow."):
        load_plan(plan_with(tmp_path, ["slow"]))


def test_the_report_shows_the_respondent_flow(tmp_path):
    from study.report.respondents import add_respondent_flow
    from study.report.sections import Section
    from study.report.tables import TableWriter

    responses = make_responses({"expert": 4, "novice": 8}, statements=2, seed=3)
    survey = tmp_path / "survey"
    survey.mkdir()
    responses.to_csv(responses_file(survey), index=False)
    flags = {"too_fast": {"N04"}, "straightlined": {"N04", "E01"}}
    quality_for(responses, flags, incomplete=2).to_csv(survey / QUALITY, index=False)
    out = tmp_path / "out"
    out.mkdir()
    config = AnalysisConfig.model_validate(
        {"plan": plan_with(tmp_path, ["too_fast"]).name}, context={"base_dir": tmp_path}
    )
    run(config, StageContext("analysis", 11, {"survey": survey, "train": tmp_path}, out, Progress(quiet=True), "t"))
    section = Section("survey", "Questionnaire respondents", "recorded")
    add_respondent_flow(section, survey, out, TableWriter(tmp_path / "report"))
    flow = pd.read_csv(tmp_path / "report" / "tables" / "respondent_flow.csv")
    assert flow.to_dict("list") == {
        "step": ["started", "completed", "excluded: answered a video page too fast", "excluded in all", "analysed"],
        "novice": [10, 8, 1, 1, 7],
        "expert": [4, 4, 0, 0, 4],
        "total": [14, 12, 1, 1, 11],
    }
    assert "respondent_flow.csv" in section.tables[0].csv
    # Every flag is counted, the ones the plan does not exclude by too.
    assert section.paragraphs == [
        "Of 12 complete respondents, 0 failed an attention check, 1 answered a video page too fast, "
        "2 gave one answer to a whole page (straightlining)."
    ]
