"""The analyses beyond the paper against R: afex, emmeans, BayesFactor and the noncentral-F interval.

The reference values come from tests/analysis/fixtures/r/anova_reference.R (committed with its
outputs, *_ref.csv), run on the demo's responses (2 x 2, AB/BA) and a synthetic 3 x 2 data set
(three_levels.csv, from make_three_levels.py). The slow test reruns the R script where R is installed.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study.analysis import PAPER_PLAN, load_plan, read_responses
from study.analysis.bayes import bayes_factors
from study.analysis.crossover import crossover_effects
from study.analysis.effect_sizes import effect_sizes
from study.analysis.pairwise import pairwise_by
from study.analysis.plan import AnalysisPlan, CrossoverTest
from study.analysis.sphericity import sphericity_by
from study.analysis.tables import anova_by

FIXTURES = Path(__file__).parent / "fixtures" / "r"
DATASETS = {
    "demo": ("responses_demo.csv", ["screen", "vr"]),
    "three_levels": ("three_levels.csv", ["screen", "vr", "robot"]),
}


def _plan(levels: list[str]) -> AnalysisPlan:
    plan = load_plan(PAPER_PLAN)
    within = plan.factors.within.model_copy(update={"levels": {level: level for level in levels}})
    tests = plan.tests.model_copy(update={"crossover": CrossoverTest()})
    return plan.model_copy(update={"factors": plan.factors.model_copy(update={"within": within}), "tests": tests})


def _data(name: str) -> tuple[pd.DataFrame, AnalysisPlan]:
    file, levels = DATASETS[name]
    plan = _plan(levels)
    return read_responses(FIXTURES / file, plan), plan


def _reference(file: str, name: str | None = None, folder: Path = FIXTURES) -> pd.DataFrame:
    table = pd.read_csv(folder / file, keep_default_na=False, na_values=["NA"], dtype={"statement": str})
    return table[table["dataset"] == name].drop(columns="dataset") if name else table


@pytest.mark.parametrize("name", list(DATASETS))
def test_anova_and_effect_sizes_agree_with_afex(name):
    data, plan = _data(name)
    anova = anova_by(data, plan)
    sizes = effect_sizes(anova, "statement", 0.9)
    ref = _reference("anova_ref.csv", name)
    merged = anova.merge(sizes.drop(columns=["source", "df1", "df2", "f", "np2"]), on=["statement", "effect"])
    merged = merged.merge(ref, on=["statement", "effect"], suffixes=("", "_r"))
    assert len(merged) == len(ref) == len(anova) == 3 * data["statement"].nunique()
    assert np.allclose(merged["df1"], merged["df1_r"]) and np.allclose(merged["df2"], merged["df2_r"])
    for ours, theirs in (("f", "f_r"), ("p_unc", "p"), ("np2", "pes"), ("ges", "ges_r")):
        assert np.abs(merged[ours] - merged[theirs]).max() < 1e-6, ours
    # The interval: R's uniroot on pf(ncp = ...) to 1e-12; ours brentq on scipy's ncf.
    assert np.abs(merged["np2_low"] - merged["pes_lo"]).max() < 1e-6
    assert np.abs(merged["np2_high"] - merged["pes_hi"]).max() < 1e-6
    assert (merged["np2_low"] <= merged["np2"]).all() and (merged["np2"] <= merged["np2_high"]).all()


def test_the_interval_excludes_zero_exactly_when_p_is_below_05():
    data, plan = _data("demo")
    sizes = effect_sizes(anova_by(data, plan), "statement", 0.9)
    anova = anova_by(data, plan)
    assert ((sizes["np2_low"] > 0) == (anova["p_unc"] < 0.05)).all()
    assert (anova["p_unc"] < 0.05).any()


def test_sphericity_agrees_with_afex_on_three_levels():
    data, plan = _data("three_levels")
    ours = sphericity_by(data, plan)
    ref = _reference("sphericity_ref.csv", "three_levels")
    merged = ours.merge(ref, on=["statement", "effect"], suffixes=("", "_r"))
    assert len(merged) == 4
    for column in ("mauchly_w", "mauchly_p", "gg_eps", "hf_eps", "p_gg", "p_hf"):
        assert np.abs(merged[column] - merged[f"{column}_r"]).max() < 1e-6, column
    # The synthetic data violate sphericity (that is what it was drawn for), so the correction matters.
    assert (merged["mauchly_p"] < 0.05).all() and (merged["gg_eps"] < 0.8).all()


@pytest.mark.parametrize("name", list(DATASETS))
def test_holm_pairs_agree_with_emmeans(name):
    data, plan = _data(name)
    ours = pairwise_by(data, plan)
    ref = _reference("pairs_ref.csv", name)
    merged = ours.merge(ref, on=["statement", "contrast"], suffixes=("", "_r"))
    k = len(DATASETS[name][1])
    assert len(merged) == len(ref) == data["statement"].nunique() * k * (k - 1) // 2
    for ours_col, ref_col in (("estimate", "estimate_r"), ("se", "se_r"), ("t", "t_r"), ("p_adj", "p"), ("df", "df_r")):
        assert np.abs(merged[ours_col] - merged[ref_col]).max() < 1e-6, ours_col
    if k > 2:
        assert (merged["p_adj"] >= merged["p_unc"] - 1e-15).all() and (merged["p_adj"] > merged["p_unc"]).any()


@pytest.mark.parametrize("name", list(DATASETS))
def test_bayes_factors_agree_with_ttestbf(name):
    data, plan = _data(name)
    ours = bayes_factors(data, plan)
    ref = _reference("bayes_ref.csv", name)
    merged = ours.merge(ref, on=["statement", "effect", "contrast"], suffixes=("", "_r"))
    assert len(merged) == len(ref) == len(ours)
    assert np.abs(merged["bf10"] - merged["bf10_r"]).max() < 1e-4
    assert np.abs(merged["bf10"] / merged["bf10_r"] - 1).max() < 1e-6


def test_crossover_agrees_with_jones_and_kenward_in_r():
    data, plan = _data("demo")
    ours = crossover_effects(data, plan)
    ref = _reference("crossover_ref.csv")
    merged = ours.merge(ref, on=["statement", "effect"], suffixes=("", "_r"))
    assert len(merged) == len(ref) == 30
    for column in ("estimate", "se", "t", "df"):
        assert np.abs(merged[column] - merged[f"{column}_r"]).max() < 1e-6, column
    assert np.abs(merged["p_unc"] - merged["p"]).max() < 1e-6


def test_crossover_treatment_is_the_anova_interaction_of_period_and_sequence():
    # The 2 x 2 crossover is a mixed ANOVA of period (within) x sequence (between): its interaction
    # is the treatment effect, its sequence main effect the carryover.
    data, plan = _data("demo")
    ours = crossover_effects(data, plan).set_index(["statement", "effect"])
    period_plan = plan.model_copy(
        update={
            "factors": plan.factors.model_copy(
                update={
                    "within": plan.factors.within.model_copy(
                        update={"name": "video_position", "levels": {"1": "1", "2": "2"}}
                    ),
                    "between": plan.factors.between.model_copy(
                        update={"name": "sequence", "levels": {"AB": "AB", "BA": "BA"}}
                    ),
                }
            )
        }
    )
    data = data.assign(video_position=data["video_position"].astype(str).str.strip())
    anova = anova_by(data, period_plan).set_index(["statement", "effect"])
    for item in ("s1", "s4", "s10"):
        assert anova.loc[(item, "interaction"), "p_unc"] == pytest.approx(
            ours.loc[(item, "treatment"), "p_unc"], abs=1e-12
        )
        assert anova.loc[(item, "between"), "p_unc"] == pytest.approx(ours.loc[(item, "sequence"), "p_unc"], abs=1e-12)
        assert anova.loc[(item, "within"), "p_unc"] == pytest.approx(ours.loc[(item, "period"), "p_unc"], abs=1e-12)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("Rscript") is None, reason="R is not installed")
def test_the_r_reference_script_reproduces_the_fixtures(tmp_path):
    for file in ("anova_reference.R", "responses_demo.csv", "three_levels.csv"):
        shutil.copy(FIXTURES / file, tmp_path / file)
    subprocess.run(["Rscript", "anova_reference.R"], cwd=tmp_path, check=True, capture_output=True, timeout=300)
    for file in ("anova_ref.csv", "sphericity_ref.csv", "pairs_ref.csv", "bayes_ref.csv", "crossover_ref.csv"):
        fresh, committed = _reference(file, folder=tmp_path), _reference(file)
        assert fresh.shape == committed.shape, file
        numeric = committed.select_dtypes("number").columns
        assert np.allclose(fresh[numeric], committed[numeric], rtol=1e-9, atol=1e-12), file
