"""``tune``: multi-start search for a design that meets a :class:`DesignSpec`, then certify it.

For every filter order ``r`` in the spec (or the start design's), ``starts`` local runs
begin at the start design and, for the others, at the best of ``screen`` seeded points of
the cube (``numpy.random.default_rng([seed, r, k])``), drawn around the start for odd ``k``
and uniformly for even ``k``: the comb of the delayed differences makes the band peak
multimodal, so a local method alone stays in the start's basin.  Before them a global phase
(:mod:`quietloop.tuning._global`; ``[design] global``, on by default, ``global = false`` skips
it) runs scipy's ``differential_evolution`` over the whole cube for each ``r``
(``numpy.random.default_rng([seed, r])``, at most ``evaluations`` merit evaluations, the start
design in its first population, no polish), and its ``points`` best distinct members start
local runs of their own (``start`` numbers ``starts``, ``starts + 1``, ...).  Then the
``polish`` runs of lowest merit continue from their best point with twice the budget.  The
result counts the distinct local optima the runs ended at (``optima``).  The runs go to the
local cores (``concurrent.futures.ProcessPoolExecutor``), or to an executor of the campaigns
(``executor=``: :class:`~quietloop.campaign.LocalExecutor`,
:class:`~quietloop.campaign.DaskExecutor` for a cluster, ``quietloop tune FILE --scheduler
ADDRESS``), and are collected in a fixed order, so the result depends only on the seed, not
on where the runs went (``TuneResult.executor`` says where).  Inside the runs the robust
constraint uses the certifier's float sweep; the candidates are then re-checked, best first,
with the rigorous certificate, and only a design that passes every constraint there is
reported as meeting the spec.  Otherwise a design with a line proved violated (a witness)
is preferred to one whose certificate was inconclusive: the status is ``"infeasible"`` with
the best such design and the constraints it violates, and only when every candidate is
undecided is the status ``"undecided"``, with the best candidate labelled so
(:func:`choose_candidate`).

The warnings of a run (e.g. the simulator's replacement of a ``dt`` that does not divide a
tuned delay, met at every evaluation) are collected, in the workers too, and each is given
once per :func:`tune`, with the number of times it arose (:func:`_warn_once`).
"""

from __future__ import annotations

import math
import os
import re
import resource
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._model import OutputFeedback
from .._scenario import Scenario
from ._global import distinct_optima, global_points
from ._objective import Evaluation, Evaluator, certifier_handle
from ._optimize import OptimizeResult, bfgs, nelder_mead
from ._result import StartRun, TuneResult
from ._space import SearchSpace
from ._spec import METHODS, DesignSpec
from ._table import design_report

__all__ = ["choose_candidate", "tune"]

#: rigorous re-checks tried (best float candidates first) before giving up
_CANDIDATES = 4
#: spread (cube units) of the screened points around the start design (odd starts)
_LOCAL_SPREAD = 0.2
#: rank of a rigorously checked candidate's status: a proof first, then a witness, then neither
_STATUS_RANK = {"met": 0, "infeasible": 1, "undecided": 2}


def _cpu() -> float:
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


#: a warning's numbers, replaced so that the same warning with other values counts as one
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _warn_once(caught: list[tuple[type[Warning], str]]) -> None:
    """Give each distinct warning of a run once, with how often it arose.

    Two warnings are the same when they have the same category and the same text once their
    numbers are left out (the dt warning names each run's own step).

    Parameters
    ----------
    caught : list of (Warning subclass, str)
        Every warning of the run, in order.
    """
    seen: dict[tuple[type[Warning], str], list[Any]] = {}
    for cat, msg in caught:
        seen.setdefault((cat, _NUMBER.sub("#", msg)), [msg, 0])[1] += 1
    for (cat, _), (msg, n) in seen.items():
        more = f" [given {n} times in this tune run, shown once]" if n > 1 else ""
        warnings.warn(msg + more, cat, stacklevel=3)


