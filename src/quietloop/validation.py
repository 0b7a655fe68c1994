"""Small validators shared by the model constructors (boundary checks only)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import ParameterError, ShapeError, invalid

__all__ = ["hurwitz_roots", "positive", "positive_int", "real_vector", "require_hurwitz"]


def positive(name: str, value: Any, fix: str) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(name, value, "is not a number", fix)) from exc
    if not np.isfinite(out) or out <= 0:
        raise ParameterError(invalid(name, value, "must be a finite number > 0", fix))
    return out


def positive_int(name: str, value: Any, fix: str, minimum: int = 1) -> int:
    """Return ``value`` as an int, or raise unless it is an integer >= ``minimum``."""
    try:
        ok = int(value) == value and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or isinstance(value, bool):
        raise ParameterError(invalid(name, value, f"must be an integer >= {minimum}", fix))
    return int(value)


def real_vector(name: str, value: Any, length: int | None = None, what: str = "") -> np.ndarray:
    """Return a finite 1-D float array, checking its length when given."""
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
        raise ParameterError(invalid(name, arr.tolist(), "contains NaN or infinity",
                                     "use finite numbers"))
    arr.setflags(write=False)
    return arr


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
