"""Power of the cumulative link mixed model by simulation (the ratings as ordinal; beyond G*Power).

No closed form exists for the power of a CLMM's likelihood-ratio tests (simr's
users are told it is not supported, simr #227), so it is simulated: each study
draws every respondent's random intercept b ~ N(0, subject_sd^2) and, per
rating, a latent y* = x' beta + b + U with U standard logistic, cut at the
declared thresholds into answer values 1 .. len(thresholds) + 1 (the CLMM's
own model, ``P(Y <= j) = F(theta_j - x' beta - b)``); the project's CLMM
(:func:`study.analysis.clmm.clmm_lr_tests`, 10-node adaptive quadrature) is
fitted to it and each effect's LR p compared with the plan's alpha. The
aligned rank transform ANOVA (:func:`study.analysis.art.art_anova`, cheap) is
run on the same data.

Seeds: study ``s`` of every size uses ``make_rng(seed, "ordinal-power", s)``
and takes its first ``n`` respondents of each group from one draw at the
largest size, so the curves use common random numbers: a larger N or effect
adds to the same studies, and the estimates are reproducible with the seed
and far smoother in N and effect size than independent draws. The Monte Carlo
error of a power p from S studies is sqrt(p (1 - p) / S).

The studies run one after another on this machine: each is a few CLMM fits
of well under a second, and the train stage's engines (joblib, Dask, SLURM;
``study.train.cluster``) key jobs by the train stage's data, which these
studies do not have; a lab that needs thousands of studies per size can run
several seeds in parallel.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from study.analysis.apriori_plan import EFFECTS, OrdinalPower
from study.analysis.plan import AnalysisPlan
from study.analysis.power import split_sizes
from study.progress import Progress
from study.seeds import make_rng

ORDINAL_COLUMNS = ("method", "effect", "n_total", "log_odds", "power", "mc_error", "simulations", "failed")
"""Columns of :func:`ordinal_power`: ``method`` ``clmm`` (the LR test) or ``art``; ``log_odds``: the
effect's declared coefficient; ``mc_error``: the Monte Carlo standard error of ``power``;
``failed``: studies whose fit gave no finite p (counted as not significant)."""


def simulate_ordinal(
    config: OrdinalPower, plan: AnalysisPlan, counts: Mapping[str, int], rng: np.random.Generator
) -> pd.DataFrame:
    """One simulated study as a long response table with the plan's columns (one statement, ``s``).

    Examples
    --------
    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two()
    >>> data = simulate_ordinal(OrdinalPower(), plan, {"n": 3, "e": 2}, np.random.default_rng(1))
    >>> len(data), sorted(data["score"].unique().tolist()) == sorted(set(data["score"]) & {1, 2, 3, 4, 5})
    (10, True)
    """
    within, between = list(plan.factors.within.levels), list(plan.factors.between.levels)
    if len(within) != 2:
        raise ValueError("the ordinal simulation takes a within factor with 2 levels")
    rows = []
    thresholds = np.asarray(config.thresholds, float)
    beta = config.log_odds
    for g, level in enumerate(between):
        n = int(counts.get(level, 0))
        intercepts = rng.normal(0.0, config.subject_sd, n)
        noise = rng.logistic(0.0, 1.0, (n, 2))
        for i in range(n):
            for w, condition in enumerate(within):
                latent = beta["within"] * w + beta["between"] * g + beta["interaction"] * w * g
                latent += intercepts[i] + noise[i, w]
                rows.append((f"{level}{i}", level, condition, int(1 + (latent > thresholds).sum())))
    columns = [plan.subject, plan.factors.between.name, plan.factors.within.name, plan.dependent_variables.column]
    frame = pd.DataFrame(rows, columns=columns)
    frame[plan.dependent_variables.by] = "s"
    return frame


def _largest_study(
    config: OrdinalPower, plan: AnalysisPlan, shares: Mapping[str, float], s: int, seed: int
) -> pd.DataFrame:
    largest = split_sizes([config.sizes[-1]], shares)[0]
    return simulate_ordinal(config, plan, largest, make_rng(seed, "ordinal-power", s))


def _subset(study: pd.DataFrame, plan: AnalysisPlan, counts: Mapping[str, int]) -> pd.DataFrame:
    """The first ``counts[level]`` respondents of each group of a study drawn at the largest size."""
    between = plan.factors.between.name
    keep = []
    for level, n in counts.items():
        subjects = list(dict.fromkeys(study.loc[study[between] == level, plan.subject]))[: int(n)]
        keep += subjects
    return study[study[plan.subject].isin(keep)].reset_index(drop=True)


def _clmm_p(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, float]:
    from study.analysis.clmm import clmm_lr_tests  # deferred: the optimiser's imports

    within, between = plan.factors.within, plan.factors.between
    if data[plan.dependent_variables.column].nunique() < 2:
        return {}
    tests, _ = clmm_lr_tests(
        data,
        response=plan.dependent_variables.column,
        fixed=[within.name, between.name],
        subject=plan.subject,
        levels={within.name: list(within.levels), between.name: list(between.levels)},
    )
    names = {within.name: "within", between.name: "between", f"{within.name}:{between.name}": "interaction"}
    return {names[row.effect]: float(row.p) for row in tests.itertuples(index=False) if row.effect in names}


def _art_p(data: pd.DataFrame, plan: AnalysisPlan) -> dict[str, float]:
    from study.analysis.art import art_anova

    table = art_anova(data, plan)
    return {str(row.effect): float(row.p_unc) for row in table.itertuples(index=False)}


def ordinal_power(
    plan: AnalysisPlan, config: OrdinalPower, planned: Mapping[str, int], seed: int, progress: Progress
) -> pd.DataFrame:
    """The CLMM's (and ART's) power per effect and total size, by simulation.

    Parameters
    ----------
    plan : AnalysisPlan
        The factors, the columns and alpha (the plan's correction is not applied: one statement).
    config : OrdinalPower
        The plan's ``apriori.ordinal``: thresholds, random-intercept SD, log-odds, sizes, simulations.
    planned : mapping of str to int
        The planned respondents per between level: the group ratio of every size.
    seed : int
        The seed; see the module docstring.
    progress : Progress
        One step per simulated study and size.

    Returns
    -------
    DataFrame
        :data:`ORDINAL_COLUMNS`, per method, effect and size.
    """
    total = sum(planned.values()) or 1
    shares = {level: planned.get(level, 0) / total for level in plan.factors.between.levels}
    sizes = split_sizes(config.sizes, shares)
    hits = {(method, effect, i): 0 for method in ("clmm", "art") for effect in EFFECTS for i in range(len(sizes))}
    failed = dict.fromkeys(hits, 0)
    with progress.task("power: CLMM simulations", total=config.simulations * len(sizes)) as task:
        for s in range(config.simulations):
            study = _largest_study(config, plan, shares, s, seed)
            for i, counts in enumerate(sizes):
                data = _subset(study, plan, counts)
                for method, fit in (("clmm", _clmm_p), ("art", _art_p)):
                    p = fit(data, plan)
                    for effect in EFFECTS:
                        value = p.get(effect, math.nan)
                        if not np.isfinite(value):
                            failed[(method, effect, i)] += 1
                        elif value < plan.alpha:
                            hits[(method, effect, i)] += 1
                task.advance()
    rows = []
    for (method, effect, i), count in hits.items():
        power = count / config.simulations
        rows.append(
            {
                "method": method,
                "effect": effect,
                "n_total": int(sum(sizes[i].values())),
                "log_odds": config.log_odds[effect],
                "power": power,
                "mc_error": math.sqrt(power * (1 - power) / config.simulations),
                "simulations": config.simulations,
                "failed": failed[(method, effect, i)],
            }
        )
    return pd.DataFrame(rows, columns=list(ORDINAL_COLUMNS))
