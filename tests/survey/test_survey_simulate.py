"""Simulated respondents: calibrated cells, random intercepts, the web app's code path."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from study.errors import ProtocolError
from study.paper import table2_cells
from study.survey import SurveyStore, calibrate_cell, discretised_moments, plan_assignments, simulate_respondents
from study.survey.config import SimulateConfig

PAPER = table2_cells()
"""The paper's Table 2 as ``survey.simulate.cells`` (its default), from study.paper."""


def test_discretised_moments_by_hand():
    # N(3, 1) rounded to 1..5: P(1) = P(5) = 1 - Phi(1.5), P(2) = P(4) = Phi(1.5) - Phi(0.5), P(3) = 2 Phi(0.5) - 1.
    p_end, p_mid = 1 - norm.cdf(1.5), norm.cdf(1.5) - norm.cdf(0.5)
    variance = 2 * (4 * p_end + 1 * p_mid)
    mean, sd = discretised_moments(3.0, 1.0)
    assert mean == pytest.approx(3.0, abs=1e-12)
    assert sd == pytest.approx(np.sqrt(variance), abs=1e-12)
    assert discretised_moments(9.0, 0.5) == pytest.approx((5.0, 0.0), abs=1e-9)


@pytest.mark.parametrize(("mean", "sd"), [(4.17, 0.8), (2.46, 0.76), (3.33, 1.43), (3.5, 1.26), (3.0, 0.0)])
def test_calibration_hits_the_cell_after_rounding(mean, sd):
    mu, sigma = calibrate_cell(mean, sd)
    assert discretised_moments(mu, sigma) == pytest.approx((mean, sd), abs=1e-6)
    if 0 < sd and mean > 4:
        assert mu > mean  # clipping at 5 pulls the scores down; the latent mean sits above


def _simulate(tmp_path, questionnaire, counts, seed, **config):
    plan = plan_assignments(counts, ["screen", "vr"], questionnaire.item_ids, seed)
    store = SurveyStore(f"sqlite:///{tmp_path / f'sim{seed}.sqlite'}", questionnaire, ["screen", "vr"], seed)
    with store, store.batch():
        simulate_respondents(store, plan, SimulateConfig(**config), seed)
    with store:
        return store.long_table()


def test_simulated_cells_reproduce_table_2(tmp_path, questionnaire):
    table = _simulate(tmp_path, questionnaire, {"expert": 150, "novice": 150}, seed=4)
    assert len(table) == 300 * 2 * 10
    assert set(table.score.unique()) <= {1, 2, 3, 4, 5}
    assert set(table.source) == {"simulate"}
    cells = table.groupby(["statement", "model", "knowledge"]).score.agg(["mean", "std"])
    target = table2_cells()
    worst_mean = max(abs(cells.loc[(s, m, k), "mean"] - target[s][m][k]["mean"]) for s, m, k in cells.index)
    worst_sd = max(abs(cells.loc[(s, m, k), "std"] - target[s][m][k]["sd"]) for s, m, k in cells.index)
    # 150 per cell: the standard error of a mean is about 1/sqrt(150) * 1.4 = 0.11 at worst.
    assert worst_mean < 0.3 and worst_sd < 0.3
    # And on average they are close, not merely within the worst bound.
    grand = np.mean([cells.loc[(s, m, k), "mean"] - target[s][m][k]["mean"] for s, m, k in cells.index])
    assert abs(grand) < 0.05


def test_respondent_random_effect_correlates_a_respondents_scores(tmp_path, questionnaire):
    def correlation(share):
        table = _simulate(
            tmp_path / str(share), questionnaire, {"expert": 0, "novice": 200}, seed=9, respondent_share=share
        )
        wide = table.pivot_table(index="respondent", columns=["model", "statement"], values="score")
        return np.corrcoef(wide[("screen", "s1")], wide[("vr", "s1")])[0, 1]

    (tmp_path / "0.0").mkdir()
    (tmp_path / "0.8").mkdir()
    assert abs(correlation(0.0)) < 0.2
    assert correlation(0.8) > 0.5


def test_simulation_is_reproducible_and_demographics_follow_the_paper(tmp_path, questionnaire):
    first = _simulate(tmp_path, questionnaire, {"expert": 12, "novice": 24}, seed=1)
    (tmp_path / "b").mkdir()
    again = _simulate(tmp_path / "b", questionnaire, {"expert": 12, "novice": 24}, seed=1)
    assert first.equals(again)
    people = first.drop_duplicates("respondent")
    assert (people.gender == "male").sum() == 23 and (people.gender == "female").sum() == 13
    assert people.knowledge.value_counts().to_dict() == {"novice": 24, "expert": 12}
    assert 16 <= people.age.min() and people.age.max() <= 99


@pytest.mark.parametrize(
    ("cells", "match"),
    [
        (
            {k: v for k, v in PAPER.items() if k != "s4"},
            r"survey\.simulate\.cells: no means and SDs for statement 's4'",
        ),
        (PAPER | {"s11": PAPER["s1"]}, r"survey\.simulate\.cells\.s11: not a statement"),
        (PAPER | {"s2": {"screen": PAPER["s2"]["screen"]}}, r"cells\.s2: no means and SDs for model 'vr'"),
        (
            PAPER | {"s2": {"screen": {"novice": {"mean": 3, "sd": 1}}, "vr": PAPER["s2"]["vr"]}},
            r"cells\.s2\.screen: no mean and SD for knowledge 'expert'",
        ),
    ],
)
def test_incomplete_cell_tables_are_refused(tmp_path, questionnaire, cells, match):
    with pytest.raises(ProtocolError, match=match):
        _simulate(tmp_path, questionnaire, {"expert": 1, "novice": 1}, seed=1, cells=cells)


def test_careless_simulated_respondents_are_flagged_and_the_others_unchanged(tmp_path, questionnaire):
    from study.survey.config import QualityConfig, SimulateConfig
    from study.survey.counterbalance import plan_assignments
    from study.survey.quality import quality_table
    from study.survey.simulate import careless_codes, simulate_respondents
    from study.survey.storage import SurveyStore

    plan = plan_assignments({"expert": 4, "novice": 6}, ["screen", "vr"], questionnaire.item_ids, seed=9)
    tables = {}
    for share in (0.0, 0.3):
        with SurveyStore(f"sqlite:///{tmp_path / f'{share}.sqlite'}", questionnaire, ["screen", "vr"], 9) as store:
            simulate_respondents(store, plan, SimulateConfig(careless_share=share), seed=9)
            people = store.respondents(complete_only=True)
            answers = store.long_table()
            tables[share] = (answers, quality_table(people, answers, questionnaire, QualityConfig()))
    careless = careless_codes(plan, 0.3, seed=9)
    assert len(careless) == 3
    answers, quality = tables[0.3]
    flagged = quality.set_index("respondent")
    # 15 s for a page of 10 statements is under 2 s each; one answer for all ten is straightlining.
    assert set(flagged.index[flagged.too_fast]) == careless == set(flagged.index[flagged.straightlined])
    assert (flagged.loc[sorted(careless), "watched_video1"] == 6.0).all()
    # The careful respondents' answers are those of a run without careless ones, score for score.
    before = tables[0.0][0].query("respondent not in @careless").reset_index(drop=True)
    after = answers.query("respondent not in @careless").reset_index(drop=True)
    pd.testing.assert_frame_equal(before, after)
