"""Small validators shared by the model constructors (boundary checks only)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._errors import ParameterError, ShapeError, invalid

__all__ = ["MAX_ORDER", "contains_bool", "gain_powers_fit", "hurwitz_roots", "positive", "positive_int",
           "real_number", "real_vector", "reject_bool", "require_hurwitz"]

#: Largest order (relative degree, number of filters) the constructors accept: far above any
#: practical design, and small enough that the matrices it sizes always fit in memory.
MAX_ORDER = 64


def contains_bool(value: Any) -> bool:
    """True for a bool, a NumPy bool, or a list, tuple or array that holds one.

    Parameters
    ----------
    value : Any
        What the caller passed where a number (or numbers) is expected.

    Returns
    -------
    bool
    """
    if isinstance(value, bool | np.bool_):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == np.bool_ or (value.dtype == object
                                           and any(contains_bool(v) for v in value.flat))
    if isinstance(value, list | tuple):
        return any(contains_bool(v) for v in value)
    return False


def reject_bool(name: str, value: Any, fix: str = "pass a number") -> None:
    """Raise :class:`ParameterError` when ``value`` is or holds a bool (``float(True)`` is 1.0,
    so a bool would otherwise be taken silently as a number).

    Parameters
    ----------
    name : str
        The parameter, as the caller spells it.
    value : Any
        The value as given.
    fix : str
        What to pass instead.
    """
    if contains_bool(value):
        raise ParameterError(invalid(name, value, "is a bool (True/False), not a number", fix))


def real_number(name: str, value: Any, fix: str, allow_inf: bool = False) -> float:
    """Return ``value`` as a float, or raise unless it is a real number (finite, unless
    ``allow_inf``); bools, strings and None are refused.

    Parameters
    ----------
    name : str
        The parameter, as the caller spells it.
    value : Any
        The value as given.
    fix : str
        What to pass instead.
    allow_inf : bool, optional
        Accept ±inf (never NaN).

    Returns
    -------
    float
    """
    reject_bool(name, value, fix)
    if value is None or isinstance(value, str | bytes):
        raise ParameterError(invalid(name, value, "is not a number", fix))
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(name, value, "is not a number", fix)) from exc
    if np.isnan(out) or (np.isinf(out) and not allow_inf):
        raise ParameterError(invalid(name, value, "must be a finite number", fix))
    return out


def positive(name: str, value: Any, fix: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0 (bools refused)."""
    out = real_number(name, value, fix)
    if out <= 0:
        raise ParameterError(invalid(name, value, "must be a finite number > 0", fix))
    return out


def positive_int(name: str, value: Any, fix: str, minimum: int = 1,
                 maximum: int | None = None) -> int:
    """Return ``value`` as an int, or raise unless it is an integer in [minimum, maximum]."""
    try:
        ok = (not contains_bool(value) and not isinstance(value, str | bytes)
              and int(value) == value and int(value) >= minimum)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ParameterError(invalid(name, value, f"must be an integer >= {minimum}", fix))
    if maximum is not None and int(value) > maximum:
        raise ParameterError(invalid(name, value, f"must be an integer <= {maximum}", fix))
    return int(value)


def real_vector(name: str, value: Any, length: int | None = None, what: str = "") -> np.ndarray:
    """Return a finite 1-D float array, checking its length when given (bools refused)."""
    reject_bool(name, value, "pass real numbers")
    if value is None or isinstance(value, str | bytes):
        raise ParameterError(invalid(name, value, "is not a list of numbers", "pass real numbers"))
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(name, value, "is not a list of numbers",
                                     "pass real numbers")) from exc
    if length is not None and arr.size != length:
        raise ShapeError(
            f"{name}={np.asarray(value).tolist()!r} has {arr.size} value(s) but {length} are "
            f"needed{(' ' + what) if what else ''}. Fix: give exactly {length} value(s)."
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(invalid(name, value, "contains NaN or infinity",
                                     "use finite numbers"))
    arr.setflags(write=False)
    return arr


def gain_powers_fit(name: str, ell: float, power: int, coefficient: float) -> None:
    """Raise unless the observer gains ``ell^i * coefficient`` (i <= power) are finite.

    Parameters
    ----------
    name : str
        The gain parameter, as the caller spells it.
    ell : float
        The high gain (> 0, already checked).
    power : int
        Highest power of ``ell`` in the gains.
    coefficient : float
        Largest coefficient multiplying it.
    """
    try:
        top = max(ell, 1.0) ** power * max(coefficient, 1.0)
    except OverflowError:
        top = np.inf
    if not top < 1e300:
        raise ParameterError(invalid(name, ell, f"gives gains {name}^{power} x {coefficient:g} "
                                     "that overflow double precision",
                                     f"use a gain with {name}^{power} well below 1e300"))


def hurwitz_roots(coefficients_descending: Sequence[float]) -> np.ndarray:
    """Roots of a polynomial given in descending powers."""
    c = np.trim_zeros(np.asarray(coefficients_descending, dtype=float), "f")
    return np.roots(c) if c.size > 1 else np.zeros(0, dtype=complex)


def require_hurwitz(
    name: str, coefficients_descending: Sequence[float], label: str, shown: Any = None
) -> None:
    """Raise unless the polynomial has positive leading coefficient and all roots in Re < 0.

    ``shown`` is the value quoted as ``name=...`` (default: the coefficients).
    """
    c = np.asarray(coefficients_descending, dtype=float)
    lead = c[np.flatnonzero(c)[0]] if np.any(c) else 0.0
    roots = hurwitz_roots(c)
    if lead <= 0 or (roots.size and np.max(roots.real) >= 0):
        worst = float(np.max(roots.real)) if roots.size else float("nan")
        raise ParameterError(
            f"{name}={(c.tolist() if shown is None else shown)!r}: the polynomial {label} is not "
            f"Hurwitz (leading coefficient {lead:g}, roots {np.round(roots, 6).tolist()}, "
            f"rightmost real part {worst:.6g}). "
            "Fix: choose coefficients whose polynomial has a positive leading coefficient and "
            "all roots with negative real part (e.g. the coefficients of (lambda + 1)^n)."
        )
