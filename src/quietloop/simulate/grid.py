"""Choice of a fixed time step aligned with every delay of a system."""

from __future__ import annotations

import warnings
from fractions import Fraction
from functools import reduce
from math import ceil, gcd

import numpy as np

from ..errors import GridAlignmentError, ParameterError, invalid

__all__ = ["aligned_step", "breakpoint_mask", "delay_steps"]

_ALIGN_RTOL = 1e-9


def delay_steps(tau: np.ndarray, dt: float) -> np.ndarray | None:
    """Delays as integer numbers of steps, or None if some delay is not a multiple of dt."""
    ratio = np.asarray(tau, dtype=float) / dt
    steps = np.rint(ratio)
    if np.all(np.abs(ratio - steps) <= _ALIGN_RTOL * np.maximum(ratio, 1.0)) and np.all(steps >= 1):
        return steps.astype(np.int64)
    return None


def _common_step(tau: np.ndarray) -> float:
    """Largest step dividing every delay: gcd of the delays as exact fractions.

    Each delay is approximated by a fraction with denominator <= 10^7; if that
    is off by more than a relative 1e-9, the delays have no usable common step
    and 0 is returned.
    """
    fracs = []
    for t in tau:
        fr = Fraction(float(t)).limit_denominator(10**7)
        if abs(float(fr) - t) > _ALIGN_RTOL * t:
            return 0.0
        fracs.append(fr)
    num = reduce(gcd, (f.numerator for f in fracs))
    den = reduce(lambda a, b: a * b // gcd(a, b), (f.denominator for f in fracs))
    return num / den


def aligned_step(tau: np.ndarray, dt_target: float, dt: float | None = None) -> float:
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

    Returns
    -------
    float
        The step, with every delay an integer number >= 3 of steps (so the
        cubic interpolation of delayed signals uses known values only).

    Raises
    ------
    ParameterError
        If ``dt`` is not a positive finite number.
    GridAlignmentError
        If the delays have no common step (ratio not rational within 1e-9).
    """
    tau = np.asarray(tau, dtype=float)
    if dt is not None and (not np.isfinite(dt) or dt <= 0):
        raise ParameterError(invalid("dt", dt, "must be a positive finite step in seconds",
                                     "pass e.g. dt=1e-4, or dt=None to choose automatically"))
    wanted = dt_target if dt is None else float(dt)
    if tau.size == 0:
        return wanted
    g = _common_step(tau)
    if g <= 1e-6 * tau.max():
        raise GridAlignmentError(
            f"tau={tau.tolist()}: the delays have no common step larger than {g:.3g} s, so no "
            "grid is aligned with all of them. Fix: round the delays to a common grid "
            "(e.g. multiples of 1e-3 s)."
        )
    limit = min(wanted, tau.min() / 3.0)
    step = g / ceil(g / limit * (1 - 1e-12))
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
    mask = np.zeros(n_points, dtype=bool)
    mask[0] = True
    level = np.zeros(1, dtype=np.int64)
    steps = np.unique(np.asarray(tau_steps, dtype=np.int64))
    for _ in range(order):
        level = np.unique((level[:, None] + steps[None, :]).ravel())
        level = level[level < n_points]
        mask[level] = True
    return mask
