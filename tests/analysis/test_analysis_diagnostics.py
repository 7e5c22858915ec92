"""Degenerate Likert statements (issue 31): detected per statement, reported, never fatal to the stage."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from study.analysis import PAPER_PLAN, AnalysisConfig, load_meta, load_plan, load_table
from study.analysis.anova import mixed_anova
from study.analysis.apa import apa_clause
from study.analysis.diagnostics import anova_notes, screen, screen_diagnostics
from study.analysis.effect_sizes import effect_sizes
from study.analysis.extras import nonparametric_tests
from study.analysis.files import PUBLISHES
from study.analysis.plan import AnalysisPlan
from study.analysis.stage import run
from study.context import StageContext, missing_files, undeclared_files
from study.progress import Progress
from study.survey.files import responses_file

from _analysis_data import make_responses

FIXTURES = Path(__file__).parent / "fixtures" / "r"

# the per-statement tables whose other statements' rows must not move when one statement is constant
PER_STATEMENT = ("anova", "cells", "nonparametric", "effect_sizes", "pairwise", "art", "crossover", "bayes")


def _clmm_plan(tmp_path: Path) -> Path:
    """The paper's plan with a CLMM per statement (not crossed: seconds, not a minute), no subscales, little power."""
    text = PAPER_PLAN.read_text()
    text = text.replace("simulations: 200", "simulations: 10")
    text = text.replace("[18, 36, 54, 72, 108, 144, 216, 288]", "[12]")
    text = text.replace("  clmm:\n    crossed: true\n", "  clmm:\n    crossed: false\n")
    # the subscales name statements s1 to s10; these data have two or three
    start = text.index("  reliability:\n")
    text = text[:start] + text[text.index("  # Beyond the paper: how many respondents") :]
    assert "crossed: false" in text and "  reliability:" not in text
    path = tmp_path / "clmm.yaml"
    path.write_text(text.replace("name: paper", "name: clmm"))
    return path


def _run(tmp_path: Path, responses: pd.DataFrame, name: str) -> Path:
    survey = tmp_path / f"survey_{name}"
    survey.mkdir()
    responses.to_csv(responses_file(survey), index=False)
    out = tmp_path / name
    out.mkdir()
    plan = _clmm_plan(tmp_path)
    config = AnalysisConfig.model_validate({"plan": plan.name}, context={"base_dir": tmp_path})
    ctx = StageContext("analysis", 5, {"survey": survey, "train": tmp_path / "train"}, out, Progress(quiet=True), "t")
    run(config, ctx)
    return out


@pytest.mark.slow
def test_a_constant_statement_is_reported_and_the_others_analysed_as_before(tmp_path):
    responses = make_responses({"expert": 4, "novice": 6}, statements=3, seed=3)
    constant = responses.copy()
    constant.loc[constant["statement"] == "s2", "score"] = 4.0
    before = _run(tmp_path, responses, "plain")
    # before the fix the CLMM raised "'score' takes fewer than two values" here and the stage wrote nothing
    after = _run(tmp_path, constant, "constant")

    assert undeclared_files(after, PUBLISHES) == [] and missing_files(after, PUBLISHES) == []
    assert "diagnostics.csv" in load_meta(after).tables
    diagnostics = load_table(after, "diagnostics", text_columns=["statement"])
    # s3's full CLMM has no finite maximum (the knowledge coefficient runs off to infinity at SD 27): a
    # clmm row of its own, in both runs
    clmm_s3 = diagnostics[(diagnostics["statement"] == "s3")]
    assert set(clmm_s3["analysis"]) == {"clmm"} and "no finite maximum" in clmm_s3["reason"].iloc[0]
    diagnostics = diagnostics[diagnostics["statement"] != "s3"]
    assert set(diagnostics["statement"]) == {"s2"}
    assert (diagnostics["status"] == "not estimable").all() and (diagnostics["effect"] == "all").all()
    assert {"anova", "nonparametric", "clmm", "effect_sizes", "bayes"} <= set(diagnostics["analysis"])
    assert diagnostics["reason"].str.startswith("every respondent answered 4: no variance").all()
    clmm = diagnostics.set_index("analysis").loc["clmm", "reason"]
    assert clmm.endswith("not fitted (an ordinal model needs two answer values)")
    # the plain data need no diagnostic, and the table is there with its columns all the same
    assert load_table(before, "diagnostics").columns.tolist() == ["statement", "analysis", "effect", "status", "reason"]
    plain_diagnostics = load_table(before, "diagnostics", text_columns=["statement"])
    assert set(plain_diagnostics["statement"]) == {"s3"} and set(plain_diagnostics["analysis"]) == {"clmm"}

    # s2 has no model of its own; s1 and s3 have theirs, as in the run without the constant statement
    fits = load_table(after, "clmm_fits", text_columns=["statement"])
    assert set(fits["statement"]) == {"s1", "s3"}
    for name in (*PER_STATEMENT, "clmm_coefficients", "clmm_lr_tests", "clmm_nominal"):
        plain = load_table(before, name, text_columns=["statement"])
        other = load_table(after, name, text_columns=["statement"])
        keep = plain["statement"] != "s2"
        pd.testing.assert_frame_equal(
            other[other["statement"] != "s2"].reset_index(drop=True), plain[keep].reset_index(drop=True), obj=name
        )
    lr = load_table(after, "clmm_anova", text_columns=["statement"]).set_index("statement")
    assert lr.loc["s2", "clmm_p"].isna().all() and lr.loc[["s1", "s3"], "clmm_p"].notna().all()


