"""Long jobs of one browser session in a worker process: one at a time, cancellable.

Each session of the page owns a :class:`SessionWorker`: a process of its own (forked from a
``forkserver`` that has already imported the package, so a fresh worker starts in
milliseconds) that runs the session's jobs one after the other: the rigorous certificate
(:func:`~quietloop.designer._compute.proof_job`), the sampled loop's
(:func:`~quietloop.designer._compute.sampled_job`) and the tuner
(:func:`~quietloop.designer._compute.tune_job`).  The server never waits for it: it polls
(:meth:`SessionWorker.poll`) from a periodic callback.  Cancelling kills the process (and
every thread in it) at once; the next job starts a fresh one.  Sessions share nothing, so
two browser tabs never see each other's jobs.
"""

from __future__ import annotations

import itertools
import multiprocessing
import time
import traceback
from dataclasses import dataclass
from typing import Any

__all__ = ["Job", "Message", "SessionWorker", "warm_up"]

#: the functions a worker may run, by name (only these: a job names one, it sends no code)
JOBS = {"proof": "proof_job", "sampled": "sampled_job", "tune": "tune_job"}

_CONTEXT: Any = None
_IDS = itertools.count(1)


def _context() -> Any:
    """The multiprocessing context: a forkserver that preloads the package (spawn elsewhere)."""
    global _CONTEXT
    if _CONTEXT is None:
        if "forkserver" in multiprocessing.get_all_start_methods():
            _CONTEXT = multiprocessing.get_context("forkserver")
            _CONTEXT.set_forkserver_preload(["quietloop.designer._compute"])
        else:  # pragma: no cover - not Linux
            _CONTEXT = multiprocessing.get_context("spawn")
    return _CONTEXT


def warm_up() -> None:
    """Start the forkserver now (it imports the package once), so that no page waits for it."""
    ctx = _context()
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _worker_main(conn: Any) -> None:
    """The worker's loop: run ``(job_id, name, args)`` requests, send ``(job_id, kind, payload)``.

    Ctrl-C (SIGINT to the terminal's or the notebook kernel's process group) is the server's
    business: the worker ignores it and ends with its pipe or its parent.
    """
    import signal

    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    from .._errors import QuietloopError
    from . import _compute

    try:  # a thread lock for the tuner's progress bar: a killed worker leaks no semaphore
        import threading

        from tqdm import tqdm

        tqdm.set_lock(threading.RLock())
    except ImportError:  # pragma: no cover - tqdm is a dependency
        pass
    with threadpool_limits(1):  # small matrices: one BLAS thread, no oversubscription
        while True:
            try:
                request = conn.recv()
            except (EOFError, OSError):
                return
            if request is None:
                return
            job_id, name, args = request

            def emit(kind: str, payload: Any, job_id: int = job_id) -> None:
                conn.send((job_id, kind, payload))

            try:
                getattr(_compute, JOBS[name])(*args, emit=emit)
            except QuietloopError as exc:
                emit("error", str(exc))
            except Exception as exc:  # the page shows it; the worker keeps serving
                emit("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=4)}")
            else:
                emit("done", None)


@dataclass(frozen=True)
class Job:
    """A job sent to the worker.

    Attributes
    ----------
    id : int
    name : str
        ``"proof"``, ``"sampled"`` or ``"tune"``.
    key : str
        What it was computed for (the state's fingerprint), to tell stale results.
    started : float
        ``time.monotonic()`` when it was sent.
    """

    id: int
    name: str
    key: str
    started: float


@dataclass(frozen=True)
class Message:
    """What the worker reported about a job.

    Attributes
    ----------
    job : Job
    kind : str
        ``"proof"``, ``"gains"``, ``"sampled"``, ``"progress"``, ``"tuned"``, ``"error"`` or ``"done"``.
    payload : object
    """

    job: Job
    kind: str
    payload: Any


class SessionWorker:
    """The worker process of one browser session (see the module docstring)."""

    def __init__(self) -> None:
        self._proc: Any = None
        self._conn: Any = None
        self.job: Job | None = None

    def start(self) -> None:
        """Start the process now (it is otherwise started by the first :meth:`submit`)."""
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = _context()
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_worker_main, args=(child,), daemon=True,
                                 name="quietloop-designer-worker")
        self._proc.start()
        child.close()
        self._conn = parent

    @property
    def busy(self) -> bool:
        """True while a job runs."""
        return self.job is not None

    def submit(self, name: str, key: str, *args: Any) -> Job:
        """Send a job; the worker must be idle (one job at a time).

        Parameters
        ----------
        name : {"proof", "sampled", "tune"}
        key : str
            The state's fingerprint the job is computed for.
        *args
            The job function's arguments (plain, picklable data).

        Returns
        -------
        Job
        """
        if self.job is not None:
            raise RuntimeError("the session's worker is busy; cancel or wait (one job at a time)")
        self.start()
        self.job = Job(next(_IDS), name, key, time.monotonic())
        self._conn.send((self.job.id, name, args))
        return self.job

    def poll(self) -> list[Message]:
        """Every message the worker has sent since the last call (never blocks).

        Returns
        -------
        list of Message
            A job ends with ``"done"`` or ``"error"``; a worker that died is reported as an
            ``"error"`` of its job.
        """
        out: list[Message] = []
        if self.job is None or self._conn is None:
            return out
        try:
            while self.job is not None and self._conn.poll():
                job_id, kind, payload = self._conn.recv()
                if job_id != self.job.id:
                    continue  # a cancelled job's last words
                out.append(Message(self.job, kind, payload))
                if kind in ("done", "error"):
                    self.job = None
        except (EOFError, OSError):
            pass
        if self.job is not None and not self._proc.is_alive():
            out.append(Message(self.job, "error", f"the worker process stopped (exit code "
                                                  f"{self._proc.exitcode})"))
            self.job = None
            self._proc = self._conn = None
        return out

    def cancel(self) -> Job | None:
        """Stop the running job now (the process is killed; a fresh one starts next time).

        Returns
        -------
        Job or None
            The job that was cancelled.
        """
        job, self.job = self.job, None
        if job is not None:
            self._stop()
        return job

    def _stop(self) -> None:
        if self._proc is not None:
            self._proc.kill()
            self._proc.join(timeout=5)
        if self._conn is not None:
            self._conn.close()
        self._proc = self._conn = None

    def close(self) -> None:
        """End the process (the session is gone)."""
        self.job = None
        if self._proc is not None and self._proc.is_alive() and self._conn is not None:
            try:
                self._conn.send(None)
            except OSError:
                pass
            self._proc.join(timeout=1)
        self._stop()
