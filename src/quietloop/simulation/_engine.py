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

This module holds :func:`simulate` and its steps (the checks, the initial state, the step, the
runs of the later events) and :func:`default_step`; a run on its grid is in
:mod:`quietloop.simulation._runs` (the split or the direct path, the parts combined into the
result), the grid and the direct path in :mod:`quietloop.simulation._run_grid`, how the inputs
enter the steps in :mod:`quietloop.simulation._inputs`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._errors import GridAlignmentError, ParameterError, ShapeError, invalid
from .._model import Constant, Signal, Zero
from .._systems import DelaySystem
from ._accuracy import check_rtol, step_target, tone_weights
from ._arguments import check_run_arguments
from ._events import Event, split_events
from ._grid import aligned_step
from ._inputs import input_signals
from ._result import SimulationResult
from ._run_grid import history_buffer
from ._runs import RunPart, combined_result, run_part, split_plan
from ._split import forced_phasors, input_tones

__all__ = ["STENCIL_NODES", "default_step", "simulate", "single_threaded_blas"]

#: interpolation scheme -> stencil width (points) of the delayed-signal interpolation
STENCIL_NODES = {"cubic": 4, "quintic": 6}
_PATHS = ("auto", "split", "direct")
_BLAS: list[Any] = []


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
    _stencil_nodes(interpolation)
    return aligned_step(system.tau, step_target(system, float(t_final), check_rtol(rtol),
                                                interpolation), smooth=True)


def _state_vector(system: DelaySystem, x0: Any) -> np.ndarray:
    """``x0`` as the system's state vector (None: zero), checked."""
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
    _require_system(system)
    t_final, dt, save_every, threshold = check_run_arguments(t_final, dt, save_every, threshold,
                                                             x0, history)
    target_rtol = check_rtol(rtol)
    nodes = _stencil_nodes(interpolation)
    if path not in _PATHS:
        raise ParameterError(invalid("path", path, "is not a known path", f"use one of {list(_PATHS)}"))
    regular, events = split_events(system, input_signals(system, inputs))
    x_init = _initial_state(system, x0, history, events)
    # later events inside the horizon (one after t_final acts on nothing that is asked for)
    later = [e for e in events if 0.0 < e.time <= t_final]
    applied = [e.describe(system) for e in events if e.time == 0.0]
    with single_threaded_blas():
        plan = split_plan(system, regular, history, path, exact_inputs)
        if dt is None:
            step = _automatic_step(system, t_final, target_rtol, interpolation, later, plan,
                                   regular, x_init, history)
        else:
            step = aligned_step(system.tau, dt, dt)
            _require_on_grid(system, later, step)
        base = run_part(system, t_final, regular, x_init, history, step, nodes, threshold,
                        save_every, exact_inputs, plan)
        shifted = _event_parts(system, later, base, step, nodes, threshold, exact_inputs, path)
    applied += [{**event.describe(system), "path": part.path}
                for event, (_, part) in zip(later, shifted, strict=True)]
    return combined_result(system, base, shifted, t_final, step, threshold, save_every,
                           interpolation, None if dt is not None else target_rtol, applied)


def _require_system(system: Any) -> None:
    """Refuse anything but a retarded :class:`DelaySystem`."""
    if not isinstance(system, DelaySystem):
        raise ParameterError(invalid("system", type(system).__name__, "is not a DelaySystem",
                                     "build one with quietloop.DelaySystem or closed_loop()"))
    system.require_retarded("simulate()")


def _stencil_nodes(interpolation: str) -> int:
    """The stencil width of an interpolation scheme (:data:`STENCIL_NODES`), refused unless known."""
    if interpolation not in STENCIL_NODES:
        raise ParameterError(invalid("interpolation", interpolation, "is not a known scheme",
                                     f"use one of {sorted(STENCIL_NODES)}"))
    return STENCIL_NODES[interpolation]


def _initial_state(system: DelaySystem, x0: Any, history: Any, events: list[Event]) -> np.ndarray:
    """The state at ``t = 0`` after the impulses there; a constant history is checked first
    (its shape and values, before any use)."""
    x_init = _state_vector(system, x0)
    if system.n_delays and history is not None and not callable(history):
        history_buffer(history, system.n_delays, 0, 1.0)  # its shape and values, before any use
    for event in events:
        if event.time == 0.0:
            x_init = x_init + event.jump(system)
    return x_init


def _event_parts(system: DelaySystem, later: list[Event], base: RunPart, step: float, nodes: int,
                 threshold: float, exact_inputs: bool | None, path: str
                 ) -> list[tuple[int, RunPart]]:
    """The zero-state response of each later impulse or step, from its grid index on to the
    end of the base run's grid (each on its own path)."""
    shifted = []
    for event in later:
        k0 = round(event.time / step)
        signals: list[Signal] = [Zero()] * system.n_inputs
        if event.kind == "step":
            signals[event.input] = Constant(event.amplitude)
        horizon = max((base.N - k0) * step, step)
        part = run_part(system, horizon, signals, event.jump(system), None, step, nodes, threshold,
                        1, exact_inputs, split_plan(system, signals, None, path, exact_inputs))
        shifted.append((k0, part))
    return shifted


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
    """Refuse an explicit step that does not land on the time of a later impulse or step."""
    for event in later:
        k = event.time / step
        if abs(k - round(k)) > 1e-9 * max(k, 1.0):
            raise ParameterError(invalid(
                "time", event.time, f"of the {event.kind} on input {system.inputs[event.input]!r} "
                f"is not on the grid of dt={step!r} (time / dt = {k:.9g})",
                "pass a dt that divides the time (e.g. dt = time / n), or dt=None for a step "
                "chosen to land on it"))
