"""Many plants from the box, one design: shared grid, per-plant summaries, all cores.

The grid is the same for every plant of a scenario, so it is built once per
worker.  Each plant runs on the simulator's split path where it applies (the
forced response of the tone inputs taken out exactly, the remainder on a
coarse step after the first delay intervals; see
:mod:`quietloop.simulate.split`), else on the direct path with the inputs'
samples shared.  Only summaries are kept (stable or not, sup ``|z^(i)|``,
sup ``|e^(i)|`` and sup ``|u|`` over the late window, growth rate when unstable)
unless ``keep_states`` asks for the saved states too.

The stability verdict per plant comes from one function,
:func:`stability_verdict`: the certified argument-principle test
``quietloop.analysis.certificate.point_stability`` where it is installed (the
certified roots where it cannot decide), else (or with ``verdict="envelope"``)
the simulated envelope, which is a search result and misses slowly growing
modes.  ``BatchResult.verdict`` names the test asked for and
``BatchResult.decided_by`` what decided each plant.
"""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from ..control import closed_loop
from ..errors import ParameterError, invalid
from ..simulate.engine import (
    STENCIL_NODES,
    default_step,
    input_signals,
    integrate,
    plan_inputs,
    prepare_grid,
    single_threaded_blas,
)
from ..simulate.grid import aligned_step
from ..simulate.kernel import STATUS_DIVERGED, STATUS_NONFINITE
from ..simulate.result import envelope_growth, late_growth, late_growth_many
from ..simulate.split import input_tones
from ..simulate.split_batch import LoopStack, forced_stack, split_stack, take_rows
from ..uncertainty import ParameterBox
from ..validation import positive_int

__all__ = ["BatchResult", "simulate_batch", "stability_verdict"]

_VERDICTS = ("auto", "certificate", "roots", "envelope")
#: most plants per task by default
_MAX_CHUNK = 250

