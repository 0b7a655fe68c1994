"""Many plants of the box, one design: stacked simulation tasks and their summaries.

A task (:class:`StackTask`) is a set of box points simulated together: their closed
loops, affine in the box coefficients where they are (:class:`LoopFamily`), are built as
one :class:`~quietloop.simulation._loop_stack.LoopStack`; the grid and the inputs' samples are
shared.  Each plant runs on the split path where it applies (the forced response of the
tone inputs taken out exactly, the remainder on a coarse step after the first delay
intervals; see :mod:`quietloop.simulation._split`), else on the direct path.  Only
summaries are kept (sup ``|z^(i)|``, sup ``|e^(i)|`` and sup ``|u|`` over the late window,
the envelope's growth) unless the task asks for the states or outputs too.

:func:`run_task` runs one task; :func:`share_tasks` runs many on every core.  The
stability verdict of record is not made here (it needs the analysis layer): the
campaign's ``simulate_batch`` adds it to each task's summaries.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, TypeVar

import numpy as np

from .._errors import ParameterError, invalid
from .._model import Impulse, ParameterBox, Step, closed_loop, summary_outputs
from ._inputs import input_signals, plan_inputs
from ._kernel import STATUS_DIVERGED, STATUS_NONFINITE
from ._loop_stack import ForcedStack, LoopStack, forced_stack, take_rows
from ._output_sums import output_sups, output_values
from ._result import envelope_growth, late_growth, late_growth_many
from ._run_grid import integrate, prepare_grid
from ._split import input_tones
from ._stack import split_stack

__all__ = ["ENVELOPE_GROWTH", "LoopFamily", "StackTask", "refuse_events", "run_task", "share_tasks",
           "shutdown_workers"]

T = TypeVar("T")

#: the envelope test's largest growth rate (1/s) over the late window for a run called stable
#: (a search result; the verdict of record is the certified test, see
#: quietloop.campaign.stability_verdict)
ENVELOPE_GROWTH = 0.05

_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


#: affine directions of recent loop families (see LoopFamily)
_DIRECTIONS: dict[bytes, Any] = {}


class LoopFamily:
    """Closed loops over the box: affine in the box coefficients where they are, built once.

    The loop's matrices at ``p`` are ``M(p0) + sum_i (p_i - p0_i) dM_i`` when the interconnection
    is affine in the coefficients (the plant's companion rows are); this is verified at a second
    point to 1e-12 of the matrices' size, else every plant is built by ``closed_loop``.
    ``p0`` is the box's centre, whatever the points: a plant's matrices (and so its
    numbers, to the last bit) do not depend on which other plants share its task.
    Where the centre is not a valid plant, the first point is the reference.
    """

    def __init__(self, box: ParameterBox, law: Any, pts: np.ndarray) -> None:
        self.box, self.law = box, law
        p0 = np.asarray(pts[0], dtype=float)
        base = None
        if box.dimension:
            lo, hi = (np.array(v, dtype=float) for v in zip(*box.intervals.values(), strict=True))
            try:
                base = closed_loop(box.plant_at((lo + hi) / 2), law)
                p0 = (lo + hi) / 2
            except ParameterError:
                base = None
        if base is None:
            base = closed_loop(box.plant_at(p0), law)
        self.base, self.p0 = base, p0
        M0 = [np.asarray(getattr(base, k), dtype=float) for k in _MATRICES]
        self.M0 = M0
        # the directions are the same for every task of a batch or campaign: kept, keyed by the
        # numbers they follow from (the reference loop, the box and the law)
        key = hashlib.blake2b(b"".join([*(m.tobytes() for m in M0), p0.tobytes(),
                                        repr((box.names, box.intervals, law)).encode()])).digest()
        if key in _DIRECTIONS:
            self.dirs = _DIRECTIONS[key]
            return
        try:
            self.dirs = self._directions(box, law, p0, base, M0)
        except ParameterError:  # a probe outside the valid plants: build every plant instead
            self.dirs = None
        if len(_DIRECTIONS) >= 16:
            _DIRECTIONS.pop(next(iter(_DIRECTIONS)))
        _DIRECTIONS[key] = self.dirs

    @staticmethod
    def _directions(box: ParameterBox, law: Any, p0: np.ndarray, base: Any,
                    M0: list[np.ndarray]) -> list[list[np.ndarray]] | None:
        dirs: list[list[np.ndarray]] = []
        lo, hi = (np.array(v) for v in zip(*box.intervals.values(), strict=True)) if box.dimension \
            else (np.zeros(0), np.zeros(0))
        for i in range(box.dimension):
            step = np.zeros(box.dimension)
            step[i] = 1.0 if hi[i] == lo[i] else (hi[i] - lo[i]) / 2
            other = closed_loop(box.plant_at(p0 + step), law)
            if other.states != base.states or other.outputs != base.outputs:
                return None
            dirs.append([(np.asarray(getattr(other, k)) - m) / step[i]
                         for k, m in zip(_MATRICES, M0, strict=True)])
        if box.dimension:
            probe = (lo + hi) / 2 + (hi - lo) * 0.3137
            true = closed_loop(box.plant_at(probe), law)
            d = probe - p0
            for j, k in enumerate(_MATRICES):
                pred = M0[j] + sum(d[i] * dirs[i][j] for i in range(box.dimension))
                ref = np.asarray(getattr(true, k))
                if ref.shape != pred.shape or np.max(np.abs(ref - pred), initial=0.0) > 1e-12 * max(
                        1.0, np.max(np.abs(ref), initial=0.0)):
                    return None
        return dirs

    def stack(self, pts: np.ndarray) -> LoopStack:
        """The loops at every point, matrices stacked (one array operation on the affine path)."""
        pts = np.atleast_2d(np.asarray(pts, dtype=float))
        if self.dirs is None:
            return LoopStack.of([self.at(p) for p in pts])
        d = pts - self.p0  # (P, dim)
        mats = {}
        for j, k in enumerate(_MATRICES):
            # plant by plant, the same sums in the same order: a plant's numbers do not depend
            # on the other plants of its task
            acc = np.repeat(self.M0[j][None], len(pts), axis=0)
            for i, dm in enumerate(self.dirs):
                acc += d[:, i, None, None] * dm[j][None]
            mats[k] = acc
        return LoopStack(**mats, tau=np.asarray(self.base.tau, dtype=float),
                         inputs=tuple(self.base.inputs), outputs=tuple(self.base.outputs))

    def at(self, p: np.ndarray) -> Any:
        """The loop at ``p`` (a light matrix holder on the affine path, else a DelaySystem)."""
        if self.dirs is None:
            return closed_loop(self.box.plant_at(p), self.law)
        return self.stack(np.asarray(p, dtype=float)[None]).member(0)


def _in_window(t: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)


_STATUS = {0: "ok", STATUS_DIVERGED: "diverged", STATUS_NONFINITE: "nonfinite"}


@dataclass(frozen=True)
class StackTask:
    """One task of a batch: box points simulated together on one grid.

    Attributes
    ----------
    scenario : Scenario or dict
        Design, signals and initial condition (its plain data when sent to a worker
        process, see ``scenario_to_dict``).
    box : ParameterBox
        The box the points are in.
    points : ndarray, shape (P, p)
        The task's points in ``box.names`` order.
    dt : float
        Step, aligned with the delays.
    nodes : int
        Stencil width of the delayed-signal interpolation
        (:data:`~quietloop.simulation._engine.STENCIL_NODES`).
    window : (float, float)
        The late window of the summaries.
    t_final : float
        Horizon (s).
    threshold : float
        Divergence threshold on max ``|x_i|``.
    save_every : int
        Stride of the saved states the summaries read.
    keep_states : bool
        Also return each plant's saved states.
    growth_tol : float
        Envelope growth (1/s) above which the envelope test calls a finished run unstable.
    keep_outputs : bool
        Also return each plant's saved ``(t, outputs)`` (:func:`summary_outputs` order).
    path : {"auto", "direct"}
        ``"direct"`` keeps every plant off the split path.
    """

    scenario: Any
    box: ParameterBox
    points: np.ndarray
    dt: float
    nodes: int
    window: tuple[float, float]
    t_final: float
    threshold: float = 1e8
    save_every: int = 10
    keep_states: bool = False
    growth_tol: float = ENVELOPE_GROWTH
    keep_outputs: bool = False
    path: str = "auto"


def _late_sups(X: np.ndarray, U: np.ndarray, V: np.ndarray, C1: np.ndarray, D11: np.ndarray,
               D12: np.ndarray, runs: np.ndarray, plants: np.ndarray,
               late: np.ndarray) -> np.ndarray:
    """``max |y|`` of each output over the saved points ``late`` (sorted, consecutive: a window)
    of rows ``runs`` of ``X``, ``V`` (and ``U`` unless it has one row), plants ``plants`` of the
    output matrices (:func:`~quietloop.simulation._output_sums.output_sups`); NaN for an empty window."""
    sup = np.full((runs.size, C1.shape[1]), np.nan)
    if late.size:
        output_sups(*(np.ascontiguousarray(a, dtype=float) for a in (X, U, V, C1, D11, D12)),
                    runs, plants, int(late[0]), int(late[-1]) + 1, sup)
    return sup


@dataclass
class _PlantRuns:
    """What the runs of a task's plants leave, per plant, as the split and direct runs fill it.

    Attributes
    ----------
    runs : list
        Per plant the saved ``(idx, X, V, U)`` up to where its run stopped; None for a split
        plant summarised in the stacked operations whose run is not kept.
    status, k_end : ndarray of int, shape (P,)
        The kernel's status and last grid index of each run.
    sup : ndarray, shape (P, outputs)
        The late sups formed in the stacked operations (NaN elsewhere).
    growth : ndarray, shape (P,)
        The late growth formed there (NaN elsewhere).
    summarised : ndarray of bool, shape (P,)
        Whether the sups and growth were formed there.
    """

    runs: list[Any]
    status: np.ndarray
    k_end: np.ndarray
    sup: np.ndarray
    growth: np.ndarray
    summarised: np.ndarray

    @classmethod
    def empty(cls, P: int, n_outputs: int) -> _PlantRuns:
        """Nothing run yet for ``P`` plants with ``n_outputs`` summary outputs."""
        return cls([None] * P, np.zeros(P, np.int64), np.zeros(P, np.int64),
                   np.full((P, n_outputs), np.nan), np.full(P, np.nan), np.zeros(P, bool))


def _initial_states(scenario: Any, box: ParameterBox, pts: np.ndarray, first: Any) -> np.ndarray:
    """Every plant's initial loop state (P, n): ``closed_loop_state``, the plant at ``z0`` and
    the rest at zero.

    With u and its derivatives zero at t = 0 the plant's state is z0 padded, whatever its
    coefficients: one for every plant, unless z0 is written in the box's parameters (e.g.
    ``"-ks"`` after an impulse on a mass).
    """
    plant_idx = [first.states.index(f"plant.{st}") for st in box.plant.realization("plant").states]
    x0s = np.zeros((len(pts), first.n_states))
    if all(isinstance(v, float) for v in scenario.z0):
        x0s[:, plant_idx] = box.plant_at(pts[0]).initial_state(list(scenario.z0))
    else:
        for j, p in enumerate(pts):
            x0s[j, plant_idx] = box.plant_at(p).initial_state(list(scenario.z0_values(p)))
    return x0s


def _split_plants(stack: LoopStack, first: Any, signals: list[Any], path: str
                  ) -> tuple[ForcedStack | None, np.ndarray]:
    """The forced response of the tone inputs over the stack (None when there is none) and
    which plants run on the split path (those that pass its resonance test)."""
    on_split = np.zeros(len(stack), bool)
    forced = None
    if path != "direct" and first.n_delays:
        omegas, U, _ = input_tones(first, signals)
        if omegas is not None:
            forced = forced_stack(stack, omegas, U)
            on_split = forced.split_ok
    return forced, on_split


def _run_on_split(task: StackTask, out: _PlantRuns, stack: LoopStack, grid: Any,
                  forced: ForcedStack, sel: np.ndarray, x0s: np.ndarray,
                  outputs: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    """The plants ``sel`` as one stack on the split path; the finished runs' sups and growth
    in a few compiled passes, a run kept only when the task keeps it or it is not summarised."""
    keep_any = task.keep_states or task.keep_outputs
    C1, D11, D12 = outputs
    # without kept states or outputs only the late window is formed
    t_from = 0.0 if keep_any else task.window[0]
    so = split_stack(stack.take(sel), grid, forced.take(sel), np.zeros(stack.n_delays), x0s[sel],
                     task.threshold, task.save_every, t_from=t_from)
    t_saved = grid.t[so.idx]
    late = np.flatnonzero(_in_window(t_saved, task.window))
    done = np.flatnonzero(so.status == 0)
    if done.size:  # the finished runs' sups and growth in a few compiled passes
        d = sel[done]
        out.sup[d] = _late_sups(so.X, so.U[None], so.V, C1, D11, D12, done, d, late)
        out.growth[d] = late_growth_many(t_saved[late], take_rows(take_rows(so.X, done), late, axis=1))
        out.summarised[d] = True
    out.status[sel], out.k_end[sel] = so.status, so.k_end
    for j, p in enumerate(sel):
        if keep_any or not out.summarised[p]:
            k = so.n_saved[j]
            out.runs[p] = (so.idx[:k], so.X[j, :k], so.V[j, :k], so.U[:k])


def _run_direct(task: StackTask, out: _PlantRuns, stack: LoopStack, grid: Any,
                signals: list[Any], plants: np.ndarray, x0s: np.ndarray) -> None:
    """The plants ``plants`` one by one on the direct path, sharing the inputs' samples."""
    plan = None
    for p in plants:
        loop = stack.member(p)  # built with the stack already
        if plan is None:  # the inputs' samples, shared by the plants on the direct path
            plan = plan_inputs(loop, signals, grid.t, None, cache=True)
        run = integrate(loop, grid, plan, x0s[p], task.threshold, task.save_every)
        out.runs[p] = (run.idx, run.X, run.V, plan.U[run.idx])
        out.status[p], out.k_end[p] = run.status, run.k_end


