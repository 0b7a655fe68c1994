"""The predicates the table readers test values with, and the kinds a key may be declared with.

:func:`is_number`, :func:`is_integer`, :func:`is_numbers`, :func:`is_coefficient`,
:func:`is_string` and :func:`is_name` (:data:`NAME_RE`); :data:`KINDS`, the kinds that
:meth:`~quietloop._scenario._table.Table.require` checks and the ``schema`` of the signals and
estimators names; :func:`type_name` of a value for the messages.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = [
    "KINDS",
    "NAME_RE",
    "is_coefficient",
    "is_integer",
    "is_name",
    "is_number",
    "is_numbers",
    "is_string",
    "type_name",
]

#: A name of a scenario or campaign (it is used in file names): letters, digits, ``_ - .``.
NAME_RE = re.compile(r"[A-Za-z0-9_.\-]+")


def type_name(value: Any) -> str:
    """The TOML name of a value's type, for the messages (``integer``, ``table``, ...).

    Parameters
    ----------
    value : Any
        The value as given.

    Returns
    -------
    str
        ``boolean``, ``integer``, ``float``, ``string``, ``array`` or ``table``; otherwise the
        Python type's name.
    """
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        return "array"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def is_number(value: Any, *, finite: bool = False, numpy: bool = False) -> bool:
    """True for an int or a float, never a bool.

    Parameters
    ----------
    value : Any
        The value as given.
    finite : bool, optional
        Refuse ``nan`` and ``±inf`` too.
    numpy : bool, optional
        Accept NumPy integer and floating scalars as well (values passed from Python rather
        than read from TOML).

    Returns
    -------
    bool
    """
    types = (int, float, np.integer, np.floating) if numpy else (int, float)
    if not isinstance(value, types) or isinstance(value, bool):
        return False
    return not finite or math.isfinite(value)


def is_integer(value: Any, *, numpy: bool = False) -> bool:
    """True for an int, never a bool (``2.0`` is not an integer).

    Parameters
    ----------
    value : Any
        The value as given.
    numpy : bool, optional
        Accept NumPy integer scalars as well.

    Returns
    -------
    bool
    """
    types = (int, np.integer) if numpy else (int,)
    return isinstance(value, types) and not isinstance(value, bool)


def is_numbers(value: Any) -> bool:
    """True for a list or tuple of numbers (see :func:`is_number`; empty included).

    Parameters
    ----------
    value : Any
        The value as given.

    Returns
    -------
    bool
    """
    return isinstance(value, list | tuple) and all(is_number(v) for v in value)


def is_coefficient(value: Any) -> bool:
    """True for a number or a string (an expression in named parameters, e.g. ``"2*ks"``).

    Parameters
    ----------
    value : Any
        The value as given.

    Returns
    -------
    bool
    """
    return is_number(value) or isinstance(value, str)


def is_string(value: Any) -> bool:
    """True for a str.

    Parameters
    ----------
    value : Any
        The value as given.

    Returns
    -------
    bool
    """
    return isinstance(value, str)


def is_name(value: Any) -> bool:
    """True for a non-empty string of letters, digits, ``_``, ``-`` and ``.`` (:data:`NAME_RE`).

    Parameters
    ----------
    value : Any
        The value as given.

    Returns
    -------
    bool
    """
    return isinstance(value, str) and NAME_RE.fullmatch(value) is not None


#: kind -> (predicate, description, example): the kinds
#: :meth:`~quietloop._scenario._table.Table.require` and
#: :meth:`~quietloop._scenario._table.Table.get` check, and that the ``schema`` of the signals
#: and estimators names.
KINDS: dict[str, tuple[Callable[[Any], bool], str, str]] = {
    "string": (is_string, "a string", '"text"'),
    "number": (is_number, "a number", "1.0"),
    "integer": (is_integer, "an integer", "5"),
    "boolean": (lambda v: isinstance(v, bool), "a boolean", "true"),
    "table": (lambda v: isinstance(v, Mapping), "a table", "[table] with keys"),
    "numbers": (is_numbers, "an array of numbers", "[1.0, 2.0]"),
    "number_or_numbers": (lambda v: is_number(v) or is_numbers(v),
                          "a number or an array of numbers", "1.0 or [1.0, 2.0]"),
    "pairs": (lambda v: isinstance(v, list | tuple)
              and all(is_numbers(p) and len(p) == 2 for p in v),
              "an array of [number, number] pairs", "[[0.5, 0.16], [0.5, 0.0525]]"),
    "interval": (lambda v: is_numbers(v) and len(v) == 2, "a pair [lower, upper]",
                 "[-1.0, 0.1]"),
    "coefficient": (is_coefficient, "a number or an expression string", '1.0 or "2*ks"'),
    "coefficients": (lambda v: isinstance(v, list | tuple) and all(is_coefficient(x) for x in v),
                     "an array of numbers or expression strings, highest power first",
                     '[1.0, 0.0, "2*ks", 0.0, 0.0]'),
}
