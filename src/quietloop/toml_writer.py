"""A small TOML writer for nested tables of numbers, strings, booleans and arrays.

Enough for scenario and campaign files: tables are written in order, scalars
before sub-tables, floats with ``repr`` (the shortest exact form), so that
``tomllib.loads(dumps(d)) == d`` for such data.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from .errors import ScenarioError, invalid

__all__ = ["dumps"]

_BARE_KEY_RE = re.compile(r"[A-Za-z0-9_\-]+")


def _toml_string(s: str) -> str:
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
               "\f": "\\f", "\r": "\\r"}
    chars = []
    for ch in s:
        if ch in escapes:
            chars.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            chars.append(f"\\u{ord(ch):04X}")
        else:
            chars.append(ch)
    return '"' + "".join(chars) + '"'


def _toml_value(value: Any, key: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ScenarioError(invalid(key, value, "is not finite", "use finite numbers"))
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v, key) for v in value) + "]"
    raise ScenarioError(invalid(key, value, f"of type {type(value).__name__} cannot be "
                                "written as TOML", "use numbers, strings, booleans, arrays"))


def _toml_key(key: str) -> str:
    return key if _BARE_KEY_RE.fullmatch(key) else _toml_string(key)


def _emit(table: Mapping[str, Any], prefix: list[str], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, Mapping)]
    subtables = [(k, v) for k, v in table.items() if isinstance(v, Mapping)]
    if prefix and (scalars or not subtables):
        if lines:
            lines.append("")
        lines.append("[" + ".".join(_toml_key(p) for p in prefix) + "]")
    for k, v in scalars:
        lines.append(f"{_toml_key(k)} = {_toml_value(v, '.'.join([*prefix, k]))}")
    for k, v in subtables:
        _emit(v, [*prefix, k], lines)


def dumps(table: Mapping[str, Any]) -> str:
    """TOML text of a nested mapping.

    Parameters
    ----------
    table : mapping
        Keys are strings; values numbers, strings, booleans, arrays of those,
        or mappings (sub-tables).

    Returns
    -------
    str
        Ends with a newline.

    Raises
    ------
    ScenarioError
        For a non-finite float or a value TOML cannot hold; names the key path.

    Examples
    --------
    >>> print(dumps({"name": "x", "plant": {"Q": [1, 0.5]}}), end="")
    name = "x"
    <BLANKLINE>
    [plant]
    Q = [1, 0.5]
    """
    lines: list[str] = []
    _emit(table, [], lines)
    return "\n".join(lines) + "\n"