def _plant_summaries(task: StackTask, out: _PlantRuns, grid: Any,
                     outputs: tuple[np.ndarray, np.ndarray, np.ndarray]
                     ) -> tuple[np.ndarray, np.ndarray, list[Any], list[Any]]:
    """``(growth, sup, states, outputs)`` of every plant: the stacked summaries completed from
    the runs kept (NaN sups where a run failed), and the states and outputs the task keeps."""
    keep, keep_outputs = task.keep_states, task.keep_outputs
    C1, D11, D12 = outputs
    P = len(out.runs)
    ok = out.status == 0
    growth, sup = out.growth.copy(), out.sup.copy()  # NaN where a run failed
    states: list[Any] = [None] * P
    kept_outputs: list[Any] = [None] * P
    for p in range(P) if keep or keep_outputs else np.flatnonzero(~out.summarised):
        idx, X, V, U = out.runs[p]
        t = grid.t[idx]
        late = _in_window(t, task.window)
        if not ok[p]:  # no samples when it failed before the saved window began
            growth[p] = envelope_growth(t, X, t[-1] / 2) if t.size else np.nan
        elif not out.summarised[p]:
            growth[p] = late_growth(t[late], X[late])
        if ok[p] and not out.summarised[p]:
            sup[p] = _late_sups(X[None], U[None], V[None], C1, D11, D12, np.zeros(1, np.int64),
                                np.array([p]), np.flatnonzero(late))[0]
        if keep_outputs:  # the numbers the sups are the maxima of (output_values)
            Y = np.empty((X.shape[0], C1.shape[1]))
            output_values(*(np.ascontiguousarray(a, dtype=float) for a in (
                X[None], U[None], V[None], C1[p: p + 1], D11[p: p + 1], D12[p: p + 1])), Y[None])
        states[p] = X if keep else None
        kept_outputs[p] = (t, Y) if keep_outputs else None
    return growth, sup, states, kept_outputs


