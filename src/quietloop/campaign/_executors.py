"""Where the chunks run: in this process, on the local cores, or on a Dask cluster.

Every executor takes chunk tasks ``(chunk, points)`` and yields
``(chunk, {"rows": [...], "worker": ...})`` as chunks complete, in any order.
All run the same pure :func:`~quietloop.campaign._point.run_chunk`, so the
same campaign gives identical rows on each.

Every executor also maps any picklable module-level function over a list of jobs
(:meth:`Executor.map`), its results in job order whatever the schedule: the tuner's
multi-starts go through it (``quietloop tune FILE --scheduler ADDRESS``).
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any
from urllib.parse import urlsplit

from .._errors import ParameterError, QuietloopError, invalid
from .._lib import positive_int
from .._version import __version__
from ..simulation import start_method
from ._point import PointFunction, run_chunk
from ._spec import Chunk, Point, PointOptions

__all__ = ["DaskExecutor", "Executor", "LocalExecutor", "SerialExecutor"]

Task = tuple[Chunk, list[Point]]
Outcome = tuple[Chunk, dict[str, Any]]


def _failed(chunk: Chunk, where: str, exc: BaseException) -> QuietloopError:
    return QuietloopError(f"chunk {chunk.id} (points {chunk.start}..{chunk.stop - 1}) failed "
                          f"{where}: {type(exc).__name__}: {exc}. Fix: correct the cause; the "
                          "chunks already stored are kept, rerun the same command to resume.")


def _job_failed(function: Callable[..., Any], i: int, n: int, labels: Sequence[str] | None,
                where: str, exc: BaseException) -> QuietloopError:
    """The error of job ``i`` (of ``n``) of a :meth:`Executor.map`, naming the job."""
    what = f" ({labels[i]})" if labels is not None else ""
    name = getattr(function, "__qualname__", repr(function))
    return QuietloopError(f"job {i + 1} of {n}{what} of {name} failed {where}: "
                          f"{type(exc).__name__}: {exc}. Fix: correct the cause and rerun.")


def _succeeded(fut: Future) -> bool:
    """Whether a future finished with a result (not cancelled, no exception)."""
    return fut.done() and not fut.cancelled() and fut.exception() is None


def _map_order(n: int, order: Sequence[int] | None) -> list[int]:
    """The submission order of :meth:`Executor.map`: ``order``, checked, or ``0..n-1``."""
    if order is None:
        return list(range(n))
    out = [int(i) for i in order]
    if sorted(out) != list(range(n)):
        raise ParameterError(invalid("order", order, f"is not a permutation of 0..{n - 1}",
                                     "give each job index once, e.g. sorted(range(n), key=cost)"))
    return out


class Executor:
    """Base class: ``start()``, ``run(...)``, ``close()``; usable as a context manager."""

    #: short description recorded in the store's ``runs`` table
    description = "executor"

    def start(self) -> None:
        """Acquire resources (idempotent)."""

    def run(self, function: PointFunction, scenario: str, tasks: Iterable[Task],
            options: PointOptions) -> Iterator[Outcome]:  # pragma: no cover - interface
        """Run every task; yield each as it completes.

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
        raise NotImplementedError

    def map(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
            order: Sequence[int] | None = None, labels: Sequence[str] | None = None
            ) -> Iterator[Any]:  # pragma: no cover - interface
        """Run ``function(*job)`` for every job; yield the results in job order.

        The results come in the order of ``jobs`` whatever the order the jobs ran or finished
        in, so a deterministic ``function`` gives the same sequence on every executor.

        Parameters
        ----------
        function : callable
            A module-level function (it travels to the workers by reference), pure: the same
            job gives the same result wherever it runs.
        jobs : sequence of tuple
            The arguments of each call (picklable).
        order : sequence of int, optional
            The order to submit the jobs in (a permutation of their indices; e.g. the costliest
            first, so that no worker is left alone with a long job at the end).  Default: as
            given.
        labels : sequence of str, optional
            A short description of each job, for the error of a job that fails.

        Returns
        -------
        iterator
            ``function(*jobs[0])``, ``function(*jobs[1])``, ... as they come (lazily: a job
            that fails raises when its result is reached).

        Raises
        ------
        QuietloopError
            When a job fails: a :class:`QuietloopError` it raised as it is, any other exception
            wrapped in one that names the job (its index and label) and where it ran.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release resources (idempotent)."""

    def __enter__(self) -> Executor:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialExecutor(Executor):
    """Run the chunks one after the other in this process (debugging, tiny campaigns)."""

    description = "serial (this process)"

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
        for chunk, points in tasks:
            try:
                out = run_chunk(function, scenario, points, options)
            except QuietloopError:
                raise
            except Exception as exc:
                raise _failed(chunk, "in this process", exc) from exc
            yield chunk, out

    def map(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
            order: Sequence[int] | None = None, labels: Sequence[str] | None = None
            ) -> Iterator[Any]:
        """Run ``function(*job)`` for every job, one after the other in this process, in job
        order (``order`` is checked, then ignored: the results do not depend on it); see
        :meth:`Executor.map`.

        Parameters
        ----------
        function : callable
            The function.
        jobs : sequence of tuple
            The arguments of each call.
        order : sequence of int, optional
            Ignored (checked to be a permutation).
        labels : sequence of str, optional
            A short description of each job, for the error of a job that fails.

        Returns
        -------
        iterator
            The results, in job order.
        """
        _map_order(len(jobs), order)
        return self._mapped(function, jobs, labels)

    @staticmethod
    def _mapped(function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
                labels: Sequence[str] | None) -> Iterator[Any]:
        for i, job in enumerate(jobs):
            try:
                out = function(*job)
            except QuietloopError:
                raise
            except Exception as exc:
                raise _job_failed(function, i, len(jobs), labels, "in this process", exc) from exc
            yield out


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
                        raise _failed(task[0], "in a local worker process", exc) from exc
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
        sequence = _map_order(len(jobs), order)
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
                    raise _job_failed(function, i, len(jobs), labels,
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


def _worker_version() -> str:
    from .._version import __version__ as version

    return version


def _probe(address: str, timeout: float) -> None:
    """Wait up to ``timeout`` s for a TCP scheduler address to accept a connection."""
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "tls") or parts.hostname is None or parts.port is None:
        return  # other protocols: leave it to distributed
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            with socket.create_connection((parts.hostname, parts.port), timeout=max(left, 0.05)):
                return
        except OSError as exc:
            if time.monotonic() + 0.1 >= deadline:
                raise ParameterError(invalid(
                    "scheduler", address, f"did not answer within {timeout:g} s ({exc})",
                    "start a scheduler there (`dask scheduler`, then `dask worker ADDRESS` on each"
                    " machine), check the address, or leave out --scheduler to use the local "
                    "cores")) from exc
            time.sleep(0.1)


