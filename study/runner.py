"""The staged runner: the one place where stages are wired together.

A stage is a plain function ``run(config, ctx) -> summary | None`` of its
slice of the protocol (``config``) and of the folders its upstream stages
wrote (``ctx.inputs``), writing only into ``ctx.output``. The runner

* derives each stage's seed from the protocol seed and the stage name,
* skips a stage whose manifest still matches: same hash of its protocol slice
  (files the slice names are hashed by content), same hashes of its inputs,
  same package version and seed, and its outputs still there,
* has each stage write into a temporary folder that is renamed into place only
  on success, so a crash never leaves a half-written stage that looks complete,
* writes ``manifest.json`` into every completed stage folder.

Stages, in order (see docs/architecture.md for what each reads and writes)::

    schedule -> participants -> dataset -> train -> robot -> survey -> analysis -> report
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import hashlib
import importlib
import json
import logging
import shutil
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from study import __version__
from study._files import replace_dir
from study.errors import StudyError
from study.progress import Progress
from study.protocol import Protocol
from study.seeds import derive_seed

log = logging.getLogger("study")

MANIFEST = "manifest.json"


@dataclass(frozen=True)
class StageContext:
    """What a stage function gets besides its configuration.

    Attributes
    ----------
    stage : str
        The stage's name.
    seed : int
        This stage's seed, derived from the protocol seed and the stage name;
        derive further generators with :func:`study.seeds.make_rng`.
    inputs : Mapping[str, Path]
        The completed output folder of each upstream stage, by stage name.
    output : Path
        The (temporary) folder to write into; it exists and is empty.
    progress : Progress
        Progress bars for long steps.
    protocol_name : str
        The protocol's ``name``.
    """

    stage: str
    seed: int
    inputs: Mapping[str, Path]
    output: Path
    progress: Progress
    protocol_name: str


@dataclass(frozen=True)
class Stage:
    """A stage: its name, its function, its slice of the protocol and the stages it reads.

    ``function`` is ``"module:function"`` (imported only when the stage runs, so
    that ``study run --until schedule`` never imports torch) or a callable.
    """

    name: str
    function: str | Callable[[Any, "StageContext"], str | None]
    config: Callable[[Protocol], Any]
    needs: tuple[str, ...] = ()
    output: Callable[[Protocol], Path] | None = None
    # True when the stage reads something outside the run that changes without
    # the protocol changing (the survey web app's database): it then always reruns.
    volatile: Callable[[Protocol], bool] | None = None

    def output_dir(self, protocol: Protocol) -> Path:
        return self.output(protocol) if self.output is not None else protocol.run_dir / self.name

    def load(self) -> Callable[[Any, StageContext], str | None]:
        if callable(self.function):
            return self.function
        module, _, name = self.function.partition(":")
        return getattr(importlib.import_module(module), name)


def _per_experiment(*sections: str) -> Callable[[Protocol], dict[str, Any]]:
    def pick(protocol: Protocol) -> dict[str, Any]:
        return {
            name: {section: getattr(experiment, section) for section in sections}
            for name, experiment in protocol.experiments.items()
        }

    return pick


STAGES: tuple[Stage, ...] = (
    Stage("schedule", "study.schedule:run", lambda p: {name: exp.schedule for name, exp in p.experiments.items()}),
    Stage("participants", "study.participants:run", _per_experiment("participants", "ingest"), needs=("schedule",)),
    Stage("dataset", "study.dataset:run", _per_experiment("window_sizes"), needs=("schedule", "participants")),
    Stage("train", "study.models:run", lambda p: p.models, needs=("dataset",)),
    Stage("robot", "study.robot:run", lambda p: p.robot, needs=("train",)),
    Stage("survey", "study.survey:run", lambda p: p.survey, needs=("robot",), volatile=lambda p: p.survey.source == "web"),
    Stage("analysis", "study.analysis:run", lambda p: p.analysis, needs=("survey", "train")),
    Stage(
        "report",
        "study.report:run",
        lambda p: {"report": p.report, "protocol": p},
        needs=("schedule", "participants", "dataset", "train", "robot", "survey", "analysis"),
        output=lambda p: p.report_dir,
    ),
)
"""The pipeline, in order."""

STAGE_ORDER = tuple(stage.name for stage in STAGES)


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


# ---------------------------------------------------------------- hashing

def hash_file(path: Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's content."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def _jsonable(value: Any) -> Any:
    """A JSON-able view of a protocol slice in which every named file carries its content hash."""
    if isinstance(value, BaseModel):
        fields = {
            name: _jsonable(getattr(value, name))
            for name, info in type(value).model_fields.items()
            if (info.json_schema_extra or {}).get("hashed", True)
        }
        return {"__model__": type(value).__name__, **fields}
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        if value.is_file():
            return {"path": str(value), "sha256": hash_file(value)}
        if value.is_dir():
            files = sorted(p for p in value.rglob("*") if p.is_file())
            return {"path": str(value), "files": {str(p.relative_to(value)): hash_file(p) for p in files}}
        return {"path": str(value)}
    return value


def hash_config(config: Any) -> str:
    """SHA-256 of a stage's protocol slice, including the content of the files it names."""
    text = json.dumps(_jsonable(config), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _hash_outputs(folder: Path) -> dict[str, dict[str, Any]]:
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    return {str(p.relative_to(folder)): {"sha256": hash_file(p), "bytes": p.stat().st_size} for p in files}


def _digest(outputs: Mapping[str, Mapping[str, Any]]) -> str:
    text = json.dumps({k: v["sha256"] for k, v in outputs.items()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of a completed stage folder, or None if there is none."""
    try:
        return json.loads((folder / MANIFEST).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _outputs_intact(folder: Path, manifest: Mapping[str, Any]) -> bool:
    for rel, info in manifest.get("outputs", {}).items():
        path = folder / rel
        if not path.is_file() or path.stat().st_size != info["bytes"]:
            return False
    return True


# ---------------------------------------------------------------- running

def select_stages(
    until: str | None = None, only: str | None = None, stages: Sequence[Stage] = STAGES
) -> list[Stage]:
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
        Run these stages even if their manifest matches. Downstream stages
        rerun only if the forced stage's outputs changed (outputs are
        compared by content, as DVC does).
    progress : Progress, optional
        Where bars go (default: a quiet progress that only logs).
    stages : sequence of Stage
        The pipeline (default: :data:`STAGES`); tests pass their own.

    Returns
    -------
    list of StageReport
        One per stage run or skipped, in order.
    """
    force = set(force)
    names = {s.name for s in stages}
    for name in force:
        if name not in names:
            raise StudyError(f"--force {name}: no such stage (stages: {', '.join(s.name for s in stages)})")
    selected = select_stages(until, only, stages)
    by_name = {s.name: s for s in stages}
    progress = progress or Progress(quiet=True)
    run_dir = protocol.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    reports: list[StageReport] = []
    with _lock(run_dir), progress:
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


def _run_stage(
    protocol: Protocol, stage: Stage, inputs: dict[str, Path], forced: bool, progress: Progress
) -> StageReport:
    output = stage.output_dir(protocol)
    config = stage.config(protocol)
    seed = derive_seed(protocol.seed, stage.name)
    expected = {
        "stage": stage.name,
        "version": __version__,
        "seed": seed,
        "config_hash": hash_config(config),
        "inputs": {name: read_manifest(folder)["output_hash"] for name, folder in inputs.items()},
    }
    previous = read_manifest(output)
    volatile = stage.volatile is not None and stage.volatile(protocol)
    if (
        not forced
        and not volatile
        and previous is not None
        and all(previous.get(k) == v for k, v in expected.items())
        and _outputs_intact(output, previous)
    ):
        log.info("%s: up to date, skipped", stage.name)
        return StageReport(stage.name, "skipped", 0.0, output, len(previous["outputs"]), previous.get("summary", ""))

    function = stage.load()
    output.parent.mkdir(parents=True, exist_ok=True)
    partial = output.parent / f".{output.name}.partial"
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir()
    started = _dt.datetime.now(_dt.timezone.utc)
    clock = time.perf_counter()
    ctx = StageContext(stage.name, seed, dict(inputs), partial, progress, protocol.name)
    log.info("%s: running", stage.name)
    try:
        summary = function(config, ctx) or ""
    except BaseException:
        # A failed stage leaves nothing that looks complete, and no debris.
        shutil.rmtree(partial, ignore_errors=True)
        raise
    seconds = time.perf_counter() - clock
    outputs = _hash_outputs(partial)
    manifest = {
        **expected,
        "started": started.isoformat(timespec="seconds"),
        "ended": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "seconds": round(seconds, 3),
        "summary": summary,
        "outputs": outputs,
        "output_hash": _digest(outputs),
    }
    (partial / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    replace_dir(partial, output)
    return StageReport(stage.name, "ran", seconds, output, len(outputs), summary)


class _lock:
    """An exclusive lock on a run folder, so two runs never write one stage at once."""

    def __init__(self, run_dir: Path) -> None:
        self.path = run_dir / ".lock"

    def __enter__(self) -> "_lock":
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