def run_task(task: StackTask) -> dict[str, Any]:
    """Simulate one task's plants on one stack: per-plant summaries, lists in point order.

    Parameters
    ----------
    task : StackTask
        Its ``scenario`` must be a Scenario (not the plain data sent to a worker).

    Returns
    -------
    dict of str to list
        ``status``, ``envelope`` (the envelope test), ``finished``, ``sup_z``, ``sup_e``,
        ``sup_u``, ``growth``, ``t_end``, ``states``, ``path`` and ``outputs``, one entry
        per plant.
    """
    scenario, box = task.scenario, task.box
    g = scenario.plant.gamma
    names = summary_outputs(g)
    pts = np.atleast_2d(np.asarray(task.points, dtype=float))
    family = LoopFamily(box, scenario.law, pts)
    first = family.base
    grid = prepare_grid(first, task.t_final, task.dt, task.nodes, None)
    rows = [first.outputs.index(n) for n in names]
    signals = input_signals(first, {"w": scenario.w, "f": scenario.f})
    x0s = _initial_states(scenario, box, pts, first)
    stack = family.stack(pts)
    forced, on_split = _split_plants(stack, first, signals, task.path)
    out = _PlantRuns.empty(len(pts), len(rows))
    C1, D11, D12 = (np.ascontiguousarray(a[:, rows]) for a in (stack.C1, stack.D11, stack.D12))
    if on_split.any():
        _run_on_split(task, out, stack, grid, forced, np.flatnonzero(on_split), x0s,
                      (C1, D11, D12))
    _run_direct(task, out, stack, grid, signals, np.flatnonzero(~on_split), x0s)
    growth, sup, states, outputs = _plant_summaries(task, out, grid, (C1, D11, D12))
    ok = out.status == 0
    return {"status": [_STATUS.get(s, "ok") for s in out.status.tolist()],
            "envelope": (ok & (growth <= task.growth_tol)).tolist(), "finished": ok.tolist(),
            "sup_z": list(sup[:, :g]), "sup_e": list(sup[:, g: 2 * g]),
            "sup_u": sup[:, 2 * g].tolist(), "growth": growth.tolist(),
            "t_end": grid.t[out.k_end].tolist(), "states": states,
            "path": ["split" if s else "direct" for s in on_split.tolist()], "outputs": outputs}