class DaskExecutor(Executor):
    """Chunks as tasks of a Dask distributed cluster.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``tcp://10.0.0.5:8786``.
    timeout : float, optional
        Seconds to wait for the scheduler to answer (default 10).
    retries : int, optional
        Reruns of a chunk whose task raised (``Client.submit(retries=...)``).
        A chunk whose *worker died* is rescheduled by the scheduler itself (up
        to ``distributed.scheduler.allowed-failures`` times, default 3).

    Notes
    -----
    The workers need the same quietloop version installed; :meth:`start`
    checks it.  Results are sent back to this process, which alone writes
    the store.
    """

    def __init__(self, address: str, timeout: float = 10.0, retries: int = 2):
        if not isinstance(address, str) or not address.strip():
            raise ParameterError(invalid("scheduler", address, "is not an address",
                                         "give e.g. tcp://127.0.0.1:8786"))
        if not (isinstance(timeout, int | float) and timeout > 0):
            raise ParameterError(invalid("timeout", timeout, "must be > 0 (seconds)",
                                         "give e.g. 10"))
        self.address = address.strip()
        self.timeout = float(timeout)
        self.retries = int(retries)
        self._client: Any = None

    @property
    def description(self) -> str:  # type: ignore[override]
        return f"dask {self.address}"

    @property
    def workers(self) -> int | None:
        """Jobs the cluster runs at once (its workers' threads), None before :meth:`start`."""
        if self._client is None:
            return None
        return max(1, sum(self._client.nthreads().values()))

    def start(self) -> None:
        if self._client is not None:
            return
        try:
            from distributed import Client
        except ImportError as exc:
            raise QuietloopError("--scheduler needs Dask: pip install 'dask[distributed]>=2024.1'."
                                 " Fix: install it, or leave out --scheduler.") from exc
        _probe(self.address, self.timeout)
        try:
            client = Client(self.address, timeout=self.timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ParameterError(invalid(
                "scheduler", self.address, f"did not answer as a Dask scheduler within "
                f"{self.timeout:g} s ({exc})", "check the address, or leave out --scheduler "
                "to use the local cores")) from exc
        try:
            versions = client.run(_worker_version)
        except Exception as exc:
            client.close()
            raise QuietloopError(f"the Dask workers at {self.address} cannot run quietloop "
                                 f"({type(exc).__name__}: {exc}). Fix: install quietloop "
                                 f"{__version__} on every worker.") from exc
        wrong = {w: v for w, v in versions.items() if v != __version__}
        if wrong:
            client.close()
            raise QuietloopError(f"Dask workers run other quietloop versions {wrong}, this is "
                                 f"{__version__}. Fix: install the same version on every worker.")
        self._client = client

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
        from distributed import as_completed

        self.start()
        client = self._client
        tag = f"{os.getpid()}-{time.time_ns()}"
        source = iter(tasks)
        window = max(32, 4 * sum(client.nthreads().values()))
        pending: dict[Any, Task] = {}
        ac = as_completed(loop=client.loop)

        def submit() -> bool:
            task = next(source, None)
            if task is None:
                return False
            fut = client.submit(run_chunk, function, scenario, task[1], options,
                                key=f"quietloop-chunk-{task[0].id}-{tag}", retries=self.retries,
                                pure=False)
            pending[fut] = task
            ac.add(fut)
            return True

        try:
            while len(pending) < window and submit():
                pass
            for fut in ac:
                task = pending.pop(fut)
                try:
                    out = fut.result()
                except QuietloopError:
                    raise
                except Exception as exc:
                    raise _failed(task[0], f"on the Dask cluster {self.address}", exc) from exc
                fut.release()
                yield task[0], out
                submit()
        finally:
            if pending:
                client.cancel(list(pending))

    def map(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
            order: Sequence[int] | None = None, labels: Sequence[str] | None = None
            ) -> Iterator[Any]:
        """Run ``function(*job)`` for every job as a task of the cluster, submitted in
        ``order``; yield the results in job order (see :meth:`Executor.map`).

        A task that raised is rerun up to ``retries`` times (``Client.submit(retries=...)``);
        one whose worker died is rescheduled by the scheduler.

        Parameters
        ----------
        function : callable
            A module-level function of a module the workers can import.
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
        sequence = _map_order(len(jobs), order)
        self.start()
        return self._mapped(function, jobs, sequence, labels)

    def _mapped(self, function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
                sequence: list[int], labels: Sequence[str] | None) -> Iterator[Any]:
        client = self._client
        tag = f"{os.getpid()}-{time.time_ns()}"
        name = getattr(function, "__name__", "job").strip("_") or "job"
        futs: dict[int, Any] = {}
        try:
            for i in sequence:
                futs[i] = client.submit(function, *jobs[i], key=f"quietloop-{name}-{i}-{tag}",
                                        retries=self.retries, pure=False)
            for i in range(len(jobs)):
                try:
                    out = futs[i].result()
                except QuietloopError:
                    raise
                except Exception as exc:
                    raise _job_failed(function, i, len(jobs), labels,
                                      f"on the Dask cluster {self.address}", exc) from exc
                futs.pop(i).release()
                yield out
        finally:
            if futs:
                client.cancel(list(futs.values()))

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