def _run_start(scenario: Scenario, spec: DesignSpec, r: int | None, k: int, method: str,
               certifier: Any, limits: dict[str, float], from_law: OutputFeedback | None = None,
               budget: int | None = None, from_u: np.ndarray | None = None
               ) -> tuple[StartRun, OptimizeResult, list[tuple[type[Warning], str]]]:
    """One local run: start ``k`` at filter order ``r`` (or a polish from ``from_law``, or a
    run from the global phase's cube point ``from_u``), and the warnings it raised (given once
    per tune by :func:`_warn_once`)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run, opt = _run_start_quiet(scenario, spec, r, k, method, certifier, limits, from_law,
                                    budget, from_u)
    return run, opt, [(w.category, str(w.message)) for w in caught]


def _merit(scenario: Scenario, spec: DesignSpec, r: int | None, certifier: Any,
           limits: dict[str, float]) -> tuple[SearchSpace, Evaluator, Any]:
    """The search space at filter order ``r``, its evaluator, and the merit of a cube point
    (``inf`` where the point decodes to no valid law)."""
    space = SearchSpace(scenario.law, spec, r)
    ev = Evaluator(scenario, spec, certifier, limits=limits)

    def merit(u: np.ndarray) -> float:
        try:
            law = space.decode(u)
        except ParameterError:
            return math.inf
        return ev.evaluate(law).merit

    return space, ev, merit


def _run_start_quiet(scenario: Scenario, spec: DesignSpec, r: int | None, k: int, method: str,
                     certifier: Any, limits: dict[str, float], from_law: OutputFeedback | None,
                     budget: int | None, from_u: np.ndarray | None = None
                     ) -> tuple[StartRun, OptimizeResult]:
    """:func:`_run_start` without the collection of its warnings."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        space, ev, merit = _merit(scenario, spec, r, certifier, limits)

        u_start = space.encode()
        if from_law is not None:
            u0 = space.encode(from_law)
        elif from_u is not None:
            u0 = np.asarray(from_u, dtype=float)
        elif k == 0:
            u0 = u_start
        else:  # exploration: the best of `screen` seeded points, near the start (odd k) or anywhere
            rng = np.random.default_rng([spec.seed, 0 if r is None else r, k])
            n = max(spec.screen, 1)
            pts = (np.clip(u_start + _LOCAL_SPREAD * rng.standard_normal((n, space.dimension)), 0, 1)
                   if k % 2 else rng.random((n, space.dimension)))
            u0 = pts[int(np.argmin([merit(p) for p in pts]))] if n > 1 else pts[0]
        run = (bfgs if method == "bfgs" else nelder_mead)(merit, u0, budget or spec.max_evaluations)
        law = space.decode(run.u)
        return StartRun(r, k, law, ev.evaluate(law), run.history, run.message,
                        polished=from_law is not None, from_global=from_u is not None), run


def _run_global(scenario: Scenario, spec: DesignSpec, r: int | None, certifier: Any,
                limits: dict[str, float]) -> tuple[list[np.ndarray], list[tuple[type[Warning], str]]]:
    """The global phase at filter order ``r``: its best distinct cube points (see
    :func:`~quietloop.tuning._global.global_points`) and the warnings it raised."""
    from threadpoolctl import threadpool_limits

    with warnings.catch_warnings(record=True) as caught, threadpool_limits(1):
        warnings.simplefilter("always")
        space, _, merit = _merit(scenario, spec, r, certifier, limits)

        count = [0]

        def counted(u: np.ndarray) -> float:
            count[0] += 1
            return merit(u)

        rng = np.random.default_rng([spec.seed, 0 if r is None else r])
        pts = global_points(counted, space.encode(), spec.global_budget, spec.global_points, rng)
    return (pts, count[0]), [(w.category, str(w.message)) for w in caught]


def _labels(jobs: list[tuple], what: str) -> list[str]:
    """A short description of each job of :func:`_run_start` or :func:`_run_global` (for the
    error of a job that fails on an executor)."""
    out = []
    for job in jobs:
        r = "" if job[2] is None else f"r={job[2]}, "
        if what == "global":
            out.append(f"{r}global phase")
        else:
            kind = " (polish)" if len(job) > 7 and job[7] is not None else ""
            out.append(f"{r}start {job[3]}{kind}")
    return out