def test_a_statement_without_within_differences_is_reported(tmp_path):
    responses = make_responses({"expert": 4, "novice": 6}, statements=2, seed=3)
    # s1: every respondent answers the same under both videos (but respondents differ)
    s1 = responses["statement"] == "s1"
    first = responses[s1 & (responses["model"] == "screen")].set_index("respondent")["score"]
    responses.loc[s1, "score"] = responses.loc[s1, "respondent"].map(first).to_numpy()
    out = _run(tmp_path, responses, "edge")
    diagnostics = load_table(out, "diagnostics", text_columns=["statement"])
    diagnostics = diagnostics[diagnostics["analysis"] != "clmm"]  # s2's CLMM notes (a large SD) aside
    assert set(diagnostics["statement"]) == {"s1"}
    s1_rows = diagnostics[diagnostics["statement"] == "s1"]
    assert set(zip(s1_rows["analysis"], s1_rows["effect"], strict=True)) == {
        ("anova", "within"),
        ("anova", "interaction"),
        ("effect_sizes", "within"),
        ("effect_sizes", "interaction"),
        ("nonparametric", "within"),
        ("pairwise", "within"),
        ("art", "within"),
        ("art", "interaction"),
        ("bayes", "within"),
        ("bayes", "interaction"),
    }
    assert s1_rows["reason"].str.contains("one answer under every level of model").all()
    # the ANOVA's within effect of s1 is indeed 0 / 0
    anova = load_table(out, "anova", text_columns=["statement"]).set_index(["statement", "effect"])
    assert pd.isna(anova.loc[("s1", "within"), "f"]) and pd.notna(anova.loc[("s1", "between"), "f"])


def _degenerate() -> pd.DataFrame:
    """s1: nobody changes their answer between the videos; s2: everyone answers 3; s3: every mean 3."""
    responses = make_responses({"expert": 4, "novice": 6}, statements=3, seed=3)
    s1, s2, s3 = (responses["statement"] == s for s in ("s1", "s2", "s3"))
    first = responses[s1 & (responses["model"] == "screen")].set_index("respondent")["score"]
    responses.loc[s1, "score"] = responses.loc[s1, "respondent"].map(first).to_numpy()
    responses.loc[s2, "score"] = 3.0
    # 2 then 4, or 4 then 2: within differences of +-2, every respondent's mean 3
    flipped = responses["respondent"].isin(["E00", "N01", "N03"])
    screen_first = (responses["model"] == "screen") != flipped
    responses.loc[s3, "score"] = np.where(screen_first[s3], 2.0, 4.0)
    return responses


