"""``analysis.json`` read back as the record the analysis stage wrote, and a broken one refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from study.analysis import load_meta
from study.analysis.exclusions import GroupCount, RespondentFlow
from study.analysis.files import ANALYSIS_JSON
from study.analysis.meta import AnalysisMeta, BeyondSettings, PlanRecord, PowerSettings
from study.errors import DataError


def _meta() -> AnalysisMeta:
    """A record with every optional part filled in (power, a started count, crossover and assumptions)."""
    groups = {"novice": 8, "expert": 4}
    return AnalysisMeta(
        plan=PlanRecord("small", "/plans/small.yaml", "a small plan"),
        ss_type=3,
        alpha=0.05,
        responses="/runs/x/survey/responses.csv",
        source="simulated",
        subjects=groups,
        n_subjects=12,
        dependent_variables=["1", "2", "10"],
        significant={"within": 1, "between": 0, "interaction": 2},
        corrections=["holm"],
        tables=["anova.csv", "cells.csv", "power.csv"],
        power=PowerSettings(target=0.8, simulations=20, sizes=[12, 24], observed_n=12, simulator="bootstrap"),
        factors={
            "within": {"name": "model", "label": None, "levels": {"2D": "2D", "VR": "VR"}},
            "between": {"name": "knowledge", "label": "Knowledge", "levels": {"novice": "Novice", "expert": "Expert"}},
        },
        by="statement",
        beyond=BeyondSettings(
            effect_sizes_ci=0.9,
            sphericity_correction=None,
            pairwise_adjust="holm",
            art=True,
            crossover={"sequence": "sequence", "period": "video_position"},
            bayes_r=0.707,
            assumptions={"levene_center": "mean"},
            files=["apa.txt", "qq.svg"],
        ),
        respondent_flow=RespondentFlow(
            rules=["too_fast"],
            started=GroupCount(14, {"novice": 10, "expert": 4}),
            completed=GroupCount(13, {"novice": 9, "expert": 4}),
            excluded={"too_fast": GroupCount(1, {"novice": 1, "expert": 0})},
            excluded_total=GroupCount(1, {"novice": 1, "expert": 0}),
            analysed=GroupCount(12, groups),
        ),
    )


def _write(folder: Path, text: str) -> Path:
    path = folder / ANALYSIS_JSON
    path.write_text(text, encoding="utf-8")
    return path


def test_the_record_written_reads_back_equal(tmp_path):
    meta = _meta()
    _write(tmp_path, meta.to_json())
    back = load_meta(tmp_path)
    assert back == meta
    assert isinstance(back.respondent_flow.started, GroupCount) and back.power is not None
    # read back and written again, the file is the same bytes
    assert back.to_json() == (tmp_path / ANALYSIS_JSON).read_text(encoding="utf-8")


def test_the_optional_parts_read_back_as_none(tmp_path):
    full = json.loads(_meta().to_json())
    full["power"] = None
    full["respondent_flow"]["started"] = None
    full["beyond"] |= {"effect_sizes_ci": None, "crossover": None, "assumptions": None, "bayes_r": None}
    _write(tmp_path, json.dumps(full))
    back = load_meta(tmp_path)
    assert back.power is None and back.respondent_flow.started is None
    assert back.beyond.crossover is None and back.beyond.effect_sizes_ci is None


def _broken(change):
    data = json.loads(_meta().to_json())
    change(data)
    return json.dumps(data, indent=2)


RERUN = "; the analysis stage writes it: rerun it (study run PROTOCOL --force analysis)"


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (
            _broken(lambda d: d["respondent_flow"]["completed"].update(total="13")),
            "respondent_flow.completed.total: must be an integer, got '13'",
        ),
        (_broken(lambda d: d.update(ss_type=3.0)), "ss_type: must be an integer, got 3.0"),
        (_broken(lambda d: d["power"].update(sizes=[12, "24"])), "power.sizes[1]: must be an integer, got '24'"),
        (_broken(lambda d: d["beyond"].pop("files")), "beyond.files: required key is missing"),
        (
            _broken(lambda d: d["respondent_flow"]["excluded"]["too_fast"].pop("by_group")),
            "respondent_flow.excluded.too_fast.by_group: required key is missing",
        ),
        (_broken(lambda d: d.update(respondent_flow=[])), "respondent_flow: must be a mapping of keys"),
        ("[1, 2]", "must be a mapping of keys"),
        ('{"ss_type": 3,', "not valid JSON: EOF while parsing a value at line 1 column 14"),
    ],
)
def test_a_broken_file_is_one_line_naming_the_first_bad_key(tmp_path, text, problem):
    path = _write(tmp_path, text)
    with pytest.raises(DataError) as caught:
        load_meta(tmp_path)
    assert str(caught.value) == f"{path}: {problem}{RERUN}"


def test_a_missing_file_is_one_line_saying_what_writes_it(tmp_path):
    with pytest.raises(DataError) as caught:
        load_meta(tmp_path)
    assert str(caught.value) == f"{tmp_path / ANALYSIS_JSON}: missing{RERUN}"
