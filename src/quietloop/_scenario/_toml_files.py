"""TOML documents: reading a file, the files shipped in a folder of the package, and nested
tables as one table of dotted keys.

:func:`read_toml` refuses a file that cannot be read or parsed with a
:class:`~quietloop._errors.ScenarioError` that names it; :func:`packaged_files` lists the
shipped scenarios and campaigns; :func:`flatten` turns ``{"a": {"b": 1}}`` into
``{"a.b": 1}``.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from importlib.resources import files
from os import PathLike
from pathlib import Path
from typing import Any

from .._errors import ScenarioError, invalid

__all__ = ["flatten", "packaged_files", "read_toml"]


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as one table of dotted keys: ``{"a": {"b": 1}}`` -> ``{"a.b": 1}``.

    Parameters
    ----------
    table : mapping
        Keys to values or to nested mappings (already dotted keys are kept as they are).
    prefix : str, optional
        Put before every key (``"a."`` for the entries of table ``a``).

    Returns
    -------
    dict
        Dotted key -> value, in the order of the table; an empty nested table gives no key.
    """
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def read_toml(path: str | PathLike, fix: str, *, shown: str | None = None,
              syntax_fix: str = "correct the syntax at that position") -> dict[str, Any]:
    """Read and parse a UTF-8 TOML file.

    Parameters
    ----------
    path : path
        The file.
    fix : str
        What to do when it cannot be read (the ``Fix:`` of the ``path=...`` message).
    shown : str, optional
        The path as the message quotes it (default: ``str(path)``).
    syntax_fix : str, optional
        What to do when it is not valid TOML.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ScenarioError
        If the file cannot be read or is not valid TOML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(invalid("path", str(p) if shown is None else shown,
                                    f"cannot be read ({exc})", fix)) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: is not valid TOML ({exc}). Fix: {syntax_fix}.") from exc


def packaged_files(folder: str, package: str = "quietloop", suffix: str = ".toml"
                   ) -> dict[str, Path]:
    """The files shipped in a folder of a package, by name.

    Parameters
    ----------
    folder : str
        The folder inside the package, e.g. ``"scenarios"``.
    package : str, optional
        The package that holds it.
    suffix : str, optional
        Only the files whose name ends with it (removed from the name).

    Returns
    -------
    dict of str to Path
        Name (the file name less ``suffix``) -> file, sorted by name; empty when the
        folder is missing.
    """
    where = files(package) / folder
    found: dict[str, Path] = {}
    if where.is_dir():
        for entry in where.iterdir():
            if entry.name.endswith(suffix) and entry.is_file():
                found[entry.name[: -len(suffix)]] = Path(str(entry))
    return dict(sorted(found.items()))
