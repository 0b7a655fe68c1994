"""Choice of a fixed time step aligned with every delay of a system.

A delay is taken as an integer multiple of a step when it is one to a relative 1e-12
(``_ALIGN_RTOL``): delays computed in floating point from one base delay (``h, 2h, 3h``) are
multiples of it to a few ulps, not exactly, and must still share ``h`` as their step.  The
largest common step is looked for among the divisors ``tau_min / k`` of the shortest delay
(small ``k``) first, then as the gcd of the delays as exact fractions (:func:`_common_step_of`).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from fractions import Fraction
from functools import lru_cache, reduce
from math import ceil, gcd

import numpy as np

from .._errors import GridAlignmentError, GridMemoryError, ParameterError, invalid

__all__ = [
    "MAX_DELAY_STEPS",
    "MEMORY_LIMIT",
    "aligned_step",
    "breakpoint_mask",
    "delay_steps",
    "grid_bytes",
    "memory_limit",
    "piece_bounds",
    "require_grid_fits",
    "stencil_limits",
]

#: Relative tolerance to which a delay must be an integer multiple of the step: far above the
#: few ulps by which a delay computed in floating point (``3 * h``) misses ``3`` steps of ``h``,
#: far below any difference between delays that matters.
_ALIGN_RTOL = 1e-12
#: Divisors ``tau_min / k`` (k = 1..this) of the shortest delay tried before the exact fractions.
_SMALL_DIVISORS = 1000

#: Largest grid (history buffer plus trajectory arrays) a simulation may allocate, in bytes;
#: the limit used is the smaller of this and half the machine's physical memory.  Raise it for
#: long runs on a machine with the memory for them.
MEMORY_LIMIT = 4 * 2**30
#: Largest delay in steps: the history buffer holds this many points per delay channel, however
#: short the run (a 1e-6 s run of a loop with 0.15 s delays at its default step 1e-9 s would
#: fill 1.5e8 of them to take 1000 steps).
MAX_DELAY_STEPS = 10**7


def memory_limit() -> float:
    """Bytes a simulation grid may take: ``min(MEMORY_LIMIT, physical memory / 2)``."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not a POSIX system: the fixed limit only
        physical = 2 * MEMORY_LIMIT
    return float(min(MEMORY_LIMIT, physical / 2))


def grid_bytes(t_final: float, step: float, tau_max: float, n: int, m: int, q: int, p: int,
               nodes: int = 6) -> float:
    """Bytes the arrays of one fixed-step run take, in floating point so nothing overflows.

    Parameters
    ----------
    t_final : float
        Horizon in seconds.
    step : float
        Time step in seconds.
    tau_max : float
        Largest delay in seconds (0 without delays).
    n, m, q, p : int
        Numbers of states, inputs, delay channels and outputs.
    nodes : int, optional
        Interpolation stencil width (the history reaches ``nodes // 2`` steps further back).

    Returns
    -------
    float
        An estimate from above: per grid point the time, inputs, input forcing, states
        (every point saved), delayed and delay-channel signals, outputs and the piece bounds,
        the split path's forced response and remainder, with room for the copies made while
        forming the result; per history point the time,
        the values and one temporary copy.  ``tests/test_grid.py`` checks it against the
        measured peak.
    """
    points = t_final / step + 2.0
    history = (tau_max / step + nodes) if q else float(nodes)
    # the split path adds the forced response on the grid and the remainder's outputs
    return 8.0 * (points * (12 + 2 * m + 4 * n + 5 * q + 3 * p) + history * (1 + 2 * q))


