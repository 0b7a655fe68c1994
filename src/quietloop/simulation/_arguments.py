"""Checks of the scalar and vector arguments of ``simulate`` (before any array is built)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._lib import positive_int, real_number, reject_bool

__all__ = ["check_run_arguments"]


def _numbers(name: str, value: Any, fix: str) -> None:
    """Refuse bools, strings and anything that is not an array of real numbers."""
    reject_bool(name, value, fix)
    if isinstance(value, str | bytes):
        raise ParameterError(invalid(name, value, "is not a number", fix))
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(name, value, "is not an array of real numbers", fix)) from exc


def check_run_arguments(
    t_final: Any, dt: Any, save_every: Any, threshold: Any, x0: Any = None, history: Any = None
) -> tuple[float, float | None, int, float]:
    """Validate the arguments of :func:`~quietloop.simulation.simulate` and convert them.

    Parameters
    ----------
    t_final : Any
        Horizon as given; must be a finite number > 0.
    dt : Any
        Step as given; None or a finite number > 0.
    save_every : Any
        Integer >= 1.
    threshold : Any
        Number > 0 (inf allowed: never stop).
    x0 : Any, optional
        Initial state as given: None, numbers, or a mapping of state names to numbers.
    history : Any, optional
        History as given: None, numbers, or a callable.

    Returns
    -------
    t_final : float
    dt : float or None
    save_every : int
    threshold : float

    Raises
    ------
    ParameterError
        Naming the argument and the value as given, for a bool, a string, None where a number
        is needed, a non-finite or non-positive horizon or step, or a bad ``save_every``.
    """
    horizon = real_number("t_final", t_final, "pass the horizon in seconds, e.g. 20.0")
    if horizon <= 0:
        raise ParameterError(invalid("t_final", t_final, "must be a positive finite time",
                                     "pass the horizon in seconds, e.g. 20.0"))
    step = None
    if dt is not None:
        step = real_number("dt", dt, "pass e.g. dt=1e-4, or dt=None to choose automatically")
        if step <= 0:
            raise ParameterError(invalid("dt", dt, "must be a positive finite step in seconds",
                                         "pass e.g. dt=1e-4, or dt=None to choose automatically"))
    every = positive_int("save_every", save_every, "pass e.g. 1 or 10", maximum=2**53)
    limit = real_number("threshold", threshold, "pass e.g. 1e8", allow_inf=True)
    if not limit > 0:
        raise ParameterError(invalid("threshold", threshold, "must be > 0", "pass e.g. 1e8"))
    if x0 is not None:
        values = list(x0.values()) if isinstance(x0, Mapping) else x0
        _numbers("x0", values, "pass a vector of numbers or a {state name: value} dict")
    if history is not None and not callable(history):
        _numbers("history", history, "give one constant per channel, a scalar, or a callable")
    return horizon, step, every, limit
