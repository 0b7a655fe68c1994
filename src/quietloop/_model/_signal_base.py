"""Signals of time for the measurement noise ``w`` and the disturbance ``f``: the base.

Every signal is a :class:`Signal`: called on an array of times (seconds) it
returns the values, with the same shape.  A signal that is the output of a
linear time-invariant generator (a sum of sinusoids (14), a constant) also
gives that generator, an :class:`Exosystem` ``e' = A e``, ``signal = e @ C``
with the state ``e(t)`` in closed form, so that a simulator can integrate the
signal exactly together with the plant.  Signals add with ``+`` (:class:`SumSignal`).

Every signal is immutable.  A signal type that scenario files can hold
declares its ``type_name`` (the ``type`` key of its table) and ``schema`` and
owns its :meth:`Signal.to_dict` / :meth:`Signal.from_dict`; declaring
``type_name`` registers it in :data:`SIGNAL_TYPES`, so adding a signal type is one
subclass, in a module of its own or beside its kin.  :meth:`Signal.describe` is the
JSON-able record.

The signal types live beside this module: :class:`Constant` and :class:`Zero` here,
sinusoids and band-limited noise in :mod:`~quietloop._model._signal_tones`, the events (impulse,
step) in :mod:`~quietloop._model._signal_events`, functions and samples in
:mod:`~quietloop._model._signal_sampled`; :mod:`~quietloop._model._signal_types` knows them all
(:func:`~quietloop._model._signal_types.signal_types`, :func:`~quietloop._model._signal_types.as_signal`).
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import block_diag

from .._errors import ScenarioError, ShapeError, bad_value, invalid
from .._lib import TypeRegistry, reject_bool

__all__ = ["SIGNAL_TYPES", "Constant", "Exosystem", "Signal", "SumSignal", "Zero"]

#: the signal types of the scenario files, filled by Signal.__init_subclass__
SIGNAL_TYPES: TypeRegistry[Signal] = TypeRegistry("signal")


def _times(t: Any, label: str = "t") -> np.ndarray:
    reject_bool(label, t, "give times in seconds")
    if t is None or isinstance(t, str | bytes):
        raise bad_value(label, t, "is not an array of real times", "give times in s")
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise bad_value(label, t, "is not an array of real times", "give times in s") from exc
    if not np.all(np.isfinite(arr)):
        raise bad_value(label, t, "contains NaN or infinity", "give finite times in seconds")
    return arr


def _floats(value: Any, label: str) -> tuple[float, ...]:
    reject_bool(label, value, "give floats")
    if value is None or isinstance(value, str | bytes):
        raise bad_value(label, value, "is not a sequence of real numbers", "give floats")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise bad_value(label, value, "is not a sequence of real numbers", "give floats") from exc
    if arr.ndim != 1:
        raise bad_value(label, value, f"has shape {arr.shape}, not a flat sequence",
                        "give a 1-D list", ShapeError)
    if not np.all(np.isfinite(arr)):
        raise bad_value(label, value, "contains NaN or infinity", "use finite values")
    return tuple(float(x) for x in arr)


def _real(value: Any, label: str) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise bad_value(label, value, "is not a real number", "give a float")
    if not math.isfinite(float(value)):
        raise bad_value(label, value, "is not finite", "give a finite float")
    return float(value)


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


# ----------------------------------------------------------------- exosystem
@dataclass(frozen=True, eq=False)
class Exosystem:
    """Linear generator of a signal: ``e' = A e``, ``signal(t) = e(t) @ C``.

    Parameters
    ----------
    A : array_like, shape (ne, ne)
        Generator matrix.
    C : array_like, shape (ne,)
        Output vector.
    state_function : callable
        Maps a 1-D array of times to the states ``e(t)``, shape
        ``(len(t), ne)``, in closed form (it must satisfy ``de/dt = A e``).

    Raises
    ------
    ParameterError
        If ``A`` or ``C`` is not finite, ``state_function`` is not callable, or
        (``ShapeError``) ``A`` is not square or ``C`` does not match it.
    """

    A: np.ndarray
    C: np.ndarray
    state_function: Callable[[np.ndarray], np.ndarray] = field(repr=False)

    def __post_init__(self) -> None:
        A = np.array(self.A, dtype=float)
        C = np.array(self.C, dtype=float).reshape(-1)
        if A.size == 0:
            A = A.reshape(0, 0)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise bad_value("A", A.tolist(), f"has shape {A.shape}, not square",
                            "give an (ne, ne) matrix", ShapeError)
        if C.shape != (A.shape[0],):
            raise bad_value("C", C.tolist(), f"has length {C.size}, but A is {A.shape[0]}x"
                            f"{A.shape[0]}", f"give {A.shape[0]} output weights", ShapeError)
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(C))):
            raise bad_value("A, C", (A.tolist(), C.tolist()), "contain NaN or infinity",
                            "use finite matrices")
        if not callable(self.state_function):
            raise bad_value("state_function", self.state_function, "is not callable",
                            "pass a function of a time array")
        object.__setattr__(self, "A", _readonly(A))
        object.__setattr__(self, "C", _readonly(C))

    @property
    def dimension(self) -> int:
        """State dimension ``ne``."""
        return self.A.shape[0]

    def states(self, t: Any) -> np.ndarray:
        """Generator state ``e(t)`` in closed form, shape ``(t.size, ne)`` (``t`` in s).

        Parameters
        ----------
        t : array_like
            Times, s.
        """
        tt = _times(t).reshape(-1)
        out = np.asarray(self.state_function(tt), dtype=float)
        if out.shape != (tt.size, self.dimension):
            raise bad_value("state_function(t)", f"shape {out.shape}", "should have shape "
                            f"({tt.size}, {self.dimension})", "return one row per time", ShapeError)
        return out

    def initial_state(self, t0: float = 0.0) -> np.ndarray:
        """State ``e(t0)``, shape (ne,).

        Parameters
        ----------
        t0 : float, optional
            Time of the state, s.
        """
        return self.states([t0])[0]

    @classmethod
    def empty(cls) -> Exosystem:
        """Generator of dimension 0 (the zero signal)."""
        return cls(np.zeros((0, 0)), np.zeros(0), lambda t: np.zeros((np.size(t), 0)))

    @classmethod
    def union(cls, parts: list[Exosystem]) -> Exosystem:
        """Generator of the sum of the parts' signals: ``A = diag(A_1, …)``,

        Parameters
        ----------
        parts : list of Exosystem
            The generators to join.
        ``C = [C_1, …]``, states side by side."""
        parts = [Exosystem.empty(), *parts]
        return cls(block_diag(*[p.A for p in parts]), np.concatenate([p.C for p in parts]),
                   lambda t: np.hstack([p.states(t) for p in parts]))


# -------------------------------------------------------------------- signals
class Signal(ABC):
    """A real signal of time (seconds)."""

    #: the ``type`` of this signal in scenario files; None: it has no file form
    type_name: ClassVar[str | None] = None
    #: keys of its file table other than ``type``: (key, value kind, required); the kinds are
    #: those :mod:`quietloop._scenario._scenario_file` checks ("number", "numbers", "integer", "string", ...)
    schema: ClassVar[tuple[tuple[str, str, bool], ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        SIGNAL_TYPES.add(cls)

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        """Values at the 1-D array of finite times ``t``."""

    def to_dict(self) -> dict[str, Any]:
        """The table of this signal in a scenario file, ``{"type": type_name, ...}``.

        Returns
        -------
        dict

        Raises
        ------
        ScenarioError
            For a signal type without a file form (a function, a sum).
        """
        raise ScenarioError(invalid("signal", type(self).__name__, "cannot be written to a "
                                    "scenario file", f"use one of the types {sorted(SIGNAL_TYPES)}"))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Signal:
        """Build the signal from its file table (``type`` optional; checked if given).

        Parameters
        ----------
        data : dict
            Keys of :attr:`schema`, values already of the right kinds.

        Returns
        -------
        Signal
        """
        return cls(**{k: v for k, v in data.items() if k != "type"})

    def describe(self) -> dict[str, Any]:
        """JSON-able description: :meth:`to_dict` where the type has a file form."""
        return self.to_dict()

    def __call__(self, t: Any) -> np.ndarray:
        """Values at the times ``t`` (s): a float array of the shape of ``t``."""
        tt = _times(t)
        return np.asarray(self._evaluate(tt.reshape(-1)), dtype=float).reshape(tt.shape)

    def exosystem(self) -> Exosystem | None:
        """Exact linear generator of the signal, or None when there is none."""
        return None

    def __add__(self, other: Any) -> Signal:
        if isinstance(other, Signal) or _is_real(other):
            return SumSignal((self, _term(other)))
        return NotImplemented

    def __radd__(self, other: Any) -> Signal:
        if _is_real(other) and other == 0:
            return self  # so that sum([...]) works
        if _is_real(other):
            return SumSignal((_term(other), self))
        return NotImplemented


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _term(x: Signal | float) -> Signal:
    """A term of a sum: a signal as it is, a real number as a :class:`Constant`."""
    return x if isinstance(x, Signal) else Constant(float(x))


@dataclass(frozen=True)
class SumSignal(Signal):
    """Sum of signals; nested sums are flattened.

    Parameters
    ----------
    parts : tuple of Signal
    """

    parts: tuple[Signal, ...]

    def __post_init__(self) -> None:
        flat: list[Signal] = []
        for p in self.parts:
            if not isinstance(p, Signal):
                raise bad_value("parts", p, "is not a Signal", "convert it with as_signal first")
            flat.extend(p.parts if isinstance(p, SumSignal) else (p,))
        object.__setattr__(self, "parts", tuple(flat))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(t.shape)
        for p in self.parts:
            out += p(t)
        return out

    def exosystem(self) -> Exosystem | None:
        """Block-diagonal union of the parts' generators, if every part has one."""
        exos = [p.exosystem() for p in self.parts]
        if any(e is None for e in exos):
            return None
        return Exosystem.union(exos)  # type: ignore[arg-type]

    def describe(self) -> dict[str, Any]:
        """``{"type": "SumSignal", "parts": [...]}``."""
        return {"type": "SumSignal", "parts": [p.describe() for p in self.parts]}


@dataclass(frozen=True)
class Constant(Signal):
    """Constant signal.

    Parameters
    ----------
    value : float
        Finite value.  The generator has dimension 1: ``A = [[0]]``, state
        ``e = 1``, ``C = [value]``.
    """

    type_name = "constant"
    schema = (("value", "number", True),)

    value: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _real(self.value, "value"))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.full(t.shape, self.value)

    def exosystem(self) -> Exosystem:
        """``A = [[0]]``, ``C = [value]``, state 1."""
        return Exosystem(np.zeros((1, 1)), np.array([self.value]),
                         lambda t: np.ones((t.size, 1)))

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "constant", "value": value}``."""
        return {"type": self.type_name, "value": self.value}


@dataclass(frozen=True)
class Zero(Signal):
    """The zero signal, with a generator of dimension 0."""

    type_name = "zero"

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.zeros(t.shape)

    def exosystem(self) -> Exosystem:
        """Generator of dimension 0."""
        return Exosystem.empty()

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "zero"}``."""
        return {"type": self.type_name}
