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

Engines: the studies are cut into chunks of ``apriori.ordinal.studies_per_job``
contiguous study indices, each chunk one job of the train stage's engines
(:func:`study.train.engine.make_engine`: joblib worker processes on this
machine, ``models.n_jobs`` of them, or a Dask cluster, a running scheduler's or
one started on SLURM; ``study power --scheduler`` chooses as ``study run
--scheduler`` does), with a progress bar over the chunks. A study's draw
depends on its index only, so every p-value, and so the table, is the same
whatever the engine, the workers and the chunking.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from study.analysis.apriori_plan import OrdinalPower
from study.analysis.effects import EFFECTS
from study.analysis.plan import AnalysisPlan
from study.analysis.power import split_sizes
from study.progress import Progress
from study.seeds import make_rng
from study.train.config import TrainConfig
from study.train.engine import make_engine
from study.train.jobs import Job, JobRecorder, data_digest, run_cached

METHODS = ("clmm", "art")
"""The fitted models, in the order of the p-values' second axis: the CLMM's LR tests, then the ART ANOVA."""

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


@dataclass(frozen=True)
class OrdinalSetting:
    """What every chunk of simulated studies reads (one object, sent to a cluster once).

    Attributes
    ----------
    plan : AnalysisPlan
        The factors, the columns and alpha.
    config : OrdinalPower
        The plan's ``apriori.ordinal``.
    sizes : tuple of dict
        Respondents per between level at each total of ``config.sizes``, in the planned ratio.
    seed : int
        The power's seed: study ``s`` draws from ``make_rng(seed, "ordinal-power", s)``.
    """

    plan: AnalysisPlan
    config: OrdinalPower
    sizes: tuple[dict[str, int], ...]
    seed: int


@dataclass(frozen=True)
class StudyChunk:
    """One job: the simulated studies ``first`` .. ``stop - 1`` (0-based, ``stop`` excluded)."""

    first: int
    stop: int

    @property
    def label(self) -> str:
        """How the progress bar and the job rows name it, 1-based: ``studies 1-20``, ``study 21``."""
        return f"study {self.stop}" if self.stop - self.first == 1 else f"studies {self.first + 1}-{self.stop}"


def simulate_chunk(chunk: StudyChunk, setting: OrdinalSetting, relay: object = None) -> np.ndarray:
    """Every p-value of the studies of one chunk: shape (studies, :data:`METHODS`, effects, sizes).

    NaN where a fit gave no p (a response with one answer value, a failed
    optimisation). ``relay`` is the engine's channel for progress messages,
    unused: the bar advances as each chunk comes back.

    Examples
    --------
    >>> from study.analysis.plan import two_by_two
    >>> plan = two_by_two()
    >>> config = OrdinalPower(sizes=[8], log_odds={"within": 3.0, "between": 0.0, "interaction": 0.0})
    >>> setting = OrdinalSetting(plan, config, tuple(split_sizes(config.sizes, {"n": 0.5, "e": 0.5})), seed=1)
    >>> simulate_chunk(StudyChunk(0, 2), setting).shape
    (2, 2, 3, 1)
    """
    p = np.full((chunk.stop - chunk.first, len(METHODS), len(EFFECTS), len(setting.sizes)), math.nan)
    for row, s in enumerate(range(chunk.first, chunk.stop)):
        # One draw at the largest size; each smaller size takes its first respondents (common random numbers).
        rng = make_rng(setting.seed, "ordinal-power", s)
        study = simulate_ordinal(setting.config, setting.plan, setting.sizes[-1], rng)
        for i, counts in enumerate(setting.sizes):
            data = _subset(study, setting.plan, counts)
            for m, fit in enumerate((_clmm_p, _art_p)):
                found = fit(data, setting.plan)
                p[row, m, :, i] = [found.get(effect, math.nan) for effect in EFFECTS]
    return p


