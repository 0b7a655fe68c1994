"""Runs on the grid: one part of a simulation, by the split or the direct path, and the parts
combined into its result.

:func:`split_plan` decides the path of a run (the split path where the inputs' tones can be
taken out exactly, :mod:`quietloop.simulation._split`); :func:`run_part` runs it
(:func:`run_split` for one loop on the split path, or
:func:`~quietloop.simulation._run_grid.integrate` on the direct path) and forms its outputs;
:func:`combined_result` adds the zero-state responses of later impulses and steps to the base
run, as one :class:`~quietloop.simulation._result.SimulationResult`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._model import Signal
from .._systems import DelaySystem
from ._inputs import plan_inputs
from ._kernel import STATUS_OK
from ._loop_stack import ForcedStack, LoopStack
from ._output_sums import output_values
from ._result import SimulationResult, Status
from ._run_grid import Grid, integrate, prepare_grid
from ._split import ForcedResponse, plan_split
from ._stack import split_stack

__all__ = ["RunPart", "combined_result", "run_part", "run_split", "split_plan"]


@dataclass(frozen=True)
class RunPart:
    """One run on the grid: what :func:`combined_result` needs of it."""

    t: np.ndarray  # the grid
    N: int  # steps of the grid
    k_end: int
    status: int
    idx: np.ndarray  # saved grid indices
    X: np.ndarray
    Y: np.ndarray
    how: dict[str, str]
    path: str
    reason: str
    coarse: dict[str, Any]
    delay_steps: list[int]


def split_plan(system: DelaySystem, signals: list[Signal], history: Any, path: str,
               exact_inputs: bool | None) -> tuple[Any, Any, str]:
    """(forced response or None, constant history, why): the path a run will take.

    Parameters
    ----------
    system : DelaySystem
        The system to run.
    signals : list of Signal
        Its inputs without their impulses and steps.
    history : None, float, array_like or callable
        The delay channels' history.
    path : {"auto", "split", "direct"}
        The path asked for.
    exact_inputs : bool or None
        As :func:`~quietloop.simulation.simulate` takes it (False: interpolated inputs, the
        direct path).

    Returns
    -------
    (ForcedResponse or None, numpy.ndarray or None, str)
        The forced response of the split path (None: the direct path), the constant history
        it starts from, and why the path was taken.

    Raises
    ------
    ParameterError
        If ``path="split"`` was asked for where it cannot run.
    """
    if path == "direct":
        return None, None, "path='direct' asked for"
    if exact_inputs is False:
        forced, hist_c, reason = None, None, "exact_inputs=False asked for interpolated inputs"
    else:
        forced, hist_c, reason = plan_split(system, signals, history)
    if forced is None and path == "split":
        raise ParameterError(invalid("path", path, f"cannot run here: {reason}",
                                     'use path="auto" or "direct"'))
    return forced, hist_c, reason


def run_part(system: DelaySystem, t_final: float, signals: list[Signal], x_init: np.ndarray,
             history: Any, step: float, nodes: int, threshold: float, save_every: int,
             exact_inputs: bool | None, plan: tuple[Any, Any, str]) -> RunPart:
    """One run on the grid of ``step`` (inside
    :func:`~quietloop.simulation._engine.single_threaded_blas`), by the path ``plan`` chose.

    Parameters
    ----------
    system : DelaySystem
        The system to run.
    t_final : float
        Horizon in seconds.
    signals : list of Signal
        Its inputs (without impulses and steps), in ``system.inputs`` order.
    x_init : numpy.ndarray
        Initial state.
    history : None, float, array_like or callable
        The delay channels' history.
    step : float
        The step, aligned with the delays.
    nodes : int
        Stencil width of the delayed-signal interpolation.
    threshold : float
        The run stops when ``max |x_i|`` exceeds it.
    save_every : int
        Keep every ``save_every``-th grid point.
    exact_inputs : bool or None
        Integrate the inputs with a generator exactly (direct path).
    plan : (ForcedResponse or None, numpy.ndarray or None, str)
        The path, from :func:`split_plan`.

    Returns
    -------
    RunPart
    """
    grid = prepare_grid(system, t_final, step, nodes, history)  # validates the history
    forced, hist_c, reason = plan
    coarse: dict[str, Any] = {}
    if forced is not None:
        run = run_split(system, grid, forced, hist_c, x_init, threshold, save_every)
        k_end, status, idx, X, V, U_idx, coarse = run
        how = {name: "exact (forced response)" for name in system.inputs}
    else:
        inputs_plan = plan_inputs(system, signals, grid.t, exact_inputs)
        raw = integrate(system, grid, inputs_plan, x_init, threshold, save_every)
        k_end, status, X, idx, V = raw.k_end, raw.status, raw.X, raw.idx, raw.V
        U_idx = inputs_plan.U[idx]
        how = inputs_plan.how
    # outputs by the batch's own sums (output_values): a plant's outputs and sups are the same
    # numbers whichever path (a single run, a task of a batch or campaign) computed them
    Y = np.empty((X.shape[0], system.C1.shape[0]))
    output_values(*(np.ascontiguousarray(a, dtype=float)[None]
                    for a in (X, U_idx, V, system.C1, system.D11, system.D12)), Y[None])
    return RunPart(grid.t, grid.N, int(k_end), int(status), idx, X, Y, how,
                 "split" if forced is not None else "direct", reason, coarse, grid.m.tolist())


_SEVERITY = {Status.OK: 0, Status.DIVERGED: 1, Status.NONFINITE: 2}


def combined_result(system: DelaySystem, base: RunPart, shifted: list[tuple[int, RunPart]],
                    t_final: float, step: float, threshold: float, save_every: int,
                    interpolation: str, rtol: float | None, events: list[dict[str, Any]]
                    ) -> SimulationResult:
    """The base run plus the shifted event responses, as one result (the worst status wins,
    the arrays stop where the first part stopped).

    Parameters
    ----------
    system : DelaySystem
        The system that ran.
    base : RunPart
        The run of its initial state and regular inputs.
    shifted : list of (int, RunPart)
        The zero-state response of each later impulse or step and the grid index it starts at.
    t_final : float
        Horizon asked for.
    step : float
        The step of every part.
    threshold : float
        The divergence threshold.
    save_every : int
        The stride of the saved points.
    interpolation : str
        The delayed signals' stencil.
    rtol : float or None
        The accuracy target the step was chosen for (None: an explicit ``dt``).
    events : list of dict
        The impulses and steps applied.

    Returns
    -------
    SimulationResult
    """
    status = Status.from_code(base.status)
    k_end = base.k_end
    for k0, part in shifted:
        k_end = min(k_end, k0 + part.k_end)
        st = Status.from_code(part.status)
        if part.status != STATUS_OK and _SEVERITY[st] >= _SEVERITY[status]:
            status = st
    if status is Status.OK and k_end < base.N:  # a part stopped early: cannot be OK
        status = Status.DIVERGED
    n_kept = int(np.searchsorted(base.idx, k_end, side="right"))  # saved indices increase
    idx, X, Y = base.idx[:n_kept], base.X[:n_kept], base.Y[:n_kept]
    if shifted:
        X, Y = X.copy(), Y.copy()
    for k0, part in shifted:
        rows = idx >= k0
        X[rows] += part.X[idx[rows] - k0]
        Y[rows] += part.Y[idx[rows] - k0]
    if status is Status.NONFINITE:
        good = np.all(np.isfinite(X), axis=1)
        X, Y, idx = X[good], Y[good], idx[good]
    how = dict(base.how)
    for ev in events:
        how[ev["input"]] = f"{how[ev['input']]} + {ev['kind']} at t = {ev['time']:g} (exact)"
    meta: dict[str, Any] = {
        "inputs": how, "steps": base.N, "delay_steps": base.delay_steps, "save_every": save_every,
        "interpolation": interpolation, "path": base.path, "path_reason": base.reason,
        "rtol": rtol, **base.coarse}
    if events:
        meta["events"] = events
    return SimulationResult(
        time=base.t[idx],
        outputs={name: Y[:, i] for i, name in enumerate(system.outputs)},
        states=X,
        state_names=system.states,
        status=status,
        t_end=float(base.t[k_end]),
        t_final=float(t_final),
        dt=float(step),
        threshold=float(threshold),
        meta=meta,
        path=base.path,
    )


def run_split(system: DelaySystem, grid: Grid, forced: ForcedResponse, hist_c: np.ndarray,
              x_init: np.ndarray, threshold: float, save_every: int) -> tuple:
    """The split path on ``grid``: (k_end, status, saved indices, states, delayed signals,
    inputs, meta); a stack of one loop for :func:`~quietloop.simulation._stack.split_stack`.

    Parameters
    ----------
    system : DelaySystem
        The loop, retarded.
    grid : Grid
        Its grid (:func:`~quietloop.simulation._run_grid.prepare_grid`).
    forced : ForcedResponse
        The forced response of its tone inputs (:func:`split_plan`).
    hist_c : numpy.ndarray
        The constant history of each delay channel.
    x_init : numpy.ndarray
        Initial state.
    threshold : float
        The run stops when ``max |x_i|`` exceeds it.
    save_every : int
        Keep every ``save_every``-th grid point.

    Returns
    -------
    tuple
        ``(k_end, status, idx, X, V, U, meta)``; ``meta`` gives the coarse step and the
        time the run switched to it.
    """
    out = split_stack(LoopStack.of([system]), grid, ForcedStack.of(forced), hist_c,
                      np.asarray(x_init, dtype=float)[None], threshold, save_every)
    k = int(out.n_saved[0])
    meta = {"coarse_step": float(grid.step * out.M[0]), "t_switch": float(out.t_switch[0])}
    return int(out.k_end[0]), int(out.status[0]), out.idx[:k], out.X[0, :k], out.V[0, :k], \
        out.U[:k], meta