def _three_statements() -> AnalysisPlan:
    """The paper's plan on whatever statements the data hold."""
    plan = load_plan(PAPER_PLAN)
    return plan.model_copy(
        update={"dependent_variables": plan.dependent_variables.model_copy(update={"include": "all"})}
    )


def test_rank_tests_give_what_r_gives_on_degenerate_statements():
    plan = _three_statements()
    table = nonparametric_tests(_degenerate(), plan).set_index(["statement", "effect"])
    # R 4.x: wilcox.test(x, y, paired = TRUE) drops the zero differences; with none left V = 0 and the
    # normal approximation is 0 / 0: p NaN (and "cannot compute exact p-value with zeroes")
    for item in ("s1", "s2"):
        assert table.loc[(item, "within"), "statistic"] == 0 and np.isnan(table.loc[(item, "within"), "p_unc"])
    # wilcox.test(expert, novice) on all-tied values: W = nx * ny / 2 = 4 * 6 / 2 = 12, its variance
    # n_x n_y / 12 * ((n + 1) - sum(t^3 - t) / (n (n - 1))) = 2 * (11 - 990 / 90) = 0, so p = NaN
    # (pingouin gave 1 before); s2 and s3 both, as every respondent's mean is 3 there
    for item in ("s2", "s3"):
        assert table.loc[(item, "between"), "statistic"] == 12 and np.isnan(table.loc[(item, "between"), "p_unc"])
    # where the scores vary, p is a number: s1's means, s3's differences
    assert 0 < table.loc[("s1", "between"), "p_unc"] < 1 and 0 < table.loc[("s3", "within"), "p_unc"] < 1


def test_screen_names_each_degenerate_statement_and_effect():
    plan = _three_statements()
    screens = screen(_degenerate(), plan)
    assert [(s.item, s.constant, s.no_difference, s.equal_means) for s in screens] == [
        ("s1", False, True, False),
        ("s2", True, True, True),
        ("s3", False, False, True),
    ]
    rows = screen_diagnostics(screens, ["anova", "nonparametric", "clmm"], plan)
    assert [(d.item, d.analysis, d.effect) for d in rows] == [
        ("s1", "anova", "within"),
        ("s1", "anova", "interaction"),
        ("s1", "nonparametric", "within"),
        ("s2", "anova", "all"),
        ("s2", "nonparametric", "all"),
        ("s2", "clmm", "all"),
        ("s3", "anova", "between"),
        ("s3", "nonparametric", "between"),
    ]
    assert rows[-1].reason == "every respondent's mean score is the same: no between-respondent variance"
    assert all(d.status == "not estimable" for d in rows)


ZERO_RESIDUAL = {"N1": (1, 2), "N2": (3, 4), "E1": (2, 4), "E2": (3, 5)}
"""(screen, vr) per respondent (N: novice, E: expert): every novice's vr is screen + 1, every expert's + 2."""


def _long(scores: dict[str, tuple[float, float]], statement: str = "s1") -> pd.DataFrame:
    """Long-format responses of one statement from each respondent's (screen, vr) scores."""
    return pd.DataFrame(
        [
            {
                "respondent": r,
                "knowledge": "novice" if r[0] == "N" else "expert",
                "model": m,
                "statement": statement,
                "score": float(y),
            }
            for r, pair in scores.items()
            for m, y in zip(("screen", "vr"), pair, strict=True)
        ]
    )


