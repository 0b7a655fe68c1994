"""The search space: a control law <-> a point of the unit cube.

Every free parameter is positive and searched on a log scale between its bounds, so a
coordinate ``u`` in ``[0, 1]`` maps to ``lo * (hi / lo) ** u``.  Polynomials that must stay
Hurwitz (``D`` of the law, the high-gain observer's ``lambda^n + a_1 lambda^(n-1) + ...``)
are parametrised by their real factors: ``lambda^2 + a lambda + b`` per pair of roots and
``lambda + c`` for a last real root, with ``a, b, c > 0``.  Any such product is Hurwitz and
every Hurwitz polynomial is one, so no point of the cube gives an unstable ``D``.  The
leading coefficient of ``D`` stays as in the start design (``alpha`` carries the scale).

The estimator's coordinates are those its :attr:`~quietloop.estimators.Estimator.tunables`
declare, by their kind: a scalar (log-uniform between its bounds), a step (the same, rounded to
a multiple of ``Ts`` when the spec gives one, else of :data:`H_QUANTUM`: the delayed
differences' ``h``), factors on each entry of an array (the low-power observer's gains) or
factors on the root parameters of a Hurwitz polynomial (the high-gain observer's
coefficients).  The coordinates are ordered ``alpha``, ``D``, the estimator's arrays, its
scalars, ``filter.mu``, ``filter.sigma``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._model import LowPassCascade, OutputFeedback
from ..estimators import Estimator, Tunable
from ._spec import DesignSpec

__all__ = ["H_QUANTUM", "SearchSpace", "factor_parameters", "from_factor_parameters"]

#: without a sample time Ts, h is rounded to a multiple of this (s): the delays h, 2h, ... then
#: share a grid step, which the simulator needs (an arbitrary float h has none)
H_QUANTUM = 1e-7


def factor_parameters(coefficients_desc: np.ndarray) -> np.ndarray:
    """Factor parameters ``(a_1, b_1, ..., [c])`` of a monic Hurwitz polynomial (descending)."""
    roots = np.roots(np.asarray(coefficients_desc, dtype=float))
    pairs = sorted((r for r in roots if r.imag > 1e-12 * max(1.0, abs(r))), key=lambda r: r.real)
    real = sorted(r.real for r in roots if abs(r.imag) <= 1e-12 * max(1.0, abs(r)))
    out: list[float] = []
    for r in pairs:
        out += [-2.0 * r.real, abs(r) ** 2]
    while len(real) >= 2:
        r1, r2 = real.pop(0), real.pop(0)
        out += [-(r1 + r2), r1 * r2]
    if real:
        out.append(-real[0])
    return np.array(out, dtype=float)


def from_factor_parameters(params: np.ndarray) -> np.ndarray:
    """Monic descending coefficients from :func:`factor_parameters`."""
    poly = np.array([1.0])
    p = list(params)
    while len(p) >= 2:
        a, b = p.pop(0), p.pop(0)
        poly = np.polymul(poly, [1.0, a, b])
    if p:
        poly = np.polymul(poly, [1.0, p[0]])
    return poly


def _array_values(est: Estimator, t: Tunable) -> np.ndarray:
    """The coordinates' start values of an array parameter (flat)."""
    value = getattr(est, t.name)
    if t.kind == "hurwitz":
        return factor_parameters(np.r_[1.0, value])
    return np.asarray(value, dtype=float).reshape(-1)


def _array_from(est: Estimator, t: Tunable, params: np.ndarray) -> Any:
    """The value of an array parameter of ``est`` from its coordinates (the inverse)."""
    if t.kind == "hurwitz":
        return tuple(from_factor_parameters(params)[1:])
    return _tuples(params.reshape(np.shape(getattr(est, t.name))).tolist())


