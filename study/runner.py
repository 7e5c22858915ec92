"""The staged runner: the one place where stages are wired together.

A stage is ``study/<stage>/stage.py: run(config, ctx) -> str``, a plain
function of its typed slice of the protocol (``config``) and of the folders its
upstream stages completed (``ctx.inputs``), writing only into ``ctx.output``
(see :mod:`study.context`). The runner

* builds each stage's slice from the protocol (:data:`STAGES`),
* knows where each stage writes (:func:`stage_dir`) and derives its seed from
  the protocol seed and the stage name (:func:`stage_seed`); nothing else does,
* skips a stage whose manifest still matches: same hash of its protocol slice
  (files the slice names are hashed by content), same hashes of its inputs,
  same package version and seed, and its outputs still there,
* has each stage write into a temporary folder that is renamed into place only
  on success, so a crash never leaves a half-written stage that looks complete,
* writes ``manifest.json`` into every completed stage folder.

Stages, in order (see docs/architecture.md for what each reads and writes)::

    schedule -> stimuli -> participants -> dataset -> train -> robot -> survey -> analysis -> report
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import importlib
import json
import logging
import os
import shutil
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from study import __version__, _provenance
from study._files import replace_dir
from study._manifest import MANIFEST, digest, hash_config, hash_outputs, outputs_intact, read_manifest
from study.analysis.files import POWER_DIR, POWER_SETTINGS
from study.context import Published, StageContext
from study.dataset.config import DatasetConfig
from study.errors import StudyError
from study.participants.config import ExperimentParticipants, ParticipantsConfig
from study.progress import Progress
from study.protocol import Protocol
from study.report.config import ReportConfig, StudyFacts
from study.schedule.config import ScheduleConfig
from study.seeds import derive_seed
from study.stimuli.config import StimuliConfig
from study.train.jobs import cache_folder
from study.train.preflight import check_machine

__all__ = [
    "MANIFEST",
    "STAGES",
    "STAGE_ORDER",
    "Stage",
    "StageReport",
    "hash_config",
    "claim_run_dir",
    "published_files",
    "read_manifest",
    "run_protocol",
    "select_stages",
    "stage_config",
    "stage_dir",
    "stage_seed",
]

log = logging.getLogger("study")

StageFunction = Callable[[Any, StageContext], "str | None"]


@dataclass(frozen=True)
class Stage:
    """A stage: its name, its function, its slice of the protocol and the stages it reads.

    ``function`` is ``"module:function"`` (imported only when the stage runs, so
    that ``study run --until schedule`` never imports torch) or a callable.
    """

    name: str
    function: str | StageFunction
    config: Callable[[Protocol], Any]
    needs: tuple[str, ...] = ()
    output: Callable[[Protocol], Path] | None = None
    # True when the stage reads something outside the run that changes without
    # the protocol changing (the survey web app's database): it then always reruns.
    volatile: Callable[[Protocol], bool] | None = None

    def output_dir(self, protocol: Protocol) -> Path:
        """The folder this stage's completed output lives in."""
        return self.output(protocol) if self.output is not None else protocol.run_dir / self.name

    def load(self) -> StageFunction:
        """The stage function (importing its module on first use)."""
        if callable(self.function):
            return self.function
        module, _, name = self.function.partition(":")
        function: StageFunction = getattr(importlib.import_module(module), name)
        return function


# ---------------------------------------------------------------- the protocol's slices


def _schedule(protocol: Protocol) -> ScheduleConfig:
    return ScheduleConfig(**{name: exp.schedule for name, exp in protocol.experiments.items()})


def _stimuli(protocol: Protocol) -> StimuliConfig:
    return StimuliConfig(
        **{name: {"schedule": exp.schedule, "stimuli": exp.stimuli} for name, exp in protocol.experiments.items()}
    )


def _participants(protocol: Protocol) -> ParticipantsConfig:
    return ParticipantsConfig(
        **{
            name: ExperimentParticipants(participants=exp.participants, ingest=exp.ingest)
            for name, exp in protocol.experiments.items()
        }
    )


def _dataset(protocol: Protocol) -> DatasetConfig:
    return DatasetConfig(**{name: exp.window_sizes for name, exp in protocol.experiments.items()})


def _report(protocol: Protocol) -> ReportConfig:
    facts = StudyFacts(name=protocol.name, description=protocol.description, seed=protocol.seed, source=protocol.source)
    return ReportConfig(
        options=protocol.report,
        study=facts,
        schedule=_schedule(protocol),
        participants=_participants(protocol),
        dataset=_dataset(protocol),
        train=protocol.models,
        robot=protocol.robot,
        survey=protocol.survey,
        analysis=protocol.analysis,
        **_registration(protocol.preregistration),
        power=_power_settings(protocol),
    )


