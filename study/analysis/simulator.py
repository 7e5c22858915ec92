"""Respondent simulators for the power analysis, at the effects observed in the data, and that analysis.

:func:`observed_power` is the analysis stage's power step: the plan's simulator, the plan's sample
sizes and the observed one, split between the groups as in the data.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.analysis.meta import PowerSettings
from study.analysis.plan import AnalysisPlan, PowerTest
from study.analysis.power import (
    SimulatedScores,
    Simulator,
    required_sizes,
    responses_to_arrays,
    simulate_power,
    split_sizes,
)
from study.analysis.responses import complete_cases, dependent_variable_order
from study.analysis.run_meta import subjects_per_group
from study.progress import Progress


def bootstrap_simulator(data: pd.DataFrame, plan: AnalysisPlan) -> Simulator:
    """Simulate studies by drawing whole respondents, with replacement, within their group.

    Each simulated subject is a copy of one observed subject's complete set
    of scores (every dependent variable under both within levels), so the
    effects, the score distributions and the correlation between a subject's
    scores are the observed ones.

    Parameters
    ----------
    data : DataFrame
        The observed long-format responses: only the respondents with every
        score (:func:`study.analysis.responses.complete_cases`) are drawn.
    plan : AnalysisPlan
        Names the subject, the factors and the dependent variables.

    Returns
    -------
    callable
        ``simulate(counts, rng) -> SimulatedScores``.
    """
    by = plan.dependent_variables.by
    complete = complete_cases(data, plan)
    items = dependent_variable_order(complete, plan)
    # only subjects who rated every dependent variable under both levels can be drawn whole
    rated = complete.groupby(plan.subject)[by].transform("nunique")
    complete = complete[rated == len(items)]
    scores, in_second = responses_to_arrays(complete, plan, items)
    pools = {False: np.flatnonzero(~in_second), True: np.flatnonzero(in_second)}
    second = list(plan.factors.between.levels)[1]

    def simulate(counts: Mapping[str, int], rng: np.random.Generator) -> SimulatedScores:
        drawn, groups = [], []
        for level, count in counts.items():
            pool = pools[level == second]
            drawn.append(pool[rng.integers(0, len(pool), size=count)])
            groups.append(np.full(count, level == second))
        return SimulatedScores(list(items), scores[:, np.concatenate(drawn), :], np.concatenate(groups))

    return simulate


def respondent_share(data: pd.DataFrame, plan: AnalysisPlan) -> float:
    """How much of the score variance is the respondent's own level: ICC(1) of standardised scores.

    Scores are standardised within each dependent variable x within level x
    between level cell (so the cell means and SDs, which carry the effects,
    do not count), then a one-way random-effects ANOVA over respondents gives
    ``(MSB - MSW) / (MSB + (k - 1) MSW)`` with ``k`` scores per respondent;
    clipped to [0, 0.95]. Rounding to the scale attenuates correlations, so
    this estimate of the survey model's latent share runs low (about 0.45 for
    a latent 0.5, 0.71 for 0.8, on 3000 simulated respondents), which makes
    the within-subject power slightly conservative.
    """
    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    column = plan.dependent_variables.column
    complete = complete_cases(data, plan)
    cells = complete.groupby([by, within.name, between.name])[column]
    sd = cells.transform(lambda s: s.std(ddof=1))
    z = ((complete[column] - cells.transform("mean")) / sd.where(sd > 0)).fillna(0.0)
    groups = z.groupby(complete[plan.subject])
    k = groups.size()
    if len(k) < 3 or k.min() < 2:
        return 0.0
    n, k_mean = len(k), float(k.mean())
    grand = z.mean()
    msb = float((k * (groups.mean() - grand) ** 2).sum() / (n - 1))
    msw = float(((z - groups.transform("mean")) ** 2).sum() / (len(z) - n))
    icc = (msb - msw) / (msb + (k_mean - 1) * msw) if msb + (k_mean - 1) * msw > 0 else 0.0
    return float(np.clip(icc, 0.0, 0.95))


def survey_simulator(data: pd.DataFrame, plan: AnalysisPlan, share: float | None = None) -> tuple[Simulator, float]:
    """Simulated respondents as the survey stage draws them, at the observed cell means and SDs.

    The survey's respondent model (:mod:`study.survey.simulate`): respondent
    ``i``'s latent rating in a cell is ``mu + sigma (sqrt(r) z_i + sqrt(1 - r) e)``,
    rounded to the scale and clipped to its ends, with ``(mu, sigma)`` of
    each cell calibrated (:func:`study.survey.calibrate_cell`) so that the
    scores have the cell's mean and SD. Here the cells are the observed ones
    and ``r`` is :func:`respondent_share` of the data unless given.

    Returns
    -------
    (callable, float)
        ``simulate(counts, rng) -> DataFrame`` and the respondent share used.
    """
    # deferred: study.survey.simulate brings the survey's storage (SurveyStore) along, which only this simulator needs
    from study.survey.simulate import calibrate_cell

    by = plan.dependent_variables.by
    within, between = plan.factors.within, plan.factors.between
    column = plan.dependent_variables.column
    complete = complete_cases(data, plan)
    low, high = int(np.floor(complete[column].min())), int(np.ceil(complete[column].max()))
    # The scale's ends: the observed range widened to the usual 1..5 when it lies inside it.
    low, high = min(low, 1), max(high, 5)
    items = dependent_variable_order(complete, plan)
    stats_ = complete.groupby([by, within.name, between.name])[column].agg(["mean", "std"])
    latent = {}
    for (item, w, b), row in stats_.iterrows():
        sd = 0.0 if not np.isfinite(row["std"]) else float(row["std"])
        latent[(item, w, b)] = calibrate_cell(round(float(row["mean"]), 6), round(sd, 6), low, high)
    r = respondent_share(data, plan) if share is None else share
    w_levels = list(within.levels)

    mu = {b: np.array([[latent[(item, w, b)][0] for w in w_levels] for item in items]) for b in between.levels}
    sigma = {b: np.array([[latent[(item, w, b)][1] for w in w_levels] for item in items]) for b in between.levels}
    second = list(between.levels)[1]

    def simulate(counts: Mapping[str, int], rng: np.random.Generator) -> SimulatedScores:
        blocks, groups = [], []
        for b, count in counts.items():
            level = rng.standard_normal(count)[None, :, None]
            noise = rng.standard_normal((len(items), count, 2))
            latent_scores = mu[b][:, None, :] + sigma[b][:, None, :] * (np.sqrt(r) * level + np.sqrt(1 - r) * noise)
            blocks.append(np.clip(np.floor(latent_scores + 0.5), low, high))
            groups.append(np.full(count, b == second))
        return SimulatedScores(list(items), np.concatenate(blocks, axis=1), np.concatenate(groups))

    return simulate, r


def observed_simulator(data: pd.DataFrame, plan: AnalysisPlan) -> tuple[Simulator, str]:
    """The simulator the plan names for its power analysis, and a sentence saying what it does."""
    kind = plan.tests.power.simulator if plan.tests.power is not None else "survey"
    if kind == "bootstrap":
        return bootstrap_simulator(data, plan), "respondents resampled with replacement within their group"
    simulate, share = survey_simulator(data, plan)
    return simulate, (
        "the survey stage's simulated respondents (latent normal scores rounded to the scale) at the observed "
        f"cell means and SDs, respondent share {share:.2f} estimated from the data"
    )


@dataclass(frozen=True)
class ObservedPower:
    """:func:`observed_power`'s tables and how they were computed."""

    power: pd.DataFrame
    """Simulated power per sample size (:func:`study.analysis.simulate_power`)."""
    summary: pd.DataFrame
    """The smallest sample size reaching the target (:func:`study.analysis.required_sizes`)."""
    settings: PowerSettings
    """What ``analysis.json`` records of it."""


def observed_power(
    data: pd.DataFrame, plan: AnalysisPlan, config: PowerTest, seed: int, progress: Progress
) -> ObservedPower:
    """Simulated power at the observed effects, per sample size of ``config`` and the observed one.

    Parameters
    ----------
    data : DataFrame
        The responses analysed.
    plan : AnalysisPlan
    config : PowerTest
        The plan's ``tests.power``.
    seed : int
        The stage's seed.
    progress : Progress
        Shows the simulations' progress.
    """
    counts = subjects_per_group(data, plan)
    n_observed = sum(counts.values())
    shares = {level: n / n_observed for level, n in counts.items()}
    sizes = sorted(set(config.sizes) | {n_observed})
    split = split_sizes(sizes, shares)
    simulate, description = observed_simulator(data, plan)
    with progress.task("analysis: simulated power", total=len(split) * config.simulations) as task:
        power = simulate_power(simulate, plan, split, config.simulations, seed, progress=task.advance)
    settings = PowerSettings(config.target, config.simulations, sizes, n_observed, description)
    return ObservedPower(power, required_sizes(power, plan, config.target), settings)
