"""``study power PROTOCOL``: a-priori power and sample size of every planned test, before any data.

Reads the protocol's analysis plan (its ``apriori`` section), questionnaire
(the statements, the family of the plan's correction) and planned respondents
(the group ratio and the N whose power is given), and writes
``runs/<name>/power/``: the table, the curves and their figure, and where the
plan asks for it the CLMM's simulated power, run in chunks of studies on the
protocol's engine (``models.engine``, ``study power --scheduler``). Nothing is read from a run, except
with ``--pilot RUN``: then every statement's cell means, SD and correlation are
estimated from that finished run's survey responses (after the plan's
exclusions, as the analysis stage reads them) and replace the plan's
assumptions (:mod:`study.analysis.pilot`). With ``--gaze`` it also simulates
participants to say how many a comparison of two gaze models over the folds
needs (:mod:`study.analysis.gaze_power`), after running the schedule and
stimuli stages the simulation watches (skipped where they are up to date).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd
from rich.table import Table

from study._files import atomic_dir
from study._manifest import hash_file, read_manifest
from study.analysis.apriori import AprioriResult, apriori_power, curve_figure
from study.analysis.apriori_plan import AprioriPower
from study.analysis.exclusions import apply_exclusions
from study.analysis.files import (
    APRIORI_FIGURE,
    GAZE_FIGURE,
    GAZE_POWER_JSON,
    ORDINAL_POWER,
    POWER_DIR,
    POWER_SETTINGS,
    GazePowerResult,
)
from study.analysis.fold_power import gaze_figure
from study.analysis.pilot import PilotEstimate, pilot_assumptions, pilot_estimates, pilot_table
from study.analysis.plan import AnalysisPlan, load_plan
from study.analysis.power_meta import OrdinalJobs, PilotSource, PowerRecord
from study.analysis.responses import read_responses
from study.errors import ProtocolError, StudyError
from study.progress import Progress
from study.protocol import Protocol
from study.runner import stage_dir
from study.seeds import derive_seed
from study.survey.files import responses_file
from study.survey.plan import load_survey
from study.train.jobs import JobRecorder
from study.train.preflight import check_scheduler

if TYPE_CHECKING:
    from rich.console import Console
    from rich.text import JustifyMethod

__all__ = ["Pilot", "PowerRun", "planned_items", "print_power", "read_pilot", "run_power"]


@dataclass(frozen=True)
class Pilot:
    """Where the assumed effects came from when ``--pilot RUN`` is given.

    Attributes
    ----------
    run : Path
        The pilot's run folder.
    responses : Path
        Its survey stage's ``responses.csv``.
    estimates : list of PilotEstimate
        Per statement, the cell means, SD and correlation.
    """

    run: Path
    responses: Path
    estimates: list[PilotEstimate]

    @property
    def label(self) -> str:
        """``pilot <run folder's name>``, the table's ``assumed_from``."""
        return f"pilot {self.run.name}"


@dataclass(frozen=True)
class PowerRun:
    """What ``study power`` computed and where it wrote it.

    Attributes
    ----------
    result : AprioriResult
        The noncentral-F table and curves.
    ordinal : DataFrame or None
        The CLMM's simulated power, where the plan asks for it.
    folder : Path
        ``runs/<name>/power/``.
    seconds : float
        Wall time of the computation.
    pilot : Pilot or None
        The pilot the effects came from (``--pilot``); None: the plan's assumptions.
    gaze : GazePowerResult or None
        The gaze models' comparison over folds (``--gaze``).
    """

    result: AprioriResult
    ordinal: pd.DataFrame | None
    folder: Path
    seconds: float
    pilot: Pilot | None = None
    gaze: GazePowerResult | None = None


def planned_items(protocol: Protocol, plan: AnalysisPlan) -> list[str]:
    """The statements the plan analyses, from the protocol's questionnaire (``include`` or all of them)."""
    include = plan.dependent_variables.include
    if include != "all":
        return list(include)
    if plan.dependent_variables.by != "statement":
        raise ProtocolError(
            f"{protocol.analysis.plan}: dependent_variables.include: name the dependent variables for study power "
            f"(`all` is read from the questionnaire only for statements)"
        )
    return load_survey(protocol.survey).item_ids


def _planned(protocol: Protocol, plan: AnalysisPlan) -> dict[str, int]:
    counts = protocol.survey.respondents.counts()
    return {level: counts.get(level, 0) for level in plan.factors.between.levels}


