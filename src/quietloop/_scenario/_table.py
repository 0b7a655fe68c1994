"""The one reader of the TOML tables of quietloop: scenarios, campaigns and design problems.

The three file readers (:mod:`quietloop._scenario._scenario_file`, :mod:`quietloop.campaign._file`
with :mod:`quietloop.campaign._spec`, and :mod:`quietloop.tuning._spec`) read their tables
through a :class:`Table`: a mapping seen with its dotted key path (``controller.estimator``)
and the name of its source (a file name or ``<dict>``).  Every problem it finds is a
:class:`~quietloop._errors.ScenarioError` whose message starts with the source and names the
key path, the value as given and the fix, e.g.::

    fig1.toml: controller.estimator.h='x': has type string, expected a number. Fix: write e.g. h = 1.0.

The predicates it tests values with and the kinds a key may be declared with are in
:mod:`quietloop._scenario._values`; reading the files themselves, the packaged files and
:func:`~quietloop._scenario._toml_files.flatten` in :mod:`quietloop._scenario._toml_files`.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from os import PathLike
from pathlib import Path
from typing import Any

from .._errors import ParameterError, ScenarioError, invalid
from ._values import KINDS, is_integer, is_number, type_name

__all__ = ["Table"]

#: The parameter name a constructor's message starts with (``mu=...: ...``).
_LEADING_NAME_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)")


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
