"""Signals given by a Python function of time or by samples (interpolated, never extrapolated)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .._errors import ParameterError, ShapeError, bad_value, invalid
from ._signal_base import Signal, _floats, _readonly

__all__ = ["FunctionSignal", "SampledSignal"]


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
