"""Run a pool of jobs in worker processes (joblib's loky), the costliest first, showing their epochs on one bar.

Whenever a worker is free the pool starts the costliest job waiting, and a
finished job may add jobs its result made possible (a retrained predictor once
its experiment's folds are in), so both cores stay busy to the last job.
Workers cannot draw on the parent's bar, so they put ``(label, epoch,
accuracy, best)`` messages on a multiprocessing queue that a thread of the
parent reads; the bar also advances as each job's result comes back.
"""

from __future__ import annotations

import concurrent.futures
import heapq
import logging
import multiprocessing
import threading
from collections.abc import Callable, Sequence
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


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)
_allocator_set = False


def keep_freed_memory() -> bool:
    """Ask glibc's allocator to keep freed memory for the next allocation instead of handing it back to the system.

    A training step allocates and frees tensors of several MiB (a batch's
    1024-wide activations); by default glibc often serves them from fresh
    pages (``mmap``, or a heap it has just trimmed), so steps fault their pages
    in again: the paper protocol's run faulted in 48 million pages (151 s of
    system time, and a Transformer epoch about 3% slower). With allocations up
    to 32 MiB kept in the heap and the heap never trimmed below 1 GiB, a
    process keeps the few MiB it reuses (2 million faults, 29 s). It changes
    no number, only where the memory comes from. Once per process; a no-op
    (False) where the C library is not glibc.
    """
    global _allocator_set
    if _allocator_set:
        return True
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    _allocator_set = bool(mallopt(_M_MMAP_THRESHOLD, 32 * 2**20)) and bool(mallopt(_M_TRIM_THRESHOLD, 2**30))
    return _allocator_set


def pool_size(n_jobs: int, n_work: int, *, growing: bool = False) -> int:
    """Workers for ``n_work`` jobs: ``n_jobs``'s count, no more than the jobs unless finished jobs may add some."""
    return worker_count(n_jobs) if growing else min(worker_count(n_jobs), n_work)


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
    on_result: Callable[[int, Any], Sequence[tuple[Callable[..., Any], tuple, float]] | None] | None = None,
    on_message: Callable[[tuple], None] | None = None,
) -> list[Any]:
    """Run ``function(*args, relay=...)`` for each job and return the results in job order.

    Parameters
    ----------
    jobs : sequence of (callable, args)
        Picklable module-level functions taking a ``relay`` keyword.
    n_jobs : int
        Worker processes (1: in this process; -1: one per CPU).
    progress : study.progress.Progress
    description : str
        Title of the bar.
    monitored : str
        What the accuracy in the epoch messages is measured on.
    costs : sequence of float, optional
        A rough cost of each job: whenever a worker is free it starts the
        costliest job waiting (ties in job order), so that the last to finish
        are the short ones and no worker is left with a long job at the end.
        Default: in job order.
    on_result : callable, optional
        Called with ``(index, result)`` in this process as each job finishes
        (the job cache keeps it there and then). It may return more jobs,
        ``(callable, args, cost)``, that the results made possible (a
        retrained predictor once its experiment's folds are in): they join the
        same pool at once, numbered after the jobs so far, and their results
        follow in the returned list.
    on_message : callable, optional
        Also gets every epoch message (which jobs are running).

    Returns
    -------
    list
        The results of ``jobs``, then those of the jobs ``on_result`` added, in the order it added them.
    """
    work: list[tuple[Callable[..., Any], tuple]] = []
    results: list[Any] = []
    waiting: list[tuple[float, int]] = []  # a heap of (-cost, index): the costliest first, ties in job order

    def add(new: Sequence[tuple[Callable[..., Any], tuple, float]]) -> None:
        for function, args, cost in new:
            heapq.heappush(waiting, (-float(cost), len(work)))
            work.append((function, args))
            results.append(None)

    add([(function, args, 0.0 if costs is None else costs[i]) for i, (function, args) in enumerate(jobs)])
    if not work:
        return results
    workers = pool_size(n_jobs, len(work), growing=on_result is not None)
    with progress.task(description, total=len(work)) as bar:

        def show(message: tuple) -> None:
            if on_message is not None:
                on_message(message)
            bar.update(description=f"{description} - {_describe(message, monitored)}")

        done = 0
        with _Serial(show) if workers == 1 else _Workers(show, workers) as pool:
            while waiting or pool.busy:
                while waiting and pool.free:
                    index = heapq.heappop(waiting)[1]
                    pool.submit(index, *work[index])
                for index, result in pool.finished():
                    results[index] = result
                    more = on_result(index, result) if on_result is not None else None
                    if more:
                        add(more)
                        bar.update(total=len(work))
                    done += 1
                    bar.advance()
                    _log_done(progress, description, done, len(work))
        bar.update(description=description)
    return results


class _Serial:
    """Jobs run here, one at a time; epoch messages go straight to ``show``."""

    def __init__(self, show: Callable[[tuple], None]) -> None:
        self.show = show
        self.job: tuple[int, Callable[..., Any], tuple] | None = None

    def __enter__(self) -> _Serial:
        return self

    def __exit__(self, *exc: object) -> None:
        self.job = None

    @property
    def busy(self) -> bool:
        return self.job is not None

    @property
    def free(self) -> bool:
        return self.job is None

    def submit(self, index: int, function: Callable[..., Any], args: tuple) -> None:
        self.job = (index, function, args)

    def finished(self) -> list[tuple[int, Any]]:
        assert self.job is not None
        index, function, args = self.job
        self.job = None
        return [(index, function(*args, relay=self.show))]


class _Workers:
    """Jobs run by ``workers`` processes of loky (joblib's executor); their epoch messages come over a queue.

    At most ``workers`` jobs are handed out at a time, so the pool, not the
    executor's queue, decides which job starts next.
    """

    def __init__(self, show: Callable[[tuple], None], workers: int) -> None:
        self.show = show
        self.workers = workers
        self.running: dict[Any, int] = {}

    def __enter__(self) -> _Workers:
        from joblib.externals.loky import get_reusable_executor

        self.manager = multiprocessing.Manager()
        self.queue = self.manager.Queue()
        self.listener = threading.Thread(target=self._listen, daemon=True)
        self.listener.start()
        self.executor = get_reusable_executor(max_workers=self.workers)
        return self

    def _listen(self) -> None:
        while (message := self.queue.get()) is not None:
            self.show(message)

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        try:
            if kind is not None and self.running:
                # A failed job or a Ctrl-C: the others' work would be thrown away, so stop them now.
                for future in self.running:
                    future.cancel()
                self.executor.shutdown(wait=False, kill_workers=True)
            self.queue.put(None)
            self.listener.join(timeout=5)
        finally:
            self.manager.shutdown()

    @property
    def busy(self) -> bool:
        return bool(self.running)

    @property
    def free(self) -> bool:
        return len(self.running) < self.workers

    def submit(self, index: int, function: Callable[..., Any], args: tuple) -> None:
        self.running[self.executor.submit(_call, function, args, self.queue)] = index

    def finished(self) -> list[tuple[int, Any]]:
        done, _ = concurrent.futures.wait(self.running, return_when=concurrent.futures.FIRST_COMPLETED)
        return [(self.running.pop(future), future.result()) for future in sorted(done, key=self.running.get)]


def _call(function: Callable[..., Any], args: tuple, relay: Any) -> Any:
    return function(*args, relay=relay)
