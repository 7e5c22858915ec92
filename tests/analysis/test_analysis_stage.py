"""The analysis stage end to end on a hand-made survey folder."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from study.analysis import PAPER_PLAN, AnalysisConfig, load_meta, load_table
from study.analysis.files import PUBLISHES, TABLES
from study.analysis.run_meta import response_source
from study.analysis.stage import run
from study.context import StageContext, missing_files, undeclared_files
from study.errors import DataError
from study.progress import Progress
from study.survey.files import responses_file

from _analysis_data import make_responses


def _small_plan(tmp_path: Path, extras: bool = True) -> Path:
    text = PAPER_PLAN.read_text()
    text = text.replace("simulations: 200", "simulations: 20")
    text = text.replace("[18, 36, 54, 72, 108, 144, 216, 288]", "[12, 24]")
    # The ordinal models take a minute; test_analysis_beyond runs them through analyse().
    text = text.replace("  clmm:\n    crossed: true\n", "")
    if not extras:
        # the paper's own analysis only: no rank tests, subscales, power or corrections
        text = text[: text.index("  # Beyond the paper: rank-based")] + "corrections: []\n"
    path = tmp_path / "small.yaml"
    path.write_text(text.replace("name: paper", "name: small"))
    return path


def _run(
    tmp_path: Path, responses: pd.DataFrame, name: str = "out", seed: int = 11, extras: bool = True
) -> tuple[Path, str]:
    survey = tmp_path / "survey"
    survey.mkdir(exist_ok=True)
    responses.to_csv(responses_file(survey), index=False)
    out = tmp_path / name
    out.mkdir()
    plan = _small_plan(tmp_path, extras)
    config = AnalysisConfig.model_validate({"plan": plan.name}, context={"base_dir": tmp_path})
    inputs = {"survey": survey, "train": tmp_path / "train"}
    ctx = StageContext("analysis", seed, inputs, out, Progress(quiet=True), "t")
    return out, run(config, ctx)


def test_stage_writes_every_table(tmp_path):
    responses = make_responses({"expert": 4, "novice": 8}, statements=10, seed=3)
    out, summary = _run(tmp_path, responses)
    assert summary.startswith("12 respondents (8 novice, 4 expert), 10 statements, Type III: p < 0.05 for model ")
    anova = pd.read_csv(out / "anova.csv")
    assert len(anova) == 30 and set(anova["ss_type"]) == {3} and set(anova["n"]) == {12}
    table2 = pd.read_csv(out / "table2.csv")
    assert table2["statement"].tolist() == [f"s{k}" for k in range(1, 11)]
    assert (table2["screen_expert_n"] == 4).all() and (table2["vr_novice_n"] == 8).all()
    holm = pd.read_csv(out / "holm.csv")
    assert len(holm) == 30 and (holm["p_corr"] >= holm["p_unc"] - 1e-12).all()
    assert len(pd.read_csv(out / "nonparametric.csv")) == 20
    assert len(pd.read_csv(out / "reliability.csv")) == 8
    power = pd.read_csv(out / "power.csv")
    # sizes 12 (the observed n, already in the grid) and 24, 10 statements, 3 effects
    assert sorted(power["n_total"].unique()) == [12, 24] and len(power) == 60
    assert (power["simulations"] == 20).all()
    assert len(pd.read_csv(out / "power_summary.csv")) == 30
    meta = json.loads((out / "analysis.json").read_text())
    assert meta["subjects"] == {"novice": 8, "expert": 4} and meta["ss_type"] == 3
    assert meta["plan"]["name"] == "small"
    assert "<table" in (out / "table2.html").read_text()


def test_stage_writes_what_it_declares_and_loads_it_back(tmp_path):
    responses = make_responses({"expert": 4, "novice": 8}, statements=10, seed=3)
    out, _ = _run(tmp_path, responses)
    assert undeclared_files(out, PUBLISHES) == [] and missing_files(out, PUBLISHES) == []
    meta = load_meta(out)
    # read back, the record writes the stage's file again byte for byte
    assert meta.to_json() == (out / "analysis.json").read_text(encoding="utf-8")
    # analysis.json lists every table file the folder holds, and only those
    assert meta.tables == sorted(p.name for p in out.glob("*.csv"))
    # every table but the other corrections and the sphericity table (a within factor with 2 levels)
    assert set(meta.tables) == {
        f"{name}.csv"
        for name in TABLES
        if name not in ("bonferroni", "sidak", "holm-sidak", "fdr_bh", "fdr_by", "sphericity")
        and not name.startswith("clmm")
    }
    assert set(meta.beyond.files) == {
        "apa.txt",
        "qq.svg",
        "analysis.R",
        "responses_long.sav",
        "responses_wide.sav",
    }
    cells = load_table(out, "cells", text_columns=["statement"])
    assert cells.equals(pd.read_csv(out / "cells.csv", dtype={"statement": str}))
    with pytest.raises(ValueError, match="'summary' is not a table of the analysis stage"):
        load_table(out, "summary")


def test_a_plan_without_extras_writes_only_the_papers_tables(tmp_path):
    responses = make_responses({"expert": 3, "novice": 5}, statements=10, seed=4)
    out, _ = _run(tmp_path, responses, extras=False)
    assert sorted(p.name for p in out.iterdir()) == [
        "analysis.json",
        "anova.csv",
        "cells.csv",
        "diagnostics.csv",
        "table2.csv",
        "table2.html",
    ]
    assert undeclared_files(out, PUBLISHES) == [] and missing_files(out, PUBLISHES) == []
    assert load_meta(out).power is None
    with pytest.raises(DataError, match=r"holm\.csv: missing from a completed stage folder"):
        load_table(out, "holm")


def test_stage_is_deterministic(tmp_path):
    responses = make_responses({"expert": 3, "novice": 5}, statements=10, seed=8)
    first, _ = _run(tmp_path, responses, "a")
    second, _ = _run(tmp_path, responses, "b")
    for path in sorted(first.iterdir()):
        if path.name != "analysis.json":  # holds the folder paths
            assert path.read_bytes() == (second / path.name).read_bytes(), path.name


def test_stage_refuses_responses_without_a_group(tmp_path):
    responses = make_responses({"novice": 6}, statements=10, seed=3)
    with pytest.raises(DataError, match="0 knowledge expert subject"):
        _run(tmp_path, responses)


@pytest.mark.parametrize(
    ("sources", "expected"),
    [
        (["simulate", "simulate"], "simulated"),
        (["web", "import"], "recorded"),
        (["simulate", "web"], "mixed"),
        (["", ""], "unknown"),
        (None, "unknown"),
    ],
)
def test_the_response_source_comes_from_the_survey_export(sources, expected):
    data = pd.DataFrame({"respondent": ["a", "b"]})
    if sources is not None:
        data["source"] = sources
    assert response_source(data) == expected
