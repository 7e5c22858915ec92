"""The ten degenerate Likert statements of issue 31 against R (fixtures/r/edge_cases.R on edge_cases.csv).

One statement per case (see fixtures/r/make_edge_cases.py); R's output: edge_case_anova.csv (afex),
edge_case_nonparametric.csv (wilcox.test), edge_case_clmm_*.csv (ordinal::clmm, nAGQ = 10).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study.analysis.clmm import clmm_lr_tests

FIXTURES = Path(__file__).parent / "fixtures" / "r"
FIXED = ["model", "knowledge"]
LEVELS = {"model": ["screen", "vr"], "knowledge": ["expert", "novice"]}  # R's default (alphabetical) coding
TOL = 1e-3  # the statistics tests' tolerance on estimates and p values (test_analysis_clmm.TOL)


def _edge() -> pd.DataFrame:
    return pd.read_csv(FIXTURES / "edge_cases.csv")


def _r(name: str) -> pd.DataFrame:
    return pd.read_csv(FIXTURES / f"edge_case_{name}.csv", keep_default_na=True)


def _complete(part: pd.DataFrame) -> pd.DataFrame:
    return part[part.groupby("respondent")["model"].transform("nunique") == 2]


def _lr(case: str, rows: str = "complete"):
    part = _edge().query("statement == @case")
    if rows == "complete":
        part = _complete(part)
    return clmm_lr_tests(part, response="score", fixed=FIXED, subject="respondent", levels=LEVELS)


@pytest.mark.parametrize("rows", ["all_rows", "complete"])
def test_missing_condition_gives_clmms_optimum(rows):
    # E00 lacks its screen rating. Before issue 31 the full model started from the main model's optimum,
    # whose SD is 0, and stayed there: -27.505 (all rows) and -26.183 (complete) against clmm's -26.611 and
    # -25.323, the interaction's LR p .0146 and .0343 against .0054 and .0128
    tests, fits = _lr("missing_condition", rows)
    ref = _r("clmm_fits").query("case == 'missing_condition' and rows == @rows").set_index("fit")
    for name, fit in fits.items():
        assert fit.loglik == pytest.approx(ref.loglik[name], abs=1e-4), name
        assert fit.converged and fit.at_bound == ()
        if ref.sd[name] > 0.1:  # clmm's SDs of 2e-4 are its 0
            assert fit.sd("respondent") == pytest.approx(ref.sd[name], abs=2e-3)
    assert fits["full"].sd("respondent") == pytest.approx(1.5583 if rows == "all_rows" else 1.5254, abs=1e-3)
    lrt = _r("clmm_lrt").query("case == 'missing_condition' and rows == @rows").set_index("effect")
    np.testing.assert_allclose(tests.set_index("effect").p, lrt.p[tests.effect], atol=TOL)
    coef = _r("clmm_coefficients").query("case == 'missing_condition' and rows == @rows").set_index("term")
    ours = fits["full"].coefficients.set_index("term")
    np.testing.assert_allclose(ours.estimate, coef.estimate[ours.index], atol=TOL)
    np.testing.assert_allclose(ours.se, coef.se[ours.index], rtol=1e-2)


# The cases as the committed fixture holds them, in its statement order (make_edge_cases.py's CASES).
CASES = tuple(_edge().sort_values("statement_position", kind="stable")["statement"].unique())

# what the diagnostics table must say per case: (analysis, effect, status) rows that must be there
EXPECTED = {
    "constant": {("anova", "all", "not estimable"), ("clmm", "all", "not estimable")},
    "missing_condition": set(),
    "scale_ends": set(),
    "separation_groups": {("clmm", "between", "note"), ("clmm", "all", "not estimable")},
    "separation_models": {("clmm", "within", "note")},
    "no_difference": {
        ("anova", "within", "not estimable"),
        ("nonparametric", "within", "not estimable"),
        ("clmm", "all", "note"),  # the respondent SD of 22: the quadrature is not to be trusted there
    },
    "constant_difference": {("anova", "within", "note")},
    "zero_interaction": {("anova", "within", "note"), ("anova", "interaction", "note")},
    "small_group": {("anova", "between", "note")},
    "ceiling": {("clmm", "all", "not estimable")},
}


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    """The analysis stage run once on all ten statements (the paper's plan with a CLMM per statement)."""
    from test_analysis_diagnostics import _run

    tmp = tmp_path_factory.mktemp("edge")
    responses = _edge().assign(started_at="2024-06-01T10:00:00", submitted_at="2024-06-01T10:10:00")
    return _run(tmp, responses, "edge")


@pytest.mark.slow
def test_the_stage_completes_on_the_ten_cases_and_writes_every_table(stage):
    from study.analysis import load_meta
    from study.analysis.files import PUBLISHES
    from study.context import missing_files, undeclared_files

    assert undeclared_files(stage, PUBLISHES) == [] and missing_files(stage, PUBLISHES) == []
    tables = load_meta(stage).tables
    for name in ("anova.csv", "nonparametric.csv", "clmm_fits.csv", "clmm_lr_tests.csv", "diagnostics.csv"):
        assert name in tables
    anova = pd.read_csv(stage / "anova.csv")
    assert sorted(anova.statement.unique()) == sorted(CASES) and len(anova) == 30
    fits = pd.read_csv(stage / "clmm_fits.csv")
    assert set(fits.statement) == set(CASES) - {"constant"} and len(fits) == 36


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_anova_and_nonparametric_against_afex_and_wilcox_test(stage, case):
    ours = pd.read_csv(stage / "anova.csv").query("statement == @case").set_index("effect")
    ref = _r("anova").query("case == @case").set_index("effect")
    diagnostics = pd.read_csv(stage / "diagnostics.csv").query("statement == @case")
    not_estimable = set(diagnostics.query("analysis == 'anova' and status == 'not estimable'").effect)
    for effect in ("within", "between", "interaction"):
        f, f_r = ours.f[effect], ref.f[effect]
        if not_estimable & {effect, "all"}:
            # afex's numbers there are rounding noise (constant: F = 1 from 0 / 0) or NaN
            assert np.isnan(f)
        elif np.isinf(f) or abs(f_r) > 1e12:
            # a zero error term: afex gives Inf or, from a residual of -1e-31, -7e16 with p = 1
            assert np.isinf(f) and ours.p_unc[effect] == 0 and abs(f_r) > 1e12
            assert ours.np2[effect] == 1
        else:
            assert f == pytest.approx(f_r, rel=1e-6, abs=1e-9), effect
            assert ours.p_unc[effect] == pytest.approx(ref.p[effect], abs=1e-9), effect
            assert ours.np2[effect] == pytest.approx(ref.pes[effect], abs=1e-9), effect
    effect_sizes = pd.read_csv(stage / "effect_sizes.csv").query("statement == @case").set_index("effect")
    errors = ours.ss_error[["between", "within"]]
    for effect in ("within", "between", "interaction"):
        if not not_estimable & {effect, "all"} and ref.ges.notna()[effect]:
            expected = ref.ges[effect]
            if (
                ours.ss[effect] > 0
                and errors["within"] > 0
                and np.isclose(errors["between"], errors["within"], rtol=1e-9)
            ):
                # afex sums unique(Error SS): two equal error terms (the ceiling case's 0.833) count once there;
                # Olejnik & Algina's ges, and ours, take both
                expected = ours.ss[effect] / (ours.ss[effect] + 2 * errors["within"])
                assert expected != pytest.approx(ref.ges[effect], abs=1e-3)
            assert effect_sizes.ges[effect] == pytest.approx(expected, abs=1e-9), effect
    nonparametric = pd.read_csv(stage / "nonparametric.csv").query("statement == @case").set_index("effect")
    np_ref = _r("nonparametric").query("case == @case").set_index("effect")
    part = _complete(_edge().query("statement == @case"))
    wide = part.pivot(index="respondent", columns="model", values="score")
    nonzero = int((wide.vr != wide.screen).sum())
    groups = part.drop_duplicates("respondent").knowledge.value_counts()
    # scipy's W is the smaller rank sum, R's V that of the positive differences; U is of the plan's second
    # group, R's W of the novices: each the other's complement to the total
    totals = {"within": nonzero * (nonzero + 1) / 2, "between": groups.get("expert", 0) * groups.get("novice", 0)}
    for effect in ("within", "between"):
        r_statistic, ours_statistic = np_ref.statistic[effect], nonparametric.statistic[effect]
        assert min(abs(ours_statistic - r_statistic), abs(ours_statistic - (totals[effect] - r_statistic))) < 1e-9
        if np.isnan(np_ref.p[effect]):
            assert np.isnan(nonparametric.p_unc[effect]), effect
        else:
            assert nonparametric.p_unc[effect] == pytest.approx(np_ref.p[effect], abs=1e-9), effect


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_each_case_is_reported_in_diagnostics(stage, case):
    diagnostics = pd.read_csv(stage / "diagnostics.csv").query("statement == @case")
    found = set(zip(diagnostics.analysis, diagnostics.effect, diagnostics.status, strict=True))
    assert EXPECTED[case] <= found
    if not EXPECTED[case]:
        assert found == set() or found <= {("clmm", "all", "note")}


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in CASES if c != "constant"])
def test_clmm_against_ordinal_clmm(case):
    # R's coding (expert, screen the references), complete cases. Where clmm stops with its own convergence
    # code 0 and ours converges, the fits agree; elsewhere ours is never below clmm's log-likelihood (clmm
    # stops on its way to infinity or at a lower maximum) and says why it cannot be read as an estimate
    tests, fits = _lr(case)
    ref = _r("clmm_fits").query("case == @case and rows == 'complete'").set_index("fit")
    agree = set()
    for name, fit in fits.items():
        r = ref.loc[name]
        if fit.converged and r.code == 0 and r.max_grad < 1e-3 and not fit.sd("respondent") > 10:
            assert fit.loglik == pytest.approx(r.loglik, abs=1e-4), name
            agree.add(name)
        elif r.code != 0:
            # clmm's "false convergence", at SDs over 10 in both: there the 10-node quadrature (clmm's and ours)
            # is off by 0.5 to 1.5 against 40 nodes and has maxima of its own error, so that neither value is
            # the likelihood's (no_difference's no_knowledge: clmm -18.945 at SD 23, these -21.473 at SD 63);
            # diagnostics.csv notes the SD
            assert fit.sd("respondent") > 10 and r.sd > 10, name
        else:
            assert fit.loglik >= r.loglik - 1e-4, name
        if fit.at_bound:
            assert not fit.converged
    lrt = _r("clmm_lrt").query("case == @case and rows == 'complete'").set_index("effect")
    pairs = {"model": ("no_model", "main"), "knowledge": ("no_knowledge", "main"), "model:knowledge": ("main", "full")}
    for row in tests.itertuples():
        assert row.chisq >= -1e-8  # R's are -0.013 and -0.56 on no_difference and constant_difference
        if set(pairs[row.effect]) <= agree:
            assert row.p == pytest.approx(lrt.p[row.effect], abs=TOL), row.effect


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Rscript") is None, reason="R is not installed")
def test_the_exported_r_script_says_what_the_report_says_on_the_ten_cases(stage, tmp_path):
    # before issue 31 analysis.R stopped at the constant statement's clmm ("response needs at least 2 levels"
    # or "length of start is 5 should equal 3") and printed afex's rounding (F = -6.8e16, p = 1) as numbers
    subprocess.run(
        ["Rscript", str(stage / "analysis.R"), str(stage.parent / "survey_edge" / "responses.csv"), str(tmp_path)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    ours = pd.read_csv(stage / "anova.csv").set_index(["statement", "effect"])
    theirs = pd.read_csv(tmp_path / "anova_r.csv", keep_default_na=True).set_index(["statement", "effect"])
    assert len(theirs) == len(ours) == 30
    both = ours.join(theirs, rsuffix="_r")
    finite = np.isfinite(both.f)
    np.testing.assert_allclose(both.f[finite], both.f_r[finite], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(both.p_unc[finite], both.p[finite], atol=1e-9)
    assert (np.isinf(both.f) == np.isinf(both.f_r)).all() and (both.f.isna() == both.f_r.isna()).all()
    assert both.note[both.f.isna()].str.startswith("not estimable").all()
    lr = pd.read_csv(tmp_path / "clmm_lr_tests_r.csv", keep_default_na=True)
    constant = lr[lr.statement == "constant"]
    assert constant.p.isna().all() and constant.note.str.startswith("not estimable").all()
    notes = lr.set_index(["statement", "effect"]).note.fillna("")
    assert notes[("separation_groups", "between")].startswith("separation")
    assert notes[("separation_models", "within")].startswith("separation")
    # where the stage's fits are ordinary (converged, no parameter at a bound, SD under 10), the same LR p
    fits = pd.read_csv(stage / "clmm_fits.csv")
    fits["ordinary"] = fits.converged & fits.at_bound.isna() & (fits.sd_subject < 10)
    ordinary = fits.groupby("statement")["ordinary"].all()
    names = {"model": "within", "knowledge": "between", "model:knowledge": "interaction"}
    ours_lr = pd.read_csv(stage / "clmm_lr_tests.csv").assign(effect=lambda t: t.effect.map(names))
    ours_lr = ours_lr.merge(lr, on=["statement", "effect"], suffixes=("", "_r"))
    ours_lr = ours_lr[ours_lr.statement.map(ordinary)]
    assert {"missing_condition", "scale_ends"} <= set(ours_lr.statement)
    np.testing.assert_allclose(ours_lr.p, ours_lr.p_r, atol=TOL)


def test_the_exported_r_script_says_what_it_cannot_estimate():
    from study.analysis import PAPER_PLAN, load_plan
    from study.analysis.exports import r_script

    script = r_script(load_plan(PAPER_PLAN), "responses.csv", ["s1", "s2"], clmm=True)
    # the statement with one answer value, afex's refusal, the rounding floor and separation, each said
    assert "paste('not estimable: every respondent answered'" in script
    assert "error = function(e) conditionMessage(e))" in script and "aov_ez(" in script
    assert script.count("1e-12 * total") == 3 and "note <- 'zero error sum of squares" in script
    assert "separated(part, 'within_')" in script and "separated(part, 'between_')" in script
