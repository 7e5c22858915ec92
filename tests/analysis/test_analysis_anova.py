"""The mixed ANOVA against independent computations, on balanced and unbalanced designs."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pingouin as pg
import pytest
import statsmodels.formula.api as smf
from statsmodels.stats.anova import anova_lm

from study.analysis import anova_arrays, mixed_anova

from _analysis_data import make_responses

TOL = {"rtol": 1e-8, "atol": 1e-10}


def _one_statement(n_by_group, seed, likert=True):
    data = make_responses(n_by_group, statements=1, seed=seed, likert=likert)
    return data[["respondent", "knowledge", "model", "score"]]


def _statsmodels_type3(data: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Type III by two independent routes through statsmodels.

    Within part: the long table with one dummy per respondent (which absorbs
    every between-subject difference) and sum-to-zero codes for Model and
    Model x Knowledge; each effect's SS is the rise in residual SS when its
    column is dropped (Type III model comparison). Between part: each
    respondent's mean score, OLS with C(knowledge, Sum), anova_lm typ=3, whose
    sums of squares are per mean score and so half the split-plot ones.
    """
    long = data.copy()
    long["w"] = np.where(long["model"] == "vr", 1.0, -1.0)
    long["k"] = np.where(long["knowledge"] == "expert", 1.0, -1.0)
    long["wk"] = long["w"] * long["k"]
    full = smf.ols("score ~ C(respondent) + w + wk", long).fit()
    out = {}
    reduced_formulas = (("within", "score ~ C(respondent) + wk"), ("interaction", "score ~ C(respondent) + w"))
    for effect, reduced_formula in reduced_formulas:
        reduced = smf.ols(reduced_formula, long).fit()
        test = anova_lm(reduced, full)
        out[effect] = {
            "ss": test["ss_diff"].iloc[1],
            "f": test["F"].iloc[1],
            "p": test["Pr(>F)"].iloc[1],
            "df2": test["df_resid"].iloc[1],
        }
    means = long.groupby(["respondent", "knowledge"], as_index=False)["score"].mean()
    table = anova_lm(smf.ols("score ~ C(knowledge, Sum)", means).fit(), typ=3)
    row = table.loc["C(knowledge, Sum)"]
    out["between"] = {"ss": 2 * row["sum_sq"], "f": row["F"], "p": row["PR(>F)"], "df2": table.loc["Residual", "df"]}
    return out


