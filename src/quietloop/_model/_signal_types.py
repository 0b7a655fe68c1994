"""Every signal type, known by name (the scenario files) and made from Python values.

:func:`signal_types` and :func:`signal_from_dict` read the registry of
:mod:`~quietloop._model._signal_base` once every module of signal types is imported (this one
imports them all); :func:`as_signal` makes a signal of a number, a callable or None.
"""

from __future__ import annotations

from typing import Any

from .._errors import bad_value
from ._signal_base import SIGNAL_TYPES, Constant, Signal, Zero, _is_real
from ._signal_events import Impulse, Step
from ._signal_sampled import FunctionSignal, SampledSignal
from ._signal_tones import BandLimitedNoise, Sinusoids

__all__ = ["as_signal", "signal_from_dict", "signal_types"]

#: the modules above define these types (imported for their registration)
_REGISTERED = (BandLimitedNoise, Impulse, SampledSignal, Sinusoids, Step)


def signal_types() -> dict[str, type[Signal]]:
    """The signal types that scenario files can hold: ``type_name -> class``.

    Returns
    -------
    dict
        A copy of the registry.
    """
    return SIGNAL_TYPES.as_dict()


def signal_from_dict(data: dict[str, Any]) -> Signal:
    """The signal of a file table, looked up by its ``type``.

    Parameters
    ----------
    data : dict
        ``{"type": type_name, ...}``.

    Returns
    -------
    Signal

    Raises
    ------
    ScenarioError
        For an unknown ``type``.
    """
    return SIGNAL_TYPES.get(data.get("type")).from_dict(data)


def as_signal(x: Any) -> Signal:
    """Convert to a :class:`Signal`.

    Parameters
    ----------
    x : Signal, real number, callable or None
        A signal is returned as is; a number becomes :class:`Constant`; a
        callable becomes :class:`FunctionSignal`; None becomes :class:`Zero`.

    Returns
    -------
    Signal

    Raises
    ------
    ParameterError
        For anything else (strings, booleans, complex numbers, arrays, ...).
    """
    if isinstance(x, Signal):
        return x
    if x is None:
        return Zero()
    if _is_real(x):
        return Constant(float(x))
    if callable(x):
        return FunctionSignal(x)
    raise bad_value("signal", x, f"of type {type(x).__name__} is not a signal",
                    "pass a Signal, a real number, a callable of a time array, or None")