_STATUS = {0: "ok", STATUS_DIVERGED: "diverged", STATUS_NONFINITE: "nonfinite"}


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
        from ..analysis.certificate import point_stability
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
        (``quietloop.analysis.certificate.point_stability``: the certified roots where the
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
            from ..analysis import certificate

            if test is getattr(certificate, "point_stability", None):
                from ..analysis.stability import points_stability

                # the installed test's own per-plant results, to say which part decided
                results = points_stability(box, law, points)
                ok = np.array([r.stable for r in results], dtype=bool)
                bad = np.array([r.unstable for r in results], dtype=bool)
                return done(ok, bad, [label(r) for r in results], "certificate")
            ok = np.asarray(test(box, law, points), dtype=bool)  # booleans only
            return done(ok, ~ok, ["certificate"] * P, "certificate")
        if verdict == "certificate":
            raise ParameterError(invalid("verdict", verdict, "needs quietloop.analysis.certificate."
                                         "point_stability, which is not installed",
                                         'use verdict="roots" or "envelope"'))
    if verdict == "roots":
        from ..analysis.robust import loop_abscissa
        from ..analysis.stability import STABILITY_TOL

        abscissa = np.array([loop_abscissa(box, law, p) for p in points], dtype=float)
        ok = abscissa < -STABILITY_TOL  # NaN (unknown) is neither
        bad = abscissa > STABILITY_TOL
        return done(ok, bad, np.where(ok | bad, "roots", "undecided"), "roots")
    envelope = np.asarray(envelope, dtype=bool)
    return done(envelope, ~envelope, ["envelope (search)"] * P, "envelope")


#: the envelope test's largest growth rate (1/s) over the late window for a run called stable
#: (a search result; the verdict of record is the certified test, see stability_verdict)
ENVELOPE_GROWTH = 0.05

_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


#: affine directions of recent loop families (see _LoopFamily)
_DIRECTIONS: dict[bytes, Any] = {}


class _LoopFamily:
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


def _run_chunk(args: tuple) -> dict[str, Any]:
    """Worker: simulate a chunk of box points (top level, so it pickles)."""
    with single_threaded_blas():
        return _chunk(args)


def _chunk(args: tuple) -> dict[str, Any]:
    scenario, box, pts, dt, nodes, window, t_final, threshold, save_every, keep, verdict, \
        growth_tol, keep_outputs, path = args
    if isinstance(scenario, dict):  # sent to a worker process as plain data
        from ..config import scenario_from_dict

        scenario = scenario_from_dict(scenario)
    g = scenario.plant.gamma
    names = [f"z{i}" for i in range(g)] + [f"e{i}" for i in range(g)] + ["u"]
    pts = np.atleast_2d(np.asarray(pts, dtype=float))
    P = len(pts)
    family = _LoopFamily(box, scenario.law, pts)
    first = family.base
    grid = prepare_grid(first, t_final, dt, nodes, None)
    rows = [first.outputs.index(n) for n in names]
    plant_idx = [first.states.index(f"plant.{st}") for st in box.plant.realization("plant").states]
    signals = input_signals(first, {"w": scenario.w, "f": scenario.f})
    # closed_loop_state: the plant at z0, the rest at zero.  With u and its derivatives zero at
    # t = 0 the plant's state is z0 padded, whatever its coefficients: one for every plant,
    # unless z0 is written in the box's parameters (e.g. "-ks" after an impulse on a mass)
    x0s = np.zeros((P, first.n_states))
    if all(isinstance(v, float) for v in scenario.z0):
        x0s[:, plant_idx] = box.plant_at(pts[0]).initial_state(list(scenario.z0))
    else:
        for j, p in enumerate(pts):
            x0s[j, plant_idx] = box.plant_at(p).initial_state(list(scenario.z0_values(p)))
    stack = family.stack(pts)
    on_split = np.zeros(P, bool)
    if path != "direct" and first.n_delays:
        omegas, U, _ = input_tones(first, signals)
        if omegas is not None:
            forced = forced_stack(stack, omegas, U)
            on_split = forced.split_ok
    # per plant: (t, X, V, U) up to where the run stopped, and the kernel status / last index
    runs: list[Any] = [None] * P
    C1, D11, D12 = stack.C1[:, rows], stack.D11[:, rows], stack.D12[:, rows]
    sup_all = np.full((P, len(rows)), np.nan)
    growth_all = np.full(P, np.nan)
    summarised = np.zeros(P, bool)  # sups and growth already formed in the stacked operations
    if on_split.any():
        sel = np.flatnonzero(on_split)
        # without kept states or outputs only the late window is formed
        t_from = 0.0 if keep or keep_outputs else window[0]
        so = split_stack(stack.take(sel), grid, forced.take(sel), np.zeros(first.n_delays), x0s[sel],
                         threshold, save_every, t_from=t_from)
        t_saved = grid.t[so.idx]
        late = np.flatnonzero(_in_window(t_saved, window))
        done = np.flatnonzero(so.status == 0)
        if done.size:  # the finished runs' sups and growth in a few stacked operations
            d = sel[done]
            Xl, Vl = (take_rows(take_rows(a, done), late, axis=1) for a in (so.X, so.V))
            Y = (Xl @ np.swapaxes(C1[d], 1, 2) + take_rows(so.U, late) @ np.swapaxes(D11[d], 1, 2)
                 + Vl @ np.swapaxes(D12[d], 1, 2))
            sup_all[d] = np.max(np.abs(Y), axis=1)
            growth_all[d] = late_growth_many(t_saved[late], Xl)
            summarised[d] = True
        for j, p in enumerate(sel):
            k = so.n_saved[j]
            runs[p] = (int(so.status[j]), int(so.k_end[j]), so.idx[:k], so.X[j, :k], so.V[j, :k],
                       so.U[:k])
    plan = None
    for p in np.flatnonzero(~on_split):
        loop = stack.member(p)  # built with the stack already
        if plan is None:  # the inputs' samples, shared by the plants on the direct path
            plan = plan_inputs(loop, signals, grid.t, None, cache=True)
        run = integrate(loop, grid, plan, x0s[p], threshold, save_every)
        runs[p] = (run.status, run.k_end, run.idx, run.X, run.V, plan.U[run.idx])
    keys = ("status", "envelope", "finished", "sup_z", "sup_e", "sup_u", "growth", "t_end",
            "states", "path", "outputs")
    out: dict[str, list] = {k: [] for k in keys}
    for p in range(P):
        status, k_end, idx, X, V, U = runs[p]
        t = grid.t[idx]
        ok = status == 0
        late = _in_window(t, window)
        if ok:
            growth = growth_all[p] if summarised[p] else late_growth(t[late], X[late])
        else:
            growth = envelope_growth(t, X, t[-1] / 2)
        out["envelope"].append(ok and growth <= growth_tol)
        out["finished"].append(ok)
        Y = None
        if keep_outputs or (ok and not summarised[p]):
            Y = X @ C1[p].T + U @ D11[p].T + V @ D12[p].T
        if ok:
            sup = sup_all[p] if summarised[p] else np.max(np.abs(Y[late]), axis=0)
            out["sup_z"].append(sup[:g])
            out["sup_e"].append(sup[g: 2 * g])
            out["sup_u"].append(sup[2 * g])
        else:
            out["sup_z"].append(np.full(g, np.nan))
            out["sup_e"].append(np.full(g, np.nan))
            out["sup_u"].append(np.nan)
        out["growth"].append(growth)
        out["status"].append(_STATUS.get(status, "ok"))
        out["t_end"].append(float(grid.t[k_end]))
        out["states"].append(X if keep else None)
        out["path"].append("split" if on_split[p] else "direct")
        out["outputs"].append((t, Y) if keep_outputs else None)
    stable, abscissa, decided, labels = stability_verdict(
        box, scenario.law, pts, np.array(out["finished"], dtype=bool),
        np.array(out["envelope"], dtype=bool), verdict, per_plant=True)
    out["stable"] = stable.tolist()
    out["abscissa"] = abscissa.tolist()
    out["verdict"] = [decided]
    out["decided_by"] = labels.tolist()
    return out


def _share(tasks: list[tuple], workers: int) -> list[dict[str, Any]]:
    """Run the tasks on ``workers`` cores: ``workers - 1`` processes and this one.

    Every task is queued on the pool; this process takes tasks from the other end of the
    queue, each one it can still withdraw (``Future.cancel``), while the pool starts up and
    works from the front.  So no core waits for a worker process to import the library, and
    the two ends meet wherever the work splits.  The results are in task order.
    """
    parts: list[Any] = [None] * len(tasks)
    with ProcessPoolExecutor(workers - 1, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_run_chunk, t) for t in tasks]
        for i in range(len(tasks) - 1, -1, -1):
            if not futures[i].cancel():
                break  # the pool has it (or has done it): the ends met
            parts[i] = _run_chunk(tasks[i])
        for i, fut in enumerate(futures):
            if parts[i] is None:
                parts[i] = fut.result()
    return parts


