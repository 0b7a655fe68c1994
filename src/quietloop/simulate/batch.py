"""Many plants from the box, one design: shared grid, per-plant summaries, all cores.

The grid, the input samples and the generator states of the signals are the
same for every plant of a scenario, so they are computed once per worker;
each plant costs its closed loop, two matrix exponentials and one run of the
compiled kernel.  Only summaries are kept (stable or not, sup |z^(i)| and
sup |e^(i)| over the late window, growth rate when unstable) unless
``keep_states`` asks for the saved states too.
"""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from ..control import closed_loop, closed_loop_state
from ..errors import ParameterError, invalid
from ..plant import ParameterBox
from .engine import (
    _NODES,
    _signals,
    default_step,
    integrate,
    plan_inputs,
    prepare_grid,
    single_threaded_blas,
)
from .grid import aligned_step
from .result import Status, envelope_growth, summarize

__all__ = ["BatchResult", "simulate_batch"]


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
    stable : ndarray of bool, shape (P,), or None
        The spectral verdict of each loop
        (:func:`quietloop.analysis.stability.loop_stability`); None when the
        batch was asked not to decide stability (``stability=False``).
    sup_z, sup_e : ndarray, shape (P, g)
        sup |z^(i)| and sup |e^(i)| over ``late_window`` (NaN when unstable).
    growth_rate : ndarray, shape (P,)
        Measured growth rate of max |x| (1/s, :class:`~quietloop.simulate.RunSummary`)
        for unstable plants, NaN otherwise.
    t_end : ndarray, shape (P,)
    abscissa : ndarray, shape (P,)
        Certified spectral abscissa (1/s) of each loop.
    late_window : tuple of float
    dt : float
    states : list of ndarray or None
        Saved states per plant when asked for.
    """

    names: tuple[str, ...]
    points: np.ndarray
    status: np.ndarray
    stable: np.ndarray | None
    sup_z: np.ndarray
    sup_e: np.ndarray
    growth_rate: np.ndarray
    t_end: np.ndarray
    abscissa: np.ndarray
    late_window: tuple[float, float]
    dt: float
    states: list[np.ndarray] | None = field(default=None, repr=False)

    @property
    def fraction_unstable(self) -> float:
        """Share of plants found unstable (NaN when stability was not decided)."""
        if self.stable is None or not self.stable.size:
            return float("nan")
        return float(np.mean(~self.stable))

    @property
    def summarised(self) -> np.ndarray:
        """Plants whose summaries are kept: stable ones, or finished ones when not decided."""
        return self.stable if self.stable is not None else self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary statistics (not the per-plant arrays)."""
        ok = self.summarised
        return {
            "plants": int(self.points.shape[0]), "fraction_unstable": self.fraction_unstable,
            "late_window": list(self.late_window), "dt": self.dt,
            "max_sup_z": np.nanmax(self.sup_z[ok], axis=0).tolist() if ok.any() else None,
            "max_sup_e": np.nanmax(self.sup_e[ok], axis=0).tolist() if ok.any() else None,
        }

    def plot(self, ax: Any = None) -> Any:
        """Histograms of log10 sup |e^(i)| over the stable plants.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Axes to draw on (a new figure otherwise).
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 4))
        for i in range(self.sup_e.shape[1]):
            vals = self.sup_e[self.summarised, i]
            ax.hist(np.log10(vals[vals > 0]), bins=40, alpha=0.5, label=f"e{i}")
        ax.set_xlabel("log10 sup |e^(i)| over the late window")
        ax.set_ylabel("plants")
        ax.legend()
        return ax


def _run_chunk(args: tuple) -> dict[str, Any]:
    """Worker: simulate a chunk of box points (top level, so it pickles)."""
    with single_threaded_blas():
        return _chunk(args)


def _chunk(args: tuple) -> dict[str, Any]:
    scenario, box, pts, dt, nodes, late, threshold, save_every, keep, decide = args
    if isinstance(scenario, dict):  # sent to a worker process as plain data
        from ..config import scenario_from_dict

        scenario = scenario_from_dict(scenario)
    first = closed_loop(box.plant_at(pts[0]), scenario.law)
    grid = prepare_grid(first, late[1], dt, nodes, None)
    plan = plan_inputs(first, _signals(first, {"w": scenario.w, "f": scenario.f}), grid.t, None,
                       cache=True)
    g = scenario.plant.gamma
    out: dict[str, list] = {k: [] for k in ("status", "stable", "sup_z", "sup_e", "growth", "t_end",
                                            "states", "abscissa")}
    from ..analysis.stability import points_stability

    verdicts = points_stability(box, scenario.law, pts) if decide else [None] * len(pts)
    names = [f"z{i}" for i in range(g)] + [f"e{i}" for i in range(g)]
    for p, verdict in zip(pts, verdicts, strict=True):
        plant = box.plant_at(p)
        loop = closed_loop(plant, scenario.law)
        x0 = closed_loop_state(loop, plant, list(scenario.z0))
        run = integrate(loop, grid, plan, x0, threshold, save_every)
        t = grid.t[run.idx]
        status = Status.from_code(run.status)
        late_mask = t >= late[0] - 1e-12
        rows = [loop.outputs.index(n) for n in names]
        signals: dict[str, np.ndarray] = {}
        stable = status is Status.OK and (verdict is None or verdict.stable)
        if stable:  # only the summarised outputs are formed
            Y = (run.X[late_mask] @ loop.C1[rows].T + plan.U[run.idx[late_mask]] @ loop.D11[rows].T
                 + run.V[late_mask] @ loop.D12[rows].T)
            signals = {n: np.zeros(t.size) for n in names}
            for j, n in enumerate(names):
                signals[n][late_mask] = Y[:, j]
        summary = summarize(t, run.X, signals, status, float(grid.t[run.k_end]), late)
        out["abscissa"].append(np.nan if verdict is None else verdict.abscissa)
        if stable:
            out["sup_z"].append(np.array(summary.sups("z", g)))
            out["sup_e"].append(np.array(summary.sups("e", g)))
            out["growth"].append(np.nan)
        else:
            out["sup_z"].append(np.full(g, np.nan))
            out["sup_e"].append(np.full(g, np.nan))
            # fitted over the last half of what was run (finished or not)
            out["growth"].append(envelope_growth(t, run.X, t[-1] / 2))
        out["status"].append(str(status))
        out["stable"].append(stable)
        out["t_end"].append(summary.t_end)
        out["states"].append(run.X if keep else None)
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
    interpolation: str = "quintic",
    workers: int | None = None,
    chunk: int = 50,
    threshold: float = 1e8,
    save_every: int = 10,
    keep_states: bool = False,
    certify: bool | None = None,
    stability: bool = True,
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
        Step (default :func:`default_step` of the first plant's loop).
    interpolation : {"cubic", "quintic"}
    workers : int, optional
        Processes (default: every core); 1 runs in this process.
    chunk : int
        Plants per task.
    threshold : float
        Divergence threshold on max |x_i|.
    save_every : int
        Stride of the saved states used for the summaries.
    keep_states : bool
        Also return the saved states of every plant.
    certify : bool, optional
        Kept for old calls and ignored (a DeprecationWarning): stability is
        always the spectral verdict
        (:func:`quietloop.analysis.stability.loop_stability`), because a slowly
        growing mode (abscissa ~1e-3 1/s) is invisible in a 20 s run under the
        forced response.  It dominates the cost: 10 to 55 times a 20 s run
        of a Fig. 1 plant (measured side by side on a loaded machine).
    stability : bool, optional
        Decide stability (default).  With False the batch decides nothing:
        ``stable`` is None, the summaries are kept for every finished run, and
        only the simulation is timed (what the benchmark measures).

    Returns
    -------
    BatchResult
    """
    if certify is not None:
        warnings.warn("simulate_batch(certify=...) has no effect: stability is always the "
                      "spectral verdict; drop the argument", DeprecationWarning, stacklevel=2)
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
    if interpolation not in _NODES:
        raise ParameterError(invalid("interpolation", interpolation, "is not known",
                                     f"use one of {sorted(_NODES)}"))
    t_final = scenario.t_final if late_window is None else late_window[1]
    late = (t_final / 2, t_final) if late_window is None else (float(late_window[0]),
                                                               float(late_window[1]))
    first = closed_loop(box.plant_at(points[0]), scenario.law)
    step = default_step(first, t_final) if dt is None else aligned_step(first.tau, dt, dt)
    tasks = [(scenario, box, points[i: i + chunk], step,
              _NODES[interpolation], late, threshold, save_every, keep_states, bool(stability))
             for i in range(0, len(points), chunk)]
    workers = os.cpu_count() or 1 if workers is None else int(workers)
    if workers <= 1 or len(tasks) == 1:
        parts = [_run_chunk(t) for t in tasks]
    else:
        from ..config import scenario_to_dict

        data = scenario_to_dict(scenario)
        tasks = [(data, *t[1:]) for t in tasks]
        saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
        os.environ.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        try:
            with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
                parts = list(pool.map(_run_chunk, tasks))
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def cat(key: str) -> np.ndarray:
        return np.array([v for part in parts for v in part[key]])

    return BatchResult(
        names=tuple(box.names), points=points, status=cat("status"),
        stable=cat("stable").astype(bool) if stability else None,
        sup_z=cat("sup_z"), sup_e=cat("sup_e"), growth_rate=cat("growth"), t_end=cat("t_end"),
        abscissa=cat("abscissa").astype(float),
        late_window=late, dt=step,
        states=[s for part in parts for s in part["states"]] if keep_states else None,
    )
