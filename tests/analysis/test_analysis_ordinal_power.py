"""The CLMM's power by simulation (study.analysis.ordinal_power): seeded, reproducible, monotone."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from study.analysis.apriori_plan import OrdinalPower
from study.analysis.ordinal_power import ORDINAL_COLUMNS, ordinal_power, simulate_ordinal
from study.analysis.plan import load_plan
from study.progress import Progress
from study.resources import PAPER_PLAN
from study.seeds import make_rng

PLANNED = {"novice": 24, "expert": 12}


@pytest.fixture(scope="module")
def plan():
    return load_plan(PAPER_PLAN)


def _power(plan, seed=3, **settings) -> pd.DataFrame:
    return ordinal_power(plan, OrdinalPower(**settings), PLANNED, seed, Progress(quiet=True))


def test_simulated_ratings_follow_the_declared_thresholds(plan):
    # no effects, no intercept SD: P(Y <= j) = logistic(theta_j), the CLMM's own model
    config = OrdinalPower(
        thresholds=[-1.0, 0.0, 1.5], subject_sd=0.0, log_odds={"within": 0, "between": 0, "interaction": 0}
    )
    data = simulate_ordinal(config, plan, {"novice": 4000, "expert": 1000}, np.random.default_rng(7))
    assert len(data) == 2 * 5000 and set(data["score"]) == {1, 2, 3, 4}
    cumulative = data["score"].value_counts(normalize=True).sort_index().cumsum().to_numpy()[:3]
    expected = 1 / (1 + np.exp(-np.array([-1.0, 0.0, 1.5])))
    assert cumulative == pytest.approx(expected, abs=0.015)  # 10 000 ratings: SE about 0.005


def _within(table: pd.DataFrame, n: int, method: str = "clmm") -> float:
    rows = table[(table["method"] == method) & (table["effect"] == "within") & (table["n_total"] == n)]
    return float(rows["power"].iloc[0])


def test_reproducible_with_the_seed(plan):
    settings = {"simulations": 3, "sizes": [12]}
    first, again = _power(plan, **settings), _power(plan, **settings)
    pd.testing.assert_frame_equal(first, again)
    assert list(first.columns) == list(ORDINAL_COLUMNS) and len(first) == 2 * 3
    # study s is make_rng(seed, "ordinal-power", s): another seed draws other ratings
    draw = {
        seed: simulate_ordinal(OrdinalPower(), plan, PLANNED, make_rng(seed, "ordinal-power", 0)) for seed in (3, 4)
    }
    assert not draw[3]["score"].equals(draw[4]["score"])


@pytest.mark.slow
def test_monotone_in_respondents_and_in_effect_size(plan):
    sizes = [12, 36]
    null = {"between": 0.0, "interaction": 0.0}
    weak = _power(plan, simulations=8, sizes=sizes, log_odds={"within": 0.8, **null})
    strong = _power(plan, simulations=8, sizes=sizes, log_odds={"within": 2.0, **null})
    for table in (weak, strong):
        assert _within(table, 36) > _within(table, 12)
        assert (table["failed"] == 0).all()
        p = table["power"].to_numpy()
        assert table["mc_error"].to_numpy() == pytest.approx(np.sqrt(p * (1 - p) / 8))
    assert _within(strong, 12) > _within(weak, 12) and _within(strong, 36) >= _within(weak, 36)
    # 36 respondents, log-odds 2 on the within effect: every study finds it, with both methods
    assert _within(strong, 36) == _within(strong, 36, "art") == 1.0