def _refuse_events(scenario: Any) -> None:
    """The batch runs sums of tones and constants: an impulse or a later step is refused by name."""
    from ..signals import Impulse, Step

    for key in ("w", "f"):
        sig = getattr(scenario, key)
        parts = getattr(sig, "parts", (sig,))
        if any(isinstance(p, Impulse) or (isinstance(p, Step) and p.time > 0) for p in parts):
            raise ParameterError(invalid(
                f"scenario.{key}", type(sig).__name__, "holds an impulse or a step after t = 0, "
                "which the batch (one stacked run per task) does not superpose",
                "simulate such plants one by one with Scenario.simulate (exact superposition), or "
                "write an impulse at t = 0 as the jump of the initial state z0"))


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
        :data:`quietloop.simulate.accuracy.DEFAULT_RTOL`); ``dt`` wins.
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
        (:func:`quietloop.analysis.robust.loop_abscissa`, about 0.1 s a plant).
    verdict : {"auto", "certificate", "roots", "envelope"}
        What decides ``stable`` (:func:`stability_verdict`).  A slowly growing
        mode (abscissa ~1e-3 1/s) is invisible to the envelope of a 20 s run
        under the forced response; the certificate and the roots see it.
    growth_tol : float
        Envelope growth (1/s) over the late window above which the envelope
        test calls a finished run unstable.
    path : {"auto", "direct"}
        ``"auto"``: the split path wherever it applies (as
        :func:`quietloop.simulate.simulate`); ``"direct"``: every plant on the
        direct path (for checks and comparisons).

    Returns
    -------
    BatchResult
    """
    box = box or scenario.box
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
    _refuse_events(scenario)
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
    tasks = [(scenario, box, points[i: i + chunk], step, STENCIL_NODES[interpolation], late, late[1],
              threshold, save_every, keep_states, verdict, growth_tol, False, path)
             for i in range(0, len(points), chunk)]
    if workers <= 1 or len(tasks) == 1:
        parts = [_run_chunk(t) for t in tasks]
    else:
        from ..config import scenario_to_dict

        data = scenario_to_dict(scenario)
        tasks = [(data, *t[1:]) for t in tasks]
        saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        try:
            parts = _share(tasks, workers)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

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