def _difference_regression(data: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Type III within effects from the paired differences, statsmodels anova_lm typ=3."""
    wide = data.pivot(index="respondent", columns="model", values="score")
    wide["d"] = wide["vr"] - wide["screen"]
    wide["knowledge"] = data.drop_duplicates("respondent").set_index("respondent")["knowledge"]
    table = anova_lm(smf.ols("d ~ C(knowledge, Sum)", wide).fit(), typ=3)
    return {
        "within": {"f": table.loc["Intercept", "F"], "p": table.loc["Intercept", "PR(>F)"]},
        "interaction": {"f": table.loc["C(knowledge, Sum)", "F"], "p": table.loc["C(knowledge, Sum)", "PR(>F)"]},
    }


DESIGNS = [
    ({"expert": 12, "novice": 24}, 1, True),  # the paper's design
    ({"expert": 12, "novice": 24}, 2, False),  # continuous scores, no ties
    ({"expert": 5, "novice": 17}, 3, True),
    ({"expert": 10, "novice": 10}, 4, True),  # balanced
    ({"expert": 3, "novice": 3}, 5, False),
]


@pytest.mark.parametrize("groups, seed, likert", DESIGNS)
def test_type3_matches_statsmodels(groups, seed, likert):
    data = _one_statement(groups, seed, likert)
    ours = mixed_anova(data, dv="score", within="model", between="knowledge", subject="respondent").set_index("effect")
    reference = _statsmodels_type3(data)
    for effect, ref in reference.items():
        np.testing.assert_allclose(ours.loc[effect, "ss"], ref["ss"], **TOL)
        np.testing.assert_allclose(ours.loc[effect, "f"], ref["f"], **TOL)
        np.testing.assert_allclose(ours.loc[effect, "p_unc"], ref["p"], **TOL)
        assert ours.loc[effect, "df2"] == ref["df2"] == sum(groups.values()) - 2
    differences = _difference_regression(data)
    for effect, ref in differences.items():
        np.testing.assert_allclose(ours.loc[effect, "f"], ref["f"], **TOL)
        np.testing.assert_allclose(ours.loc[effect, "p_unc"], ref["p"], **TOL)
    # partial eta squared from its definition: F df1 / (F df1 + df2)
    np.testing.assert_allclose(ours["np2"], ours["f"] / (ours["f"] + ours["df2"]), **TOL)
    assert (ours["ss_type"] == 3).all() and (ours["n"] == sum(groups.values())).all()


@pytest.mark.parametrize("groups, seed", [({"expert": 10, "novice": 10}, 4), ({"expert": 6, "novice": 6}, 8)])
def test_balanced_design_matches_pingouin(groups, seed):
    data = _one_statement(groups, seed)
    ours = mixed_anova(data, dv="score", within="model", between="knowledge", subject="respondent")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # pingouin 0.7's own pandas deprecation
        theirs = pg.mixed_anova(data=data, dv="score", within="model", between="knowledge", subject="respondent")
    theirs = theirs.set_index("Source").loc[["model", "knowledge", "Interaction"]]
    for ours_col, their_col in (("ss", "SS"), ("f", "F"), ("p_unc", "p_unc"), ("np2", "np2"), ("df2", "DF2")):
        np.testing.assert_allclose(ours[ours_col].to_numpy(float), theirs[their_col].to_numpy(float), **TOL)


def test_unbalanced_type2_is_pingouins_and_differs_from_type3():
    data = _one_statement({"expert": 12, "novice": 24}, 11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # pingouin 0.7's own pandas deprecation
        theirs = pg.mixed_anova(data=data, dv="score", within="model", between="knowledge", subject="respondent")
    theirs = theirs.set_index("Source").loc[["model", "knowledge", "Interaction"]]
    type2 = mixed_anova(data, dv="score", within="model", between="knowledge", subject="respondent", ss_type=2)
    np.testing.assert_allclose(type2["f"].to_numpy(), theirs["F"].to_numpy(float), **TOL)
    # the vectorised Type II formula (used by the power simulation) gives pingouin's numbers too
    wide = data.pivot(index="respondent", columns="model", values="score")[["screen", "vr"]]
    group = data.drop_duplicates("respondent").set_index("respondent")["knowledge"].reindex(wide.index) == "expert"
    core = anova_arrays(wide.to_numpy(), group.to_numpy(), ss_type=2)
    np.testing.assert_allclose(
        [core["within_f"], core["between_f"], core["interaction_f"]], theirs["F"].to_numpy(float), **TOL
    )
    type3 = mixed_anova(data, dv="score", within="model", between="knowledge", subject="respondent").set_index("effect")
    type2 = type2.set_index("effect")
    # only the within main effect depends on the type, and only when the groups are unequal
    assert abs(type3.loc["within", "ss"] - type2.loc["within", "ss"]) > 1e-3
    np.testing.assert_allclose(
        type3.loc[["between", "interaction"], "f"], type2.loc[["between", "interaction"], "f"], **TOL
    )


def test_hand_computed_example():
    # Differences d = vr - screen: group 1 (1, 2, 0), group 2 (2, 0, 2); group means 1 and 4/3;
    # within-group SS of d = 2 + 8/3; SS_model(III) = (1 + 4/3)^2 / (2 (1/3 + 1/3)) = 49/12;
    # MS_error = (14/3 / 2) / 4 = 7/12; F = 7.
    y = np.array([[1, 2], [2, 4], [3, 3], [4, 6], [2, 2], [3, 5]], dtype=float)
    out = anova_arrays(y, np.array([0, 0, 0, 1, 1, 1], dtype=bool))
    assert out["within_ss"] == pytest.approx(49 / 12)
    assert out["within_f"] == pytest.approx(7.0)
    assert out["interaction_ss"] == pytest.approx((1 / 3) ** 2 / (4 / 3))
    assert int(out["df2"]) == 4


def test_batches_equal_one_by_one():
    rng = np.random.default_rng(3)
    scores = rng.integers(1, 6, size=(4, 7, 15, 2)).astype(float)
    group = rng.random(15) < 0.4
    batch = anova_arrays(scores, group)
    for i in range(4):
        for j in range(7):
            single = anova_arrays(scores[i, j], group)
            for key in ("within_f", "between_p", "interaction_np2"):
                assert batch[key][i, j] == pytest.approx(float(single[key]), nan_ok=True)


def test_constant_scores_give_nan_not_a_warning():
    y = np.full((6, 2), 3.0)
    with np.errstate(all="raise"):
        out = anova_arrays(y, np.array([0, 0, 0, 1, 1, 1], dtype=bool))
    assert np.isnan(out["within_f"]) and np.isnan(out["within_p"])


@pytest.mark.parametrize(
    "change, message",
    [
        (
            lambda d: d.drop(index=d.index[d.model == "vr"][0]),
            "every subject needs exactly one score per level of model",
        ),
        (lambda d: pd.concat([d, d.iloc[:1]]), "every subject needs exactly one score per level of model"),
        (lambda d: d.assign(knowledge="novice"), "knowledge must have exactly 2 levels, got 1"),
        (lambda d: d.assign(model="screen"), "model must have at least 2 levels, got 1"),
        (lambda d: d.assign(knowledge=np.where(d.index == 0, "novice", d.knowledge)), "is in both levels of knowledge"),
    ],
)
def test_bad_designs_are_refused(change, message):
    data = _one_statement({"expert": 4, "novice": 4}, 0)
    data = data.sort_values(["knowledge", "respondent"], ascending=[True, True]).reset_index(drop=True)
    with pytest.raises(ValueError, match=message):
        mixed_anova(change(data), dv="score", within="model", between="knowledge", subject="respondent")
