"""The chunks and jobs of an executor on a Dask distributed cluster: :class:`DaskExecutor`.

:func:`_probe` waits for the scheduler's address to answer before the client connects, and
:meth:`DaskExecutor.start` checks that every worker runs this quietloop version.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any
from urllib.parse import urlsplit

from .._errors import ParameterError, QuietloopError, invalid
from .._version import __version__
from ._executors import Executor, Outcome, Task, chunk_failed, job_failed, map_order
from ._point import PointFunction, run_chunk
from ._spec import PointOptions

__all__ = ["DaskExecutor"]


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
                    raise chunk_failed(task[0], f"on the Dask cluster {self.address}", exc) from exc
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
        sequence = map_order(len(jobs), order)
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
                    raise job_failed(function, i, len(jobs), labels,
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