def test_effect_sizes_come_from_the_sums_of_squares_and_a_zero_error_term_gives_an_infinite_f():
    # two novices and two experts, (screen, vr); every novice's vr is screen + 1, every expert's + 2,
    # so the within-subject residual is 0
    data = _long(ZERO_RESIDUAL)
    # Grand mean 24 / 8 = 3; total SS = 4 + 1 + 0 + 1 + 1 + 1 + 0 + 4 = 12.
    # model: level means 2.25, 3.75, four scores each: 4 * (0.75^2 + 0.75^2) = 4.5.
    # knowledge: group means 2.5 (novice), 3.5, four scores each: 4 * (0.5^2 + 0.5^2) = 2.
    # cells 2, 3 (novice), 2.5, 4.5 (expert), two scores each: 2 * (1 + 0 + 0.25 + 2.25) = 7;
    #   interaction 7 - 4.5 - 2 = 0.5.
    # subjects within groups: subject means 1.5, 3.5 (novice 2.5), 3, 4 (expert 3.5), two scores each:
    #   2 * (1 + 1 + 0.25 + 0.25) = 5.
    # residual: 12 - 4.5 - 2 - 0.5 - 5 = 0.
    levels = {"within_levels": ["screen", "vr"], "between_levels": ["novice", "expert"]}
    for ss_type in (3, 2):
        anova = mixed_anova(data, "score", "model", "knowledge", "respondent", ss_type=ss_type, **levels)
        anova = anova.set_index("effect")
        assert anova["ss"].to_dict() == pytest.approx({"within": 4.5, "between": 2, "interaction": 0.5})
        assert anova["ss_error"].to_dict() == pytest.approx({"within": 0, "between": 5, "interaction": 0})
    anova = mixed_anova(data, "score", "model", "knowledge", "respondent", **levels)
    # between: F = (2 / 1) / (5 / 2) = 0.8; within and interaction: x / 0, afex's F = Inf and p = 0
    assert anova["f"].tolist() == [np.inf, pytest.approx(0.8), np.inf]
    assert anova["p_unc"].tolist() == [0, pytest.approx(stats.f.sf(0.8, 1, 2)), 0]
    sizes = effect_sizes(anova.assign(statement="s1"), "statement").set_index("effect")
    # partial: ss / (ss + its error); generalized (afex's ges): ss / (ss + 5 + 0), every error term
    assert sizes["np2"].to_dict() == pytest.approx({"within": 1, "between": 2 / 7, "interaction": 1})
    assert sizes["ges"].to_dict() == pytest.approx({"within": 4.5 / 9.5, "between": 2 / 7, "interaction": 0.5 / 5.5})
    notes = anova_notes(anova.reset_index().assign(statement="s1"), "statement")
    assert [(d.effect, d.status) for d in notes] == [("within", "note"), ("interaction", "note")]
    assert notes[0].reason == "zero error sum of squares: F is infinite and p is 0, as afex reports it"
    assert apa_clause(1, 2, np.inf, 0.0, 1.0, np.nan, np.nan, 0.9).startswith("F(1, 2) = Inf, p < .001, partial eta")


def test_a_statement_without_any_variance_has_nan_f_and_effect_sizes():
    data = pd.DataFrame(
        {
            "respondent": [r for r in ("N1", "N2", "E1", "E2") for _ in (0, 1)],
            "knowledge": ["novice"] * 4 + ["expert"] * 4,
            "model": ["screen", "vr"] * 4,
            "score": [3.0] * 8,
        }
    )
    anova = mixed_anova(data, "score", "model", "knowledge", "respondent")
    assert anova["f"].isna().all() and anova["p_unc"].isna().all()
    sizes = effect_sizes(anova.assign(statement="s1"), "statement")
    assert sizes["np2"].isna().all() and sizes["ges"].isna().all()
    assert anova_notes(anova.assign(statement="s1"), "statement") == []


