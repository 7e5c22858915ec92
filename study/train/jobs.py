"""The train stage's jobs as cached units, run on this machine (joblib) or on a Dask cluster (a scheduler, SLURM).

Every job (a network on a fold, the baselines of a fold, a retrained
predictor) is named by a key: the SHA-256 of its function, its spec (situations,
seeds, settings), the content of its dataset and the package version. Its result
is kept in ``<run>/.jobs/<stage>/<key>.pkl`` the moment it comes back, written
atomically (a temporary file renamed), so a rerun after a crash or a kill runs
only the jobs without a result, and a protocol change reruns only the jobs whose
key changed (a new ``patience`` changes the networks' settings, not the
baselines'). The stage's outputs are assembled from the results in job order,
so they are the same bytes whether a result was computed now or read back.

The cache is kept out of the stage folder (which holds exactly its declared
files) and is cleaned (:meth:`JobCache.prune`) when the stage completes: the
results of jobs the stage did not ask for this time are removed, those it
used stay for the next protocol change. ``study run --force train`` empties it
first (a forced stage recomputes everything). Removing ``<run>/.jobs`` is
always safe: it costs only the time to recompute.

``state.json`` beside the results lists the planned jobs and those running,
for ``study run PROTOCOL --jobs``.

:func:`run_cached` takes the jobs on (a :class:`CachedRun`): a job with a kept
result is done at once; the others go, as :class:`WorkItem`, to an
:class:`Engine`: :class:`LocalEngine` here, or
:class:`~study.train.cluster.DaskEngine`. Each result comes back with its
:class:`Timing` (a :class:`Timed`) and is kept the moment it does.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import logging
import os
import pickle
import platform
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Generic, Literal, Protocol, TypeVar, cast

import numpy as np

from study import __version__
from study.train._parallel import EpochMessage, Relay, Task, pool_size, run_jobs

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

    from study.progress import Progress

log = logging.getLogger("study")

R = TypeVar("R")
R_co = TypeVar("R_co", covariant=True)

JOBS_DIR = ".jobs"
"""The folder of a run where stages that fan out keep each job's result, a folder per stage."""

STATE = "state.json"
"""The file beside a stage's kept results that lists its planned and running jobs."""


@dataclass(frozen=True)
class Timing:
    """Where and how long one job ran (wall and CPU seconds of the job itself, in its worker)."""

    wall: float
    cpu: float
    worker: str
    started: str

    def record(self) -> dict[str, float | str]:
        """The timing as a manifest's job row holds it (seconds rounded to the millisecond)."""
        return {
            "wall_s": round(self.wall, 3),
            "cpu_s": round(self.cpu, 3),
            "worker": self.worker,
            "started": self.started,
        }


@dataclass(frozen=True)
class Timed(Generic[R_co]):
    """A job's result with its :class:`Timing`: what a worker sends back and what the cache keeps."""

    result: R_co
    timing: Timing


def timed(function: Callable[..., R], args: tuple[object, ...], relay: Relay = None) -> Timed[R]:
    """``function(*args, relay=relay)`` with its :class:`Timing` (run in the worker)."""
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    wall, cpu = time.perf_counter(), time.thread_time()
    result = function(*args, relay=relay)
    # thread_time: the job's own thread, also on a Dask worker that runs other threads beside it.
    timing = Timing(time.perf_counter() - wall, time.thread_time() - cpu, f"{platform.node()}:{os.getpid()}", started)
    return Timed(result, timing)


