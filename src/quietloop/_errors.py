"""Exception hierarchy of quietloop.

Every error raised at a boundary (constructors, configuration loading, the
command line) is a subclass of :class:`QuietloopError` and of a standard
exception, so callers may catch either.  Messages name the parameter, the
offending value and how to fix it.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "DelayStructureError",
    "GridAlignmentError",
    "ParameterError",
    "QuietloopError",
    "ScenarioError",
    "ShapeError",
    "bad_value",
    "invalid",
]


class QuietloopError(Exception):
    """Base class of every error raised by quietloop."""


class ParameterError(QuietloopError, ValueError):
    """A parameter has an invalid value."""


class ShapeError(ParameterError):
    """An array has the wrong shape or length."""


class DelayStructureError(QuietloopError, ValueError):
    """A system has the wrong delay structure for the requested operation.

    Raised when delays would be dropped (conversion to a delay-free model), or
    when an engine that needs a retarded loop (``D22 = 0``) is given a neutral
    or algebraic delay loop.
    """


class GridAlignmentError(ParameterError):
    """A time step cannot be aligned with the delays of a system."""


class GridMemoryError(ParameterError):
    """A time step and horizon need a grid (history buffer, trajectory) too large for memory."""


class ScenarioError(ParameterError):
    """A scenario file or dictionary is invalid (unknown, missing or bad key)."""


def invalid(name: str, value: Any, problem: str, fix: str) -> str:
    """Format a uniform error message.

    Parameters
    ----------
    name : str
        Name of the offending parameter, as the user spells it.
    value : Any
        The value that was given.
    problem : str
        What is wrong with it.
    fix : str
        What to do instead.

    Returns
    -------
    str
        ``"<name>=<value>: <problem>. Fix: <fix>."``
    """
    return f"{name}={value!r}: {problem}. Fix: {fix}."



def bad_value(name: str, value: Any, problem: str, fix: str,
              kind: type[ParameterError] = ParameterError) -> ParameterError:
    """The exception ``kind`` with the uniform message of :func:`invalid`, to be raised.

    Parameters
    ----------
    name : str
        Name of the offending parameter, as the user spells it.
    value : Any
        The value that was given.
    problem : str
        What is wrong with it.
    fix : str
        What to do instead.
    kind : type, optional
        The exception class (:class:`ParameterError` or a subclass, e.g. :class:`ShapeError`).

    Returns
    -------
    ParameterError
        ``kind(invalid(name, value, problem, fix))``, e.g. ``raise bad_value("h", -1, ...)``.
    """
    return kind(invalid(name, value, problem, fix))