def _global_all(jobs: list[tuple], workers: int, in_process: bool,
                caught: list[tuple[type[Warning], str]], executor: Any = None
                ) -> list[tuple[list[np.ndarray], int]]:
    """Run ``_run_global(*job)`` for every job (on ``executor`` when given); results (points,
    merit evaluations made) in job order (deterministic)."""
    if executor is not None:
        done = list(executor.map(_run_global, jobs, order=_costliest_first(jobs),
                                 labels=_labels(jobs, "global")))
    elif workers == 1 or in_process or len(jobs) == 1:
        done = [_run_global(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs))) as pool:
            futs = [pool.submit(_run_global, *job) for job in jobs]
            done = [f.result() for f in futs]
    for _, said in done:
        caught += said
    return [pts for pts, _ in done]


def _costliest_first(jobs: list[tuple]) -> list[int]:
    """The job indices, the highest filter order first (the largest characteristic function:
    the longest runs), so that no worker is left alone with a long run at the end."""
    return sorted(range(len(jobs)), key=lambda i: -(jobs[i][2] or 0))


def _run_all(jobs: list[tuple], workers: int, in_process: bool, bar: Any,
             caught: list[tuple[type[Warning], str]], executor: Any = None) -> list[StartRun]:
    """Run ``_run_start(*job)`` for every job (on ``executor`` when given); results in job order
    (deterministic), their warnings appended to ``caught``."""
    out: list[StartRun] = []
    if executor is not None:
        for run, _, said in executor.map(_run_start, jobs, order=_costliest_first(jobs),
                                         labels=_labels(jobs, "start")):
            out.append(run)
            caught += said
            bar.update()
        return out
    if workers == 1 or in_process:
        for job in jobs:
            run, _, said = _run_start(*job)
            out.append(run)
            caught += said
            bar.update()
        return out
    # the costliest first (the highest filter order: the largest characteristic function), so
    # that no worker is left alone with a long run at the end; collected in job order, so the
    # result does not depend on the schedule
    order = _costliest_first(jobs)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futs = {i: pool.submit(_run_start, *jobs[i]) for i in order}
        for i in range(len(jobs)):
            run, _, said = futs[i].result()
            out.append(run)
            caught += said
            bar.update()
    return out


def choose_candidate(tried: list[tuple[int, Evaluation]]) -> tuple[int, Evaluation]:
    """The reported design among the rigorously checked candidates.

    A design that meets the spec (every line proved) wins, the first in the search's order;
    else the lowest merit among those with a line proved violated; only when nothing was
    decided, the lowest merit among the undecided ones.  An inconclusive certificate is thus
    never preferred to a proved one.

    Parameters
    ----------
    tried : list of (int, Evaluation)
        Run index and rigorous evaluation, in the order they were checked (best float first).

    Returns
    -------
    (int, Evaluation)
        The chosen run index and its evaluation (its ``status`` is the result's status).

    Raises
    ------
    ValueError
        When ``tried`` is empty (there is always at least one run to check).
    """
    if not tried:
        raise ValueError("choose_candidate: no candidate was checked")
    order = range(len(tried))

    def key(k: int) -> tuple[int, float, int]:
        ev = tried[k][1]
        rank = _STATUS_RANK[ev.status]
        return rank, 0.0 if rank == 0 else ev.merit, k

    return tried[min(order, key=key)]


def _candidate_record(run: int, ev: Evaluation) -> dict[str, Any]:
    """What the rigorous re-check said of one candidate (for the result and its JSON)."""
    return {"run": run, "status": ev.status, "objective": ev.objective, "error": ev.error,
            "violated": [c.name for c in ev.constraints if c.outcome == "violated"],
            "undecided": [{"name": c.name, "reason": c.reason} for c in ev.constraints
                          if c.undecided]}