def read_pilot(protocol: Protocol, plan: AnalysisPlan, items: list[str], run: Path) -> Pilot:
    """The cell means, SD and correlation of every statement in a finished run's survey responses.

    Read as the analysis stage reads them (:func:`study.analysis.read_responses`,
    then the plan's exclusions), with the pilot's own survey folder in place of
    this protocol's.

    Raises
    ------
    StudyError
        If ``run`` has no completed survey stage.
    DataError
        If its responses do not fit the plan, or a statement's SD or correlation cannot be estimated.
    """
    survey = Path(run) / stage_dir(protocol, "survey").relative_to(protocol.run_dir)
    if read_manifest(survey) is None:
        raise StudyError(
            f"--pilot {run}: {survey} is not a completed survey stage (name a finished run's folder, runs/<name>, "
            "whose survey stage has run)"
        )
    responses = responses_file(survey)
    data, _ = apply_exclusions(read_responses(responses, plan), plan, survey)
    return Pilot(Path(run), responses, pilot_estimates(data, plan, items, str(responses)))


def _with_pilot(plan: AnalysisPlan, pilot: Pilot) -> AnalysisPlan:
    """The plan with the pilot's estimates as every statement's assumption (target, search and ordinal kept)."""
    config = plan.apriori or AprioriPower(statements={})
    epsilons = {e.item: a.epsilon for e in pilot.estimates if (a := config.assumption(e.item)) is not None}
    statements = pilot_assumptions(pilot.estimates, epsilons)
    return plan.model_copy(update={"apriori": config.model_copy(update={"statements": statements})})


def run_power(
    protocol: Protocol,
    progress: Progress | None = None,
    pilot: Path | None = None,
    gaze: Sequence[str] | None = None,
) -> PowerRun:
    """Compute the protocol's a-priori power and write ``runs/<name>/power/``.

    Parameters
    ----------
    protocol : Protocol
        A loaded protocol whose plan has an ``apriori`` section (not needed with ``pilot``).
    progress : Progress, optional
        For the CLMM simulations (default: a quiet one).
    pilot : Path, optional
        A finished run's folder: the effects are its responses' (:func:`read_pilot`), not the plan's.
    gaze : sequence of str, optional
        Also the gaze models' power (:func:`study.commands.gaze_power.gaze_power`) for these models;
        empty: the protocol's parameter-free baselines and the oracle.

    Returns
    -------
    PowerRun

    Raises
    ------
    ProtocolError
        If the plan has no ``apriori`` section and no pilot is given.
    """
    plan_path = Path(protocol.analysis.plan)
    plan = load_plan(plan_path)
    if plan.apriori is None and pilot is None:
        raise ProtocolError(
            f"{plan_path}: apriori: the analysis plan declares no a-priori power (add an apriori section: a "
            "smallest effect of interest or expected means per statement; or give --pilot RUN)"
        )
    if (plan.apriori is not None and plan.apriori.ordinal is not None) or gaze is not None:
        # The simulations run on models.engine: a Dask scheduler that does not answer is found now, not after.
        check_scheduler(protocol.models, protocol.where)
    started = time.perf_counter()
    items = planned_items(protocol, plan)
    planned = _planned(protocol, plan)
    found = read_pilot(protocol, plan, items, pilot) if pilot is not None else None
    if found is not None:
        plan = _with_pilot(plan, found)
    config = plan.apriori
    if config is None:  # unreachable: checked above, or set from the pilot; narrows the type
        raise ProtocolError(f"{plan_path}: apriori: no a-priori assumptions")
    result = apriori_power(plan, items, planned)
    result = AprioriResult(result.table.assign(assumed_from=found.label if found else "plan"), result.curves)
    ordinal, simulated = None, None
    progress = progress or Progress(quiet=True)
    if config.ordinal is not None:
        from study.analysis.ordinal_power import ordinal_power  # deferred: the CLMM's optimiser

        seed = derive_seed(protocol.seed, "power")
        recorder = JobRecorder()
        ordinal = ordinal_power(plan, config.ordinal, planned, seed, progress, protocol.models, recorder)
        simulated = _jobs_note(recorder)
    swept = None
    if gaze is not None:
        from study.commands.gaze_power import gaze_power  # deferred: the simulator and the train stage's jobs

        swept = gaze_power(protocol, plan, config, gaze, progress)
    seconds = time.perf_counter() - started
    folder = protocol.run_dir / POWER_DIR
    with atomic_dir(folder) as out:
        tables: dict[str, pd.DataFrame | None] = {
            "apriori": result.table,
            "apriori_curves": result.curves,
            ORDINAL_POWER: ordinal,
        }
        if found is not None:
            tables["pilot"] = pilot_table(found.estimates, plan.dependent_variables.by)
        if swept is not None:
            tables.update(gaze_power=swept.summary, gaze_power_needed=swept.needed, gaze_power_folds=swept.folds)
            (out / GAZE_POWER_JSON).write_text(swept.settings.to_json(), encoding="utf-8")
            gaze_figure(swept.summary, swept.settings.difference, out / GAZE_FIGURE)
        for name, frame in tables.items():
            if frame is not None:
                frame.to_csv(out / f"{name}.csv", index=False, float_format="%.10g")
        curve_figure(result, plan, out / APRIORI_FIGURE)
        settings = PowerRecord(
            protocol=str(protocol.source or protocol.name),
            plan=str(plan_path),
            plan_sha256=hash_file(plan_path),
            statements=items,
            planned=planned,
            alpha=plan.alpha,
            corrections=list(plan.corrections),
            apriori=config.model_dump(mode="json"),
            seconds=round(seconds, 3),
            ordinal_jobs=simulated,
            pilot=None
            if found is None
            else PilotSource(str(found.run), str(found.responses), hash_file(found.responses)),
            # Every output's hash: power.json changes whenever one does (the report reruns on power.json).
            outputs={path.name: hash_file(path) for path in sorted(out.iterdir())},
        )
        (out / POWER_SETTINGS).write_text(settings.to_json(), encoding="utf-8")
    gazed = None if swept is None else GazePowerResult(swept.summary, swept.needed, swept.settings)
    return PowerRun(result, ordinal, folder, seconds, found, gazed)


