"""The analyses beyond the paper: ART by hand, APA text, assumption checks, exports, k-level plans."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from study.analysis import PAPER_PLAN, AnalysisConfig, analyse, load_meta, load_plan, read_responses
from study.analysis.apa import apa_bounded, apa_clause, apa_p
from study.analysis.art import align, art_anova
from study.analysis.assumptions import assumption_checks, residuals
from study.analysis.crossover import crossover_effects
from study.analysis.exports import write_sav
from study.analysis.files import PUBLISHES
from study.analysis.plan import AnalysisPlan, CrossoverTest
from study.analysis.stage import run
from study.context import StageContext, missing_files, undeclared_files
from study.errors import DataError
from study.progress import Progress

FIXTURES = Path(__file__).parent / "fixtures" / "r"

# Four subjects, two per group, scores under (screen, vr); the alignment and the ranks below are
# computed by hand with ARTool's formulas (Wobbrock et al. 2011, steps 1-3): grand mean 31/8,
# cell means 1.5, 3.5 | 4, 6.5, level means 2.75, 5 (model) and 2.5, 5.25 (knowledge).
HAND_SCORES = np.array([[1.0, 3.0], [2.0, 4.0], [3.0, 6.0], [5.0, 7.0]])
HAND_GROUP = np.array([0, 0, 1, 1])
HAND_ALIGNED = {
    "within": [[-1.625, 0.625], [-0.625, 1.625], [-2.125, 0.625], [-0.125, 1.625]],
    "between": [[-1.875, -1.875], [-0.875, -0.875], [0.375, 0.875], [2.375, 1.875]],
    "interaction": [[-0.375, -0.625], [0.625, 0.375], [-1.125, -0.375], [0.875, 0.625]],
}
HAND_RANKS = {
    "within": [[2, 5.5], [3, 7.5], [1, 5.5], [4, 7.5]],
    "between": [[1.5, 1.5], [3.5, 3.5], [5, 6], [8, 7]],
    "interaction": [[3.5, 2], [6.5, 5], [1, 3.5], [8, 6.5]],
}
# The mixed ANOVA of each effect's ranks, by hand (Type III; df 1, 2): within, d = 3.5, 4.5, 4.5, 3.5:
# SS 32, error 0.5, F 128; between, subject means 1.5, 3.5 | 5.5, 7.5: SS 32, error 8, F 8;
# interaction, d = -1.5, -1.5 | 2.5, -1.5: SS 2, error 4, F 1.
HAND_F = {"within": 128.0, "between": 8.0, "interaction": 1.0}


def _hand_long() -> pd.DataFrame:
    rows = []
    for subject, (scores, group) in enumerate(zip(HAND_SCORES, HAND_GROUP, strict=True)):
        for model, score in zip(("screen", "vr"), scores, strict=True):
            rows.append(
                {
                    "respondent": f"R{subject}",
                    "knowledge": ("novice", "expert")[group],
                    "model": model,
                    "statement": "s1",
                    "score": score,
                }
            )
    return pd.DataFrame(rows)


def test_art_alignment_and_ranks_match_the_hand_computation():
    out = align(HAND_SCORES, HAND_GROUP)
    for effect in HAND_ALIGNED:
        aligned, ranks = out[effect]
        assert aligned.tolist() == pytest.approx(np.array(HAND_ALIGNED[effect])), effect
        assert ranks.tolist() == HAND_RANKS[effect], effect
        assert aligned.sum() == pytest.approx(0, abs=1e-12)


def test_art_anova_matches_the_hand_computation_and_its_checks(paper_plan):
    table = art_anova(_hand_long(), paper_plan).set_index("effect")
    for effect, f in HAND_F.items():
        assert table.loc[effect, "f"] == pytest.approx(f, rel=1e-12), effect
        assert (table.loc[effect, "df1"], table.loc[effect, "df2"]) == (1, 2)
        assert abs(table.loc[effect, "aligned_sum"]) < 1e-12
    # Balanced groups: ARTool's second check, the other effects' F on the aligned responses, is 0.
    assert table["other_f_max"].abs().max() < 1e-12


def test_art_checks_flag_unequal_groups(paper_plan):
    data = read_responses(FIXTURES / "responses_demo.csv", paper_plan)  # 4 experts, 8 novices
    table = art_anova(data, paper_plan)
    assert len(table) == 30 and table["aligned_sum"].abs().max() < 1e-9
    assert (table["other_f_max"] > 1e-6).any()
    assert table["p_unc"].between(0, 1).all()


def test_apa_numbers_follow_the_manual():
    assert apa_p(0.0396) == "= .040" and apa_p(0.0009) == "< .001" and apa_p(0.5) == "= .500"
    assert apa_bounded(0.1234) == ".12" and apa_bounded(0.0) == ".00" and apa_bounded(1.0) == "1.00"
    text = apa_clause(1, 34, 4.57, 0.0398, 0.1185, 0.0012, 0.2975, 0.9)
    assert text == "F(1, 34) = 4.57, p = .040, partial eta squared = .12, 90 % CI [.00, .30]"
    assert apa_clause(1.48, 23.68, 2.0, 0.16, 0.11, 0.0, 0.3, 0.9).startswith("F(1.48, 23.68) = 2.00")


def test_apa_table_with_a_sphericity_correction_has_fractional_df():
    plan = _three_level_plan()
    data = read_responses(FIXTURES / "three_levels.csv", plan)
    tables = analyse(data, plan)
    apa = tables["apa"].set_index(["statement", "effect"])
    sph = tables["sphericity"].set_index(["statement", "effect"])
    eps = sph.loc[("s1", "within"), "gg_eps"]
    assert apa.loc[("s1", "within"), "df"] == f"{2 * eps:.2f}, {32 * eps:.2f}"
    assert apa.loc[("s1", "between"), "df"] == "1, 16"
    p_gg = sph.loc[("s1", "within"), "p_gg"]
    assert apa.loc[("s1", "within"), "p"] == ("< .001" if p_gg < 0.001 else f"{p_gg:.3f}"[1:])
    # Table 2 takes the corrected p of the within effects too.
    assert tables["table2"].set_index("statement").loc["s1", "p_model"] == pytest.approx(p_gg)


def _three_level_plan() -> AnalysisPlan:
    plan = AnalysisPlan.model_validate(yaml.safe_load(_three_level_text()))
    assert len(plan.factors.within.levels) == 3 and plan.tests.crossover is None
    return plan


def _three_level_text() -> str:
    text = PAPER_PLAN.read_text()
    text = text.replace("      vr: Virtual Reality\n", "      vr: Virtual Reality\n      robot: Robot\n")
    for section in ("nonparametric", "reliability", "power", "crossover", "clmm"):
        start = text.index(f"  {section}:")
        end = text.index("\n  # Beyond", start) if "\n  # Beyond" in text[start:] else text.index("\n\n", start)
        text = text[:start] + text[end + 1 :]
    return text


def test_the_stage_runs_a_three_level_plan(tmp_path):
    survey = tmp_path / "survey"
    survey.mkdir()
    shutil.copy(FIXTURES / "three_levels.csv", survey / "responses.csv")
    (tmp_path / "plan.yaml").write_text(_three_level_text())
    out = tmp_path / "analysis"
    out.mkdir()
    config = AnalysisConfig.model_validate({"plan": "plan.yaml"}, context={"base_dir": tmp_path})
    summary = run(config, StageContext("analysis", 1, {"survey": survey}, out, Progress(quiet=True), "t"))
    assert summary.startswith("18 respondents (11 novice, 7 expert), 2 statements")
    assert undeclared_files(out, PUBLISHES) == [] and missing_files(out, PUBLISHES) == []
    sphericity = pd.read_csv(out / "sphericity.csv")
    assert len(sphericity) == 4 and load_meta(out).beyond.sphericity_correction == "GG"
    assert "Note. Within effects with GG correction of the degrees of freedom." in (out / "apa.txt").read_text()
    table2 = pd.read_csv(out / "table2.csv")
    assert {"robot_novice_mean", "robot_expert_n"} <= set(table2.columns)


def test_a_three_level_plan_runs_every_analysis_it_declares():
    plan = _three_level_plan()
    data = read_responses(FIXTURES / "three_levels.csv", plan)
    tables = analyse(data, plan)
    expected = {"anova", "cells", "table2", "holm", "sphericity", "effect_sizes", "pairwise", "art", "bayes"}
    assert expected <= set(tables)
    anova = tables["anova"].set_index("effect")
    assert anova.loc["within", "df1"].tolist() == [2, 2] and anova.loc["interaction", "df2"].tolist() == [32, 32]
    assert len(tables["pairwise"]) == 6 and len(tables["bayes"]) == 2 * (1 + 3 + 3)
    assert set(tables["bayes"]["contrast"]) == {"", "vr - screen", "robot - screen", "robot - vr"}
    assert len(tables["cells"]) == 2 * 3 * 2


def test_a_three_level_plan_refuses_the_two_level_tests(tmp_path):
    text = PAPER_PLAN.read_text().replace("      vr: Virtual Reality\n", "      vr: Virtual Reality\n      robot: R\n")
    path = tmp_path / "three.yaml"
    path.write_text(text)
    with pytest.raises(Exception, match="tests.nonparametric needs a within factor with 2 levels, model has 3"):
        load_plan(path)


def test_crossover_refuses_data_without_both_sequences(paper_plan):
    plan = paper_plan.model_copy(update={"tests": paper_plan.tests.model_copy(update={"crossover": CrossoverTest()})})
    data = read_responses(FIXTURES / "responses_demo.csv", plan)
    only_ab = data[data["sequence"] == "AB"]
    with pytest.raises(DataError, match="needs two sequences, one starting with each model level; got AB"):
        crossover_effects(only_ab, plan)
    with pytest.raises(DataError, match="no column period"):
        crossover_effects(
            data,
            plan.model_copy(
                update={"tests": plan.tests.model_copy(update={"crossover": CrossoverTest(period="period")})}
            ),
        )


def test_residuals_and_assumption_checks(paper_plan):
    data = read_responses(FIXTURES / "responses_demo.csv", paper_plan)
    res = residuals(data, paper_plan)
    assert len(res) == 240
    sums = res.groupby(["statement", "model", "knowledge"])["residual"].sum()
    assert sums.abs().max() < 1e-12
    checks = assumption_checks(data, paper_plan)
    assert len(checks) == 10 * 3
    shapiro = checks[checks["test"] == "shapiro_wilk"].set_index("statement")
    s1 = res.loc[res["statement"] == "s1", "residual"].to_numpy()
    assert shapiro.loc["s1", "statistic"] == pytest.approx(stats.shapiro(s1).statistic)
    levene = checks[checks["test"] == "levene"]
    assert set(levene["within"]) == {"screen", "vr"} and (levene["df2"] == 10).all()


def test_sav_files_read_back_with_their_labels(tmp_path, paper_plan):
    import pyreadstat

    data = read_responses(FIXTURES / "responses_demo.csv", paper_plan)
    long_path, wide_path = write_sav(data, paper_plan, tmp_path)
    long, meta = pyreadstat.read_sav(str(long_path))
    assert len(long) == 240 and meta.column_names_to_labels["knowledge"] == "Knowledge"
    assert meta.variable_value_labels["model"] == {1.0: "2D Animation", 2.0: "Virtual Reality"}
    assert meta.variable_value_labels["knowledge"] == {1.0: "Novices", 2.0: "Experts"}
    back = long.assign(model=long["model"].map({1.0: "screen", 2.0: "vr"}))
    original = data.set_index(["respondent", "statement", "model"])["score"]
    assert (
        back.set_index(["respondent", "statement", "model"])["score"].reindex(original.index).tolist()
        == original.tolist()
    )
    wide, wide_meta = pyreadstat.read_sav(str(wide_path))
    assert wide.shape == (12, 2 + 20)
    assert wide_meta.column_names_to_labels["s3_vr"] == "Statement 3 (s3), Virtual Reality"
    e01 = wide.set_index("respondent").loc["E01"]
    assert e01["s5_screen"] == original.loc[("E01", "s5", "screen")] and e01["knowledge"] == 2.0
    # Rewritten, the files are the same bytes (ReadStat's timestamp is fixed).
    first = long_path.read_bytes()
    write_sav(data, paper_plan, tmp_path)
    assert long_path.read_bytes() == first


def _stage(tmp_path: Path, responses: Path) -> Path:
    survey = tmp_path / "survey"
    survey.mkdir()
    shutil.copy(responses, survey / "responses.csv")
    text = PAPER_PLAN.read_text()
    start = text.index("  # Beyond the paper: how many respondents")
    end = text.index("  # Beyond the paper: partial eta")
    text = (text[:start] + text[end:]).replace("  clmm:\n    crossed: true\n", "")
    (tmp_path / "plan.yaml").write_text(text)  # no power simulation or ordinal models: the test stays fast
    out = tmp_path / "analysis"
    out.mkdir()
    config = AnalysisConfig.model_validate({"plan": "plan.yaml"}, context={"base_dir": tmp_path})
    run(config, StageContext("analysis", 1, {"survey": survey}, out, Progress(quiet=True), "t"))
    return out


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Rscript") is None, reason="R is not installed")
def test_the_exported_r_script_reproduces_the_anova(tmp_path):
    out = _stage(tmp_path, FIXTURES / "responses_demo.csv")
    assert {"analysis.R", "apa.txt", "qq.svg", "responses_long.sav", "responses_wide.sav"} <= {
        p.name for p in out.iterdir()
    }
    work = tmp_path / "r"
    work.mkdir()
    # Run from elsewhere: the script finds the responses from its own folder.
    subprocess.run(["Rscript", str(out / "analysis.R")], cwd=work, check=True, capture_output=True, timeout=300)
    ours = pd.read_csv(out / "anova.csv", dtype={"statement": str})
    theirs = pd.read_csv(work / "anova_r.csv", dtype={"statement": str})
    merged = ours.merge(theirs, on=["statement", "effect"], suffixes=("", "_r"))
    assert len(merged) == len(ours) == 30
    # anova.csv keeps 10 significant digits.
    assert np.abs(merged["f"] - merged["f_r"]).max() < 1e-6
    assert np.abs(merged["p_unc"] - merged["p"]).max() < 1e-6
    sizes = pd.read_csv(out / "effect_sizes.csv", dtype={"statement": str}).merge(theirs, on=["statement", "effect"])
    assert np.abs(sizes["ges_x"] - sizes["ges_y"]).max() < 1e-6


def test_stage_writes_apa_text_qq_plot_and_exports(tmp_path):
    out = _stage(tmp_path, FIXTURES / "responses_demo.csv")
    text = (out / "apa.txt").read_text()
    anova = pd.read_csv(out / "anova.csv", dtype={"statement": str}).set_index(["statement", "effect"])
    f = anova.loc[("s2", "interaction"), "f"]
    assert f"Model x Knowledge, F(1, 10) = {f:.2f}, p = " in text
    assert text.count("Statement ") >= 2 * 10
    apa = pd.read_csv(out / "apa.csv", dtype={"statement": str, "p": str, "np2": str})
    assert len(apa) == 30 and apa["text"].str.startswith("F(1, 10) = ").all()
    svg = (out / "qq.svg").read_text()
    assert svg.count("Statement ") >= 10
    script = (out / "analysis.R").read_text()
    assert "aov_ez(" in script and '"../survey/responses.csv"' in script


def test_the_ordinal_models_run_from_the_plan_beside_the_anova(paper_plan):
    data = read_responses(FIXTURES / "responses_demo.csv", paper_plan)
    data = data[data["statement"].isin(["s1", "s2"])]
    dv = paper_plan.dependent_variables.model_copy(update={"include": ["s1", "s2"]})
    tests = paper_plan.tests.model_copy(update={"reliability": None, "power": None})
    plan = paper_plan.model_copy(update={"dependent_variables": dv, "tests": tests})
    tables = analyse(data, plan)
    beside = tables["clmm_anova"]
    assert beside["statement"].tolist() == ["s1"] * 3 + ["s2"] * 3
    assert beside["anova_p"].tolist() == tables["anova"]["p_unc"].tolist()
    lr = tables["clmm_lr_tests"]
    assert lr["statement"].tolist() == ["s1"] * 3 + ["s2"] * 3 + ["all"] * 3
    # s2's interaction, as R's ordinal finds it on these data (analysis.R: clmm, nAGQ = 10; LR 6.946).
    s2 = beside.set_index(["statement", "effect"]).loc[("s2", "interaction")]
    assert s2["clmm_chisq"] == pytest.approx(6.9465, abs=1e-3) and s2["clmm_p"] == pytest.approx(0.008398, abs=1e-4)
    terms = tables["clmm_coefficients"].query("statement == 's2' and kind == 'fixed'")["term"].tolist()
    assert terms == ["modelvr", "knowledgeexpert", "modelvr:knowledgeexpert"]
    assert set(tables["clmm_nominal"]["statement"]) == {"s1", "s2"}
