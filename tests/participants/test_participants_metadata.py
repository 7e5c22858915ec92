"""Simulated groups match the paper's participant metadata (section 3.1.4)."""

from __future__ import annotations

import numpy as np
import pytest

from study.participants import ScreenParticipantsConfig, VRParticipantsConfig, draw_ages, draw_group, participant_ids


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_screen_group_is_nine_men_six_women_aged_25_4_sd_3_14(seed):
    group = draw_group(15, ScreenParticipantsConfig().group, np.random.default_rng(seed))
    assert (group["sex"] == "m").sum() == 9 and (group["sex"] == "f").sum() == 6
    assert round(group["age_y"].mean(), 1) == 25.4
    assert round(group["age_y"].std(ddof=1), 2) == 3.14
    assert (group["age_y"] == group["age_y"].round()).all()  # whole years
    assert group["id"].tolist() == participant_ids(15) == [f"P{k:02d}" for k in range(1, 16)]


def test_vr_group_is_aged_24_0_sd_0_65_without_a_sex_split():
    group = draw_group(15, VRParticipantsConfig().group, np.random.default_rng(4))
    assert round(group["age_y"].mean(), 1) == 24.0
    assert round(group["age_y"].std(ddof=1), 2) == 0.65
    assert (group["sex"] == "").all()


def test_tiny_group_falls_back_to_decimal_ages():
    # No 4 whole years have mean 24.0 and sd 0.65 (sum of squares would have to be 1.27).
    ages = draw_ages(4, 24.0, 0.65, np.random.default_rng(0))
    assert (ages != ages.round()).any()
    assert ages.mean() == pytest.approx(24.0, abs=0.01)
    assert ages.std(ddof=1) == pytest.approx(0.65, abs=0.01)