def _jobs_note(recorder: JobRecorder) -> OrdinalJobs:
    """Where the CLMM's chunks of studies ran, as ``power.json`` records it: the engine, the jobs, their time."""
    timings = [record.timing for record in recorder.records]
    return OrdinalJobs(
        engine=recorder.engine,
        jobs=len(timings),
        wall_s=round(sum(t.wall for t in timings), 3),
        cpu_s=round(sum(t.cpu for t in timings), 3),
        workers=sorted({t.worker for t in timings}),
    )


def print_power(done: PowerRun, console: Console) -> None:
    """Print the a-priori table: per statement and effect, N for the target power, the planned N's power."""
    table = done.result.table
    if table.empty:
        console.print("no statement has an a-priori assumption (apriori.statements names none of them)")
        return
    by = table.columns[0]
    first = table.iloc[0]
    title = (
        f"a-priori power (alpha per test {first['alpha']:.4g}; within: {first['source']}, between: "
        f"{table['source'].iloc[min(1, len(table) - 1)]}"
        + (
            f"; effects from {done.pilot.label}: its cell means, SD and correlation, not a smallest effect of interest)"
            if done.pilot
            else ")"
        )
    )
    out = Table(title=title)
    for column, justify in COLUMNS:
        out.add_column(column, justify=justify, no_wrap=column in ("statement", "effect"))
    for row in table.itertuples(index=False):
        record = row._asdict()
        needed = record["n_required"]
        out.add_row(
            str(record[by]),
            str(record["effect"]),
            f"{record['f']:.3f}",
            f"{record['pes']:.3f}",
            f"> {done_largest(done)}" if pd.isna(needed) else str(int(needed)),
            f"{record['power_planned']:.3f}",
            "n/a" if pd.isna(record["f_detectable"]) else f"{record['f_detectable']:.3f}",
        )
    console.print(out)
    if done.pilot is not None:
        _print_pilot(done.pilot, by, console)
    if done.ordinal is not None:
        ordinal = Table(
            title="ordinal power by simulation: CLMM likelihood-ratio tests and ART, one statement at the plan's alpha"
        )
        for column in ("method", "effect", "N", "log-odds", "power", "MC error", "studies"):
            left = column in ("method", "effect")
            ordinal.add_column(column, justify="left" if left else "right", no_wrap=left)
        for row in done.ordinal.itertuples(index=False):
            record = row._asdict()
            ordinal.add_row(
                str(record["method"]),
                str(record["effect"]),
                str(record["n_total"]),
                f"{record['log_odds']:g}",
                f"{record['power']:.3f}",
                f"{record['mc_error']:.3f}",
                str(record["simulations"]),
            )
        console.print(ordinal)
    if done.gaze is not None:
        from study.commands.gaze_power import print_gaze  # deferred: the simulator and the train stage's jobs

        print_gaze(done.gaze, console)


def _print_pilot(pilot: Pilot, by: str, console: Console) -> None:
    """The pilot's estimates behind the table: respondents per group, the SD and the correlation per statement."""
    out = Table(title=f"assumed effects from {pilot.label} ({pilot.responses}); pilot effects are noisy and biased")
    for column in (by, "respondents", "sd", "correlation"):
        out.add_column(column, justify="left" if column == by else "right", no_wrap=column == by)
    for e in pilot.estimates:
        counts = ", ".join(f"{n} {group}" for group, n in e.counts.items())
        out.add_row(e.item, counts, f"{e.sd:.3f}", f"{e.correlation:.3f}")
    console.print(out)


def done_largest(done: PowerRun) -> int:
    """The largest total the search went to (the plan's ``apriori.largest_n``)."""
    return int(done.result.curves["n_total"].max()) if len(done.result.curves) else 0


COLUMNS: tuple[tuple[str, JustifyMethod], ...] = (
    ("statement", "left"),
    ("effect", "left"),
    ("f", "right"),
    ("pes", "right"),
    ("N for target power", "right"),
    ("power at planned N", "right"),
    ("smallest f detected", "right"),
)
"""The printed table's columns and their justification."""