def _power_settings(protocol: Protocol) -> Path | None:
    """``runs/<name>/power/power.json`` where ``study power`` has written it (the report shows what it found)."""
    path = protocol.run_dir / POWER_DIR / POWER_SETTINGS
    return path if path.is_file() else None


def _registration(value: str | None) -> dict[str, Any]:
    """The report slice's preregistration fields: a file (hashed by content, as every path of a slice) or a hash."""
    if value is None:
        return {}
    if value.startswith("sha256:"):
        return {"preregistration_sha256": value.removeprefix("sha256:")}
    path = Path(value)
    return {"preregistration": path / "prereg.json" if path.is_dir() else path}


STAGES: tuple[Stage, ...] = (
    Stage("schedule", "study.schedule.stage:run", _schedule),
    Stage("stimuli", "study.stimuli.stage:run", _stimuli, needs=("schedule",)),
    Stage("participants", "study.participants.stage:run", _participants, needs=("schedule", "stimuli")),
    Stage("dataset", "study.dataset.stage:run", _dataset, needs=("schedule", "participants")),
    Stage("train", "study.train.stage:run", lambda p: p.models, needs=("schedule", "dataset")),
    Stage("robot", "study.robot.stage:run", lambda p: p.robot, needs=("train",)),
    Stage(
        "survey",
        "study.survey.stage:run",
        lambda p: p.survey,
        needs=("robot",),
        volatile=lambda p: p.survey.source == "web",
    ),
    Stage("analysis", "study.analysis.stage:run", lambda p: p.analysis, needs=("survey", "train")),
    Stage(
        "report",
        "study.report.stage:run",
        _report,
        needs=("schedule", "stimuli", "participants", "dataset", "train", "robot", "survey", "analysis"),
        output=lambda p: p.report_dir,
    ),
)
"""The pipeline, in order."""

STAGE_ORDER = tuple(stage.name for stage in STAGES)

_BY_NAME = {stage.name: stage for stage in STAGES}


def _stage(name: str) -> Stage:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise StudyError(f"{name}: no such stage (stages: {', '.join(STAGE_ORDER)})") from None


def stage_dir(protocol: Protocol, name: str) -> Path:
    """The folder where stage ``name`` of ``protocol`` writes (whether or not it has run).

    Examples
    --------
    >>> from study.protocol import load_protocol
    >>> protocol = load_protocol("protocols/demo.yaml")  # doctest: +SKIP
    >>> stage_dir(protocol, "robot").relative_to(protocol.run_dir)  # doctest: +SKIP
    PosixPath('robot')
    """
    return _stage(name).output_dir(protocol)


def stage_seed(protocol: Protocol, name: str) -> int:
    """The seed stage ``name`` of ``protocol`` runs with: derived from the protocol seed and the stage name."""
    _stage(name)
    return derive_seed(protocol.seed, name)


def stage_config(protocol: Protocol, name: str) -> Any:
    """Stage ``name``'s typed slice of ``protocol``, as the stage function gets it."""
    return _stage(name).config(protocol)


def published_files(name: str) -> tuple[Published, ...]:
    """The files stage ``name`` declares it publishes (``study/<stage>/files.py: PUBLISHES``)."""
    _stage(name)
    published: tuple[Published, ...] = importlib.import_module(f"study.{name}.files").PUBLISHES
    return published


@dataclass
class StageReport:
    """How one stage went, for the closing summary table."""

    stage: str
    status: str  # "ran", "skipped" or "failed"
    seconds: float
    output: Path
    files: int = 0
    summary: str = ""
    notes: list[str] = field(default_factory=list)


# ---------------------------------------------------------------- running


def select_stages(until: str | None = None, only: str | None = None, stages: Sequence[Stage] = STAGES) -> list[Stage]:
    """The stages a run covers: all, those up to ``until``, or only ``only``."""
    names = [s.name for s in stages]
    for option, value in (("--until", until), ("--only", only)):
        if value is not None and value not in names:
            raise StudyError(f"{option} {value}: no such stage (stages: {', '.join(names)})")
    if until is not None and only is not None:
        raise StudyError("--until and --only cannot be combined")
    if only is not None:
        return [s for s in stages if s.name == only]
    if until is not None:
        return list(stages[: names.index(until) + 1])
    return list(stages)