def chunks(simulations: int, per_job: int) -> list[StudyChunk]:
    """The studies ``0 .. simulations - 1`` in contiguous chunks of ``per_job`` (the last may be shorter).

    Examples
    --------
    >>> [(c.first, c.stop) for c in chunks(5, 2)]
    [(0, 2), (2, 4), (4, 5)]
    """
    return [StudyChunk(first, min(first + per_job, simulations)) for first in range(0, simulations, per_job)]


def ordinal_setting(plan: AnalysisPlan, config: OrdinalPower, planned: Mapping[str, int], seed: int) -> OrdinalSetting:
    """The chunks' common setting: the plan, the settings, the group sizes in the planned ratio, the seed."""
    total = sum(planned.values()) or 1
    shares = {level: planned.get(level, 0) / total for level in plan.factors.between.levels}
    return OrdinalSetting(plan, config, tuple(split_sizes(config.sizes, shares)), seed)


def simulated_p_values(
    setting: OrdinalSetting, progress: Progress, *, models: TrainConfig | None, recorder: JobRecorder
) -> np.ndarray:
    """Every simulated study's p-values, by study, method, effect and size, run in chunks on the engine.

    Parameters
    ----------
    setting : OrdinalSetting
        :func:`ordinal_setting`.
    progress : Progress
        One step per chunk of ``studies_per_job`` studies.
    models : TrainConfig or None
        The protocol's ``models`` section: its ``engine`` (and ``n_jobs`` for
        the local one) runs the chunks; None: one after another in this process.
    recorder : JobRecorder
        Gets the engine's description and every chunk's timing and worker.

    Returns
    -------
    ndarray
        Shape (``simulations``, :data:`METHODS`, effects, sizes), NaN for no p; the same on every engine.
    """
    config = setting.config
    digest = data_digest(setting)
    jobs = [
        Job(chunk.label, simulate_chunk, chunk, setting, digest)
        for chunk in chunks(config.simulations, config.studies_per_job)
    ]
    description = f"power: CLMM simulations, {config.simulations} studies in {len(jobs)} jobs"
    engine = make_engine(models or TrainConfig(n_jobs=1), progress, description)
    results = run_cached(jobs, engine=engine, cache=None, recorder=recorder, description=description)
    return np.concatenate(results)


def ordinal_power(
    plan: AnalysisPlan,
    config: OrdinalPower,
    planned: Mapping[str, int],
    seed: int,
    progress: Progress,
    models: TrainConfig | None = None,
    recorder: JobRecorder | None = None,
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
        One step per chunk of ``config.studies_per_job`` studies.
    models : TrainConfig, optional
        Where the chunks run (``models.engine``, ``models.n_jobs``); None: in this process.
        The table is the same on every engine.
    recorder : JobRecorder, optional
        Gets the engine and every chunk's timing (:func:`simulated_p_values`).

    Returns
    -------
    DataFrame
        :data:`ORDINAL_COLUMNS`, per method, effect and size.
    """
    setting = ordinal_setting(plan, config, planned, seed)
    p = simulated_p_values(setting, progress, models=models, recorder=recorder or JobRecorder())
    hits = (p < plan.alpha).sum(axis=0)  # NaN (no p) counts as not significant
    failed = (~np.isfinite(p)).sum(axis=0)
    sizes = [int(sum(counts.values())) for counts in setting.sizes]
    rows = []
    for m, method in enumerate(METHODS):
        for e, effect in enumerate(EFFECTS):
            for i in range(len(sizes)):
                power = int(hits[m, e, i]) / config.simulations
                rows.append(
                    {
                        "method": method,
                        "effect": effect,
                        "n_total": sizes[i],
                        "log_odds": config.log_odds[effect],
                        "power": power,
                        "mc_error": math.sqrt(power * (1 - power) / config.simulations),
                        "simulations": config.simulations,
                        "failed": int(failed[m, e, i]),
                    }
                )
    return pd.DataFrame(rows, columns=list(ORDINAL_COLUMNS))