#: the worker pool kept for the next batch of this session, by its number of processes (one
#: at a time); ended when the interpreter exits (the hook below :func:`shutdown_workers`)
_POOLS: dict[int, ProcessPoolExecutor] = {}


def start_method() -> str:
    """How worker processes start: ``"fork"`` on Linux while this process runs no other
    thread, else ``"spawn"``.

    A forked worker has the library imported already, so it works within milliseconds, where a
    spawned one first spends about a second importing it.  Forking is safe only without other
    threads (one could hold a lock the child would inherit locked): a design page's server, or
    any program that started a thread, gets spawned workers.  The workers use single-threaded
    BLAS either way (each task runs under ``single_threaded_blas``).
    """
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "spawn"


def _pool(processes: int) -> ProcessPoolExecutor:
    """The kept pool of ``processes`` workers (:func:`start_method`), started on first use.

    A spawned worker reads single-threaded BLAS from the variables set while it starts; a
    forked one has this process's BLAS already loaded, and each task limits it
    (``single_threaded_blas``)."""
    pool = _POOLS.get(processes)
    if pool is None:
        shutdown_workers()  # one kept pool at a time: another size ends the one kept before
        saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        try:
            pool = ProcessPoolExecutor(processes, mp_context=get_context(start_method()))
            # the executor starts a process per task queued while none is idle: queue one
            # empty task a process, so that all of them start now, under these variables
            for _ in range(processes):
                pool.submit(os.getpid)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        _POOLS[processes] = pool
    return pool