def run_protocol(
    protocol: Protocol,
    *,
    until: str | None = None,
    only: str | None = None,
    force: Iterable[str] = (),
    progress: Progress | None = None,
    stages: Sequence[Stage] = STAGES,
) -> list[StageReport]:
    """Run a protocol's stages, skipping those whose manifest still matches.

    Parameters
    ----------
    protocol : Protocol
        A loaded protocol (:func:`study.protocol.load_protocol`).
    until : str, optional
        Run the stages up to and including this one.
    only : str, optional
        Run this stage alone; its upstream stages must have completed before.
    force : iterable of str
        Run these stages even if their manifest matches (``"all"``: every
        stage the run covers). Downstream stages rerun only if the forced
        stage's outputs changed (outputs are compared by content, as DVC
        does). A forced stage must be among those the run covers; ``"all"``
        also lets this protocol take over a run folder that another protocol
        file with the same name made.
    progress : Progress, optional
        Where bars go (default: a quiet progress that only logs).
    stages : sequence of Stage
        The pipeline (default: :data:`STAGES`); tests pass their own.

    Returns
    -------
    list of StageReport
        One per stage run or skipped, in order.

    Raises
    ------
    StudyError
        For a stage name that does not exist, a forced stage the run does not
        cover, a run covering the train stage on a machine it cannot use
        (``models.device: cuda`` without a GPU, a Dask scheduler that does not
        answer; before any stage runs), ``paths.runs`` naming a file, a run
        folder made by another protocol file of the same name (without
        ``force=["all"]``), or a needed upstream stage that has not completed.
    """
    force = set(force)
    names = {s.name for s in stages}
    for name in force - {"all"}:
        if name not in names:
            raise StudyError(f"--force {name}: no such stage (stages: {', '.join(s.name for s in stages)})")
    selected = select_stages(until, only, stages)
    covered = [s.name for s in selected]
    outside = sorted(force - {"all"} - set(covered), key=[s.name for s in stages].index)
    if outside:
        limit = f"--only {only}" if only is not None else f"--until {until}"
        raise StudyError(
            f"--force {outside[0]}: this run covers {', '.join(covered)} ({limit}), not {outside[0]}; "
            f"widen {limit.split()[0]} or drop --force {outside[0]}"
        )
    # Only a plain --force (every stage) takes over another protocol file's run folder: it reruns
    # everything, so no stage keeps the other protocol's results.
    take_over = "all" in force
    if take_over:
        force = set(covered)
    if "train" in covered:
        # Before any stage runs: a missing GPU or scheduler would otherwise stop the run only at train.
        check_machine(protocol.models, protocol.where)
    by_name = {s.name: s for s in stages}
    progress = progress or Progress(quiet=True)
    run_dir = protocol.run_dir
    runs = protocol.paths.runs
    if runs.exists() and not runs.is_dir():
        raise StudyError(f"{protocol.where('paths', 'runs')}: {runs} is a file, not a folder for the runs")
    run_dir.mkdir(parents=True, exist_ok=True)
    reports: list[StageReport] = []
    with _lock(run_dir), progress:
        claim_run_dir(protocol, take_over=take_over)
        for stage in selected:
            inputs = {}
            for need in stage.needs:
                folder = by_name[need].output_dir(protocol)
                if read_manifest(folder) is None:
                    raise StudyError(
                        f"stage {stage.name} needs the output of stage {need}, which has not completed; "
                        f"run `study run {protocol.source or protocol.name} --until {need}` first"
                    )
                inputs[need] = folder
            reports.append(_run_stage(protocol, stage, inputs, stage.name in force, progress))
    return reports


def _output_hash(folder: Path) -> str:
    """The output hash in a completed stage folder's manifest (the runner checked that it completed)."""
    manifest = read_manifest(folder)
    if manifest is None:
        raise StudyError(f"{folder}: no {MANIFEST}: the stage has not completed")
    return str(manifest["output_hash"])


