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
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from study import __version__
from study.errors import ProtocolError
from study.train._parallel import pool_size, run_jobs

log = logging.getLogger("study")

JOBS_DIR = ".jobs"
"""The folder of a run that holds every stage's job cache."""

STATE = "state.json"


@dataclass(frozen=True)
class Job:
    """One unit of work: ``function(spec, data, relay=...)``.

    Attributes
    ----------
    label : str
        How progress and ``study run --jobs`` name it.
    function : callable
        A module-level function (picklable).
    spec : dataclass
        Everything the job needs besides the data, by value.
    data : object
        The arrays it reads (shared by many jobs: sent to a cluster once).
    data_digest : str
        The content hash of ``data`` (:func:`data_digest`).
    cost : float
        A rough relative cost, to start the longest first.
    cores : int
        Cores the job uses (one torch thread: 1).
    """

    label: str
    function: Callable[..., Any]
    spec: Any
    data: Any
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


def data_digest(data: Any) -> str:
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


@dataclass(frozen=True)
class Timing:
    """Where and how long one job ran (wall and CPU seconds of the job itself, in its worker)."""

    wall: float
    cpu: float
    worker: str
    started: str

    def record(self) -> dict[str, Any]:
        """The timing as a manifest's job row holds it (seconds rounded to the millisecond)."""
        return {
            "wall_s": round(self.wall, 3),
            "cpu_s": round(self.cpu, 3),
            "worker": self.worker,
            "started": self.started,
        }


def timed(function: Callable[..., Any], args: tuple, relay: Any = None) -> tuple[Any, Timing]:
    """``function(*args, relay=relay)`` and its :class:`Timing` (run in the worker)."""
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    wall, cpu = time.perf_counter(), time.thread_time()
    result = function(*args, relay=relay)
    # thread_time: the job's own thread, also on a Dask worker that runs other threads beside it.
    timing = Timing(time.perf_counter() - wall, time.thread_time() - cpu, f"{platform.node()}:{os.getpid()}", started)
    return result, timing


class JobCache:
    """The results of one stage's jobs under ``<run>/.jobs/<stage>/``, by key."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder

    def path(self, key: str) -> Path:
        """The file holding the result of the job with ``key``."""
        return self.folder / f"{key}.pkl"

    def get(self, key: str) -> tuple[Any, Timing] | None:
        """The kept ``(result, timing)`` of a job, or None (none kept, or unreadable: it reruns)."""
        try:
            with open(self.path(key), "rb") as handle:
                kept = pickle.load(handle)
        except FileNotFoundError:
            return None
        except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ValueError, TypeError) as error:
            log.warning("%s: unreadable job result (%s), running the job again", self.path(key), error)
            return None
        return kept["result"], Timing(**kept["timing"])

    def put(self, key: str, label: str, result: Any, timing: Timing) -> None:
        """Keep a result: written to a temporary file and renamed, so a kill leaves it whole or absent."""
        self.folder.mkdir(parents=True, exist_ok=True)
        payload = {"label": label, "version": __version__, "timing": dataclasses.asdict(timing), "result": result}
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


def job_status(run_dir: Path, stage: str = "train", *, live: bool = True) -> list[dict[str, str]]:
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
        status = "done" if key in done else "running" if label in running else "left"
        rows.append({"label": label, "key": key[:12], "status": status})
    return rows


class JobRecorder:
    """The timings of every job a stage used (computed now or read back), for its manifest's provenance."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []
        self.engine: dict[str, Any] = {}

    def add(self, job: Job, key: str, timing: Timing, cached: bool) -> None:
        """Record one job: its label, key, timing and whether its result was read back."""
        self.rows.append({"label": job.label, "key": key[:12], "cached": cached, **timing.record()})