def shutdown_workers() -> None:
    """End the worker processes that batches keep between calls (the next batch starts new
    ones; also done when the interpreter exits)."""
    while _POOLS:
        _, pool = _POOLS.popitem()
        pool.shutdown(wait=True, cancel_futures=True)


atexit.register(shutdown_workers)


def share_tasks(function: Callable[[Any], T], tasks: Sequence[Any], workers: int) -> list[T]:
    """``[function(t) for t in tasks]`` on ``workers`` cores: ``workers - 1`` processes and this one.

    ``function`` must be importable at module level (the processes may be spawned:
    :func:`start_method`) and the tasks picklable.  The processes, and this one meanwhile,
    use single-threaded BLAS.

    Every task is queued on the pool; this process takes tasks from the other end of the
    queue, each one it can still withdraw (``Future.cancel``), while the pool starts up and
    works from the front.  So no core waits for a worker process to import the library, and
    the two ends meet wherever the work splits.  The results are in task order.

    The worker processes are kept for the next call (a second batch in a session does not
    wait for them to import the library again); :func:`shutdown_workers` ends them.  A pool
    whose process died is dropped, and the next call starts a new one.
    """
    parts: list[Any] = [None] * len(tasks)
    pool = _pool(workers - 1)
    futures: list[Any] = []
    try:
        futures = [pool.submit(function, t) for t in tasks]
        for i in range(len(tasks) - 1, -1, -1):
            if not futures[i].cancel():
                break  # the pool has it (or has done it): the ends met
            parts[i] = function(tasks[i])
        for i, fut in enumerate(futures):
            if parts[i] is None:
                parts[i] = fut.result()
    except BrokenProcessPool:
        _POOLS.pop(workers - 1, None)
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    except BaseException:  # interrupted or failed: no queued task is left to run for nobody
        for fut in futures:
            fut.cancel()
        raise
    return parts


def refuse_events(scenario: Any) -> None:
    """The batch runs sums of tones and constants: an impulse or a later step is refused by name.

    Parameters
    ----------
    scenario : Scenario

    Raises
    ------
    ParameterError
        If ``scenario.w`` or ``scenario.f`` holds an impulse or a step after t = 0, or the
        scenario asks for the hold start (the batch starts every controller from zero).
    """
    start = getattr(scenario, "start", "zero")
    if start != "zero":
        raise ParameterError(invalid(
            "scenario.start", start, "is not run by the batch, whose stacked runs start every "
            "controller from zero history",
            'simulate such plants one by one (scenario.at(point).simulate()), or use start = "zero"'))
    for key in ("w", "f"):
        sig = getattr(scenario, key)
        parts = getattr(sig, "parts", (sig,))
        if any(isinstance(p, Impulse) or (isinstance(p, Step) and p.time > 0) for p in parts):
            raise ParameterError(invalid(
                f"scenario.{key}", type(sig).__name__, "holds an impulse or a step after t = 0, "
                "which the batch (one stacked run per task) does not superpose",
                "simulate such plants one by one with Scenario.simulate (exact superposition), or "
                "write an impulse at t = 0 as the jump of the initial state z0"))


