"""The chunks and jobs of an executor on the local cores: :class:`LocalExecutor`.

Worker processes of ``concurrent.futures``, each with one BLAS thread and watching its parent;
a pool whose process died is restarted and the unfinished chunks or jobs submitted again.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from .._errors import ParameterError, QuietloopError, invalid
from .._lib import positive_int
from ..simulation import start_method
from ._executors import Executor, Outcome, Task, chunk_failed, job_failed, map_order
from ._point import PointFunction, run_chunk
from ._spec import PointOptions

__all__ = ["LocalExecutor"]


def _succeeded(fut: Future) -> bool:
    """Whether a future finished with a result (not cancelled, no exception)."""
    return fut.done() and not fut.cancelled() and fut.exception() is None


def _init_worker(parent: int) -> None:
    """In a worker process: one BLAS thread (the processes share the cores), and exit when
    the parent is gone (e.g. killed with SIGKILL) instead of lingering as an orphan."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - optional
        pass
    else:
        threadpool_limits(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(3)

    threading.Thread(target=watch, name="quietloop-parent-watch", daemon=True).start()


class LocalExecutor(Executor):
    """Worker processes on this machine (``concurrent.futures``).

    Parameters
    ----------
    workers : int, optional
        Number of processes (default: ``os.cpu_count()``).
    context : str, optional
        Multiprocessing start method.  Default: as the batch's workers
        (:func:`quietloop.simulation._batch.start_method`), ``"fork"`` on Linux while this
        process runs no other thread (the library is then imported in the workers already),
        else ``"spawn"``; ``"spawn"`` and ``"forkserver"`` are safe with threads.
    retries : int, optional
        How many times a pool whose process died is restarted (its
        unfinished chunks resubmitted) before giving up.
    """

    def __init__(self, workers: int | None = None, context: str | None = None, retries: int = 2):
        self.workers = positive_int("workers", (os.cpu_count() or 1) if workers is None else workers,
                                     "give the number of worker processes, e.g. --workers 2")
        if context is not None and context not in multiprocessing.get_all_start_methods():
            raise ParameterError(invalid("context", context, "is not a start method here",
                                         f"use one of {multiprocessing.get_all_start_methods()}"))
        self.context = context
        self.retries = int(retries)
        self._pool: ProcessPoolExecutor | None = None

    def _method(self) -> str:
        return self.context or start_method()

    @property
    def description(self) -> str:  # type: ignore[override]
        return f"local ({self.workers} {self._method()} processes)"

    def start(self) -> None:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers,
                                             mp_context=multiprocessing.get_context(self._method()),
                                             initializer=_init_worker, initargs=(os.getpid(),))

    def run(self, function: PointFunction, scenario: str, tasks: Iterable[Task],
            options: PointOptions) -> Iterator[Outcome]:
        """Run every task; yield each as it completes (see :meth:`Executor.run`).

        Parameters
        ----------
        function : callable
            The point function, ``(scenario dict, point, options) -> row``.
        scenario : str
            The campaign's scenario as JSON (sent to every worker once).
        tasks : iterable of Task
            The chunks to run.
        options : PointOptions
            Late window, save stride, trajectories.
        """
        self.start()
        source = iter(tasks)
        retry: deque[Task] = deque()
        pending: dict[Future, Task] = {}
        window = 2 * self.workers
        restarts = 0

        def fill() -> None:
            while len(pending) < window:
                task = retry.popleft() if retry else next(source, None)
                if task is None:
                    return
                pending[self._submit(run_chunk, function, scenario, task[1], options)] = task

        try:
            fill()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                broken: list[Task] = []
                for fut in done:
                    task = pending.pop(fut)
                    try:
                        out = fut.result()
                    except BrokenProcessPool:
                        broken.append(task)
                        continue
                    except QuietloopError:
                        raise
                    except Exception as exc:
                        raise chunk_failed(task[0], "in a local worker process", exc) from exc
                    yield task[0], out
                if broken:
                    restarts += 1
                    if restarts > self.retries:
                        raise QuietloopError(
                            f"a local worker process died {restarts} times (last while computing "
                            f"chunk {broken[0][0].id}). Fix: look for the cause (memory: try fewer "
                            "--workers or a larger save_every); the chunks already stored are "
                            "kept, rerun the same command to resume.")
                    retry.extend(sorted([*broken, *pending.values()], key=lambda t: t[0].id))
                    pending.clear()
                    self._shutdown(wait=False)
                    self.start()
                fill()
        finally:
            for fut in pending:
                fut.cancel()

    def map(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
            order: Sequence[int] | None = None, labels: Sequence[str] | None = None
            ) -> Iterator[Any]:
        """Run ``function(*job)`` for every job on the pool, submitted in ``order``; yield the
        results in job order (see :meth:`Executor.map`).

        A pool whose process died is restarted (up to ``retries`` times) and the jobs not
        finished are submitted again.

        Parameters
        ----------
        function : callable
            A module-level function.
        jobs : sequence of tuple
            The arguments of each call (picklable).
        order : sequence of int, optional
            The order to submit the jobs in (default: as given).
        labels : sequence of str, optional
            A short description of each job, for the error of a job that fails.

        Returns
        -------
        iterator
            The results, in job order.
        """
        sequence = map_order(len(jobs), order)
        self.start()
        return self._mapped(function, jobs, sequence, labels)

    def _mapped(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
                sequence: list[int], labels: Sequence[str] | None) -> Iterator[Any]:
        futs: dict[int, Future] = {}

        def submit(indices: Iterable[int]) -> None:
            for j in indices:
                futs[j] = self._submit(function, *jobs[j])

        restarts = 0
        try:
            submit(sequence)
            i = 0
            while i < len(jobs):
                try:
                    out = futs[i].result()
                except BrokenProcessPool as exc:
                    restarts += 1
                    if restarts > self.retries:
                        raise QuietloopError(
                            f"a local worker process died {restarts} times (last while job "
                            f"{i + 1} of {len(jobs)} ran). Fix: look for the cause (memory: try "
                            "fewer workers) and rerun.") from exc
                    self._shutdown(wait=False)
                    self.start()
                    submit([j for j in sequence if j >= i and not _succeeded(futs[j])])
                    continue
                except QuietloopError:
                    raise
                except Exception as exc:
                    raise job_failed(function, i, len(jobs), labels,
                                      "in a local worker process", exc) from exc
                yield out
                i += 1
        finally:
            for fut in futs.values():
                fut.cancel()

    def _submit(self, *args: Any) -> Future:
        self.start()
        pool = self._pool
        if pool is None:  # pragma: no cover - start() always sets it
            raise QuietloopError("the local process pool could not be started")
        return pool.submit(*args)

    def _shutdown(self, wait: bool) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        self._shutdown(wait=True)
