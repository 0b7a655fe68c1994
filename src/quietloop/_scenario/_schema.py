"""The one reader of the TOML tables of quietloop: scenarios, campaigns and design problems.

The three file readers (:mod:`quietloop._scenario._scenario_file`, :mod:`quietloop.campaign._file`
with :mod:`quietloop.campaign._spec`, and :mod:`quietloop.tuning._spec`) read their tables
through a :class:`Table`: a mapping seen with its dotted key path (``controller.estimator``)
and the name of its source (a file name or ``<dict>``).  Every problem it finds is a
:class:`~quietloop._errors.ScenarioError` whose message starts with the source and names the
key path, the value as given and the fix, e.g.::

    fig1.toml: controller.estimator.h='x': has type string, expected a number. Fix: write e.g. h = 1.0.

Beside it live the predicates the readers test values with (:func:`is_number`,
:func:`is_integer`, :func:`is_numbers`, :func:`is_string`, :func:`is_name`), the kinds a key
may be declared with (:data:`KINDS`, used by the ``schema`` of the signals and estimators),
:func:`type_name` for the messages, :func:`flatten` of nested tables to dotted keys,
:func:`read_toml` and :func:`packaged_files`, the TOML files shipped in a folder of the package.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from importlib.resources import files
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from .._errors import ParameterError, ScenarioError, invalid

__all__ = [
    "KINDS",
    "NAME_RE",
    "Table",
    "flatten",
    "is_coefficient",
    "is_integer",
    "is_name",
    "is_number",
    "is_numbers",
    "is_string",
    "packaged_files",
    "read_toml",
    "type_name",
]

#: A name of a scenario or campaign (it is used in file names): letters, digits, ``_ - .``.
NAME_RE = re.compile(r"[A-Za-z0-9_.\-]+")
#: The parameter name a constructor's message starts with (``mu=...: ...``).
_LEADING_NAME_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)")


# --------------------------------------------------------------------------- predicates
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


#: kind -> (predicate, description, example): the kinds :meth:`Table.require` and
#: :meth:`Table.get` check, and that the ``schema`` of the signals and estimators names.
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


# --------------------------------------------------------------------------- nested tables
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


# --------------------------------------------------------------------------- files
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


# --------------------------------------------------------------------------- the reader
class Table:
    """A table being read: its data, its dotted key path and where it came from.

    Parameters
    ----------
    data : mapping
        The table's keys and values (as parsed from TOML, or passed as a dict).
    path : str, optional
        Its dotted key path (``""``: the top level of the document).
    source : str, optional
        Where the document comes from (a file name, ``<dict>``); starts every message.
    base_dir : path, optional
        Folder against which relative file names inside the table are resolved
        (:meth:`resolve`); None: the current directory.
    """

    def __init__(self, data: Mapping[str, Any], path: str = "", source: str = "<dict>",
                 base_dir: str | PathLike | None = None) -> None:
        self.data = data
        self.path = path
        self.source = source
        self.base_dir = None if base_dir is None else Path(base_dir)

    def __repr__(self) -> str:
        return f"Table(path={self.path!r}, source={self.source!r}, keys={list(self.data)})"

    # ------------------------------------------------------------ names and messages
    def key(self, name: str) -> str:
        """The key path of ``name`` in this table.

        Parameters
        ----------
        name : str
            A key of the table (may itself be dotted).

        Returns
        -------
        str
            ``path.name``, or ``name`` at the top level.
        """
        return f"{self.path}.{name}" if self.path else name

    @property
    def label(self) -> str:
        """The table as the messages name it: ``[path]``, or ``the top level``."""
        return f"[{self.path}]" if self.path else "the top level"

    def at(self, name: str, data: Mapping[str, Any]) -> Table:
        """The table ``data`` found under ``name`` (same source and folder).

        Parameters
        ----------
        name : str
            Its key in this table.
        data : mapping
            Its keys and values.

        Returns
        -------
        Table
        """
        return Table(data, self.key(name), self.source, self.base_dir)

    def error(self, text: str) -> ScenarioError:
        """The error ``"<source>: <text>"`` (``text`` names the key path itself).

        Parameters
        ----------
        text : str
            The message after the source.

        Returns
        -------
        ScenarioError
        """
        return ScenarioError(f"{self.source}: {text}")

    def invalid(self, name: str | None, value: Any, problem: str, fix: str) -> ScenarioError:
        """The error ``"<source>: <key path>=<value!r>: <problem>. Fix: <fix>."``.

        Parameters
        ----------
        name : str or None
            The key in this table; None: the table itself.
        value : Any
            The value as given.
        problem : str
            What is wrong with it.
        fix : str
            What to write instead.

        Returns
        -------
        ScenarioError
        """
        return self.error(invalid(self.path if name is None else self.key(name), value,
                                  problem, fix))

    def missing(self, name: str, fix: str, *, what: str = "key", located: bool = True
                ) -> ScenarioError:
        """The error ``"<source>: <key path>: required <what> is missing [from <label>]. Fix: ..."``.

        Parameters
        ----------
        name : str
            The missing key.
        fix : str
            What to add.
        what : str, optional
            ``"key"`` or ``"table"``.
        located : bool, optional
            Say which table it is missing from.

        Returns
        -------
        ScenarioError
        """
        where = f" from {self.label}" if located else ""
        return self.error(f"{self.key(name)}: required {what} is missing{where}. Fix: {fix}.")

    @contextmanager
    def building(self, path: str | None = None, fields: Mapping[str, str] | None = None
                 ) -> Iterator[None]:
        """Re-raise a constructor's ParameterError as ScenarioError prefixed with a key path.

        Parameters
        ----------
        path : str, optional
            The key path of the messages (default: this table's).
        fields : mapping of str to str, optional
            The constructor's parameter names (as its messages spell them first) -> key
            paths; a message that starts with another name gets ``path``.

        Yields
        ------
        None
        """
        where = self.path if path is None else path
        try:
            yield
        except ScenarioError:
            raise
        except ParameterError as exc:
            text = str(exc)
            at = where
            match = _LEADING_NAME_RE.match(text)
            if fields and match and match.group(1) in fields:
                at = fields[match.group(1)]
            raise self.error(f"{at or '<top level>'}: {text}") from exc

    def resolve(self, file: str | PathLike) -> Path:
        """A file named in the table, relative to ``base_dir`` unless absolute.

        Parameters
        ----------
        file : path
            The file as written.

        Returns
        -------
        Path
        """
        path = Path(file)
        if not path.is_absolute() and self.base_dir is not None:
            path = self.base_dir / path
        return path

    # ------------------------------------------------------------ keys
    def unknown(self, allowed: tuple[str, ...]) -> list[str]:
        """The keys of the table that ``allowed`` does not list, in the table's order.

        Parameters
        ----------
        allowed : tuple of str
            Every key the table may have.

        Returns
        -------
        list of str
        """
        return [k for k in self.data if k not in allowed]

    def only(self, allowed: tuple[str, ...], why: str = "") -> None:
        """Refuse the first key that ``allowed`` does not list, naming it and the allowed ones.

        Parameters
        ----------
        allowed : tuple of str
            Every key the table may have.
        why : str, optional
            Said after the table's label (e.g. ``' for type = "zero"'``).

        Raises
        ------
        ScenarioError
            ``<key path>=<value>: is not a known key of [<path>]<why>. Fix: remove or rename
            it; the allowed keys are [...]``.
        """
        unknown = self.unknown(allowed)
        if unknown:
            k = unknown[0]
            raise self.invalid(str(k), self.data[k], f"is not a known key of {self.label}{why}",
                               f"remove or rename it; the allowed keys are {list(allowed)}")

    def _check(self, name: str, value: Any, kind: str) -> Any:
        predicate, what, example = KINDS[kind]
        if not predicate(value):
            raise self.invalid(name, value, f"has type {type_name(value)}, expected {what}",
                               f"write e.g. {name} = {example}")
        return value

    def require(self, name: str, kind: str, hint: str = "") -> Any:
        """The value of a required key, checked to be of ``kind``.

        Parameters
        ----------
        name : str
            The key.
        kind : str
            A key of :data:`KINDS`.
        hint : str, optional
            Appended to the fix when the key is missing.

        Returns
        -------
        Any
            The value as given.

        Raises
        ------
        ScenarioError
            If the key is missing or its value is not of ``kind``.
        """
        if name not in self.data:
            _, what, example = KINDS[kind]
            target = f"a [{self.key(name)}] table" if kind == "table" else \
                f"{name} = {example} ({what})"
            raise self.missing(name, f"add {target}{hint}")
        return self._check(name, self.data[name], kind)

    def get(self, name: str, kind: str | None = None, default: Any = None) -> Any:
        """The value of an optional key, checked to be of ``kind`` when given.

        Parameters
        ----------
        name : str
            The key.
        kind : str, optional
            A key of :data:`KINDS`; None: the value is not checked.
        default : Any, optional
            Returned when the key is absent.

        Returns
        -------
        Any

        Raises
        ------
        ScenarioError
            If the value is not of ``kind``.
        """
        if name not in self.data:
            return default
        value = self.data[name]
        return value if kind is None else self._check(name, value, kind)

    def read(self, schema: tuple[tuple[str, str, bool], ...]) -> dict[str, Any]:
        """The keys of ``schema`` that the table has, each checked for its kind.

        Parameters
        ----------
        schema : tuple of (name, kind, required)
            The keys, their kinds (keys of :data:`KINDS`) and whether they must be given.

        Returns
        -------
        dict
            Name -> value, for the keys present.
        """
        values = {}
        for key, kind, required in schema:
            value = self.require(key, kind) if required else self.get(key, kind)
            if value is not None:
                values[key] = value
        return values

    # ------------------------------------------------------------ sub-tables
    def table(self, name: str, hint: str = "") -> Table:
        """A required sub-table (missing or not a table: refused as by :meth:`require`).

        Parameters
        ----------
        name : str
            Its key.
        hint : str, optional
            Appended to the fix when it is missing.

        Returns
        -------
        Table
        """
        return self.at(name, self.require(name, "table", hint))

    def optional_table(self, name: str) -> Table | None:
        """An optional sub-table: None when absent, refused when not a table.

        Parameters
        ----------
        name : str
            Its key.

        Returns
        -------
        Table or None
        """
        value = self.get(name, "table")
        return None if value is None else self.at(name, value)

    def sub(self, name: str, required: bool = False) -> Table:
        """A sub-table that reads as empty when absent (or None) unless ``required``.

        Parameters
        ----------
        name : str
            Its key.
        required : bool, optional
            Refuse an absent one (``required table is missing``).

        Returns
        -------
        Table

        Raises
        ------
        ScenarioError
            If it is required and absent, or is not a table (``is not a table``).
        """
        value = self.data.get(name)
        if value is None:
            if required:
                raise self.missing(name, f"add a [{self.key(name)}] table", what="table",
                                   located=False)
            return self.at(name, {})
        if not isinstance(value, Mapping):
            raise self.invalid(name, value, "is not a table", f"write a [{self.key(name)}] table")
        return self.at(name, value)

    # ------------------------------------------------------------ values
    def interval(self, name: str, value: Any, fix: str) -> tuple[float, float]:
        """``value`` of key ``name`` as a pair ``(lower, upper)`` of finite numbers.

        Parameters
        ----------
        name : str
            The key (for the message).
        value : Any
            The value as given.
        fix : str
            What to write instead when it is not a pair.

        Returns
        -------
        (float, float)

        Raises
        ------
        ScenarioError
            If it is not a pair of finite numbers, or lower > upper.
        """
        if not (isinstance(value, list | tuple) and len(value) == 2
                and all(is_number(x, finite=True) for x in value)):
            raise self.invalid(name, value, "is not a pair [lower, upper] of finite numbers", fix)
        lo, hi = float(value[0]), float(value[1])
        if lo > hi:
            raise self.invalid(name, value, "is inverted (lower > upper)", f"write [{hi:g}, {lo:g}]")
        return lo, hi

    def positive(self, name: str, value: Any, fix: str) -> float:
        """``value`` of key ``name`` as a float, refused unless a finite number > 0.

        Parameters
        ----------
        name : str
            The key (for the message).
        value : Any
            The value as given.
        fix : str
            What to write instead.

        Returns
        -------
        float
        """
        if not is_number(value, finite=True) or value <= 0:
            raise self.invalid(name, value, "must be a finite number > 0", fix)
        return float(value)

    def integer(self, name: str, value: Any, minimum: int, fix: str, *, numpy: bool = False
                ) -> int:
        """``value`` of key ``name`` as an int, refused unless an integer >= ``minimum``.

        Parameters
        ----------
        name : str
            The key (for the message).
        value : Any
            The value as given.
        minimum : int
            The smallest value allowed.
        fix : str
            What to write instead.
        numpy : bool, optional
            Accept NumPy integer scalars as well.

        Returns
        -------
        int
        """
        if not is_integer(value, numpy=numpy) or value < minimum:
            raise self.invalid(name, value, f"must be an integer >= {minimum}", fix)
        return int(value)
