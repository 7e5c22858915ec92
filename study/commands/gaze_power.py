"""``study power PROTOCOL --gaze``: how many participants a comparison of two gaze models over the folds needs.

Runs the protocol's schedule and stimuli stages (skipped where up to date: the
simulated participants watch that stimulus), then
:func:`study.analysis.gaze_power.simulated_folds` for the plan's
``apriori.gaze`` grid and :func:`study.analysis.fold_power.fold_summary` for
every pair of models, at the plan's alpha and the a-priori target power.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import pandas as pd
from rich.table import Table

from study.analysis.apriori_plan import AprioriPower
from study.analysis.files import GazePowerResult
from study.analysis.fold_power import fold_summary, participants_needed
from study.analysis.gaze_power import GazeStudy, check_models, default_models, model_pairs, simulated_folds
from study.analysis.plan import AnalysisPlan
from study.analysis.power_meta import GazePowerSettings
from study.progress import Progress
from study.protocol import Protocol
from study.runner import run_protocol, stage_config, stage_dir, stage_seed
from study.schedule.model import load_schedules
from study.seeds import derive_seed
from study.stimuli.files import load_aois
from study.train.config import ARCHITECTURES
from study.train.jobs import JobCache, cache_folder

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["TEST", "GazeSweep", "gaze_power", "gaze_study", "print_gaze"]

TEST = (
    "two-sided corrected resampled t-test over the folds (Nadeau & Bengio 2003; Bouckaert & Frank 2004): the "
    "variance of the mean fold difference is (1/k + 1/(k-1)) s^2, not s^2/k, because the folds share training "
    "situations; power by the noncentral t with k-1 degrees of freedom"
)
"""The test whose power the table gives, as the outputs name it."""


@dataclass(frozen=True)
class GazeSweep:
    """The gaze models' power: the pair table, the participants needed, every fold and the settings.

    Attributes
    ----------
    summary : DataFrame
        :data:`study.analysis.fold_power.PAIR_COLUMNS`.
    needed : DataFrame
        Per pair and dataset, the smallest count of the grid reaching the declared difference.
    folds : DataFrame
        :data:`study.analysis.fold_power.FOLD_COLUMNS`.
    settings : GazePowerSettings
        What ``gaze_power.json`` holds.
    """

    summary: pd.DataFrame
    needed: pd.DataFrame
    folds: pd.DataFrame
    settings: GazePowerSettings


def gaze_study(protocol: Protocol) -> GazeStudy:
    """What the simulation reads of ``protocol``: its run's schedules and areas of interest, its slices, the seeds.

    The power's seed is derived from the protocol's (key ``power``, ``gaze``); the folds' and the models'
    seeds are the train stage's, so the folds are those ``study run`` evaluates.
    """
    schedules = load_schedules(stage_dir(protocol, "schedule"))
    stimuli = stage_dir(protocol, "stimuli")
    return GazeStudy(
        schedules,
        {name: load_aois(stimuli, name, tuple(s.target_names)) for name, s in schedules.items()},
        stage_config(protocol, "participants"),
        stage_config(protocol, "dataset"),
        protocol.models,
        derive_seed(protocol.seed, "power", "gaze"),
        stage_seed(protocol, "train"),
    )


def gaze_power(
    protocol: Protocol, plan: AnalysisPlan, config: AprioriPower, models: Sequence[str], progress: Progress
) -> GazeSweep:
    """Simulate the plan's grid of participants and summarise every pair of ``models`` (empty: the defaults).

    Raises
    ------
    ProtocolError
        For an unknown model, or fewer than two.
    StudyError
        If the schedule or stimuli stage cannot run.
    """
    started = time.perf_counter()
    chosen = check_models(models) if models else default_models(protocol.models)
    run_protocol(protocol, until="stimuli", progress=progress)
    study = gaze_study(protocol)
    cache = JobCache(cache_folder(protocol.run_dir, "power"))
    folds = simulated_folds(study, config.gaze, chosen, progress, cache)
    summary = fold_summary(folds, model_pairs(chosen), plan.alpha, config.target)
    needed = participants_needed(summary, config.gaze.difference)
    networks = [name for name in chosen if name in ARCHITECTURES]
    settings = GazePowerSettings(
        models=chosen,
        networks=bool(networks),
        note=(
            f"networks trained with the protocol's settings (max_epochs {protocol.models.max_epochs}, early stopping "
            f"on {protocol.models.early_stopping})"
            if networks
            else "the figures are the baselines' and the oracle's: no network was trained "
            "(--models lstm,transformer trains them)"
        ),
        participants=list(config.gaze.participants),
        replications=config.gaze.replications,
        difference=config.gaze.difference,
        target=config.target,
        alpha=plan.alpha,
        folds=protocol.models.folds,
        test=TEST,
        seed=study.seed,
        seconds=round(time.perf_counter() - started, 3),
    )
    return GazeSweep(summary, needed, folds, settings)


def _pm(value: float, error: float) -> str:
    return f"{value:.3f}" if pd.isna(error) else f"{value:.3f} ± {error:.3f}"


def print_gaze(result: GazePowerResult, console: Console) -> None:
    """Print the pair table (N, means, fold SDs, paired SD, detectable difference) and the N each pair needs."""
    settings = result.settings
    out = Table(
        title=f"gaze models over {settings.folds} folds: test top-1 by N simulated participants per experiment "
        f"({settings.replications} replications, ± Monte Carlo error)"
    )
    for column in ("dataset", "a - b", "N", "mean a", "mean b", "SD a", "SD b", "SD a-b", "detectable"):
        left = column in ("dataset", "a - b")
        out.add_column(column, justify="left" if left else "right", no_wrap=left)
    for row in result.summary.itertuples(index=False):
        out.add_row(
            f"{row.experiment} w{row.window}",
            f"{row.model_a} - {row.model_b}",
            str(row.n_participants),
            f"{row.mean_a:.3f}",
            f"{row.mean_b:.3f}",
            f"{row.sd_a:.3f}",
            f"{row.sd_b:.3f}",
            _pm(row.sd_diff, row.sd_diff_mc),
            _pm(row.detectable_difference, row.detectable_difference_mc),
        )
    console.print(out)
    console.print(f"{settings.note}; SD: across the folds of one replication, averaged")
    largest = max(settings.participants)
    console.print(
        f"detectable: the smallest mean difference found with power {settings.target:g} at alpha "
        f"{settings.alpha:g} by the {settings.test}"
    )
    needed = Table(title=f"participants per experiment for a difference of {settings.difference:g} in top-1")
    for column in ("dataset", "a - b", "participants"):
        needed.add_column(column, justify="right" if column == "participants" else "left")
    for row in result.needed.itertuples(index=False):
        count = f"> {largest} (beyond the grid)" if pd.isna(row.n_required) else str(int(row.n_required))
        needed.add_row(f"{row.experiment} w{row.window}", f"{row.model_a} - {row.model_b}", count)
    console.print(needed)
