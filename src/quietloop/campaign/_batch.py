"""Many plants from the box, one design, with the verdict of record for each.

:func:`simulate_batch` cuts the points into tasks, simulates each task's plants as one
stack (:mod:`quietloop.simulation._batch`: shared grid, per-plant summaries, every core)
and adds, in the same worker, what the summaries cannot say alone: whether each plant is
stable.

The stability verdict per plant comes from one function, :func:`stability_verdict`: the
certified argument-principle test ``quietloop.analysis._certificate._certificate.point_stability``
(the certified roots where it cannot decide), or with ``verdict="envelope"`` the simulated
envelope, which is a search result and misses slowly growing modes.
``BatchResult.verdict`` names the test asked for and ``BatchResult.decided_by`` what
decided each plant.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import positive_int
from .._model import ParameterBox, closed_loop
from ..simulation import (
    ENVELOPE_GROWTH,
    STENCIL_NODES,
    StackTask,
    aligned_step,
    default_step,
    refuse_events,
    run_task,
    share_tasks,
    shutdown_workers,
    single_threaded_blas,
)

__all__ = ["BatchResult", "judged_task", "shutdown_workers", "simulate_batch", "stability_verdict"]

_VERDICTS = ("auto", "certificate", "roots", "envelope")
#: most plants per task by default
_MAX_CHUNK = 250

@dataclass(frozen=True)
class BatchResult:
    """Per-plant summaries of a batch.

    Attributes
    ----------
    names : tuple of str
        Box parameter names (columns of ``points``).
    points : ndarray, shape (P, p)
    status : ndarray of str, shape (P,)
        ``"ok"``, ``"diverged"`` or ``"nonfinite"``.
    stable : ndarray of bool, shape (P,)
        The verdict named by ``verdict`` (and the run finished).
    sup_z, sup_e : ndarray, shape (P, g)
        sup ``|z^(i)|`` and sup ``|e^(i)|`` over ``late_window`` (NaN when unstable).
    growth_rate : ndarray, shape (P,)
        Growth rate of max ``|x|`` (1/s) for unstable plants, NaN otherwise.
    t_end : ndarray, shape (P,)
    abscissa : ndarray, shape (P,)
        Certified spectral abscissa (1/s) of each loop with ``verdict="roots"`` (NaN where
        the root search failed: unknown), else NaN.
    late_window : tuple of float
    dt : float
    states : list of ndarray or None
        Saved states per plant when asked for.
    verdict : str
        The test asked for: ``"certificate"`` (the certified test: the argument principle,
        the certified roots where it cannot decide), ``"roots"`` (rightmost roots) or
        ``"envelope"`` (a simulation search result).  ``decided_by`` says which decided
        each plant.
    path : ndarray of str, shape (P,)
        ``"split"`` or ``"direct"`` per plant.
    sup_u : ndarray, shape (P,)
        sup ``|u|`` over the late window (NaN when unstable).
    envelope_stable : ndarray of bool, shape (P,)
        The envelope test's own verdict, kept beside a certified one.
    decided_by : ndarray of str, shape (P,), optional
        What decided each plant (:func:`stability_verdict` with ``per_plant=True``):
        ``"argument principle"``, ``"roots"``, ``"envelope (search)"``, ``"certificate"`` (a
        test that reports booleans only), ``"invalid plant"``, ``"simulation diverged"``, or
        ``"undecided"``: neither stable nor unstable was shown (``stable`` is False there,
        and the plant is not counted unstable).
    """

    names: tuple[str, ...]
    points: np.ndarray
    status: np.ndarray
    stable: np.ndarray
    sup_z: np.ndarray
    sup_e: np.ndarray
    growth_rate: np.ndarray
    t_end: np.ndarray
    abscissa: np.ndarray
    late_window: tuple[float, float]
    dt: float
    states: list[np.ndarray] | None = field(default=None, repr=False)
    verdict: str = "envelope"
    path: np.ndarray | None = None
    sup_u: np.ndarray | None = None
    envelope_stable: np.ndarray | None = None
    decided_by: np.ndarray | None = None

    @property
    def undecided(self) -> np.ndarray:
        """Per plant: neither stable nor unstable was shown (all False without ``decided_by``)."""
        if self.decided_by is None:
            return np.zeros(self.stable.shape, bool)
        return np.asarray(self.decided_by) == "undecided"

    @property
    def fraction_unstable(self) -> float:
        """Share of plants found unstable (not stable, and not undecided)."""
        return float(np.mean(~self.stable & ~self.undecided)) if self.stable.size else float("nan")

    @property
    def fraction_undecided(self) -> float:
        """Share of plants that no test decided."""
        return float(np.mean(self.undecided)) if self.stable.size else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary statistics (not the per-plant arrays)."""
        ok = self.stable
        out = {
            "plants": int(self.points.shape[0]), "fraction_unstable": self.fraction_unstable,
            "late_window": list(self.late_window), "dt": self.dt, "verdict": self.verdict,
            "max_sup_z": np.nanmax(self.sup_z[ok], axis=0).tolist() if ok.any() else None,
            "max_sup_e": np.nanmax(self.sup_e[ok], axis=0).tolist() if ok.any() else None,
        }
        if self.decided_by is not None:
            labels, counts = np.unique(np.asarray(self.decided_by, dtype=str), return_counts=True)
            out["fraction_undecided"] = self.fraction_undecided
            out["decided_by"] = {str(k): int(n) for k, n in zip(labels, counts, strict=True)}
        return out

    def plot(self, ax: Any = None) -> Any:
        """Histograms of log10 sup ``|e^(i)|`` over the stable plants.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Axes to draw on (a new figure otherwise).

        Returns
        -------
        matplotlib Axes
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(7, 4))
        for i in range(self.sup_e.shape[1]):
            vals = self.sup_e[self.stable, i]
            ax.hist(np.log10(vals[vals > 0]), bins=40, alpha=0.5, label=f"e{i}")
        ax.set_xlabel("log10 sup |e^(i)| over the late window")
        ax.set_ylabel("plants")
        ax.legend()
        return ax


def _certified_test() -> Any:
    """``point_stability`` of the certificate module, or None where it is not installed."""
    try:
        from ..analysis import point_stability
    except ImportError:
        return None
    return point_stability


def stability_verdict(box: ParameterBox, law: Any, points: np.ndarray, finished: np.ndarray,
                      envelope: np.ndarray, verdict: str, *, per_plant: bool = False) -> tuple:
    """Stability of each plant: ``(stable, abscissa, what decided)``.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    points : ndarray, shape (P, p)
    finished : ndarray of bool
        The run reached the horizon (a diverged run is unstable whatever the test).
    envelope : ndarray of bool
        The envelope test: no growth over the late window.
    verdict : {"auto", "certificate", "roots", "envelope"}
        ``"certificate"``: certified argument-principle test
        (``quietloop.analysis._certificate._certificate.point_stability``: the certified roots where the
        argument principle cannot decide); ``"roots"``: the certified rightmost characteristic
        root of each loop (about 0.1 s a plant): stable only below ``-STABILITY_TOL``, unstable
        only above ``+STABILITY_TOL``, otherwise (or where the search failed) undecided;
        ``"envelope"``: the simulation only; ``"auto"``: the certificate where it is
        installed, else the envelope.
    per_plant : bool
        Also return the per-plant labels of what decided.

    Returns
    -------
    stable : ndarray of bool
        Shown stable (and the run finished); False also where undecided.
    abscissa : ndarray of float
        Certified rightmost root per plant with ``"roots"`` (NaN where unknown), else NaN.
    decided : str
        The test asked for (``"certificate"``, ``"roots"`` or ``"envelope"``).
    labels : ndarray of str
        Only with ``per_plant``: what decided each plant (see :class:`BatchResult`'s
        ``decided_by``; ``"undecided"`` where nothing did).
    """
    P = len(points)
    abscissa = np.full(P, np.nan)
    finished = np.asarray(finished, dtype=bool)

    def label(result: Any) -> str:  # which part of the certified test decided one plant
        if result.method == "argument principle":
            return "argument principle"
        if result.certified and result.abscissa == np.inf:
            return "invalid plant"
        if result.stable or result.unstable:
            return "roots"
        return "undecided"  # the root search failed, or a certified abscissa within the tolerance

    def done(ok: np.ndarray, bad: np.ndarray, labels: Any, decided: str) -> tuple:
        labels = np.array(labels, dtype=object)
        # a run that diverged is unstable whatever the test, unless the test showed it first
        labels[~finished & ~bad] = "simulation diverged"
        stable = finished & ok
        out = (stable, abscissa, decided)
        return (*out, labels.astype(str)) if per_plant else out

    if verdict in ("auto", "certificate"):
        test = _certified_test()
        if test is not None:
            from ..analysis import certifier as certificate

            if test is getattr(certificate, "point_stability", None):
                from ..analysis import points_stability

                # the installed test's own per-plant results, to say which part decided
                results = points_stability(box, law, points)
                ok = np.array([r.stable for r in results], dtype=bool)
                bad = np.array([r.unstable for r in results], dtype=bool)
                return done(ok, bad, [label(r) for r in results], "certificate")
            ok = np.asarray(test(box, law, points), dtype=bool)  # booleans only
            return done(ok, ~ok, ["certificate"] * P, "certificate")
        if verdict == "certificate":
            raise ParameterError(invalid("verdict", verdict, "needs the certificate's "
                                         "point_stability, which is not installed",
                                         'use verdict="roots" or "envelope"'))
    if verdict == "roots":
        from ..analysis import STABILITY_TOL, loop_abscissa

        abscissa = np.array([loop_abscissa(box, law, p) for p in points], dtype=float)
        ok = abscissa < -STABILITY_TOL  # NaN (unknown) is neither
        bad = abscissa > STABILITY_TOL
        return done(ok, bad, np.where(ok | bad, "roots", "undecided"), "roots")
    envelope = np.asarray(envelope, dtype=bool)
    return done(envelope, ~envelope, ["envelope (search)"] * P, "envelope")


def judged_task(task: StackTask, verdict: str) -> dict[str, Any]:
    """:func:`~quietloop.simulation._batch.run_task` plus the stability verdict of its plants.

    Parameters
    ----------
    task : StackTask
        Its scenario a Scenario or its plain data (rebuilt here, in the worker).
    verdict : {"auto", "certificate", "roots", "envelope"}
        The test of :func:`stability_verdict`.

    Returns
    -------
    dict of str to list
        The summaries of ``run_task`` with ``stable``, ``abscissa``, ``verdict`` (one entry:
        the test asked for) and ``decided_by`` added.
    """
    if isinstance(task.scenario, dict):  # sent to a worker process as plain data
        from .._scenario import scenario_from_dict

        task = replace(task, scenario=scenario_from_dict(task.scenario))
    with single_threaded_blas():
        out = run_task(task)
        stable, abscissa, decided, labels = stability_verdict(
            task.box, task.scenario.law, np.atleast_2d(np.asarray(task.points, dtype=float)),
            np.array(out["finished"], dtype=bool), np.array(out["envelope"], dtype=bool), verdict,
            per_plant=True)
    out["stable"] = stable.tolist()
    out["abscissa"] = abscissa.tolist()
    out["verdict"] = [decided]
    out["decided_by"] = labels.tolist()
    return out


def simulate_batch(
    scenario: Any,
    box: ParameterBox | None = None,
    *,
    points: np.ndarray | None = None,
    samples: int | None = None,
    seed: int = 0,
    late_window: tuple[float, float] | None = None,
    dt: float | None = None,
    rtol: float | None = None,
    interpolation: str = "quintic",
    workers: int | None = None,
    chunk: int | None = None,
    threshold: float = 1e8,
    save_every: int = 10,
    keep_states: bool = False,
    certify: bool = False,
    verdict: str = "auto",
    growth_tol: float = ENVELOPE_GROWTH,
    path: str = "auto",
) -> BatchResult:
    """Simulate one design on many plants of the box.

    Parameters
    ----------
    scenario : Scenario
        Design, signals, initial condition; its ``t_final`` is the horizon
        unless ``late_window`` ends elsewhere.
    box : ParameterBox, optional
        Default: the scenario's box.
    points : ndarray, shape (P, p), optional
        Parameter points in ``box.names`` order; or give ``samples``.
    samples : int, optional
        Number of seeded uniform samples of the box.
    seed : int
        Seed of the samples.
    late_window : (float, float), optional
        Window of the summaries (default: the last half of the horizon).
    dt : float, optional
        Step (default :func:`default_step` of the first plant's loop for ``rtol``).
    rtol : float, optional
        Accuracy target of the default step (default: the scenario's, else
        :data:`quietloop.simulation._accuracy.DEFAULT_RTOL`); ``dt`` wins.
    interpolation : {"cubic", "quintic"}
    workers : int, optional
        Cores (default: every core): ``workers - 1`` worker processes and this
        one, which works while they start; 1 runs in this process only.
    chunk : int, optional
        Plants per task.  Default: at least eight tasks a core (one task in
        this process with one worker), at most 250 plants a task: the stacked
        engine's per-task cost (about 6 ms) is then a few per cent, and the
        last tasks are short enough for the cores to finish together.
    threshold : float
        Divergence threshold on max ``|x_i|``.
    save_every : int
        Stride of the saved states used for the summaries.
    keep_states : bool
        Also return the saved states of every plant.
    certify : bool
        Same as ``verdict="roots"``: decide stability by the rightmost
        characteristic root of each loop
        (:func:`quietloop.analysis._certificate._robust.loop_abscissa`, about 0.1 s a plant).
    verdict : {"auto", "certificate", "roots", "envelope"}
        What decides ``stable`` (:func:`stability_verdict`).  A slowly growing
        mode (abscissa ~1e-3 1/s) is invisible to the envelope of a 20 s run
        under the forced response; the certificate and the roots see it.
    growth_tol : float
        Envelope growth (1/s) over the late window above which the envelope
        test calls a finished run unstable.
    path : {"auto", "direct"}
        ``"auto"``: the split path wherever it applies (as
        :func:`quietloop.simulation.simulate`); ``"direct"``: every plant on the
        direct path (for checks and comparisons).

    Returns
    -------
    BatchResult
    """
    if box is not None and not isinstance(box, ParameterBox):
        raise ParameterError(invalid("box", type(box).__name__, "is not a ParameterBox",
                                     "pass the plants' parameter points as points=..., or a "
                                     "ParameterBox as box"))
    box = box if box is not None else scenario.box
    if box is None:
        raise ParameterError(invalid("box", None, "is missing", "give a ParameterBox or a scenario with one"))
    if points is None:
        if samples is None or int(samples) != samples or samples <= 0:
            raise ParameterError(invalid("samples", samples, "must be an integer > 0",
                                         "pass e.g. samples=10000, or explicit points"))
        points = box.sample(int(samples), seed)
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if points.shape[1] != box.dimension:
        raise ParameterError(invalid("points", points.shape, f"need {box.dimension} columns "
                                     f"{list(box.names)}", "pass points in box.names order"))
    if interpolation not in STENCIL_NODES:
        raise ParameterError(invalid("interpolation", interpolation, "is not known",
                                     f"use one of {sorted(STENCIL_NODES)}"))
    if verdict not in _VERDICTS:
        raise ParameterError(invalid("verdict", verdict, "is not known", f"use one of {list(_VERDICTS)}"))
    verdict = "roots" if certify else verdict
    if path not in ("auto", "direct"):
        raise ParameterError(invalid("path", path, "is not known", 'use "auto" or "direct"'))
    t_final = scenario.t_final if late_window is None else late_window[1]
    late = (t_final / 2, t_final) if late_window is None else (float(late_window[0]),
                                                               float(late_window[1]))
    refuse_events(scenario)
    first = closed_loop(box.plant_at(points[0]), scenario.law)
    if dt is None:
        rtol = scenario.rtol if rtol is None else rtol
        step = default_step(first, t_final, rtol=rtol, interpolation=interpolation)
    else:
        step = aligned_step(first.tau, dt, dt)
    workers = os.cpu_count() or 1 if workers is None else int(workers)
    if chunk is None:
        share = len(points) if workers <= 1 else -(-len(points) // (8 * workers))
        chunk = int(min(_MAX_CHUNK, max(1, share)))
    else:
        chunk = positive_int("chunk", chunk, "pass e.g. chunk=200, or leave it out")
    tasks = [StackTask(scenario, box, points[i: i + chunk], step, STENCIL_NODES[interpolation], late,
                       late[1], threshold, save_every, keep_states, growth_tol, False, path)
             for i in range(0, len(points), chunk)]
    if workers <= 1 or len(tasks) == 1:
        parts = [judged_task(t, verdict) for t in tasks]
    else:
        from .._scenario import scenario_to_dict

        data = scenario_to_dict(scenario)
        parts = share_tasks(partial(judged_task, verdict=verdict),
                            [replace(t, scenario=data) for t in tasks], workers)

    def cat(key: str) -> np.ndarray:
        return np.array([v for part in parts for v in part[key]])

    return BatchResult(
        names=tuple(box.names), points=points, status=cat("status"), stable=cat("stable").astype(bool),
        sup_z=cat("sup_z"), sup_e=cat("sup_e"), growth_rate=cat("growth"), t_end=cat("t_end"),
        abscissa=cat("abscissa").astype(float),
        late_window=late, dt=step,
        states=[s for part in parts for s in part["states"]] if keep_states else None,
        verdict=parts[0]["verdict"][0], path=cat("path"), sup_u=cat("sup_u").astype(float),
        envelope_stable=cat("envelope").astype(bool), decided_by=cat("decided_by").astype(str),
    )