def _run_stage(
    protocol: Protocol, stage: Stage, inputs: dict[str, Path], forced: bool, progress: Progress
) -> StageReport:
    output = stage.output_dir(protocol)
    config = stage.config(protocol)
    seed = derive_seed(protocol.seed, stage.name)  # as stage_seed(), also for the test pipelines
    expected = {
        "stage": stage.name,
        "version": __version__,
        "seed": seed,
        "config_hash": hash_config(config),
        "inputs": {name: _output_hash(folder) for name, folder in inputs.items()},
    }
    previous = read_manifest(output)
    volatile = stage.volatile is not None and stage.volatile(protocol)
    if (
        not forced
        and not volatile
        and previous is not None
        and all(previous.get(k) == v for k, v in expected.items())
        and outputs_intact(output, previous)
    ):
        log.info("%s: up to date, skipped", stage.name)
        return StageReport(stage.name, "skipped", 0.0, output, len(previous["outputs"]), previous.get("summary", ""))

    function = stage.load()
    output.parent.mkdir(parents=True, exist_ok=True)
    partial = output.parent / f".{output.name}.partial"
    # Everything from the first write to the manifest is inside the try: a Ctrl-C at any moment
    # (even right after the log line) leaves nothing that looks complete, and no debris.
    try:
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir()
        started = _dt.datetime.now(_dt.UTC)
        clock = time.perf_counter()
        ctx = StageContext(stage.name, seed, dict(inputs), partial, progress, protocol.name, protocol.run_dir)
        if forced:
            # A forced stage recomputes everything, kept job results included (study.train.jobs).
            shutil.rmtree(cache_folder(protocol.run_dir, stage.name), ignore_errors=True)
        log.info("%s: running", stage.name)
        cpu = time.process_time()
        with _provenance.collect() as notes:
            summary = function(config, ctx) or ""
        seconds = time.perf_counter() - clock
        # Beside the compared fields, never among them: another machine or other timings rerun nothing.
        provenance = {
            **_provenance.machine(protocol.source),
            "stage_wall_s": round(seconds, 3),
            "stage_cpu_s": round(time.process_time() - cpu, 3),
            **notes,
        }
        outputs = hash_outputs(partial)
        manifest = {
            **expected,
            "started": started.isoformat(timespec="seconds"),
            "ended": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "seconds": round(seconds, 3),
            "summary": summary,
            "outputs": outputs,
            "output_hash": digest(outputs),
            "provenance": provenance,
        }
        (partial / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    except BaseException as error:
        shutil.rmtree(partial, ignore_errors=True)
        if isinstance(error, OSError) and error.filename is None:
            # A write that failed without naming its file (a full disk): say which stage's folder it was.
            error.filename = str(output)
        raise
    replace_dir(partial, output)
    return StageReport(stage.name, "ran", seconds, output, len(outputs), summary)


def run_in_progress(run_dir: Path) -> bool:
    """Whether a `study run` holds the run folder's lock now."""
    path = run_dir / ".lock"
    if not path.exists():
        return False
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
    return False


RUN_RECORD = "run.json"
"""The file in a run folder that names the protocol file and seed that made it."""


def claim_run_dir(protocol: Protocol, *, take_over: bool = False, write: bool = True) -> None:
    """Check that the run folder is this protocol file's, and record that it is.

    Two protocol files with the same ``name`` share ``<runs>/<name>``; without
    this check the second would silently replace some of the first one's stage
    outputs and keep others. The folder's ``run.json`` names the protocol file
    and seed that made it.

    Parameters
    ----------
    protocol : Protocol
        The loaded protocol (one built in memory, without a file, is not checked).
    take_over : bool
        Let this protocol take over a folder another protocol file made (``--force``).
    write : bool
        Record this protocol as the folder's (the runner does; read-only commands do not).

    Raises
    ------
    StudyError
        Naming both protocol files, when another one made the folder.
    """
    if protocol.source is None:
        return
    record = protocol.run_dir / RUN_RECORD
    try:
        previous = json.loads(record.read_text(encoding="utf-8"))
    except FileNotFoundError:
        previous = None
    except (OSError, ValueError):
        previous = {}
    previous = previous if isinstance(previous, dict) else {}
    owner = previous.get("protocol")
    # Relative to the run folder too: a project folder moved or cloned elsewhere is still the same study.
    relative = os.path.relpath(protocol.source, protocol.run_dir)
    same = owner is None or owner == str(protocol.source) or previous.get("protocol_relative") == relative
    if not same and not take_over:
        raise StudyError(
            f"{protocol.source}: its run folder {protocol.run_dir} was made by another protocol file with the "
            f"same name {protocol.name!r}, {owner} (seed {previous.get('seed')}); give this protocol another "
            f"name, or take the folder over with `study run {protocol.source} --force`"
        )
    mine = {
        "name": protocol.name,
        "protocol": str(protocol.source),
        "protocol_relative": relative,
        "seed": protocol.seed,
    }
    if write and previous != mine:
        protocol.run_dir.mkdir(parents=True, exist_ok=True)
        partial = record.with_name(f".{RUN_RECORD}.partial")
        partial.write_text(json.dumps(mine, indent=2) + "\n", encoding="utf-8")
        partial.replace(record)


class _lock:
    """An exclusive lock on a run folder, so two runs never write one stage at once."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir / ".lock"

    def __enter__(self) -> _lock:
        self.handle = open(self.path, "w")
        try:
            fcntl.flock(self.handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.handle.close()
            raise StudyError(f"{self.path.parent}: another `study run` is using this run folder") from None
        return self

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()
