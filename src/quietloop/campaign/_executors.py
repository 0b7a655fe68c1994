"""Where the chunks run: in this process, on the local cores, or on a Dask cluster.

Every executor takes chunk tasks ``(chunk, points)`` and yields
``(chunk, {"rows": [...], "worker": ...})`` as chunks complete, in any order.
All run the same pure :func:`~quietloop.campaign._point.run_chunk`, so the
same campaign gives identical rows on each.

Every executor also maps any picklable module-level function over a list of jobs
(:meth:`Executor.map`), its results in job order whatever the schedule: the tuner's
multi-starts go through it (``quietloop tune FILE --scheduler ADDRESS``).

This module holds the base class :class:`Executor`, the :class:`SerialExecutor` and the
errors every executor raises; the worker processes are in
:mod:`quietloop.campaign._local` (:class:`~quietloop.campaign._local.LocalExecutor`), the
cluster in :mod:`quietloop.campaign._dask` (:class:`~quietloop.campaign._dask.DaskExecutor`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from .._errors import ParameterError, QuietloopError, invalid
from ._point import PointFunction, run_chunk
from ._spec import Chunk, Point, PointOptions

__all__ = ["Executor", "Outcome", "SerialExecutor", "Task", "chunk_failed", "job_failed", "map_order"]

#: a chunk and its points, as an executor takes them
Task = tuple[Chunk, list[Point]]
#: a chunk and its result (``{"rows": [...], "worker": ...}``), as an executor yields them
Outcome = tuple[Chunk, dict[str, Any]]


def chunk_failed(chunk: Chunk, where: str, exc: BaseException) -> QuietloopError:
    """The error of a chunk that failed ``where`` (in this process, a local worker, a cluster).

    Parameters
    ----------
    chunk : Chunk
        The chunk.
    where : str
        Where it ran, for the message.
    exc : BaseException
        What it raised.

    Returns
    -------
    QuietloopError
    """
    return QuietloopError(f"chunk {chunk.id} (points {chunk.start}..{chunk.stop - 1}) failed "
                          f"{where}: {type(exc).__name__}: {exc}. Fix: correct the cause; the "
                          "chunks already stored are kept, rerun the same command to resume.")


def job_failed(function: Callable[..., Any], i: int, n: int, labels: Sequence[str] | None,
                where: str, exc: BaseException) -> QuietloopError:
    """The error of job ``i`` (of ``n``) of a :meth:`Executor.map`, naming the job.

    Parameters
    ----------
    function : callable
        The function mapped.
    i : int
        The job's index.
    n : int
        The number of jobs.
    labels : sequence of str, optional
        A short description of each job.
    where : str
        Where it ran, for the message.
    exc : BaseException
        What it raised.

    Returns
    -------
    QuietloopError
    """
    what = f" ({labels[i]})" if labels is not None else ""
    name = getattr(function, "__qualname__", repr(function))
    return QuietloopError(f"job {i + 1} of {n}{what} of {name} failed {where}: "
                          f"{type(exc).__name__}: {exc}. Fix: correct the cause and rerun.")


def map_order(n: int, order: Sequence[int] | None) -> list[int]:
    """The submission order of :meth:`Executor.map`: ``order``, checked, or ``0..n-1``.

    Parameters
    ----------
    n : int
        The number of jobs.
    order : sequence of int, optional
        The order asked for.

    Returns
    -------
    list of int

    Raises
    ------
    ParameterError
        If ``order`` is not a permutation of the job indices.
    """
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
                raise chunk_failed(chunk, "in this process", exc) from exc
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
        map_order(len(jobs), order)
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
                raise job_failed(function, i, len(jobs), labels, "in this process", exc) from exc
            yield out
