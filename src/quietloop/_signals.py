"""Signals of time for the measurement noise ``w`` and the disturbance ``f``.

Every signal is a :class:`Signal`: called on an array of times (seconds) it
returns the values, with the same shape.  A signal that is the output of a
linear time-invariant generator (a sum of sinusoids (14), a constant) also
gives that generator, an :class:`Exosystem` ``e' = A e``, ``signal = e @ C``
with the state ``e(t)`` in closed form, so that a simulator can integrate the
signal exactly together with the plant.  Signals add with ``+``.

Every signal is immutable.  A signal type that scenario files can hold
declares its ``type_name`` (the ``type`` key of its table) and ``schema`` and
owns its :meth:`Signal.to_dict` / :meth:`Signal.from_dict`; declaring
``type_name`` registers it (:func:`signal_types`), so adding a signal type
touches this one file.  :meth:`Signal.describe` is the JSON-able record.

Two signals are events at one time rather than functions to sample: :class:`Impulse` (a
Dirac impulse, which has no values) and :class:`Step` (a jump).  :func:`quietloop.simulation.simulate`
applies them exactly, the impulse as a jump of the state and both, when later than t = 0, by
superposition (:mod:`quietloop.simulation._events`).
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import block_diag

from ._errors import ParameterError, ScenarioError, ShapeError, bad_value, invalid
from ._registry import TypeRegistry
from ._validation import reject_bool

__all__ = ["BandLimitedNoise", "Constant", "Exosystem", "FunctionSignal", "Impulse", "SampledSignal",
           "Signal", "Sinusoids", "Step", "SumSignal", "Zero", "as_signal", "signal_from_dict",
           "signal_types"]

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
    #: those :mod:`quietloop._scenario_file` checks ("number", "numbers", "integer", "string", ...)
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
            return SumSignal((self, as_signal(other)))
        return NotImplemented

    def __radd__(self, other: Any) -> Signal:
        if _is_real(other) and other == 0:
            return self  # so that sum([...]) works
        if _is_real(other):
            return SumSignal((as_signal(other), self))
        return NotImplemented


def _is_real(x: Any) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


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
class Sinusoids(Signal):
    """Sum of sinusoids ``w(t) = Σ A_i sin(ω_i t + φ_i)`` (eq. (14) of the paper).

    Parameters
    ----------
    amplitudes : sequence of float
        ``A_i`` (any real).
    frequencies : sequence of float
        ``ω_i`` in rad/s, >= 0 (``ω = 0`` gives the constant ``A sin φ``).
    phases : sequence of float, optional
        ``φ_i`` in rad (default 0).

    Raises
    ------
    ParameterError
        If a value is not finite, a frequency is negative, there is no term,
        or (``ShapeError``) the lengths differ.

    Notes
    -----
    The generator has, per term, the state ``[sin(ω t + φ), cos(ω t + φ)]``,
    the block ``[[0, ω], [-ω, 0]]`` and the output weights ``[A, 0]``.
    """

    type_name = "sinusoids"
    schema = (("amplitudes", "numbers", True), ("frequencies", "numbers", True),
              ("phases", "numbers", False))

    amplitudes: tuple[float, ...]
    frequencies: tuple[float, ...]
    phases: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        amp = _floats(self.amplitudes, "amplitudes")
        freq = _floats(self.frequencies, "frequencies")
        ph = (0.0,) * len(freq) if self.phases is None else _floats(self.phases, "phases")
        if not (len(amp) == len(freq) == len(ph)):
            raise bad_value("amplitudes, frequencies, phases", (len(amp), len(freq), len(ph)),
                            "have different lengths", "give one of each per term", ShapeError)
        if not freq:
            raise bad_value("frequencies", [], "is empty", "give at least one term, or use Zero()")
        if min(freq) < 0:
            raise bad_value("frequencies", list(freq), f"contains the negative frequency "
                            f"{min(freq):g} rad/s", "use ω >= 0 (A sin(-ω t + φ) = "
                            "A sin(ω t + π - φ): flip the phase)")
        object.__setattr__(self, "amplitudes", amp)
        object.__setattr__(self, "frequencies", freq)
        object.__setattr__(self, "phases", ph)

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.amplitudes), np.array(self.frequencies), np.array(self.phases)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(t.shape)
        for a, w, p in zip(*self._arrays, strict=True):
            out += a * np.sin(w * t + p)
        return out

    def exosystem(self) -> Exosystem:
        """Generator with per-term state ``[sin(ω t + φ), cos(ω t + φ)]``."""
        amp, freq, ph = self._arrays
        v = freq.size
        A = np.zeros((2 * v, 2 * v))
        A[0::2, 1::2] = np.diag(freq)
        A[1::2, 0::2] = -np.diag(freq)
        C = np.zeros(2 * v)
        C[0::2] = amp

        def states(t: np.ndarray) -> np.ndarray:
            arg = np.outer(t, freq) + ph
            out = np.empty((t.size, 2 * v))
            out[:, 0::2] = np.sin(arg)
            out[:, 1::2] = np.cos(arg)
            return out

        return Exosystem(A, C, states)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "sinusoids", "amplitudes", "frequencies" (rad/s)[, "phases" (rad)]}``."""
        out: dict[str, Any] = {"type": self.type_name, "amplitudes": list(self.amplitudes),
                               "frequencies": list(self.frequencies)}
        if any(self.phases or ()):
            out["phases"] = list(self.phases or ())
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Sinusoids:
        """Build from ``amplitudes``, ``frequencies`` and optional ``phases``.

        Parameters
        ----------
        data : dict
            The file table.

        Returns
        -------
        Sinusoids
        """
        phases = data.get("phases")
        return cls(tuple(data["amplitudes"]), tuple(data["frequencies"]),
                   None if phases is None else tuple(phases))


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