def require_grid_fits(system, t_final: float, step: float, nodes: int) -> None:
    """Raise :class:`GridMemoryError` unless the grid of ``step`` over ``[0, t_final]`` fits.

    Parameters
    ----------
    system : DelaySystem
        The system to simulate (its sizes and delays set the arrays' widths and the history
        length).
    t_final : float
        Horizon in seconds.
    step : float
        The step chosen for the run.
    nodes : int
        Interpolation stencil width.

    Raises
    ------
    GridMemoryError
        When the grid would take more than :func:`memory_limit`, or the largest delay is more
        than :data:`MAX_DELAY_STEPS` steps; the message gives the memory it would need, the
        number of steps per delay and per horizon, and what to change.
    """
    tau_max = float(np.max(system.tau)) if system.n_delays else 0.0
    need = grid_bytes(t_final, step, tau_max, system.n_states, system.n_inputs,
                      system.n_delays, system.n_outputs, nodes)
    limit = memory_limit()
    if np.isfinite(need) and need <= limit and tau_max / step <= MAX_DELAY_STEPS:
        return
    if np.isfinite(need) and need <= limit:
        raise GridMemoryError(
            f"dt={step!r} with t_final={t_final!r}: the delay of {tau_max:g} s is "
            f"{tau_max / step:.3g} steps, more than the {MAX_DELAY_STEPS:.0e} a history buffer "
            f"may hold (the grid would need {need / 2**30:.3g} GiB). Fix: use a larger dt (the "
            "default step is at most t_final/1000, so for a horizon shorter than the delays "
            "pass dt explicitly, e.g. dt=1e-4)."
        )
    per_delay = f"{tau_max / step:.3g} steps per delay of {tau_max:g} s and " if tau_max else ""
    raise GridMemoryError(
        f"dt={step!r} with t_final={t_final!r}: the grid needs {need / 2**30:.3g} GiB "
        f"({per_delay}{t_final / step:.3g} steps to t_final), more than the "
        f"{limit / 2**30:.3g} GiB a simulation may take. Fix: use a larger dt (the default "
        "step is at most t_final/1000, so for a horizon shorter than the delays pass dt "
        "explicitly), a shorter run, or, on a machine with the memory, raise "
        "quietloop.simulation._grid.MEMORY_LIMIT."
    )


def delay_steps(tau: np.ndarray, dt: float) -> np.ndarray | None:
    """Delays as integer numbers of steps, or None if some delay is not a multiple of ``dt``.

    Parameters
    ----------
    tau : ndarray
        Delays in seconds.
    dt : float
        Step in seconds.

    Returns
    -------
    ndarray of int64 or None
        ``m`` with ``|tau / dt - m| <= 1e-12 max(tau / dt, 1)`` and every ``m >= 1``, else None.
        A delay computed in floating point (``3 * h`` rounded) is a multiple of ``h`` to a few
        ulps, far inside the tolerance.
    """
    ratio = np.asarray(tau, dtype=float) / dt
    steps = np.rint(ratio)
    if np.all(np.abs(ratio - steps) <= _ALIGN_RTOL * np.maximum(ratio, 1.0)) and np.all(steps >= 1):
        return steps.astype(np.int64)
    return None


def _common_step(tau: np.ndarray) -> float:
    """Largest step dividing every delay (see :func:`_common_step_of`); 0 when there is none."""
    return _common_step_of(tuple(float(t) for t in np.asarray(tau, dtype=float).ravel()))