def _tuples(value: Any) -> Any:
    """Nested lists as nested tuples (the estimators' immutable arrays)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _tuned_estimator(est: Estimator, vals: dict[str, float], sizes: dict[str, int],
                     quantum: float) -> Estimator:
    """``est`` with the tunables that have coordinates in ``vals`` set from them."""
    changes: dict[str, Any] = {}
    for t in est.tunables:
        if t.scalar and t.key in vals:
            v = vals[t.key]
            changes[t.name] = round(quantum * max(1, round(v / quantum)), 12) if t.kind == "step" else v
        elif not t.scalar and f"{t.key}[0]" in vals:
            p = np.array([vals[f"{t.key}[{i}]"] for i in range(sizes[t.key])])
            changes[t.name] = _array_from(est, t, p)
    return est.with_parameters(**changes) if changes else est


@dataclass(frozen=True)
class _Coord:
    name: str  # display name, e.g. "alpha", "D[0]", "filter.sigma[2]"
    lo: float
    hi: float


class SearchSpace:
    """The unit cube of one design problem at a fixed filter order ``r``.

    Parameters
    ----------
    start : OutputFeedback
        The start design (fixes everything that is not free).
    spec : DesignSpec
        Which parameters are free, and their bounds.
    r : int or None, optional
        Filter order of this space (default: the start design's).
    """

    def __init__(self, start: OutputFeedback, spec: DesignSpec, r: int | None = None) -> None:
        self.spec = spec
        flt = start.filter
        if flt is not None and r is not None and r != flt.r:
            sig = np.full(r, float(np.exp(np.mean(np.log(flt.sigma)))))
            flt = LowPassCascade(r=r, mu=flt.mu, sigma=tuple(sig))
        self.start = replace(start, filter=flt)
        self.r = None if flt is None else flt.r
        d = np.asarray(self.start.d, dtype=float)
        self._d_lead = d[-1]
        self._d_params = factor_parameters(d[::-1] / d[-1]) if d.size > 1 else np.zeros(0)
        est = self.start.estimator
        arrays = [("D", self._d_params)] + [(t.key, _array_values(est, t))
                                            for t in est.tunables if not t.scalar]
        #: number of coordinates of each array parameter
        self._sizes = {name: base.size for name, base in arrays}
        coords: list[_Coord] = []
        free = spec.free
        if "alpha" in free:
            coords.append(_Coord("alpha", *free["alpha"]))
        for name, base in arrays:
            if name in free:
                f_lo, f_hi = free[name]
                coords += [_Coord(f"{name}[{i}]", v * f_lo, v * f_hi) for i, v in enumerate(base)]
        for name in [t.key for t in est.tunables if t.scalar] + ["filter.mu"]:
            if name in free:
                coords.append(_Coord(name, *free[name]))
        if "filter.sigma" in free and self.r is not None:
            coords += [_Coord(f"filter.sigma[{j}]", *free["filter.sigma"]) for j in range(self.r)]
        self.coords = tuple(coords)
        self._lo = np.log([c.lo for c in coords])
        self._span = np.log([c.hi for c in coords]) - self._lo

    @property
    def dimension(self) -> int:
        """Number of continuous coordinates."""
        return len(self.coords)

    @property
    def names(self) -> tuple[str, ...]:
        """Coordinate names."""
        return tuple(c.name for c in self.coords)

    def values(self, u: np.ndarray) -> np.ndarray:
        """Parameter values at cube point ``u``.

        Parameters
        ----------
        u : ndarray
            Point of the unit cube (clipped into it).

        Returns
        -------
        ndarray
            One value per coordinate, log-uniform between its bounds.
        """
        uc = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        with np.errstate(invalid="ignore"):
            return np.exp(self._lo + np.where(self._span > 0, uc * self._span, 0.0))

    def encode(self, law: OutputFeedback | None = None) -> np.ndarray:
        """Cube point of ``law``, clipped to the bounds.

        Parameters
        ----------
        law : OutputFeedback, optional
            Default: the start design.

        Returns
        -------
        ndarray
        """
        law = self.start if law is None else law
        vals: list[float] = []
        for c in self.coords:
            vals.append(self._value_of(law, c.name))
        v = np.log(np.asarray(vals, dtype=float))
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(self._span > 0, (v - self._lo) / np.where(self._span > 0, self._span, 1), 0.0)
        return np.clip(u, 0.0, 1.0)

    def _value_of(self, law: OutputFeedback, name: str) -> float:
        base, _, idx = name.partition("[")
        i = int(idx[:-1]) if idx else 0
        est, flt = law.estimator, law.filter
        if base == "alpha":
            return law.alpha
        if base == "D":
            d = np.asarray(law.d)
            return float(factor_parameters(d[::-1] / d[-1])[i])
        if base.startswith("estimator."):
            t = est.tunable(base[len("estimator."):])
            return float(getattr(est, t.name)) if t.scalar else float(_array_values(est, t)[i])
        if base == "filter.mu":
            return flt.mu
        return float(flt.sigma[i])

    def decode(self, u: np.ndarray) -> OutputFeedback:
        """The control law at cube point ``u``.

        Parameters
        ----------
        u : ndarray
            Point of the unit cube, one entry per coordinate.

        Returns
        -------
        OutputFeedback

        Raises
        ------
        ParameterError
            When a constructor refuses the point (e.g. an unstable low-power observer).
        """
        vals = dict(zip(self.names, self.values(u), strict=True))
        law = self.start
        alpha = vals.get("alpha", law.alpha)
        d = np.asarray(law.d)
        if "D[0]" in vals:
            params = np.array([vals[f"D[{i}]"] for i in range(self._sizes["D"])])
            d = (self._d_lead * from_factor_parameters(params))[::-1]
        quantum = H_QUANTUM if self.spec.Ts is None else self.spec.Ts
        est = _tuned_estimator(law.estimator, vals, self._sizes, quantum)
        flt = law.filter
        if flt is not None:
            mu = vals.get("filter.mu", flt.mu)
            sigma = tuple(vals.get(f"filter.sigma[{j}]", flt.sigma[j]) for j in range(flt.r))
            flt = LowPassCascade(r=flt.r, mu=mu, sigma=sigma)
        return OutputFeedback(alpha=alpha, d=tuple(d), estimator=est, filter=flt)
