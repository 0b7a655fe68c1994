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
    "MovedError",
    "NotAvailableError",
    "ParameterError",
    "QuietloopError",
    "ScenarioError",
    "ShapeError",
    "invalid",
    "moved",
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


class MovedError(QuietloopError, AttributeError):
    """A name that was public has moved; the message names the new place.

    Raised instead of importing the new place from a lower layer (imports go
    one way, see the package layout).
    """


class NotAvailableError(QuietloopError, AttributeError):
    """A public entry point whose module this installation does not ship (yet)."""


def moved(old: str, new: str, how: str = "") -> MovedError:
    """The :class:`MovedError` for ``old``, now ``new``.

    Parameters
    ----------
    old : str
        The former spelling, e.g. ``"LowPassCascade.condition4_lhs"``.
    new : str
        Where it lives now, e.g. ``"quietloop.analysis.condition4_lhs"``.
    how : str, optional
        How to call it there.

    Returns
    -------
    MovedError
    """
    fix = how or "import it from there"
    return MovedError(f"{old} has moved to {new}. Fix: {fix}.")