def _event_time(value: Any) -> float:
    time = _real(value, "time")
    if time < 0:
        raise bad_value("time", time, "is before t = 0, where the run starts",
                        "give a time >= 0 s (the history describes t < 0)")
    return time


@dataclass(frozen=True)
class Impulse(Signal):
    """Dirac impulse of area ``amplitude`` at ``time``: ``amplitude * delta(t - time)``.

    Parameters
    ----------
    amplitude : float
        Area of the impulse (finite, any sign).
    time : float, optional
        When it acts, s (>= 0; default 0).

    Raises
    ------
    ParameterError
        If ``amplitude`` or ``time`` is not a finite real number, or ``time < 0``; on
        evaluation at times (an impulse has no values: see Notes).

    Notes
    -----
    :func:`quietloop.simulation.simulate` applies it exactly: the state jumps by
    ``amplitude * B1[:, i]`` at ``time`` (``i`` the input), so the saved state at ``time``
    is the one just after the impulse.  An input with a feedthrough into the outputs or the
    delay channels (a nonzero column of ``D11`` or ``D21``) cannot take an impulse (the
    output would hold a Dirac); :func:`~quietloop.simulation.simulate` refuses it and names
    the input.  Sampling the signal at times raises instead of returning a value: its
    samples (zero almost everywhere) would lose the impulse without a word.
    """

    type_name = "impulse"
    schema = (("amplitude", "number", True), ("time", "number", False))

    amplitude: float
    time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _real(self.amplitude, "amplitude"))
        object.__setattr__(self, "time", _event_time(self.time))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        raise bad_value("signal", self.describe(), "is a Dirac impulse, which has no values at times",
                        "pass it to quietloop.simulation.simulate, which applies it as a jump of the "
                        "state, or use a Step or a narrow pulse (FunctionSignal) where samples are "
                        "needed")

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "impulse", "amplitude": area[, "time": s]}`` (time left out when 0)."""
        out: dict[str, Any] = {"type": self.type_name, "amplitude": self.amplitude}
        if self.time:
            out["time"] = self.time
        return out


@dataclass(frozen=True)
class Step(Signal):
    """Step of height ``amplitude`` at ``time``: ``amplitude`` for ``t >= time``, 0 before.

    Parameters
    ----------
    amplitude : float
        Height (finite, any sign).
    time : float, optional
        When it switches on, s (>= 0; default 0, where it is a constant over the run).

    Raises
    ------
    ParameterError
        If ``amplitude`` or ``time`` is not a finite real number, or ``time < 0``.

    Notes
    -----
    :func:`quietloop.simulation.simulate` integrates it exactly: a step at ``time = 0`` is
    the constant ``amplitude`` over the run, a later one the zero-state response to that
    constant, shifted to ``time`` and added (the system is linear and time-invariant).  It
    has no generator of its own (:meth:`Signal.exosystem` is None): before ``time`` it is 0.
    """

    type_name = "step"
    schema = (("amplitude", "number", True), ("time", "number", False))

    amplitude: float
    time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _real(self.amplitude, "amplitude"))
        object.__setattr__(self, "time", _event_time(self.time))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.where(t >= self.time, self.amplitude, 0.0)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "step", "amplitude": height[, "time": s]}`` (time left out when 0)."""
        out: dict[str, Any] = {"type": self.type_name, "amplitude": self.amplitude}
        if self.time:
            out["time"] = self.time
        return out


