"""Run independent jobs with joblib, showing each job's epochs on one progress bar.

Workers cannot draw on the parent's bar, so they put ``(label, epoch,
accuracy, best)`` messages on a multiprocessing queue that a thread of the
parent reads; the bar also advances as each job's result comes back.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from collections.abc import Callable, Sequence
from typing import Any

from joblib import Parallel, delayed, effective_n_jobs

log = logging.getLogger("study")


def worker_count(n_jobs: int) -> int:
    """Workers joblib would start for ``n_jobs`` (-1: one per CPU)."""
    return max(1, int(effective_n_jobs(n_jobs)))


def threads_per_worker(n_jobs: int) -> int:
    """torch threads per run: one.

    A batch of 20 small windows parallelises poorly inside one operation, and
    two busy processes each running several threads on the same cores slow
    down many times over (spinning OpenMP threads); cores are used by running
    ``n_jobs`` runs side by side instead.
    """
    return 1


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
    """
    results: list[Any] = [None] * len(jobs)
    if not jobs:
        return results
    workers = min(worker_count(n_jobs), len(jobs))
    with progress.task(description, total=len(jobs)) as bar:
        def show(message: tuple) -> None:
            bar.update(description=f"{description} - {_describe(message, monitored)}")

        if workers == 1:
            for index, (function, args) in enumerate(jobs):
                results[index] = function(*args, relay=show)
                bar.advance()
                _log_done(progress, description, index + 1, len(jobs))
            bar.update(description=description)
            return results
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
                for done, (index, result) in enumerate(parallel(
                    delayed(_indexed)(i, function, args, queue) for i, (function, args) in enumerate(jobs)
                ), start=1):
                    results[index] = result
                    bar.advance()
                    _log_done(progress, description, done, len(jobs))
            finally:
                queue.put(None)
                listener.join(timeout=5)
        finally:
            manager.shutdown()
        bar.update(description=description)
    return results