@dataclass(frozen=True)
class Job(Generic[R]):
    """One unit of work: ``function(spec, data, relay=...)``.

    Attributes
    ----------
    label : str
        How progress and ``study run --jobs`` name it.
    function : callable
        A module-level function (picklable).
    spec : dataclass
        Everything the job needs besides the data, by value.
    data : dataclass
        The arrays it reads (shared by many jobs: sent to a cluster once).
    data_digest : str
        The content hash of ``data`` (:func:`data_digest`).
    cost : float
        A rough relative cost, to start the longest first.
    cores : int
        Cores the job uses (one torch thread: 1).
    """

    label: str
    function: Callable[..., R]
    spec: DataclassInstance
    data: DataclassInstance
    data_digest: str
    cost: float = 0.0
    cores: int = 1

    @property
    def key(self) -> str:
        """The SHA-256 of what determines the result: function, spec, data content, package version."""
        text = json.dumps(
            {
                "function": f"{self.function.__module__}:{self.function.__qualname__}",
                "spec": dataclasses.asdict(self.spec),
                "data": self.data_digest,
                "version": __version__,
            },
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(text.encode()).hexdigest()

    def task(self, data: object = None) -> Task[Timed[R]]:
        """What a worker runs: the job's function on its spec and data (or ``data``, sent ahead), timed."""
        return Task(timed, (self.function, (self.spec, self.data if data is None else data)), self.cost)


def data_digest(data: DataclassInstance) -> str:
    """SHA-256 of a dataclass of arrays and names (a :class:`~study.train.crossval.RunData`), by content."""
    digest = hashlib.sha256()
    for field in dataclasses.fields(data):
        value = getattr(data, field.name)
        digest.update(field.name.encode())
        if isinstance(value, np.ndarray):
            array = np.ascontiguousarray(value)
            digest.update(f"{array.dtype.str}{array.shape}".encode())
            digest.update(array.data)
        else:
            digest.update(repr(value).encode())
    return digest.hexdigest()


class JobCache:
    """The results of one stage's jobs under ``<run>/.jobs/<stage>/``, by key."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, key: str) -> Path:
        """The file holding the result of the job with ``key``."""
        return self.folder / f"{key}.pkl"

    def get(self, key: str) -> Timed[object] | None:
        """The kept result of a job with its timing, or None (none kept, or unreadable: it reruns)."""
        try:
            with open(self.path(key), "rb") as handle:
                kept = pickle.load(handle)
        except FileNotFoundError:
            return None
        except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ValueError, TypeError) as error:
            log.warning("%s: unreadable job result (%s), running the job again", self.path(key), error)
            return None
        return Timed(kept["result"], Timing(**kept["timing"]))

    def put(self, key: str, label: str, outcome: Timed[object]) -> None:
        """Keep a result: written to a temporary file and renamed, so a kill leaves it whole or absent."""
        self.folder.mkdir(parents=True, exist_ok=True)
        payload = {
            "label": label,
            "version": __version__,
            "timing": dataclasses.asdict(outcome.timing),
            "result": outcome.result,
        }
        handle, temporary = tempfile.mkstemp(dir=self.folder, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(handle, "wb") as out:
                pickle.dump(payload, out, protocol=pickle.HIGHEST_PROTOCOL)
                out.flush()
                os.fsync(out.fileno())
            os.replace(temporary, self.path(key))
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise

    def keys(self) -> set[str]:
        """Keys of every kept result."""
        if not self.folder.is_dir():
            return set()
        return {p.stem for p in self.folder.glob("*.pkl")}

    def prune(self, keep: set[str]) -> int:
        """Remove the results not in ``keep`` and leftover temporary files; how many results went."""
        removed = 0
        for key in self.keys() - keep:
            self.path(key).unlink(missing_ok=True)
            removed += 1
        if self.folder.is_dir():
            for leftover in self.folder.glob(".*.tmp"):
                leftover.unlink(missing_ok=True)
        return removed

    def write_state(self, jobs: Mapping[str, str], running: Sequence[str]) -> None:
        """``state.json``: every planned job (key: label) and the labels running now (atomically)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps(
            {
                "updated": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                "jobs": dict(jobs),
                "running": sorted(running),
            },
            indent=1,
        )
        temporary = self.folder / f".{STATE}.{os.getpid()}.tmp"
        temporary.write_text(text + "\n")
        temporary.replace(self.folder / STATE)


def cache_folder(run_dir: Path, stage: str) -> Path:
    """Where stage ``stage`` of the run in ``run_dir`` keeps its job results."""
    return run_dir / JOBS_DIR / stage


JobState = Literal["done", "running", "left"]
JOB_STATES: tuple[JobState, ...] = ("done", "running", "left")


@dataclass(frozen=True)
class JobStatus:
    """One planned job of a stage's last run, as ``study run --jobs`` lists it."""

    label: str
    key: str
    """The job's key, its first 12 hex digits (enough to find its file in the cache)."""
    status: JobState


def job_status(run_dir: Path, stage: str = "train", *, live: bool = True) -> list[JobStatus]:
    """Every job of the stage's last planned run: label, key and ``done``, ``running`` or ``left``.

    Parameters
    ----------
    live : bool
        Whether a run is going on now (its lock is held): otherwise nothing is running.
    """
    cache = JobCache(cache_folder(run_dir, stage))
    try:
        state = json.loads((cache.folder / STATE).read_text())
    except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
        return []
    done = cache.keys()
    running = set(state.get("running", [])) if live else set()
    rows = []
    for key, label in state.get("jobs", {}).items():
        status: JobState = "done" if key in done else "running" if label in running else "left"
        rows.append(JobStatus(label, key[:12], status))
    return rows


@dataclass(frozen=True)
class JobRecord:
    """One job a stage used, computed now or read back: its row of the manifest's ``jobs``."""

    label: str
    key: str
    cached: bool
    """Whether its result was read back from the cache."""
    timing: Timing

    def row(self) -> dict[str, object]:
        """The manifest's row: label, the key's first 12 digits, whether it was kept, and the timing."""
        return {"label": self.label, "key": self.key[:12], "cached": self.cached, **self.timing.record()}


class JobRecorder:
    """The timings of every job a stage used (computed now or read back), for its manifest's provenance."""

    def __init__(self) -> None:
        self.records: list[JobRecord] = []
        self.engine: dict[str, object] = {}
        """The engine as the manifest records it (set once jobs have run)."""

    def add(self, label: str, key: str, timing: Timing, cached: bool) -> None:
        """Record one job: its label, key, timing and whether its result was read back."""
        self.records.append(JobRecord(label, key, cached, timing))


@dataclass(frozen=True)
class WorkItem(Generic[R]):
    """A job left to run: its place among the jobs of a :func:`run_cached` call, and its key."""

    index: int
    """Where its result goes among the call's results."""
    job: Job[R]
    key: str
    """The job's key (:attr:`Job.key`, computed once)."""


class Engine(Protocol):
    """Where the jobs left to run go: worker processes on this machine, or a Dask cluster."""

    def run(self, work: Sequence[WorkItem[R]], run: CachedRun[R]) -> dict[str, object]:
        """Run ``work``; the engine as the manifest records it.

        Each result goes to ``run.finished`` as it comes back; the jobs that
        returns run in the same pool, ahead of those still waiting.
        """
        ...


@dataclass(frozen=True)
class LocalEngine:
    """joblib's worker processes on this machine (:func:`~study.train._parallel.run_jobs`), or this process."""

    n_jobs: int
    """Worker processes (-1: one per CPU)."""
    progress: Progress
    description: str
    """The bar's title."""
    monitored: str
    """What early stopping watches, as the bar names it."""

    def run(self, work: Sequence[WorkItem[R]], run: CachedRun[R]) -> dict[str, object]:
        """Run ``work`` in a pool of ``n_jobs`` workers; the engine as the manifest records it."""
        workers = pool_size(self.n_jobs, len(work), growing=run.growing)
        items = list(work)  # by the pool's task numbers: these, then the ones finished jobs add

        def on_result(position: int, outcome: Timed[R]) -> list[Task[Timed[R]]]:
            more = run.finished(items[position], outcome)
            items.extend(more)
            return [item.job.task() for item in more]

        run_jobs(
            [item.job.task() for item in items],
            n_jobs=self.n_jobs,
            progress=self.progress,
            description=self.description,
            monitored=self.monitored,
            on_result=on_result,
            on_message=run.started,
        )
        return {"kind": "local", "workers": workers, "backend": "joblib (loky)" if workers > 1 else "serial"}


class CachedRun(Generic[R]):
    """The jobs of one :func:`run_cached` call: taken on in order, read back or run, kept as they come in.

    ``running`` (the labels that sent an epoch message and have not finished)
    is written to ``state.json`` with the plan; the engine's message thread
    and its result loop both change it, hence the lock.
    """

    def __init__(
        self,
        cache: JobCache | None,
        recorder: JobRecorder,
        plan: dict[str, str] | None,
        follow: Callable[[int, R], Sequence[Job[R]]] | None,
    ) -> None:
        self.cache = cache
        self.recorder = recorder
        self.plan = plan
        self.follow = follow
        self.jobs: list[Job[R]] = []
        self.results: dict[int, R] = {}
        self.running: set[str] = set()
        self.lock = threading.Lock()

    @property
    def growing(self) -> bool:
        """Whether finished jobs may add jobs (``follow``)."""
        return self.follow is not None

    def take(self, jobs: Sequence[Job[R]]) -> list[WorkItem[R]]:
        """Take jobs on: a kept result is used at once (and followed); the jobs left to run."""
        items = [WorkItem(len(self.jobs) + offset, job, job.key) for offset, job in enumerate(jobs)]
        self.jobs.extend(jobs)
        if self.plan is not None:
            self.plan.update({item.key: item.job.label for item in items})
        left: list[WorkItem[R]] = []
        for item in items:
            # The key names the function and the spec: a kept result is what this job returns.
            kept = cast("Timed[R] | None", self.cache.get(item.key) if self.cache is not None else None)
            if kept is None:
                left.append(item)
                continue
            self.results[item.index] = kept.result
            self.recorder.add(item.job.label, item.key, kept.timing, cached=True)
            left += self._followed(item, kept.result)
        return left

    def finished(self, item: WorkItem[R], outcome: Timed[R]) -> list[WorkItem[R]]:
        """A job's new result: kept, recorded and followed; the jobs it made possible that are left to run."""
        self.results[item.index] = outcome.result
        self.recorder.add(item.job.label, item.key, outcome.timing, cached=False)
        if self.cache is not None:
            self.cache.put(item.key, item.job.label, outcome)
        with self.lock:
            self.running.discard(item.job.label)
            self.save_state()
        return self._followed(item, outcome.result)

    def started(self, message: EpochMessage) -> None:
        """An epoch message: its job is running."""
        with self.lock:
            if message.label not in self.running:
                self.running.add(message.label)
                self.save_state()

    def save_state(self) -> None:
        """``state.json``: the plan so far and the jobs running (only in a run folder, with a plan)."""
        if self.cache is not None and self.plan is not None:
            self.cache.write_state(self.plan, sorted(self.running))

    def ordered(self) -> list[R]:
        """Every result, in the order the jobs were taken on."""
        return [self.results[index] for index in range(len(self.jobs))]

    def _followed(self, item: WorkItem[R], result: R) -> list[WorkItem[R]]:
        return self.take(self.follow(item.index, result)) if self.follow is not None else []


def run_cached(
    jobs: Sequence[Job[R]],
    *,
    engine: Engine,
    cache: JobCache | None,
    recorder: JobRecorder,
    description: str,
    plan: dict[str, str] | None = None,
    follow: Callable[[int, R], Sequence[Job[R]]] | None = None,
) -> list[R]:
    """Each job's result in job order: read back from ``cache`` where it has one, else run on ``engine``.

    Parameters
    ----------
    jobs : sequence of Job
    engine : Engine
        Where the jobs without a kept result run (:class:`LocalEngine`,
        :class:`~study.train.cluster.DaskEngine`).
    cache : JobCache or None
        None: nothing kept (the stage called outside a run).
    recorder : JobRecorder
        Gets every job's timing and the engine's description.
    description : str
        How the log names these jobs.
    plan : dict, optional
        Every job of the stage so far (key: label), updated with these, for ``state.json``.
    follow : callable, optional
        Called with ``(index, result)`` for every job's result, kept or new;
        returns the jobs that result made possible (the retrained predictor of
        an experiment once all its folds are in). They run in the same pool as
        soon as they are made, read back from the cache like the others.

    Returns
    -------
    list
        The results of ``jobs``, then those of the jobs ``follow`` made, in the order it made them.
    """
    run = CachedRun(cache, recorder, plan, follow)
    left = run.take(jobs)
    if left and len(left) < len(run.jobs):
        log.info("%s: %d of %d results kept from an earlier run", description, len(run.jobs) - len(left), len(run.jobs))
    if not left:
        return run.ordered()
    run.save_state()
    recorder.engine = engine.run(left, run)
    run.save_state()
    return run.ordered()
