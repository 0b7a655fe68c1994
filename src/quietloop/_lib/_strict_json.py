"""Strict JSON: every file quietloop writes parses with a parser that rejects NaN and Infinity.

A number that is not finite (an upper end without a witness, the frequency of a design that has
none) is written ``null``; the record that holds it says why (its ``reason`` or ``certified``
field).
"""

from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["dumps", "strict_json"]


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None and numpy scalars made plain.

    Parameters
    ----------
    value : any
        Nested dicts, lists and tuples of JSON-able leaves (numpy scalars and arrays too).

    Returns
    -------
    any
        Writable with ``json.dumps(..., allow_nan=False)``.
    """
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if hasattr(value, "tolist") and not isinstance(value, float):  # numpy scalar or array
        return strict_json(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`strict_json` of ``value``, refusing NaN and infinity.

    Parameters
    ----------
    value : any
    **kwargs
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``...).

    Returns
    -------
    str
    """
    return json.dumps(strict_json(value), allow_nan=False, **kwargs)