def tune(scenario: Scenario, spec: DesignSpec, *, seed: int | None = None, method: str | None = None,
         certifier: Any = None, workers: int | None = None, progress: bool = True,
         executor: Any = None) -> TuneResult:
    """Search for a design meeting ``spec``, starting from ``scenario.law``, and certify it.

    The global phase (one job per filter order) and the local runs (one job per start, then
    the polish runs) go to ``executor`` when one is given, else to ``workers`` local processes
    (or this process).  Their results are collected in job order, so the result is the same
    wherever the runs went (for the same seed, on machines of the same kind).

    An executor is any object with a method ``map(function, jobs, order=None, labels=None)``
    that calls ``function(*job)`` for every tuple of ``jobs`` and returns (or yields) the
    results in the order of ``jobs``, whatever the order it ran them in; ``order`` is the
    order to submit them in (a permutation of the job indices, the costliest first) and
    ``labels`` a description of each job for its errors.  The campaigns' executors have it
    (:class:`~quietloop.campaign.SerialExecutor`, :class:`~quietloop.campaign.LocalExecutor`,
    :class:`~quietloop.campaign.DaskExecutor`).  The functions are module-level functions of
    this module and the jobs plain picklable data, so the workers need the same quietloop.  Its
    ``description`` attribute, where it has one, is recorded as ``TuneResult.executor``, and
    its ``workers`` (the jobs it runs at once) as ``TuneResult.workers``.  ``tune`` does not
    close it: the caller does, and may use it for several tunes (e.g. a front's).

    Parameters
    ----------
    scenario : Scenario
        Plant (nominal point), box Xi and start design.
    spec : DesignSpec
        The problem (see :mod:`quietloop.tuning._spec`).
    seed : int, optional
        Overrides ``spec.seed``.
    method : str, optional
        ``"nelder-mead"`` or ``"bfgs"``; overrides ``spec.method``.
    certifier : module or object, optional
        CertificateResult functions (default :mod:`quietloop.analysis._certificate._certificate`); a stand-in
        with the same API, a module or any object, may be injected (tests).  Only the default
        travels to worker processes (the jobs carry None, and each worker uses the module it
        imports itself); a stand-in runs every job in this process, and cannot be combined with
        ``executor`` (it would not travel to the workers).  A module's name is refused: nothing
        is imported by name (:func:`~quietloop.tuning._objective.resolve_certifier`).
    workers : int, optional
        Worker processes (default: every core; 1 runs in this process).  Not with
        ``executor`` (it has its own workers).
    progress : bool, optional
        Show a progress bar on stderr.
    executor : object with a ``map`` method, optional
        Where the runs go (see above), e.g. ``DaskExecutor("tcp://10.0.0.5:8786")``.
        Default: ``workers`` local processes.

    Returns
    -------
    TuneResult

    Raises
    ------
    ParameterError
        For an unknown ``method``, ``workers < 1``, an ``executor`` without a ``map`` method,
        an ``executor`` with ``workers`` or with a certifier other than the default, or a
        certifier given by name.
    """
    from dataclasses import replace

    if seed is not None:
        spec = replace(spec, seed=int(seed))
    if method is not None:
        if method not in METHODS:
            raise ParameterError(invalid("method", method, "is not known", f"use one of {list(METHODS)}"))
        spec = replace(spec, method=method)
    if executor is not None:
        _check_executor(executor, certifier, workers)
        workers = 1  # replaced by the executor's own count once it has run the jobs
    if workers is None:
        workers = max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else
                      (os.cpu_count() or 1))
    if not isinstance(workers, int) or workers < 1:
        raise ParameterError(invalid("workers", workers, "must be an integer >= 1", "use e.g. 2"))
    caught: list[tuple[type[Warning], str]] = []
    try:
        with warnings.catch_warnings(record=True) as here:
            warnings.simplefilter("always")
            return _tune(scenario, spec, certifier, workers, progress, caught, executor)
    finally:
        _warn_once([(w.category, str(w.message)) for w in here] + caught)


def _check_executor(executor: Any, certifier: Any, workers: int | None) -> None:
    """Refuse an ``executor`` that cannot run the jobs of :func:`tune` (see its Raises)."""
    if not callable(getattr(executor, "map", None)):
        raise ParameterError(invalid(
            "executor", executor, "has no map(function, jobs, order=None, labels=None) method",
            "give one of the campaigns' executors, e.g. LocalExecutor(2) or "
            "DaskExecutor(address), or leave it out to use the local cores"))
    if certifier_handle(certifier) is not None:
        raise ParameterError(invalid(
            "certifier", certifier, "is not the default certifier, and a stand-in runs in this "
            "process only (it cannot travel to an executor's workers)", "leave certifier out "
            "(the default travels), or leave out executor (workers=1 runs in this process)"))
    if workers is not None:
        raise ParameterError(invalid(
            "workers", workers, "applies to the local processes without an executor only",
            "leave it out with executor (e.g. LocalExecutor(workers) sets its own)"))


