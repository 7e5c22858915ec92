"""Run independent jobs with joblib, showing each job's epochs on one progress bar.

Workers cannot draw on the parent's bar, so they put ``(label, epoch,
accuracy, best)`` messages on a multiprocessing queue that a thread of the
parent reads; the bar also advances as each job's result comes back.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import closing
from typing import Any

log = logging.getLogger("study")


def worker_count(n_jobs: int) -> int:
    """Workers joblib would start for ``n_jobs`` (-1: one per CPU)."""
    # joblib is imported where jobs run: importing it sets KMP_INIT_AT_FORK, and importing a
    # study module must leave the environment as it found it.
    from joblib import effective_n_jobs

    return max(1, int(effective_n_jobs(n_jobs)))


THREADS_PER_RUN = 1
"""torch threads inside every training run, whatever ``n_jobs`` and the machine's CPU count.

The number of threads changes a trained network's weights (the order of
floating-point sums inside an operation depends on how it is split: after two
epochs of a screen LSTM by about 1e-6, of a Transformer by about 1e-3), so a
thread count that followed ``n_jobs`` or the CPUs would make results depend on
them. One thread is also the fastest: a batch of 20 small windows
parallelises poorly inside one operation, and busy processes each running
several threads on the same cores slow down many times over (spinning OpenMP
threads). Cores are used by running ``n_jobs`` runs side by side instead.
"""


def _indexed(index: int, function: Callable[..., Any], args: tuple, relay: Any) -> tuple[int, Any]:
    return index, function(*args, relay=relay)


def _describe(message: tuple, monitored: str) -> str:
    label, epoch, accuracy, best = message
    if accuracy is None:
        return f"{label}: epoch {epoch}"
    return f"{label}: epoch {epoch}, {monitored} {100 * accuracy:.1f}% (best {100 * best:.1f}%)"


def _log_done(progress: Any, description: str, done: int, total: int) -> None:
    # Without bars (--quiet) a long stage would be silent for an hour: log every tenth of the way.
    if getattr(progress, "quiet", False) and (done == total or done % max(1, total // 10) == 0):
        log.info("%s: %d of %d done", description, done, total)


def run_jobs(
    jobs: Sequence[tuple[Callable[..., Any], tuple]],
    *,
    n_jobs: int,
    progress: Any,
    description: str,
    monitored: str = "val",
    costs: Sequence[float] | None = None,
    on_result: Callable[[int, Any], None] | None = None,
    on_message: Callable[[tuple], None] | None = None,
) -> list[Any]:
    """Run ``function(*args, relay=...)`` for each job and return the results in job order.

    Parameters
    ----------
    jobs : sequence of (callable, args)
        Picklable module-level functions taking a ``relay`` keyword.
    n_jobs : int
        joblib workers (1: in this process).
    progress : study.progress.Progress
    description : str
        Title of the bar.
    monitored : str
        What the accuracy in the epoch messages is measured on.
    costs : sequence of float, optional
        A rough cost of each job: the costliest start first (ties in job
        order), so that the last to finish are the short ones and no worker
        is left with a long job at the end. Default: in job order.
    on_result : callable, optional
        Called with ``(index, result)`` in this process as each job finishes
        (the job cache keeps it there and then).
    on_message : callable, optional
        Also gets every epoch message (which jobs are running).
    """
    results: list[Any] = [None] * len(jobs)
    if not jobs:
        return results
    order = range(len(jobs)) if costs is None else sorted(range(len(jobs)), key=lambda i: -costs[i])
    indexed = [(i, *jobs[i]) for i in order]
    workers = min(worker_count(n_jobs), len(jobs))
    with progress.task(description, total=len(jobs)) as bar:

        def show(message: tuple) -> None:
            if on_message is not None:
                on_message(message)
            bar.update(description=f"{description} - {_describe(message, monitored)}")

        finished = _in_process(indexed, show) if workers == 1 else _in_workers(indexed, show, workers)
        with closing(finished):
            for done, (index, result) in enumerate(finished, start=1):
                results[index] = result
                if on_result is not None:
                    on_result(index, result)
                bar.advance()
                _log_done(progress, description, done, len(jobs))
        bar.update(description=description)
    return results


IndexedJob = tuple[int, Callable[..., Any], tuple]


def _in_process(jobs: Sequence[IndexedJob], show: Callable[[tuple], None]) -> Iterator[tuple[int, Any]]:
    """Each job's ``(index, result)``, run here one after the other; epoch messages go straight to ``show``."""
    for index, function, args in jobs:
        yield index, function(*args, relay=show)


def _in_workers(jobs: Sequence[IndexedJob], show: Callable[[tuple], None], workers: int) -> Iterator[tuple[int, Any]]:
    """Each job's ``(index, result)`` as joblib workers finish them; their epoch messages come over a queue."""
    from joblib import Parallel, delayed

    manager = multiprocessing.Manager()
    try:
        queue = manager.Queue()

        def listen() -> None:
            while (message := queue.get()) is not None:
                show(message)

        listener = threading.Thread(target=listen, daemon=True)
        listener.start()
        try:
            parallel = Parallel(n_jobs=workers, return_as="generator_unordered")
            yield from parallel(delayed(_indexed)(i, function, args, queue) for i, function, args in jobs)
        finally:
            queue.put(None)
            listener.join(timeout=5)
    finally:
        manager.shutdown()
