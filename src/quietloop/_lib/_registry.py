"""One registry of the classes that scenario files name by their ``type`` key.

A :class:`TypeRegistry` holds the subclasses of one base (signals, estimators) under the
``type_name`` each declares.  The base calls :meth:`TypeRegistry.add` from its
``__init_subclass__``, so defining a subclass with a ``type_name`` is all it takes to make a
new type known to the scenario files; :meth:`TypeRegistry.get` looks a name up with a message
that lists the known ones.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

from .._errors import ParameterError, ScenarioError, bad_value

__all__ = ["TypeRegistry"]

T = TypeVar("T")


class TypeRegistry(Generic[T]):
    """Classes by their ``type_name``, in the order they were defined.

    Parameters
    ----------
    what : str
        What the classes are, for the messages (``"signal"``, ``"estimator"``).
    """

    def __init__(self, what: str) -> None:
        self.what = what
        self._types: dict[str, type[T]] = {}

    def add(self, cls: type[T]) -> None:
        """Register ``cls`` under the ``type_name`` it declares itself (none: nothing to do).

        A class of the same qualified name may replace its namesake (a module imported again).

        Parameters
        ----------
        cls : type
            The new subclass.

        Raises
        ------
        ParameterError
            If another class already has the name.
        """
        name = cls.__dict__.get("type_name")
        if name is None:
            return
        taken = self._types.get(name)
        if taken is not None and taken.__qualname__ != cls.__qualname__:
            raise bad_value("type_name", name, f"is already taken by {taken.__name__}",
                            f"give the new {self.what} type its own name")
        self._types[name] = cls

    def remove(self, name: str) -> None:
        """Forget the class of ``name`` (nothing when there is none), e.g. after a test.

        Parameters
        ----------
        name : str
            A ``type_name``.
        """
        self._types.pop(name, None)

    def get(self, name: object, kind: type[ParameterError] = ScenarioError) -> type[T]:
        """The class of ``name``.

        Parameters
        ----------
        name : object
            The ``type`` of a file table (anything: a wrong one is reported).
        kind : type, optional
            The exception raised for an unknown name.

        Returns
        -------
        type

        Raises
        ------
        ScenarioError
            (or ``kind``) For an unknown name; the message lists the known ones.
        """
        if not isinstance(name, str) or name not in self._types:
            raise bad_value("type", name, f"is not a known {self.what} type",
                            f"use one of {self.names()}", kind)
        return self._types[name]

    def names(self) -> list[str]:
        """The known names, in the order their classes were defined."""
        return list(self._types)

    def as_dict(self) -> dict[str, type[T]]:
        """A copy: ``type_name -> class``."""
        return dict(self._types)

    def values(self) -> list[type[T]]:
        """The classes, in the order they were defined."""
        return list(self._types.values())

    def __contains__(self, name: object) -> bool:
        return name in self._types

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._types))