def test_the_degenerate_cases_agree_with_r():
    # fixtures/r/edge_cases.R: afex 1.2.1 and stats::wilcox.test on R 4.2.2 (write.csv writes NaN as NA)
    ref = pd.read_csv(FIXTURES / "edge_cases_ref.csv").set_index(["case", "effect"])
    levels = {"within_levels": ["screen", "vr"], "between_levels": ["novice", "expert"]}
    anova = mixed_anova(_long(ZERO_RESIDUAL), "score", "model", "knowledge", "respondent", **levels)
    sizes = effect_sizes(anova.assign(statement="s1"), "statement").set_index("effect")
    for effect, row in anova.set_index("effect").iterrows():
        r = ref.loc[("zero_residual", effect)]
        assert row["f"] == pytest.approx(r["statistic"], rel=1e-12) and row["p_unc"] == pytest.approx(r["p"], abs=1e-12)
        assert sizes.loc[effect, "np2"] == pytest.approx(r["pes"], rel=1e-12)
        assert sizes.loc[effect, "ges"] == pytest.approx(r["ges"], rel=1e-12)
    plan = _three_statements()
    # every score 3, four respondents per group: Mann-Whitney's W 8, p NaN
    constant = _long({f"{g}{k}": (3, 3) for g in "NE" for k in range(4)})
    between = nonparametric_tests(constant, plan).set_index("effect").loc["between"]
    assert between["statistic"] == ref.loc[("constant", "between"), "statistic"]
    assert np.isnan(between["p_unc"]) and np.isnan(ref.loc[("constant", "between"), "p"])
    # screen = vr = 3, 2, 4, 5: the signed-rank V 0, p NaN
    same = _long({"N1": (3, 3), "N2": (2, 2), "E1": (4, 4), "E2": (5, 5)})
    within = nonparametric_tests(same, plan).set_index("effect").loc["within"]
    assert within["statistic"] == ref.loc[("no_difference", "within"), "statistic"]
    assert np.isnan(within["p_unc"]) and np.isnan(ref.loc[("no_difference", "within"), "p"])


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Rscript") is None, reason="R is not installed")
def test_the_edge_case_script_reproduces_its_fixture(tmp_path):
    shutil.copy(FIXTURES / "edge_cases.R", tmp_path / "edge_cases.R")
    shutil.copy(FIXTURES / "edge_cases.csv", tmp_path / "edge_cases.csv")
    subprocess.run(["Rscript", "edge_cases.R"], cwd=tmp_path, check=True, capture_output=True, timeout=300)
    for name in ("edge_cases_ref", "edge_case_anova", "edge_case_nonparametric", "edge_case_clmm_lrt"):
        fresh = pd.read_csv(tmp_path / f"{name}.csv")
        committed = pd.read_csv(FIXTURES / f"{name}.csv")
        pd.testing.assert_frame_equal(fresh, committed, rtol=1e-8)


def test_a_zero_error_term_at_three_levels_is_infinite_as_afex_gives_it():
    # fixtures/r/edge_cases.R's zero_residual_k3: novices (2, 1, 1) + their offset, experts (1, 1, 1) + theirs;
    # the matrix algebra left an error SS of ~1e-31 and F = 1.02e32 here before issue 31
    offsets = {"N1": 0, "N2": 2, "N3": 1, "N4": 2, "N5": 1, "E1": 1, "E2": 2, "E3": 2, "E4": 1}
    rows = [
        {
            "respondent": r,
            "knowledge": "novice" if r[0] == "N" else "expert",
            "model": model,
            "score": float(offsets[r] + ((2, 1, 1)[level] if r[0] == "N" else 1)),
        }
        for r in offsets
        for level, model in enumerate(("screen", "vr", "robot"))
    ]
    levels = {"within_levels": ["screen", "vr", "robot"], "between_levels": ["novice", "expert"]}
    anova = mixed_anova(pd.DataFrame(rows), "score", "model", "knowledge", "respondent", **levels)
    ref = pd.read_csv(FIXTURES / "edge_cases_ref.csv").query("case == 'zero_residual_k3'").set_index("effect")
    sizes = effect_sizes(anova.assign(statement="s1"), "statement").set_index("effect")
    for effect, row in anova.set_index("effect").iterrows():
        if ref.statistic[effect] > 1e12:
            # afex's own rounding here (F 3.5e16, p 1e-110): the error is exactly 0, F infinite, p 0
            assert np.isinf(row["f"]) and row["p_unc"] == 0
        else:
            assert row["f"] == pytest.approx(ref.statistic[effect], rel=1e-9)
            assert row["p_unc"] == pytest.approx(ref.p[effect], rel=1e-9)
        assert sizes.loc[effect, "np2"] == pytest.approx(ref.pes[effect], rel=1e-9)
        assert sizes.loc[effect, "ges"] == pytest.approx(ref.ges[effect], rel=1e-9)
    assert np.isinf(anova.set_index("effect").loc[["within", "interaction"], "f"]).all()