def _where(executor: Any, workers: int, in_process: bool) -> str:
    """Where the runs of a tune went, in words (``TuneResult.executor``)."""
    if executor is not None:
        return str(getattr(executor, "description", type(executor).__name__))
    if workers == 1 or in_process:
        return "this process"
    return f"local ({workers} processes)"


def _tune(scenario: Scenario, spec: DesignSpec, certifier: Any, workers: int, progress: bool,
          caught: list[tuple[type[Warning], str]], executor: Any = None) -> TuneResult:
    """The body of :func:`tune` (its arguments checked), the runs' warnings kept in ``caught``."""
    from .._lib import progress_bar

    t0, c0 = time.perf_counter(), _cpu()
    handle = certifier_handle(certifier)  # None (the default) travels to the workers
    base = Evaluator(scenario, spec, handle)
    limits = base.limits
    # the whole spec is evaluated once on the start design before any run, so that a part that
    # cannot be computed (e.g. a worst case over a box it does not support) fails now, not as
    # "infeasible" after every evaluation of every run
    probe = base.evaluate(scenario.law)
    if probe.error is not None:
        raise ParameterError(invalid(
            "spec", scenario.name, f"cannot be evaluated on the start design: {probe.error}",
            "change the [design] table (or the scenario) so that every objective and constraint "
            "can be computed for the start design"))
    rs: tuple[int | None, ...] = spec.r_range or (None,)
    in_process = handle is not None
    jobs = [(scenario, spec, r, k, spec.method, handle, limits) for r in rs for k in range(spec.starts)]
    global_evaluations = 0
    if spec.global_method is not None:  # the global phase: its points start more local runs
        found = _global_all([(scenario, spec, r, handle, limits) for r in rs], workers, in_process,
                            caught, executor)
        global_evaluations = sum(n for _, n in found)
        jobs += [(scenario, spec, r, spec.starts + j, spec.method, handle, limits, None, None, u)
                 for r, (pts, _) in zip(rs, found, strict=True) for j, u in enumerate(pts)]
    bar = progress_bar(len(jobs) + spec.polish, f"tune {scenario.name} ({spec.method})", progress)
    runs = _run_all(jobs, workers, in_process, bar, caught, executor)
    if spec.polish:  # continue the most promising runs with a fresh budget
        top = sorted(range(len(runs)), key=lambda i: runs[i].evaluation.merit)[: spec.polish]
        more = [(scenario, spec, runs[i].r, runs[i].start, spec.method, handle, limits, runs[i].law,
                 2 * spec.max_evaluations) for i in top]
        runs += _run_all(more, workers, in_process, bar, caught, executor)
    bar.close()
    if executor is not None:
        count = getattr(executor, "workers", None)
        workers = count if isinstance(count, int) and count >= 1 else 1
    optima = distinct_optima([(run.r, SearchSpace(scenario.law, spec, run.r).encode(run.law),
                               run.evaluation.merit) for run in runs])
    order = sorted(range(len(runs)), key=lambda i: (not runs[i].evaluation.feasible,
                                                    runs[i].evaluation.merit))
    start_eval = base.evaluate(scenario.law, rigorous=True)
    tried: list[tuple[int, Evaluation]] = []
    for i in order[:_CANDIDATES]:
        ev = base.evaluate(runs[i].law, rigorous=True)
        tried.append((i, ev))
        if ev.feasible:
            break
    best_i, best_eval = choose_candidate(tried)
    status = best_eval.status
    best = runs[best_i]
    tuned = scenario.with_(law=best.law, name=f"{scenario.name}_tuned",
                           description=f"tuned from {scenario.name} by quietloop tune "
                           f"({spec.method}, seed {spec.seed}): {status}")
    table = {"start": design_report(scenario, scenario.law, spec, handle),
             "tuned": design_report(scenario, best.law, spec, handle)}
    return TuneResult(status=status, spec=spec, start=scenario, tuned=tuned, start_evaluation=start_eval,
                      evaluation=best_eval, runs=tuple(runs), best_run=best_i, limits=dict(limits),
                      seconds=time.perf_counter() - t0, cpu_seconds=_cpu() - c0, workers=workers,
                      table=table, candidates=tuple(_candidate_record(i, ev) for i, ev in tried),
                      optima=optima, global_evaluations=global_evaluations,
                      executor=_where(executor, workers, in_process))