@dataclass(frozen=True)
class BandLimitedNoise(Signal):
    """Seeded random-phase multisine: band-limited noise with a given RMS.

    ``components`` frequencies are drawn uniformly in ``[low, high]`` rad/s
    and phases uniformly in ``[0, 2π)`` by ``numpy.random.default_rng(seed)``;
    every term has the amplitude ``rms * sqrt(2 / components)``, so that the
    mean power over a long window is ``rms**2``.

    Parameters
    ----------
    low, high : float
        Band in rad/s, ``0 < low < high``.
    rms : float
        Root-mean-square value, >= 0.
    seed : int
        Seed (>= 0); the same seed gives the same signal.
    components : int, optional
        Number of sinusoids, >= 1 (default 64).

    Raises
    ------
    ParameterError
        If the band, ``rms``, ``seed`` or ``components`` is invalid.
    """

    type_name = "band_limited"
    schema = (("low", "number", True), ("high", "number", True), ("rms", "number", True),
              ("seed", "integer", True), ("components", "integer", False))

    low: float
    high: float
    rms: float
    seed: int
    components: int = 64

    def __post_init__(self) -> None:
        low, high = _real(self.low, "low"), _real(self.high, "high")
        if not 0 < low < high:
            raise bad_value("low, high", (low, high), "must satisfy 0 < low < high (rad/s)",
                            "give a positive band with low below high")
        rms = _real(self.rms, "rms")
        if rms < 0:
            raise bad_value("rms", rms, "is negative", "give rms >= 0")
        for label, val, least in (("seed", self.seed, 0), ("components", self.components, 1)):
            if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < least:
                raise bad_value(label, val, f"must be an integer >= {least}",
                                f"give an integer >= {least}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "rms", rms)
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "components", int(self.components))

    @cached_property
    def _sinusoids(self) -> Sinusoids:
        rng = np.random.default_rng(self.seed)
        freq = rng.uniform(self.low, self.high, self.components)
        phase = rng.uniform(0.0, 2.0 * np.pi, self.components)
        amp = np.full(self.components, self.rms * math.sqrt(2.0 / self.components))
        return Sinusoids(tuple(amp), tuple(freq), tuple(phase))

    def as_sinusoids(self) -> Sinusoids:
        """The same signal as an explicit :class:`Sinusoids`."""
        return self._sinusoids

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return self._sinusoids(t)

    def exosystem(self) -> Exosystem:
        """Generator of :meth:`as_sinusoids`."""
        return self._sinusoids.exosystem()

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "band_limited", "low", "high" (rad/s), "rms", "seed", "components"}``."""
        return {"type": self.type_name, "low": self.low, "high": self.high, "rms": self.rms,
                "seed": self.seed, "components": self.components}


@dataclass(frozen=True)
class FunctionSignal(Signal):
    """Signal given by a vectorised callable ``fn(t) -> values``.

    Parameters
    ----------
    fn : callable
        Takes a float array of times (s) and returns a real array of the
        same shape (a scalar result is broadcast, for constant functions).

    Raises
    ------
    ParameterError
        If ``fn`` is not callable, or called on a small test array it raises,
        returns non-real or non-finite values, or the wrong shape.  Wrap a
        scalar-only function with ``numpy.vectorize``.
    """

    fn: Callable[[np.ndarray], Any]

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise bad_value("fn", self.fn, "is not callable", "pass a function of a time array")
        self._checked(np.linspace(0.0, 1.0, 5))

    def _checked(self, t: np.ndarray) -> np.ndarray:
        name = self._name()
        try:
            raw = self.fn(t)
        except Exception as exc:
            raise bad_value("fn", name, f"raised {type(exc).__name__}: {exc} when called on a time "
                            f"array of shape {t.shape}", "make it accept numpy arrays (use numpy "
                            "functions, or wrap it with numpy.vectorize)") from exc
        out = np.asarray(raw)
        if np.iscomplexobj(out) or not np.issubdtype(out.dtype, np.number):
            raise bad_value("fn", name, f"returned {out.dtype} values, not real numbers",
                            "return a real float array")
        out = np.full(t.shape, float(out)) if out.ndim == 0 else out.astype(float)
        if out.shape != t.shape:
            raise bad_value("fn", name, f"returned shape {out.shape} for times of shape {t.shape}",
                            "return one value per time", ShapeError)
        if not np.all(np.isfinite(out)):
            raise bad_value("fn", name, f"returned NaN or infinity at t = "
                            f"{t[~np.isfinite(out)][:3].tolist()}", "return finite values")
        return out

    def _name(self) -> str:
        return getattr(self.fn, "__qualname__", None) or repr(self.fn)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return self._checked(t)

    def describe(self) -> dict[str, Any]:
        """``{"type": "FunctionSignal", "function": <qualified name>}`` (not reloadable)."""
        module = getattr(self.fn, "__module__", None)
        return {"type": "FunctionSignal",
                "function": f"{module}.{self._name()}" if module else self._name()}


@dataclass(frozen=True, eq=False)
class SampledSignal(Signal):
    """Signal interpolated from samples; never extrapolated.

    Parameters
    ----------
    t : array_like
        Sample times in seconds, strictly increasing, >= 2 of them (>= 4 for
        ``kind="cubic"``).
    values : array_like
        Samples, same length, finite.
    kind : {"cubic", "linear"}, optional
        ``"cubic"``: ``scipy.interpolate.CubicSpline`` (not-a-knot);
        ``"linear"``: piecewise linear.

    Raises
    ------
    ParameterError
        At construction for invalid samples; at evaluation for a time outside
        ``[t[0], t[-1]]`` (beyond a round-off margin of a few ulps).
    """

    type_name = "sampled"
    schema = (("file", "string", False), ("t", "numbers", False), ("values", "numbers", False),
              ("kind", "string", False))

    t: np.ndarray
    values: np.ndarray
    kind: str = "cubic"

    def __post_init__(self) -> None:
        if self.kind not in ("cubic", "linear"):
            raise bad_value("kind", self.kind, "is not a known interpolation",
                            "use 'cubic' or 'linear'")
        t, v = np.array(_floats(self.t, "t")), np.array(_floats(self.values, "values"))
        if t.size != v.size:
            raise bad_value("values", f"{v.size} samples", f"but t has {t.size}",
                            "give one value per sample time", ShapeError)
        least = 4 if self.kind == "cubic" else 2
        if t.size < least:
            raise bad_value("t", t.tolist(), f"has {t.size} sample(s), {self.kind} interpolation "
                            f"needs >= {least}", "give more samples or use kind='linear'")
        if np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise bad_value("t", t.tolist() if t.size <= 10 else f"array of {t.size}",
                            f"is not strictly increasing (t[{i}] = {t[i]:g}, t[{i + 1}] = "
                            f"{t[i + 1]:g})", "sort the samples and remove duplicate times")
        object.__setattr__(self, "t", _readonly(t))
        object.__setattr__(self, "values", _readonly(v))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SampledSignal):
            return NotImplemented
        return (self.kind == other.kind and np.array_equal(self.t, other.t)
                and np.array_equal(self.values, other.values))

    def __hash__(self) -> int:
        return hash((self.kind, self.t.tobytes(), self.values.tobytes()))

    @cached_property
    def _spline(self) -> Any:
        # imported here: scipy.interpolate costs a third of a second at import, and only
        # sampled signals need it (worker processes of the batch start faster without it)
        from scipy.interpolate import CubicSpline

        return CubicSpline(self.t, self.values)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        t0, t1 = float(self.t[0]), float(self.t[-1])
        margin = 8 * np.finfo(float).eps * max(abs(t0), abs(t1), t1 - t0)
        if t.size and (t.min() < t0 - margin or t.max() > t1 + margin):
            outside = t[(t < t0 - margin) | (t > t1 + margin)]
            raise bad_value("t", outside[:3].tolist(), f"lies outside the sampled range [{t0:g}, "
                            f"{t1:g}] s (the signal is not extrapolated)",
                            "evaluate within the sampled range, or give samples covering it")
        tc = np.clip(t, t0, t1)
        if self.kind == "linear":
            return np.interp(tc, self.t, self.values)
        return self._spline(tc)

    def to_dict(self) -> dict[str, Any]:
        """``{"type": "sampled", "kind", "t" (s), "values"}`` (samples inline)."""
        return {"type": self.type_name, "kind": self.kind, "t": [float(x) for x in self.t],
                "values": [float(x) for x in self.values]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SampledSignal:
        """Build from ``t``, ``values`` and optional ``kind``.

        A ``file`` key is resolved by the scenario reader into ``t`` and
        ``values`` first (files are read relative to the scenario file).

        Parameters
        ----------
        data : dict
            The file table.

        Returns
        -------
        SampledSignal
        """
        if "file" in data:
            raise ParameterError(invalid("file", data["file"], "is read by the scenario loader",
                                         "load the scenario file, or pass t and values"))
        return cls(data["t"], data["values"], kind=data.get("kind", "cubic"))


def signal_types() -> dict[str, type[Signal]]:
    """The signal types that scenario files can hold: ``type_name -> class``.

    Returns
    -------
    dict
        A copy of the registry.
    """
    return SIGNAL_TYPES.as_dict()


def signal_from_dict(data: dict[str, Any]) -> Signal:
    """The signal of a file table, looked up by its ``type``.

    Parameters
    ----------
    data : dict
        ``{"type": type_name, ...}``.

    Returns
    -------
    Signal

    Raises
    ------
    ScenarioError
        For an unknown ``type``.
    """
    return SIGNAL_TYPES.get(data.get("type")).from_dict(data)


def as_signal(x: Any) -> Signal:
    """Convert to a :class:`Signal`.

    Parameters
    ----------
    x : Signal, real number, callable or None
        A signal is returned as is; a number becomes :class:`Constant`; a
        callable becomes :class:`FunctionSignal`; None becomes :class:`Zero`.

    Returns
    -------
    Signal

    Raises
    ------
    ParameterError
        For anything else (strings, booleans, complex numbers, arrays, ...).
    """
    if isinstance(x, Signal):
        return x
    if x is None:
        return Zero()
    if _is_real(x):
        return Constant(float(x))
    if callable(x):
        return FunctionSignal(x)
    raise bad_value("signal", x, f"of type {type(x).__name__} is not a signal",
                    "pass a Signal, a real number, a callable of a time array, or None")
