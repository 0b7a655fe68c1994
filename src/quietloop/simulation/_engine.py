"""``simulate``: fixed-step integration of a retarded delay system.

Method
------
The grid ``t_k = k dt`` is aligned with every delay (``tau_c = m_c dt``).
Over each step the LTI part is integrated exactly with the matrix
exponential; what is approximated is only how the signals entering the step
are represented between grid points:

* inputs with an exact linear generator (sinusoid sums, constants: see
  :meth:`quietloop._model._signal_base.Signal.exosystem`) are integrated *exactly* by
  augmenting the state with the generator;
* other inputs are interpolated by cubic Lagrange polynomials through their
  grid samples;
* delayed signals ``v_c(t) = s_c(t - tau_c)`` are interpolated by quintic
  (or cubic) polynomials through stored values of ``s`` that never straddle a
  point where ``s`` may lose smoothness (t = 0 and sums of delays).

The error is therefore O(dt^6) (O(dt^4)) in the smooth parts, and zero for
delay-free systems driven by sinusoids.  The exponential handles stiff loops
(observer gains ~1e8) without any step restriction.

Unless ``dt`` is given, the step comes from an accuracy target ``rtol`` (default 1e-6,
relative to each signal's peak) through the step model of :mod:`quietloop.simulation._accuracy`.
Impulses and steps in the inputs are applied exactly, as jumps of the state and by
superposition of shifted zero-state runs (:mod:`quietloop.simulation._events`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np

from .._errors import GridAlignmentError, ParameterError, ShapeError, invalid
from .._model import Constant, Signal, Zero, as_signal
from .._systems import DelaySystem, polynomial_input_integrals, stencil_weights
from ._accuracy import check_rtol, step_target, tone_weights
from ._arguments import check_run_arguments
from ._events import Event, split_events
from ._grid import aligned_step, breakpoint_mask, delay_steps, piece_bounds, require_grid_fits
from ._kernel import STATUS_OK, run_kernel
from ._output_sums import output_values
from ._result import SimulationResult, Status
from ._split import forced_phasors, input_tones, plan_split
from ._stack import ForcedStack, LoopStack, split_stack
from ._weights import delay_weights

__all__ = ["STENCIL_NODES", "default_step", "input_signals", "run_split", "simulate"]

_MAX_EXO_STATES = 256
_CACHE_EXO_VALUES = 8_000_000
#: interpolation scheme -> stencil width (points) of the delayed-signal interpolation
STENCIL_NODES = {"cubic": 4, "quintic": 6}
_EXO_CHUNK = 16384
_PATHS = ("auto", "split", "direct")


def default_step(system: DelaySystem, t_final: float, rtol: float | None = None,
                 interpolation: str = "quintic") -> float:
    """Step the library picks when ``dt`` is not given: the step model for ``rtol``.

    Only the delayed signals (and inputs without a generator) are interpolated, so the step
    is set by how fast they move: ``omega dt = rtol^(1/p)`` with ``p = 6`` (quintic) or 4
    (cubic) and ``omega`` the loop's bandwidth (the spectral radius of ``A``, clipped to
    ``[5, 25] / tau_min``), at most ``t_final / 1000``, rounded down to divide every delay
    (into a 5-smooth number of steps, so that the split path finds coarse steps);
    ``min(1e-3, t_final / 1000)`` without delays (where generator inputs are exact).  The
    model, its calibration on the paper's loops and on random systems, and its limits are
    in :mod:`quietloop.simulation._accuracy`.  At the default ``rtol = 1e-6`` the paper's
    Fig. 1 loop gets ``dt = h / 60 = 8.3e-4 s``, measured 5.7e-9 from the exact solution
    relative to each state's peak (the default before the accuracy target, 2.1e-4 s, is
    about this model at ``rtol = 2.4e-10``).  :func:`simulate` tightens the step
    further for a direct-path run whose delayed signals carry input tones, and aligns it
    with the times of later impulses and steps.

    Parameters
    ----------
    system : DelaySystem
        The system to run.
    t_final : float
        Horizon in seconds.
    rtol : float, optional
        Accuracy target relative to each signal's peak (default
        :data:`~quietloop.simulation._accuracy.DEFAULT_RTOL`, 1e-6).
    interpolation : {"quintic", "cubic"}, optional
        Stencil of the delayed signals.

    Returns
    -------
    float
        Step in seconds.

    Raises
    ------
    ParameterError
        For an ``rtol`` outside (0, 1) or an unknown ``interpolation``.
    """
    if interpolation not in STENCIL_NODES:
        raise ParameterError(invalid("interpolation", interpolation, "is not a known scheme",
                                     f"use one of {sorted(STENCIL_NODES)}"))
    return aligned_step(system.tau, step_target(system, float(t_final), check_rtol(rtol),
                                                interpolation), smooth=True)


def _state_vector(system: DelaySystem, x0: Any) -> np.ndarray:
    n = system.n_states
    if x0 is None:
        return np.zeros(n)
    if isinstance(x0, Mapping):
        out = np.zeros(n)
        for key, val in x0.items():
            if key not in system.states:
                raise ParameterError(
                    invalid("x0", key, "is not a state of the system",
                            f"use names among {list(system.states)}")
                )
            out[system.states.index(key)] = float(val)
        return out
    arr = np.asarray(x0, dtype=float).reshape(-1)
    if arr.size != n:
        raise ShapeError(
            f"x0 has {arr.size} value(s) but the system has {n} state(s) {list(system.states)}. "
            "Fix: pass a vector of that length or a {state name: value} dict."
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(invalid("x0", arr.tolist(), "is not finite", "use finite values"))
    return arr


def _history_buffer(history: Any, q: int, L: int, dt: float) -> np.ndarray:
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


def input_signals(system: DelaySystem, inputs: Mapping[str, Any] | None) -> list[Signal]:
    """The system's inputs as Signals, in ``system.inputs`` order (missing ones are zero).

    Parameters
    ----------
    system : DelaySystem
    inputs : mapping of str to signal-like, optional

    Returns
    -------
    list of Signal

    Raises
    ------
    ParameterError
        For a name that is not an input of ``system``.
    """
    inputs = dict(inputs or {})
    unknown = [k for k in inputs if k not in system.inputs]
    if unknown:
        raise ParameterError(
            invalid("inputs", unknown, f"are not inputs of {system.name!r}",
                    f"use names among {list(system.inputs)}")
        )
    return [as_signal(inputs.get(name)) for name in system.inputs]


@dataclass(frozen=True)
class InputPlan:
    """How the external inputs enter the steps; shared by every system with the same inputs.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Grid.
    U : ndarray, shape (N + 1, m)
        Input values at the grid points.
    exact_idx : list of int
        Inputs integrated exactly through their generators.
    sampled_idx : list of int
        Nonzero inputs interpolated (cubic) through their samples.
    Ae : ndarray, shape (ne, ne)
        Block-diagonal generator of the exact inputs.
    Cu : ndarray, shape (len(exact_idx), ne)
        Their output maps.
    blocks : list
        The generators, for evaluating their states on the grid.
    how : dict of str to str
        What each input got, for the result's metadata.
    """

    t: np.ndarray
    U: np.ndarray
    exact_idx: list[int]
    sampled_idx: list[int]
    Ae: np.ndarray
    Cu: np.ndarray
    blocks: list[Any]
    how: dict[str, str]
    cached_states: np.ndarray | None = None

    def exo_states(self, start: int, stop: int) -> np.ndarray:
        """Generator states at grid points ``start..stop-1``."""
        if self.cached_states is not None:
            return self.cached_states[start:stop]
        return np.hstack([b.states(self.t[start:stop]) for b in self.blocks])


def plan_inputs(
    system: DelaySystem, signals: list[Signal], t: np.ndarray, exact_inputs: bool | None,
    cache: bool = False,
) -> InputPlan:
    """Decide, once, how each input is integrated and sample it on the grid."""
    U = np.column_stack([s(t) for s in signals]) if signals else np.zeros((t.size, 0))
    exos = [s.exosystem() for s in signals]
    n_exo = sum(e.A.shape[0] for e in exos if e is not None)
    use_exact = exact_inputs if exact_inputs is not None else n_exo <= _MAX_EXO_STATES
    exact_idx = [i for i, e in enumerate(exos) if use_exact and e is not None and e.A.shape[0]]
    sampled_idx = [i for i in range(len(signals)) if i not in exact_idx and np.any(U[:, i])]
    how = {name: "exact (generator)" if i in exact_idx else (
        "cubic interpolation" if i in sampled_idx else "zero")
        for i, name in enumerate(system.inputs)}
    blocks = [exos[i] for i in exact_idx]
    ne = sum(b.A.shape[0] for b in blocks)
    Ae = np.zeros((ne, ne))
    Cu = np.zeros((len(exact_idx), ne))
    r = 0
    for row, b in enumerate(blocks):
        d = b.A.shape[0]
        Ae[r: r + d, r: r + d] = b.A
        Cu[row, r: r + d] = b.C
        r += d
    if sampled_idx and t.size < 4:
        raise ParameterError(invalid("t_final", float(t[-1]), "gives fewer than 3 steps",
                                     "lengthen the run or reduce dt"))
    plan = InputPlan(t, U, exact_idx, sampled_idx, Ae, Cu, blocks, how)
    if cache and blocks and t.size * ne <= _CACHE_EXO_VALUES:
        plan = replace(plan, cached_states=plan.exo_states(0, t.size))
    return plan


def input_forcing(
    system: DelaySystem, plan: InputPlan, dt: float
) -> tuple[np.ndarray | None, np.ndarray]:
    """Propagator Phi (None when no generator input needs its own) and input contribution F (N, n)."""
    n, N = system.n_states, plan.t.size - 1
    A, B1 = system.A, system.B1
    F = np.zeros((N, n))
    Phi = None  # unless generators augment A, the caller takes it from the delay stencils
    if plan.exact_idx:
        ne = plan.Ae.shape[0]
        Aaug = np.zeros((n + ne, n + ne))
        Aaug[:n, :n] = A
        Aaug[:n, n:] = B1[:, plan.exact_idx] @ plan.Cu
        Aaug[n:, n:] = plan.Ae
        Phi_aug, _ = polynomial_input_integrals(Aaug, np.zeros((n + ne, 1)), dt, 0)
        Phi, Phi_xe = Phi_aug[:n, :n], Phi_aug[:n, n:]
        for start in range(0, N, _EXO_CHUNK):
            stop = min(N, start + _EXO_CHUNK)
            F[start:stop] += plan.exo_states(start, stop) @ Phi_xe.T
    if plan.sampled_idx:
        Bs = B1[:, plan.sampled_idx]
        Us = plan.U[:, plan.sampled_idx]
        k = np.arange(N)
        offset = np.where(k == 0, 0, np.where(k == N - 1, -2, -1))
        offsets = (0, -1, -2)
        _, weights = stencil_weights(A, Bs, dt, [np.arange(o, o + 4) for o in offsets])
        for off, W in zip(offsets, weights, strict=True):
            sel = k[offset == off]
            for j in range(4):
                F[sel] += Us[sel + off + j] @ W[j].T
    return Phi, F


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
    """Grid aligned with the delays of ``system``, with history buffer and stencil bounds."""
    require_grid_fits(system, t_final, step, nodes)  # before any array is sized by the step
    m = delay_steps(system.tau, step) if system.n_delays else np.zeros(0, dtype=np.int64)
    N = int(np.ceil(t_final / step - 1e-9))
    q = system.n_delays
    L = max(int(m.max()) + nodes // 2 if q else 0, nodes - 1)
    hist = _history_buffer(history, q, L, step)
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
    """Discretize ``system`` on ``grid`` and run the compiled kernel (no validation here)."""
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


_BLAS: list[Any] = []


def single_threaded_blas() -> Any:
    """Context limiting BLAS to one thread: the matrices here are small, and several BLAS
    threads on them only contend (3x slower measured on 2 cores)."""
    if not _BLAS:
        from threadpoolctl import ThreadpoolController

        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def simulate(
    system: DelaySystem,
    t_final: float,
    inputs: Mapping[str, Signal | float | Callable[[np.ndarray], np.ndarray] | None]
    | None = None,
    x0: Any = None,
    history: Any = None,
    dt: float | None = None,
    save_every: int = 1,
    threshold: float = 1e8,
    exact_inputs: bool | None = None,
    interpolation: str = "quintic",
    path: str = "auto",
    rtol: float | None = None,
) -> SimulationResult:
    """Simulate a retarded delay system on a fixed grid aligned with its delays.

    Parameters
    ----------
    system : DelaySystem
        Must have ``D22 = 0``.
    t_final : float
        Horizon in seconds (> 0); the grid ends at the first point >= t_final.
    inputs : mapping, optional
        ``{input name: signal}``; a signal is a :class:`~quietloop._model._signal_base.Signal`,
        a number (constant) or a callable of a time array.  Missing inputs are 0.
        :class:`~quietloop._model._signal_events.Impulse` and
        :class:`~quietloop._model._signal_events.Step` (alone or
        in sums) are applied exactly, as jumps of the state and by superposition
        (:mod:`quietloop.simulation._events`); an impulse needs an input without feedthrough
        (zero columns of ``D11`` and ``D21``).
    x0 : array_like or mapping, optional
        Initial state, a vector or ``{state name: value}`` (others 0).
    history : None, float, array_like (q,), or callable, optional
        Values of the delay-channel signals ``s(t)`` for ``t < 0`` (default 0).
        A callable takes a time array (t <= 0) and returns shape (len(t), q).
    dt : float, optional
        Step in seconds; it wins over ``rtol``.  A step that does not divide every delay is
        replaced by the nearest smaller one that does, with a ``UserWarning``; one that
        does not divide the time of a later impulse or step is refused.
    save_every : int, optional
        Keep every ``save_every``-th grid point.
    threshold : float, optional
        The run stops with status ``"diverged"`` when ``max |x_i|`` exceeds it (judged on
        each part of a run with later impulses or steps).
    exact_inputs : bool, optional
        Integrate inputs that have a generator exactly (default: yes when the
        generators have at most 256 states in all).
    interpolation : {"cubic", "quintic"}, optional
        Polynomial through which delayed signals are interpolated (4 or 6
        nodes): O(dt^4) or O(dt^6) accuracy.
    path : {"auto", "split", "direct"}, optional
        ``"split"`` takes the exact forced response of sinusoid/constant
        inputs out of the step and integrates only the homogeneous remainder,
        on ``dt`` for the first delay intervals and on a coarse step set by
        the remainder's smoothness after them (:mod:`quietloop.simulation._split`);
        ``"direct"`` integrates the whole solution on ``dt``.  ``"auto"``
        (default) takes the split path where it applies: a loop with delays,
        inputs that are sums of tones, a constant history, and no input
        frequency near a characteristic root.  The result's ``path`` says
        which ran, ``meta["path_reason"]`` why.
    rtol : float, optional
        Accuracy target when ``dt`` is not given (default
        :data:`~quietloop.simulation._accuracy.DEFAULT_RTOL`, 1e-6): the step is chosen so
        that every state's max error over the run is about ``rtol`` times that state's
        peak or less (the scale of each signal is its own peak;
        :mod:`quietloop.simulation._accuracy` gives the step model, its calibration and
        its limits); see :func:`default_step`.

    Returns
    -------
    SimulationResult
        ``meta["rtol"]`` is the target the step was chosen for (None with an explicit
        ``dt``), ``meta["events"]`` the impulses and steps applied.

    Raises
    ------
    DelayStructureError
        If ``D22 != 0``.
    ParameterError
        For a bad horizon, input name, initial state, history, step or ``rtol``, an
        impulse on an input with feedthrough, or an explicit ``dt`` off the time of a later
        impulse or step.
    """
    if not isinstance(system, DelaySystem):
        raise ParameterError(invalid("system", type(system).__name__, "is not a DelaySystem",
                                     "build one with quietloop.DelaySystem or closed_loop()"))
    system.require_retarded("simulate()")
    t_final, dt, save_every, threshold = check_run_arguments(t_final, dt, save_every, threshold,
                                                             x0, history)
    target_rtol = check_rtol(rtol)
    if interpolation not in STENCIL_NODES:
        raise ParameterError(invalid("interpolation", interpolation, "is not a known scheme",
                                     f"use one of {sorted(STENCIL_NODES)}"))
    nodes = STENCIL_NODES[interpolation]
    if path not in _PATHS:
        raise ParameterError(invalid("path", path, "is not a known path", f"use one of {list(_PATHS)}"))
    regular, events = split_events(system, input_signals(system, inputs))
    x_init = _state_vector(system, x0)
    if system.n_delays and history is not None and not callable(history):
        _history_buffer(history, system.n_delays, 0, 1.0)  # its shape and values, before any use
    for event in events:
        if event.time == 0.0:
            x_init = x_init + event.jump(system)
    # later events inside the horizon (one after t_final acts on nothing that is asked for)
    later = [e for e in events if 0.0 < e.time <= t_final]
    applied = [e.describe(system) for e in events if e.time == 0.0]
    with single_threaded_blas():
        plan = _split_plan(system, regular, history, path, exact_inputs)
        if dt is None:
            step = _automatic_step(system, t_final, target_rtol, interpolation, later, plan,
                                   regular, x_init, history)
        else:
            step = aligned_step(system.tau, dt, dt)
            _require_on_grid(system, later, step)
        base = _run(system, t_final, regular, x_init, history, step, nodes, threshold,
                    save_every, exact_inputs, plan)
        shifted = []
        for event in later:
            k0 = round(event.time / step)
            signals: list[Signal] = [Zero()] * system.n_inputs
            if event.kind == "step":
                signals[event.input] = Constant(event.amplitude)
            horizon = max((base.N - k0) * step, step)
            part = _run(system, horizon, signals, event.jump(system), None, step, nodes, threshold,
                        1, exact_inputs, _split_plan(system, signals, None, path, exact_inputs))
            shifted.append((k0, part))
            applied.append({**event.describe(system), "path": part.path})
    return _result(system, base, shifted, t_final, step, threshold, save_every, interpolation,
                   None if dt is not None else target_rtol, applied)


@dataclass(frozen=True)
class _Part:
    """One run on the grid: what :func:`_result` needs of it."""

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


def _split_plan(system: DelaySystem, signals: list[Signal], history: Any, path: str,
                exact_inputs: bool | None) -> tuple[Any, Any, str]:
    """(forced response or None, constant history, why): the path a run will take."""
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


def _run_scale(signals: list[Signal], U: np.ndarray | None, x_init: np.ndarray, history: Any) -> float:
    """``max(|x0|, largest sum of an input's tone amplitudes, |history|)``: the scale of a run."""
    parts = [float(np.max(np.abs(x_init), initial=0.0))]
    if U is not None and U.size:
        parts.append(float(np.max(np.sum(np.abs(U), axis=0))))
    if history is not None and not callable(history):
        parts.append(float(np.max(np.abs(np.asarray(history, dtype=float)), initial=0.0)))
    return max(parts)


def _automatic_step(system: DelaySystem, t_final: float, rtol: float, interpolation: str,
                    later: list[Event], plan: tuple[Any, Any, str], signals: list[Signal],
                    x_init: np.ndarray, history: Any) -> float:
    """The step for ``rtol``: :func:`default_step`'s, tightened for the forced tones that a
    direct-path run interpolates, and aligned with the delays and the later events' times."""
    tones = None
    if plan[0] is None and system.n_delays:
        omegas, U, _ = input_tones(system, signals)
        if omegas is not None and U is not None and omegas.size:
            _, S, _ = forced_phasors(*(np.asarray(getattr(system, k))[None]
                                       for k in ("A", "B1", "B2", "C2", "D21")), system.tau,
                                     omegas, U)
            S = np.where(np.isfinite(S), S, np.inf)
            tones = (omegas, tone_weights(S[0], _run_scale(signals, U, x_init, history)))
    target = step_target(system, t_final, rtol, interpolation, tones)
    times = [e.time for e in later]
    try:
        return aligned_step(system.tau, target, times=times, smooth=True)
    except GridAlignmentError as exc:
        if not times:
            raise
        raise ParameterError(invalid(
            "time", times, f"of the impulses/steps share no step with the delays {system.tau.tolist()} "
            f"({exc})", "put the events on a common grid with the delays (e.g. multiples of "
            "1e-3 s)")) from exc


def _require_on_grid(system: DelaySystem, later: list[Event], step: float) -> None:
    for event in later:
        k = event.time / step
        if abs(k - round(k)) > 1e-9 * max(k, 1.0):
            raise ParameterError(invalid(
                "time", event.time, f"of the {event.kind} on input {system.inputs[event.input]!r} "
                f"is not on the grid of dt={step!r} (time / dt = {k:.9g})",
                "pass a dt that divides the time (e.g. dt = time / n), or dt=None for a step "
                "chosen to land on it"))


def _run(system: DelaySystem, t_final: float, signals: list[Signal], x_init: np.ndarray,
         history: Any, step: float, nodes: int, threshold: float, save_every: int,
         exact_inputs: bool | None, plan: tuple[Any, Any, str]) -> _Part:
    """One run on the grid of ``step`` (inside :func:`single_threaded_blas`)."""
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
    return _Part(grid.t, grid.N, int(k_end), int(status), idx, X, Y, how,
                 "split" if forced is not None else "direct", reason, coarse, grid.m.tolist())


_SEVERITY = {Status.OK: 0, Status.DIVERGED: 1, Status.NONFINITE: 2}


def _result(system: DelaySystem, base: _Part, shifted: list[tuple[int, _Part]], t_final: float,
            step: float, threshold: float, save_every: int, interpolation: str,
            rtol: float | None, events: list[dict[str, Any]]) -> SimulationResult:
    """The base run plus the shifted event responses, as one result (the worst status wins,
    the arrays stop where the first part stopped)."""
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


def run_split(system, grid, forced, hist_c, x_init, threshold, save_every):
    """The split path on ``grid``: (k_end, status, saved indices, states, delayed signals,
    inputs, meta); a stack of one loop for :func:`~quietloop.simulation._stack.split_stack`."""
    out = split_stack(LoopStack.of([system]), grid, ForcedStack.of(forced), hist_c,
                      np.asarray(x_init, dtype=float)[None], threshold, save_every)
    k = int(out.n_saved[0])
    meta = {"coarse_step": float(grid.step * out.M[0]), "t_switch": float(out.t_switch[0])}
    return int(out.k_end[0]), int(out.status[0]), out.idx[:k], out.X[0, :k], out.V[0, :k], \
        out.U[:k], meta
