"""The checks of a :class:`~quietloop._systems._systems.DelaySystem`'s arguments.

Its matrices as read-only float arrays of the sizes the others set (:func:`checked_matrix`,
:func:`raw_matrix`, :func:`first_size`), its signal names (:func:`signal_names`) and the
positions of named signals (:func:`name_indices`, also used by the interconnections).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._errors import ParameterError, ShapeError, invalid
from .._lib import reject_bool

__all__ = ["checked_matrix", "first_size", "name_indices", "raw_matrix", "signal_names"]


def checked_matrix(value: Any, rows: int, cols: int, label: str) -> np.ndarray:
    """Return ``value`` as a read-only float (rows, cols) array, or zeros if None.

    Parameters
    ----------
    value : array_like or None
        The matrix as given (or as :func:`raw_matrix` left it).
    rows, cols : int
        The shape the other matrices set.
    label : str
        The matrix's name, for the messages.

    Returns
    -------
    numpy.ndarray
        Read-only, shape (rows, cols).

    Raises
    ------
    ShapeError
        If it has another shape (or is no numeric matrix).
    ParameterError
        If it holds NaN or infinity (or a bool).
    """
    if value is None:
        out = np.zeros((rows, cols))
    else:
        out = raw_matrix(value, label)
        if out.size == 0 and rows * cols == 0:
            out = out.reshape(rows, cols)
        if out.ndim == 1 and (rows == 1 or cols == 1) and out.size == rows * cols:
            out = out.reshape(rows, cols)
        if out.ndim == 0 and rows == 1 and cols == 1:
            out = out.reshape(1, 1)
        if out.shape != (rows, cols):
            raise ShapeError(
                f"{label} has shape {out.shape}, expected ({rows}, {cols}) from the other "
                f"matrices. Fix: give {label} {rows} row(s) and {cols} column(s)."
            )
        if not np.all(np.isfinite(out)):
            raise ParameterError(
                invalid(label, out, "contains NaN or infinity", "use finite coefficients")
            )
    out.setflags(write=False)
    return out


def raw_matrix(value: Any, label: str) -> np.ndarray | None:
    """``value`` as a float array (a scalar as (1, 1)), not yet checked for its shape.

    Parameters
    ----------
    value : array_like or None
        The matrix as given.
    label : str
        The matrix's name, for the messages.

    Returns
    -------
    numpy.ndarray or None
        None when ``value`` is None.

    Raises
    ------
    ShapeError
        If it is a string or not numeric.
    ParameterError
        If it is a bool.
    """
    if value is None:
        return None
    reject_bool(label, value, "pass real numbers")
    if isinstance(value, str | bytes):
        raise ShapeError(invalid(label, value, "is not a real numeric matrix", "pass numbers only"))
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            invalid(label, value, "is not a real numeric matrix", "pass numbers only")
        ) from exc
    return arr.reshape(1, 1) if arr.ndim == 0 else arr


def first_size(
    candidates: Sequence[tuple[np.ndarray | None, int]], names: Sequence[str] | None
) -> int:
    """Size of a dimension from the first matrix that defines it, else from the names.

    Parameters
    ----------
    candidates : sequence of (array or None, int)
        Matrices and the axis of each that has the dimension, in order of precedence.
    names : sequence of str or str, optional
        The signal names of that dimension.

    Returns
    -------
    int
        0 when neither a matrix nor names define it.
    """
    for arr, axis in candidates:
        if arr is not None and arr.ndim == 2:
            return arr.shape[axis]
    if names is None:
        return 0
    return 1 if isinstance(names, str) else len(names)


def signal_names(names: Sequence[str] | None, count: int, default: str, label: str
                 ) -> tuple[str, ...]:
    """The names of ``count`` signals: as given (checked), or ``<default>0, <default>1, ...``.

    Parameters
    ----------
    names : sequence of str or str, optional
        The names as given.
    count : int
        How many signals the matrices define.
    default : str
        Prefix of the default names.
    label : str
        What they name (``inputs``, ``outputs``, ``states``), for the messages.

    Returns
    -------
    tuple of str

    Raises
    ------
    ShapeError
        If there are not ``count`` of them.
    ParameterError
        If a name repeats.
    """
    if names is None:
        return tuple(f"{default}{i}" for i in range(count))
    if isinstance(names, str):
        names = [names]
    names = tuple(str(n) for n in names)
    if len(names) != count:
        raise ShapeError(
            f"{label} has {len(names)} name(s) {names!r}, but the matrices define {count}. "
            f"Fix: give exactly {count} name(s)."
        )
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ParameterError(
            invalid(label, names, f"repeats the name(s) {dup}", "give each signal a unique name")
        )
    return names


def name_indices(names: tuple[str, ...], wanted: Sequence[str] | None, label: str) -> list[int]:
    """The positions of the ``wanted`` names among ``names`` (all of them when None).

    Parameters
    ----------
    names : tuple of str
        The available names.
    wanted : sequence of str or str, optional
        The names asked for, in the order wanted.
    label : str
        What they name, for the message.

    Returns
    -------
    list of int

    Raises
    ------
    ParameterError
        If a wanted name is not available.
    """
    if wanted is None:
        return list(range(len(names)))
    if isinstance(wanted, str):
        wanted = [wanted]
    missing = [w for w in wanted if w not in names]
    if missing:
        raise ParameterError(
            invalid(label, missing, f"not among the available names {list(names)}",
                    "use one of the available names")
        )
    return [names.index(w) for w in wanted]