def run_cached(
    jobs: Sequence[Job],
    *,
    engine: Any,
    n_jobs: int,
    cache: JobCache | None,
    recorder: JobRecorder,
    progress: Any,
    description: str,
    monitored: str = "val",
    plan: dict[str, str] | None = None,
    follow: Callable[[int, Any], Sequence[Job]] | None = None,
) -> list[Any]:
    """Each job's result in job order: read back from ``cache`` where it has one, else run on ``engine``.

    Parameters
    ----------
    jobs : sequence of Job
    engine : EngineConfig
        local (joblib, ``n_jobs`` workers), dask (a scheduler's address) or slurm.
    n_jobs : int
        Local workers (-1: one per CPU).
    cache : JobCache or None
        None: nothing kept (the stage called outside a run).
    recorder : JobRecorder
        Gets every job's timing and the engine's description.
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
    planned = jobs
    jobs: list[Job] = []  # the planned jobs, then those ``follow`` made
    keys: list[str] = []
    results: list[Any] = []
    running: set[str] = set()
    lock = threading.Lock()

    def save_state() -> None:
        if cache is not None and plan is not None:
            cache.write_state(plan, sorted(running))

    def add(new: Sequence[Job]) -> list[int]:
        """Take jobs on: a kept result is used at once (and followed); the indices of the jobs left to run."""
        first = len(jobs)
        jobs.extend(new)
        keys.extend(job.key for job in new)
        results.extend([None] * len(new))
        if plan is not None:
            plan.update({keys[i]: jobs[i].label for i in range(first, len(jobs))})
        to_run = []
        for index in range(first, first + len(new)):
            kept = cache.get(keys[index]) if cache is not None else None
            if kept is None:
                to_run.append(index)
                continue
            results[index] = kept[0]
            recorder.add(jobs[index], keys[index], kept[1], cached=True)
            to_run += add(follow(index, kept[0])) if follow is not None else []
        return to_run

    missing = add(planned)
    if missing and len(missing) < len(jobs):
        log.info("%s: %d of %d results kept from an earlier run", description, len(jobs) - len(missing), len(jobs))
    if not missing:
        return results

    def on_message(message: tuple) -> None:
        with lock:
            if message[0] not in running:
                running.add(message[0])
                save_state()

    def unit(index: int) -> tuple[Callable[..., Any], tuple, float]:
        return timed, (jobs[index].function, (jobs[index].spec, jobs[index].data)), jobs[index].cost

    def on_result(position: int, value: tuple[Any, Timing]) -> list[tuple[Callable[..., Any], tuple, float]]:
        index = missing[position]
        result, timing = value
        results[index] = result
        recorder.add(jobs[index], keys[index], timing, cached=False)
        if cache is not None:
            cache.put(keys[index], jobs[index].label, result, timing)
        with lock:
            running.discard(jobs[index].label)
            save_state()
        more = add(follow(index, result)) if follow is not None else []
        missing.extend(more)
        return [unit(i) for i in more]

    save_state()
    work = [unit(i) for i in missing]
    if engine.kind == "local":
        workers = pool_size(n_jobs, len(work), growing=follow is not None)
        recorder.engine = {"kind": "local", "workers": workers, "backend": "joblib (loky)" if workers > 1 else "serial"}
        run_jobs(
            [(function, args) for function, args, _ in work],
            n_jobs=n_jobs,
            progress=progress,
            description=description,
            monitored=monitored,
            costs=[cost for _, _, cost in work],
            on_result=on_result,
            on_message=on_message,
        )
    else:
        with dask_client(engine) as client:
            recorder.engine = describe_client(client, engine)
            _run_dask(client, work, lambda position: jobs[missing[position]], engine, progress, description, on_result)
    save_state()
    return results


# ---------------------------------------------------------------- Dask


@contextmanager
def dask_client(engine: Any) -> Iterator[Any]:
    """A ``distributed.Client`` of the engine: connected to ``address``, or to a SLURM cluster started here."""
    try:
        from distributed import Client
    except ImportError:
        raise RuntimeError(
            "models.engine kind dask or slurm needs the `distributed` package: pip install 'study[cluster]'"
        ) from None
    if engine.kind == "dask":
        try:
            client = Client(engine.address, timeout="30s")
        except (OSError, TimeoutError, ValueError) as error:
            raise ProtocolError(
                f"models.engine.address: no Dask scheduler answers at {engine.address} ({error}); start one "
                "(dask scheduler) or run with --scheduler local"
            ) from None
        with client:
            yield client
        return
    with slurm_cluster(engine) as cluster, Client(cluster) as client:
        yield client


@contextmanager
def slurm_cluster(engine: Any) -> Iterator[Any]:
    """A dask-jobqueue ``SLURMCluster`` of ``engine.slurm``, scaled to its jobs, closed on exit."""
    cluster = make_slurm_cluster(engine)
    try:
        cluster.scale(jobs=engine.slurm.jobs)
        yield cluster
    finally:
        cluster.close()


def make_slurm_cluster(engine: Any, **extra: Any) -> Any:
    """The ``SLURMCluster`` (not yet scaled): one single-threaded worker per core, each declaring ``cores=1``."""
    try:
        from dask_jobqueue import SLURMCluster
    except ImportError:
        raise RuntimeError("models.engine kind slurm needs `dask-jobqueue`: pip install 'study[cluster]'") from None
    from dask.utils import parse_bytes

    slurm = engine.slurm
    per_worker = parse_bytes(slurm.memory) // slurm.cores
    options: dict[str, Any] = {
        "cores": slurm.cores,
        "processes": slurm.cores,
        "memory": slurm.memory,
        "walltime": slurm.walltime,
        "job_script_prologue": list(slurm.job_script_prologue),
        # One torch thread per job: a worker process per core, each running one job at a time,
        # declaring its core and its share of the SLURM job's memory for the jobs to claim.
        "worker_extra_args": ["--resources", f"cores=1,memory={per_worker}"],
    }
    if slurm.queue:
        options["queue"] = slurm.queue
    if slurm.account:
        options["account"] = slurm.account
    return SLURMCluster(**options, **extra)


def describe_client(client: Any, engine: Any) -> dict[str, Any]:
    """The engine and its workers as the manifest records them."""
    info = client.scheduler_info()
    workers = info.get("workers", {})
    return {
        "kind": engine.kind,
        "scheduler": info.get("address"),
        "workers": len(workers),
        "threads": sum(int(w.get("nthreads", 0)) for w in workers.values()),
        "hosts": sorted({str(w.get("host", "")) for w in workers.values()}),
    }


def _run_dask(
    client: Any,
    work: Sequence[tuple[Callable[..., Any], tuple, float]],
    job: Callable[[int], Job],
    engine: Any,
    progress: Any,
    description: str,
    on_result: Callable[[int, Any], Sequence[tuple[Callable[..., Any], tuple, float]]],
) -> None:
    """Submit every job (the costliest with the highest priority), keeping each result as it comes back.

    The jobs a result makes possible (``on_result`` returns them) are
    submitted at once, ahead of every job still waiting.
    """
    from dask.utils import parse_bytes
    from distributed import as_completed

    workers = list(client.scheduler_info().get("workers", {}).values())
    # Only resources every worker declares: a task asking for one no worker has would wait forever.
    declared = set.intersection(*(set(w.get("resources") or {}) for w in workers)) if workers else set()
    if any(int(w.get("nthreads", 1)) > 1 for w in workers):
        # torch's thread count belongs to the process: jobs side by side in one process can change it
        # for each other, and with it the last bits of the weights.
        log.warning("Dask workers with several threads: start them with --nthreads 1 for reproducible networks")
    memory = parse_bytes(engine.job_memory)
    shared: dict[int, Any] = {}
    futures: dict[Any, int] = {}
    submitted = 0

    def submit(units: Sequence[tuple[Callable[..., Any], tuple, float]]) -> list[Any]:
        """Submit jobs above every earlier one in priority (Dask runs the highest first), the costliest first."""
        nonlocal submitted
        order = sorted(range(len(units)), key=lambda i: -units[i][2])
        new = []
        for rank, offset in enumerate(order):
            function, (inner, (spec, data)), _ = units[offset]
            position = submitted + offset
            wanted = {"cores": job(position).cores, "memory": memory}
            if id(data) not in shared:
                # Each dataset goes to the cluster once, not once per job.
                shared[id(data)] = client.scatter(data, broadcast=False, hash=False)
            future = client.submit(
                function,
                inner,
                (spec, shared[id(data)]),
                pure=False,
                priority=submitted + len(units) - rank,
                resources={name: amount for name, amount in wanted.items() if name in declared} or None,
                key=f"study-{position}-{job(position).label.replace(' ', '-')}",
            )
            futures[future] = position
            new.append(future)
        submitted += len(units)
        return new

    pending = as_completed(submit(work))
    log.info("%s: %d jobs on %s (%s each)", description, len(work), client.scheduler_info().get("address"), memory)
    with progress.task(description, total=len(work)) as bar:
        for future in pending:
            position = futures[future]
            more = on_result(position, future.result())
            if more:
                # Ahead of every job still waiting: they were made possible by the ones that ran.
                for extra in submit(more):
                    pending.add(extra)
                bar.update(total=submitted)
            bar.advance()
            bar.update(description=f"{description} - {job(position).label} done")
        bar.update(description=description)