def _multiples(tau: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Per step: every delay is an integer multiple of it to a relative ``_ALIGN_RTOL``."""
    ratio = tau[None, :] / steps[:, None]
    near = np.abs(ratio - np.rint(ratio)) <= _ALIGN_RTOL * np.maximum(ratio, 1.0)
    return np.all(near, axis=1)


@lru_cache(maxsize=256)
def _common_step_of(tau: tuple[float, ...]) -> float:
    """Largest step dividing every delay, to a relative ``_ALIGN_RTOL`` (a pure function, kept).

    Two routes, the first that succeeds:

    1. the divisors of the shortest delay, ``tau_min / k`` for ``k = 1 .. _SMALL_DIVISORS``, the
       largest first: the delays of one base delay and its integer multiples (``h, 2h, 3h`` of
       the delayed differences, whatever ``h`` and however they were rounded) share
       ``tau_min`` itself, and decimal delays such as 0.03 and 0.05 share 0.03 / 3.  The common
       step is ``tau_min / k`` for an integer ``k`` whenever there is one, so this finds the
       largest one when ``k`` is small;
    2. the delays as exact fractions (denominator <= 10^7, each within ``_ALIGN_RTOL`` of its
       delay) and the gcd of those: delays on a fine decimal grid (0.5 and 0.123 share 1e-3,
       ``k = 500``).  The gcd is then checked like a candidate of route 1.

    Returns 0 when neither finds a step.
    """
    arr = np.asarray(tau, dtype=float)
    tau_min = float(arr.min())
    candidates = tau_min / np.arange(1, _SMALL_DIVISORS + 1)
    hit = np.flatnonzero(_multiples(arr, candidates))
    if hit.size:
        return float(candidates[hit[0]])
    fracs = []
    for t in tau:
        fr = Fraction(float(t)).limit_denominator(10**7)
        if abs(float(fr) - t) > _ALIGN_RTOL * t:
            return 0.0
        fracs.append(fr)
    num = reduce(gcd, (f.numerator for f in fracs))
    den = reduce(lambda a, b: a * b // gcd(a, b), (f.denominator for f in fracs))
    step = num / den
    return step if step > 0 and bool(_multiples(arr, np.array([step]))[0]) else 0.0


def aligned_step(tau: np.ndarray, dt_target: float, dt: float | None = None,
                 times: Sequence[float] = (), smooth: bool = False) -> float:
    """Step that divides every delay, as close to (and not above) the target as possible.

    Parameters
    ----------
    tau : ndarray
        Delays in seconds (may be empty).
    dt_target : float
        Largest acceptable step when choosing automatically.
    dt : float, optional
        A step requested by the user.  If it does not divide every delay, the
        nearest smaller step that does is used and a ``UserWarning`` says so.
    times : sequence of float, optional
        Times (> 0, s) that the automatic step must also divide, so that they lie on the
        grid (impulses and steps in the inputs); ignored with ``dt``.
    smooth : bool, optional
        Round the number of steps per common step up to a number with no prime factor
        above 5 (59 -> 60), so that multiples of the step divide the delays too: the split
        path's coarse phase needs one (a prime count leaves it the fine step throughout).
        Ignored with ``dt``.

    Returns
    -------
    float
        The step, with every delay an integer number >= 3 of steps (so the
        cubic interpolation of delayed signals uses known values only), and every
        time of ``times`` an integer number of steps.

    Raises
    ------
    ParameterError
        If ``dt`` is not a positive finite number.
    GridAlignmentError
        If the delays have no common step larger than ``1e-6 max(tau)`` (their ratios are not
        rational within a relative 1e-12).
    """
    tau = np.asarray(tau, dtype=float)
    if dt is not None and (not np.isfinite(dt) or dt <= 0):
        raise ParameterError(invalid("dt", dt, "must be a positive finite step in seconds",
                                     "pass e.g. dt=1e-4, or dt=None to choose automatically"))
    wanted = dt_target if dt is None else float(dt)
    marks = np.asarray(times if dt is None else (), dtype=float).reshape(-1)
    aligned = np.concatenate([tau.reshape(-1), marks])
    if aligned.size == 0:
        return wanted
    g = _common_step(aligned)
    if g <= 1e-6 * aligned.max():
        what = "the delays" if not marks.size else "the delays and the times"
        raise GridAlignmentError(
            f"tau={tau.tolist()}{f', times={marks.tolist()}' if marks.size else ''}: {what} have "
            f"no common step larger than {g:.3g} s, so no grid is aligned with all of them. "
            "Fix: round them to a common grid (e.g. multiples of 1e-3 s)."
        )
    limit = min(wanted, tau.min() / 3.0) if tau.size else wanted
    count = ceil(g / limit * (1 - 1e-12))
    step = g / (_smooth_count(count) if smooth and dt is None else count)
    if dt is not None and delay_steps(tau, float(dt)) is not None and dt <= tau.min() / 3.0:
        return float(dt)
    if dt is not None:
        warnings.warn(
            f"dt={dt!r} does not divide every delay {tau.tolist()} (or is above min(tau)/3); "
            f"using dt={step:.6g} s instead, the nearest smaller aligned step.",
            UserWarning,
            stacklevel=3,
        )
    return step


def _smooth_count(count: int) -> int:
    """Smallest integer >= ``count`` whose prime factors are 2, 3 and 5 only (at most 25 %
    above it).  Counts beyond any grid that fits (over 1e12) are returned as they are, for
    the memory guard to refuse."""
    n = max(int(count), 1)
    if n > 10**12:
        return n
    best = 5 * n
    p2 = 1
    while p2 < best:
        p23 = p2
        while p23 < best:
            v = p23
            while v < n:
                v *= 5
            best = min(best, v)
            p23 *= 3
        p2 *= 2
    return best


def breakpoint_mask(tau_steps: np.ndarray, n_points: int, order: int = 3) -> np.ndarray:
    """Grid indices where delayed signals may lose smoothness.

    A jump of the delayed signal ``s`` at t = 0 (history versus solution)
    propagates: ``s`` has a kink at each delay, a jump of the second
    derivative at each sum of two delays, and so on.  Interpolation stencils
    must not straddle these points.

    Parameters
    ----------
    tau_steps : ndarray of int
        Delays in steps.
    n_points : int
        Number of grid points (indices 0..n_points-1).
    order : int
        Largest number of delays summed: ``r - 1`` for ``r``-node stencils
        (a jump of order 0 at t = 0 is smoothed once per delay).

    Returns
    -------
    ndarray of bool, shape (n_points,)
    """
    return _breakpoints(tuple(int(v) for v in np.asarray(tau_steps).ravel()), int(n_points),
                        int(order)).copy()


@lru_cache(maxsize=16)
def _breakpoints(tau_steps: tuple[int, ...], n_points: int, order: int) -> np.ndarray:
    """:func:`breakpoint_mask` for hashable arguments (kept: a pure function of them)."""
    mask = np.zeros(n_points, dtype=bool)
    mask[0] = True
    level = np.zeros(1, dtype=np.int64)
    steps = np.unique(np.asarray(tau_steps, dtype=np.int64))
    for _ in range(order):
        level = np.unique((level[:, None] + steps[None, :]).ravel())
        level = level[level < n_points]
        mask[level] = True
    return mask


def piece_bounds(mask: np.ndarray, big: int) -> tuple[np.ndarray, np.ndarray]:
    """Per grid index ``i``: the last breakpoint ``<= i`` and the first ``>= i + 1``.

    ``mask`` marks the breakpoints (:func:`breakpoint_mask`); ``big`` stands for "none after".
    """
    idx = np.arange(mask.size)
    lb = np.maximum.accumulate(np.where(mask, idx, 0))
    nxt = np.where(mask, idx, big)
    rb_incl = np.minimum.accumulate(nxt[::-1])[::-1]  # first break >= i
    rb = np.append(rb_incl[1:], big)  # first break >= i + 1
    return lb.astype(np.int64), rb.astype(np.int64)


@lru_cache(maxsize=32)
def stencil_limits(tau_steps: tuple[int, ...], n_points: int, order: int,
                   big: int) -> tuple[np.ndarray, np.ndarray]:
    """``piece_bounds(breakpoint_mask(tau_steps, n_points, order), big)``, kept between calls
    (a pure function of integers; read-only).  ``tau_steps = ()`` marks index 0 alone (a
    restart)."""
    lb, rb = piece_bounds(_breakpoints(tau_steps, n_points, order), big)
    lb.flags.writeable = False
    rb.flags.writeable = False
    return lb, rb

