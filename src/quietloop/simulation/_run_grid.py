"""The grid of a run, and the direct path on it.

:func:`prepare_grid` lays the grid of a run (:class:`Grid`: aligned with the delays, with the
history buffer of :func:`history_buffer` and the stencil bounds between breakpoints);
:func:`integrate` runs the whole solution on it, step by step, in the compiled kernel
(:class:`RawRun`): the direct path, which the split path of :mod:`quietloop.simulation._split`
falls back to.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from .._systems import DelaySystem
from ._grid import breakpoint_mask, delay_steps, piece_bounds, require_grid_fits
from ._inputs import InputPlan, input_forcing
from ._kernel import run_kernel
from ._weights import delay_weights

__all__ = ["Grid", "RawRun", "history_buffer", "integrate", "prepare_grid"]


def history_buffer(history: Any, q: int, L: int, dt: float) -> np.ndarray:
    """The delay channels' history on the ``L + 1`` grid points ``-L dt .. 0``, checked.

    Parameters
    ----------
    history : None, float, array_like (q,), or callable
        As :func:`~quietloop.simulation.simulate` takes it (None: zero).
    q : int
        Number of delay channels.
    L : int
        Grid points of history before ``t = 0``.
    dt : float
        The step.

    Returns
    -------
    numpy.ndarray, shape (L + 1, q)

    Raises
    ------
    ShapeError
        If it does not give one value per channel.
    ParameterError
        If a value is not finite.
    """
    times = -dt * np.arange(L, -1, -1)  # -L dt .. 0
    if history is None:
        return np.zeros((L + 1, q))
    if callable(history):
        vals = np.asarray(history(times), dtype=float)
        if vals.shape == (L + 1,) and q == 1:
            vals = vals.reshape(L + 1, 1)
        if vals.shape != (L + 1, q):
            raise ShapeError(
                f"history(t) returned shape {vals.shape} for {L + 1} times; expected "
                f"({L + 1}, {q}) (one column per delay channel). Fix: return s(t) per channel."
            )
    else:
        arr = np.asarray(history, dtype=float).reshape(-1)
        if arr.size == 1:
            arr = np.full(q, arr[0])
        if arr.size != q:
            raise ShapeError(
                f"history has {arr.size} value(s) but the system has {q} delay channel(s). "
                "Fix: give one constant per channel, a scalar, or a callable."
            )
        vals = np.tile(arr, (L + 1, 1))
    if not np.all(np.isfinite(vals)):
        raise ParameterError(invalid("history", "non-finite values", "must be finite",
                                     "give a finite history"))
    return vals


@dataclass(frozen=True)
class Grid:
    """Time grid, delay steps, breakpoints and history: shared by systems with equal delays."""

    step: float
    N: int
    t: np.ndarray
    m: np.ndarray
    nodes: int
    L: int
    hist: np.ndarray

    @cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per grid index the last breakpoint at or before it and the first after it (the
        direct path's stencil limits; built on first use, the split path has its own)."""
        return piece_bounds(breakpoint_mask(self.m, self.N + 1, self.nodes - 1), self.N + 10)

    @property
    def lb(self) -> np.ndarray:
        """Last breakpoint <= each grid index."""
        return self.bounds[0]

    @property
    def rb(self) -> np.ndarray:
        """First breakpoint >= each grid index + 1."""
        return self.bounds[1]


def prepare_grid(system: DelaySystem, t_final: float, step: float, nodes: int, history: Any) -> Grid:
    """Grid aligned with the delays of ``system``, with history buffer and stencil bounds.

    Parameters
    ----------
    system : DelaySystem
        The system (its delays set the grid's delay steps).
    t_final : float
        Horizon in seconds; the grid ends at the first point >= it.
    step : float
        The step, aligned with the delays.
    nodes : int
        Stencil width of the delayed-signal interpolation.
    history : None, float, array_like or callable
        The delay channels' history (:func:`history_buffer`).

    Returns
    -------
    Grid

    Raises
    ------
    GridMemoryError
        If the grid would not fit in memory, or a delay takes too many steps.
    ShapeError, ParameterError
        For a history that gives no finite value per channel.
    """
    require_grid_fits(system, t_final, step, nodes)  # before any array is sized by the step
    m = delay_steps(system.tau, step) if system.n_delays else np.zeros(0, dtype=np.int64)
    N = int(np.ceil(t_final / step - 1e-9))
    q = system.n_delays
    L = max(int(m.max()) + nodes // 2 if q else 0, nodes - 1)
    hist = history_buffer(history, q, L, step)
    return Grid(step, N, step * np.arange(N + 1), m, nodes, L, hist)


@dataclass(frozen=True)
class RawRun:
    """What the kernel returns, before outputs are formed."""

    status: int
    k_end: int
    X: np.ndarray  # saved states
    idx: np.ndarray  # grid indices of the saved states
    V: np.ndarray  # delayed signals at the saved points


def integrate(
    system: DelaySystem, grid: Grid, plan: InputPlan, x_init: np.ndarray, threshold: float,
    save_every: int,
) -> RawRun:
    """Discretize ``system`` on ``grid`` and run the compiled kernel (no validation here).

    Parameters
    ----------
    system : DelaySystem
        The system, retarded.
    grid : Grid
        Its grid (:func:`prepare_grid`).
    plan : InputPlan
        How its inputs enter the steps (:func:`~quietloop.simulation._inputs.plan_inputs`).
    x_init : numpy.ndarray
        Initial state.
    threshold : float
        The run stops when ``max |x_i|`` exceeds it.
    save_every : int
        Keep every ``save_every``-th grid point.

    Returns
    -------
    RawRun
    """
    Phi, F = input_forcing(system, plan, grid.step)
    Phi_d, Gam, widths, bases = delay_weights(system.A, system.B2, grid.step, grid.nodes)
    Phi = Phi_d if Phi is None else Phi
    q, m, N = system.n_delays, grid.m, grid.N
    S_in = plan.U @ system.D21.T
    X = np.zeros((N // save_every + 1, system.n_states))
    S = np.zeros((N + 1, q))
    status, k_end = run_kernel(
        np.ascontiguousarray(Phi), F, Gam, widths, bases, m, np.ascontiguousarray(system.C2),
        np.ascontiguousarray(S_in), grid.hist, grid.lb, grid.rb, x_init, float(threshold),
        save_every, 0, X, S,
    )
    n_saved = k_end // save_every + 1
    idx = save_every * np.arange(n_saved)
    V = np.zeros((n_saved, q))
    L = grid.L
    for c in range(q):
        j = idx - m[c]
        V[:, c] = np.where(j >= 0, S[np.maximum(j, 0), c], grid.hist[np.clip(L + j, 0, L), c])
    return RawRun(status, k_end, X[:n_saved], idx, V)
