"""Metadata of a simulated group: ids, sex and age as the paper reports them (section 3.1.4)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from study.participants.config import GroupConfig


def participant_ids(count: int) -> list[str]:
    """``P01``, ``P02``, ... (``P001`` from 100 participants on)."""
    width = max(2, len(str(count)))
    return [f"P{k:0{width}d}" for k in range(1, count + 1)]


def _matches(ages: np.ndarray, mean: float, sd: float) -> bool:
    # As the paper reports them: the mean to 0.1 year, the sd to 0.01 year.
    sample_sd = float(np.std(ages, ddof=1)) if len(ages) > 1 else 0.0
    return abs(float(np.mean(ages)) - mean) < 0.05 and abs(sample_sd - sd) < 0.005


def draw_ages(count: int, mean_y: float, sd_y: float, rng: np.random.Generator, *, max_steps: int = 4000) -> np.ndarray:
    """Ages whose sample mean and sd (ddof=1) match ``mean_y`` and ``sd_y`` as reported.

    Whole years are searched first: start from rounded normal draws, fix their
    sum to the one the mean needs, then move a year from one person to another
    while that brings the sd closer to the target. When no set of whole years
    matches (a tiny group), normal draws are standardised to the exact mean and
    sd and rounded to 0.01 year.

    Examples
    --------
    >>> ages = draw_ages(15, 24.0, 0.65, np.random.default_rng(0))
    >>> round(float(ages.mean()), 1), round(float(ages.std(ddof=1)), 2)
    (24.0, 0.65)
    """
    if count == 1:
        return np.array([round(mean_y)], dtype=np.float64)
    total = round(mean_y * count)
    if abs(total / count - mean_y) < 0.05:
        ages = np.round(rng.normal(mean_y, sd_y, count))
        while ages.sum() != total:  # fix the sum, one year at a time
            ages[rng.integers(count)] += np.sign(total - ages.sum())
        target_ss = sd_y**2 * (count - 1)
        ss = float(((ages - ages.mean()) ** 2).sum())
        for _ in range(max_steps):
            if _matches(ages, mean_y, sd_y):
                return ages.astype(np.float64)
            i, j = rng.choice(count, 2, replace=False)
            # Moving a year from j to i changes the sum of squares by 2 (a_i - a_j + 1).
            trial_ss = ss + 2.0 * (ages[i] - ages[j] + 1.0)
            if abs(trial_ss - target_ss) <= abs(ss - target_ss) or rng.random() < 0.05:
                ages[i] += 1.0
                ages[j] -= 1.0
                ss = trial_ss
    z = rng.normal(size=count)
    z = (z - z.mean()) / z.std(ddof=1)
    return np.round(mean_y + sd_y * z, 2)


def draw_group(count: int, group: GroupConfig, rng: np.random.Generator) -> pd.DataFrame:
    """A simulated group: ``id``, ``sex`` (m, f, or empty when not reported) and ``age_y``.

    ``men_share`` of the group are men (rounded to whole people), in random order.
    """
    ids = participant_ids(count)
    if group.men_share is None:
        sex = np.full(count, "", dtype=object)
    else:
        men = int(round(group.men_share * count))
        sex = np.array(["m"] * men + ["f"] * (count - men), dtype=object)
        rng.shuffle(sex)
    ages = draw_ages(count, group.age_mean_y, group.age_sd_y, rng)
    return pd.DataFrame({"id": ids, "sex": sex, "age_y": ages})
