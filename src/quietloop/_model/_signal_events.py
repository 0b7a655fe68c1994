"""Two signals that are events at one time rather than functions to sample.

:class:`Impulse` (a Dirac impulse, which has no values) and :class:`Step` (a jump).
:func:`quietloop.simulation.simulate` applies them exactly, the impulse as a jump of the state
and both, when later than t = 0, by superposition (:mod:`quietloop.simulation._events`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._errors import bad_value
from ._signal_base import Signal, _real

__all__ = ["Impulse", "Step"]


def _event_time(value: Any) -> float:
    time = _real(value, "time")
    if time < 0:
        raise bad_value("time", time, "is before t = 0, where the run starts",
                        "give a time >= 0 s (the history describes t < 0)")
    return time


@dataclass(frozen=True)
class Impulse(Signal):
    """Dirac impulse of area ``amplitude`` at ``time``: ``amplitude * delta(t - time)``.

    Parameters
    ----------
    amplitude : float
        Area of the impulse (finite, any sign).
    time : float, optional
        When it acts, s (>= 0; default 0).

    Raises
    ------
    ParameterError
        If ``amplitude`` or ``time`` is not a finite real number, or ``time < 0``; on
        evaluation at times (an impulse has no values: see Notes).

    Notes
    -----
    :func:`quietloop.simulation.simulate` applies it exactly: the state jumps by
    ``amplitude * B1[:, i]`` at ``time`` (``i`` the input), so the saved state at ``time``
    is the one just after the impulse.  An input with a feedthrough into the outputs or the
    delay channels (a nonzero column of ``D11`` or ``D21``) cannot take an impulse (the
    output would hold a Dirac); :func:`~quietloop.simulation.simulate` refuses it and names
    the input.  Sampling the signal at times raises instead of returning a value: its
    samples (zero almost everywhere) would lose the impulse without a word.
    """

    type_name = "impulse"
    schema = (("amplitude", "number", True), ("time", "number", False))

    amplitude: float
    time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _real(self.amplitude, "amplitude"))
        object.__setattr__(self, "time", _event_time(self.time))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        raise bad_value("signal", self.describe(), "is a Dirac impulse, which has no values at times",
                        "pass it to quietloop.simulation.simulate, which applies it as a jump of the "
                        "state, or use a Step or a narrow pulse (FunctionSignal) where samples are "
                        "needed")

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "impulse", "amplitude": area[, "time": s]}`` (time left out when 0)."""
        out: dict[str, Any] = {"type": self.type_name, "amplitude": self.amplitude}
        if self.time:
            out["time"] = self.time
        return out


@dataclass(frozen=True)
class Step(Signal):
    """Step of height ``amplitude`` at ``time``: ``amplitude`` for ``t >= time``, 0 before.

    Parameters
    ----------
    amplitude : float
        Height (finite, any sign).
    time : float, optional
        When it switches on, s (>= 0; default 0, where it is a constant over the run).

    Raises
    ------
    ParameterError
        If ``amplitude`` or ``time`` is not a finite real number, or ``time < 0``.

    Notes
    -----
    :func:`quietloop.simulation.simulate` integrates it exactly: a step at ``time = 0`` is
    the constant ``amplitude`` over the run, a later one the zero-state response to that
    constant, shifted to ``time`` and added (the system is linear and time-invariant).  It
    has no generator of its own (:meth:`Signal.exosystem` is None): before ``time`` it is 0.
    """

    type_name = "step"
    schema = (("amplitude", "number", True), ("time", "number", False))

    amplitude: float
    time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _real(self.amplitude, "amplitude"))
        object.__setattr__(self, "time", _event_time(self.time))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.where(t >= self.time, self.amplitude, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "step", "amplitude": height[, "time": s]}`` (time left out when 0)."""
        out: dict[str, Any] = {"type": self.type_name, "amplitude": self.amplitude}
        if self.time:
            out["time"] = self.time
        return out
