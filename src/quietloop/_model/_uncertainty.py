"""The uncertainty set Ξ: a box of parameters, and the plant as a function of them.

Two kinds of box, one class:

* **coefficient boxes** ``ParameterBox(plant, {"q3": (-1, 0.1), ...})``: the
  uncertain parameters *are* plant coefficients (``q0 …``, ``r0 …``, ``k``), each
  in its own interval (the paper's Ξ);
* **physical boxes** ``ParameterBox.from_model(model, parameters)``: the plant's
  coefficients are expressions (:class:`~quietloop._expressions._expressions.Expression`) in
  named parameters, e.g. a stiffness ``ks`` that enters both ``q2 = 2 ks`` and the
  gain ``k = ks`` (a :class:`~quietloop._model._plant_model.PlantModel`).

Either way :attr:`ParameterBox.names` are the uncertain parameters, the box is
their product of intervals, :meth:`ParameterBox.plant_at` gives the plant at a
point and :meth:`ParameterBox.coefficient_polynomials` the coefficients as exact
polynomials in the parameters (the form the certificate works on).  A
coefficient box is the physical box whose model maps each uncertain coefficient
to a parameter of the same name.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np

from .._errors import ParameterError, QuietloopError, ShapeError
from .._expressions import Polynomial, polynomial_product, polynomial_range, polynomial_shift
from .._lib import reject_bool
from ._denominators import ClearedCoefficients, clear_denominators, coefficient_labels
from ._plant import Plant
from ._plant_model import PlantModel, bad_value

__all__ = ["ParameterBox"]


# ---------------------------------------------------------------------------- box
def _as_interval(name: str, value: Any) -> tuple[float, float]:
    label = f"intervals[{name!r}]"
    reject_bool(label, value, "give (lower, upper) as numbers")
    if value is None or isinstance(value, str | bytes):
        raise bad_value(label, value, "is not a pair of numbers", "give (lower, upper)")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise bad_value(label, value, "is not a pair of numbers", "give (lower, upper)") from exc
    if arr.shape != (2,):
        raise bad_value(label, value, f"has shape {arr.shape}, not a pair", "give (lower, upper)",
                   ShapeError)
    lo, hi = float(arr[0]), float(arr[1])
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise bad_value(label, (lo, hi), "is not finite", "give finite bounds: Ξ must be compact")
    if lo > hi:
        raise bad_value(label, (lo, hi), f"has lower bound {lo:g} > upper bound {hi:g}",
                   f"swap them: ({hi:g}, {lo:g})")
    return lo, hi


@dataclass(frozen=True, eq=False)
class ParameterBox:
    """Box Ξ of uncertain parameters: one interval per name, and the plant at each point.

    Parameters
    ----------
    plant : Plant
        Nominal plant.  For a coefficient box, coefficients not in
        ``intervals`` keep its values.
    intervals : mapping of str to (float, float)
        ``{name: (lower, upper)}``.  Without ``model`` the names are any subset
        of ``plant.coefficients`` (``q0``, …, ``r0``, …, ``k``); with it they are
        parameters of the model.  The order of the mapping is the order of
        :attr:`names` and of the columns of :meth:`vertices` and :meth:`sample`.
    model : PlantModel, optional
        The plant as expressions in named parameters (build such a box with
        :meth:`from_model`).
    nominal : mapping of str to float, optional
        With ``model``: the nominal value of every model parameter (the fixed
        ones included); ``plant`` must be the model there.

    Raises
    ------
    ParameterError
        If a name is not a coefficient of ``plant`` (or a parameter of the
        model), a bound is not finite, a lower bound exceeds its upper bound,
        or the gain ``k`` may reach ``k <= 0`` inside the box.

    Examples
    --------
    The box of Section 5 of the paper:

    >>> box = ParameterBox(Plant(Q=(1, 0, 0, 0, 0)),
    ...                    {"q3": (-1, 0.1), "q2": (-2, 2), "q1": (-3, 3), "q0": (-1, 1)})
    >>> box.vertices().shape
    (16, 4)
    """

    plant: Plant
    intervals: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    model: PlantModel | None = None
    nominal: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise bad_value("plant", type(self.plant).__name__, "is not a Plant",
                       "pass Plant(Q=..., R=..., k=...)")
        if not isinstance(self.intervals, Mapping):
            raise bad_value("intervals", self.intervals, "is not a mapping",
                       "give a dict {name: (lower, upper)}")
        if self.model is None:
            if self.nominal is not None:
                raise bad_value("nominal", dict(self.nominal), "is given without a model",
                           "the nominal point of a coefficient box is its plant; pass model= too, "
                           "or leave nominal out")
            valid = list(self.plant.coefficients)
            unknown = [name for name in self.intervals if name not in valid]
            if unknown:
                raise bad_value("intervals", unknown, "are not coefficients of the plant (n = "
                           f"{self.plant.n}, m = {self.plant.m})", f"use names among {valid}")
        else:
            if not isinstance(self.model, PlantModel):
                raise bad_value("model", type(self.model).__name__, "is not a PlantModel",
                           "pass quietloop.PlantModel(...)")
            valid = list(self.model.parameters)
            unknown = [name for name in self.intervals if name not in valid]
            if unknown:
                raise bad_value("intervals", unknown, "are not parameters of the model",
                           f"use names among {valid}")
            nominal = dict(self.nominal or {})
            missing = [p for p in valid if p not in nominal]
            if missing:
                raise bad_value("nominal", nominal, f"lacks the parameters {missing}",
                           "give the nominal value of every model parameter")
            object.__setattr__(self, "nominal", MappingProxyType(
                {p: float(nominal[p]) for p in valid}))
        clean = {str(name): _as_interval(name, v) for name, v in self.intervals.items()}
        object.__setattr__(self, "intervals", MappingProxyType(clean))
        if self.model is None:
            if "k" in clean and clean["k"][0] <= 0:
                raise bad_value("intervals['k']", clean["k"], "reaches k <= 0, but the method needs k > 0",
                           "give a lower bound > 0")
        else:
            if self.model.at(self.nominal) != self.plant:
                raise bad_value("plant", self.plant, "is not the model at the nominal point",
                           "build the box with ParameterBox.from_model")
            self._check_gain()

    @classmethod
    def from_model(cls, model: PlantModel, parameters: Mapping[str, Any]) -> ParameterBox:
        """A physical box: the model and each parameter's nominal value and range.

        Parameters
        ----------
        model : PlantModel
        parameters : mapping of str to float or (float, float, float)
            ``{name: value}`` for a fixed parameter, ``{name: (nominal, lower, upper)}``
            for an uncertain one.

        Returns
        -------
        ParameterBox

        Raises
        ------
        ParameterError
            For a parameter of the model without a value, a nominal value outside its
            range, or an invalid plant at the nominal point.
        """
        nominal: dict[str, float] = {}
        intervals: dict[str, tuple[float, float]] = {}
        for name, spec in parameters.items():
            label = f"parameters[{name!r}]"
            vals = spec if isinstance(spec, Sequence) and not isinstance(spec, str) else (spec,)
            reject_bool(label, vals, "give numbers")
            if len(vals) not in (1, 3) or not all(isinstance(v, int | float) for v in vals):
                raise bad_value(label, spec, "is neither a value nor (nominal, lower, upper)",
                           "give e.g. 1.0 or (1.0, 0.5, 2.0)")
            nominal[name] = float(vals[0])
            if len(vals) == 3:
                lo, hi = _as_interval(name, vals[1:])
                if not lo <= nominal[name] <= hi:
                    raise bad_value(label, spec, f"has its nominal value {nominal[name]:g} outside the "
                               f"range [{lo:g}, {hi:g}]", "put the nominal value inside the range")
                intervals[name] = (lo, hi)
        return cls(model.at(nominal), intervals, model=model, nominal=nominal)

    def _check_gain(self) -> None:
        """Raise unless ``k > 0`` on the whole box (proved on the Bernstein form when polynomial)."""
        poly = self._gain_polynomial()
        if poly is not None:
            low = polynomial_range(poly, self.lower, self.upper)[0]
            ok = low > 0
            detail = f"its lower bound on the box is {float(low):.6g}"
        else:
            values = [self.model.k({**self.nominal, **dict(zip(self.names, v, strict=True))})
                      for v in self.vertices()]
            ok = all(v > 0 for v in values)
            detail = f"its smallest vertex value is {min(values):.6g}"
        if not ok:
            raise bad_value("k", self.model.k.text, f"may reach k <= 0 inside the box ({detail}), but "
                       "the method needs k > 0", "narrow the parameter ranges")

    def _gain_polynomial(self) -> Polynomial | None:
        """A polynomial of the sign of ``k`` on the box: ``k``, or ``d k`` with ``d > 0``."""
        poly = self.coefficient_polynomials()["k"]
        if poly is not None:
            return poly
        try:
            cleared = self.cleared_coefficients()
        except ParameterError:  # a denominator may vanish: the certificate says so when asked
            return None
        return None if cleared is None else cleared.kR[-1]

    def __reduce__(self) -> tuple:
        """Pickle as plain arguments; a mapping proxy does not pickle."""
        return (ParameterBox, (self.plant, dict(self.intervals), self.model,
                               None if self.nominal is None else dict(self.nominal)))

    def _key(self) -> tuple:
        return (self.plant, tuple(self.intervals.items()), self.model,
                None if self.nominal is None else tuple(self.nominal.items()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ParameterBox):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        if self.model is None:
            return f"ParameterBox(plant={self.plant!r}, intervals={dict(self.intervals)!r})"
        return (f"ParameterBox(model={self.model!r}, intervals={dict(self.intervals)!r}, "
                f"nominal={dict(self.nominal)!r})")

    # ------------------------------------------------------------ properties
    @property
    def names(self) -> tuple[str, ...]:
        """Names of the uncertain parameters, in the order given."""
        return tuple(self.intervals)

    @property
    def dimension(self) -> int:
        """Number ``p`` of uncertain parameters."""
        return len(self.intervals)

    @property
    def is_physical(self) -> bool:
        """True for a box of named parameters (:meth:`from_model`), False for a coefficient box."""
        return self.model is not None

    def _bounds(self, side: int) -> np.ndarray:
        out = np.array([b[side] for b in self.intervals.values()], dtype=float)
        out.setflags(write=False)
        return out

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds, shape (p,), read-only."""
        return self._bounds(0)

    @property
    def upper(self) -> np.ndarray:
        """Upper bounds, shape (p,), read-only."""
        return self._bounds(1)

    @property
    def nominal_point(self) -> np.ndarray:
        """The nominal point, shape (p,), in :attr:`names` order (read-only)."""
        source = self.plant.coefficients if self.model is None else self.nominal
        out = np.array([source[name] for name in self.names], dtype=float)
        out.setflags(write=False)
        return out

    def reference(self, scaling: str = "nominal") -> np.ndarray:
        """The point a scaled box is taken about: the nominal point or the centre.

        Parameters
        ----------
        scaling : {"nominal", "center"}

        Returns
        -------
        ndarray, shape (p,)
        """
        return self.nominal_point if scaling == "nominal" else 0.5 * (self.lower + self.upper)

    @cached_property
    def plant_model(self) -> PlantModel:
        """The model of the box (for a coefficient box: its uncertain coefficients as parameters)."""
        return self.model if self.model is not None else PlantModel.of_plant(self.plant, self.names)

    def coefficient_polynomials(self) -> dict[str, Polynomial | None]:
        """Every plant coefficient as an exact polynomial in the uncertain parameters.

        Fixed model parameters are substituted by their nominal values.

        Returns
        -------
        dict of str to (dict or None)
            ``{"q0": poly, …, "r0": …, "k": …}`` with exponent tuples in :attr:`names`
            order; None for a coefficient that is not polynomial in the parameters.
        """
        model = self.plant_model
        fixed = {p: self.nominal[p] for p in model.parameters if p not in self.intervals}
        return {name: e.substitute(fixed).polynomial(self.names)
                for name, e in model.coefficients().items()}

    @cached_property
    def _cleared(self) -> ClearedCoefficients | None:
        model = self.plant_model
        fixed = {p: self.nominal[p] for p in model.parameters if p not in self.intervals}
        exprs = {name: e.substitute(fixed) for name, e in model.coefficients().items()}
        n, m = self.plant.n, self.plant.m
        return clear_denominators({nm: e.rational(self.names) for nm, e in exprs.items()},
                                  coefficient_labels(n, m),
                                  {nm: e.text for nm, e in exprs.items()}, n, m,
                                  self.lower.tolist(), self.upper.tolist())

    def cleared_coefficients(self) -> ClearedCoefficients | None:
        """``d Q`` and ``d k R`` as exact polynomials, with ``d > 0`` the common denominator.

        Where every coefficient is a ratio of polynomials in the uncertain parameters whose
        denominators keep one sign over the box (:mod:`~quietloop._model._denominators`); for a
        polynomial model ``d = 1``.

        Returns
        -------
        ClearedCoefficients or None
            None when a coefficient is not a ratio of polynomials.

        Raises
        ------
        ParameterError
            When a denominator may vanish on the box (the message names the coefficient's key
            path, e.g. ``plant.k``).
        """
        return self._cleared

    def gain_times_r(self) -> list[Polynomial] | None:
        """The coefficients of ``k R(lambda)``, ascending powers, as polynomials (None if not).

        Returns
        -------
        list of dict or None
        """
        polys = self.coefficient_polynomials()
        m = self.plant.m
        r = [polys[f"r{i}"] for i in range(m)] + [{(0,) * self.dimension: Fraction(1)}]
        if polys["k"] is None or any(p is None for p in r):
            return None
        return [polynomial_product(polys["k"], p) for p in r]

    def scale_limit(self, scaling: str = "nominal") -> float:
        """The largest scale of the box about its reference at which ``k > 0`` still holds.

        A box scaled by ``m`` about the reference ``p0`` holds ``p0 + m (p - p0)``
        for ``p`` in the box.  Past this scale some member has ``k <= 0`` (the loop is
        open or reversed there), so no stability margin can exceed it.

        Parameters
        ----------
        scaling : {"nominal", "center"}

        Returns
        -------
        float
            ``inf`` when ``k`` stays positive at every scale.  Exact for a gain
            affine in the parameters; for a polynomial gain a proved lower bound.
        """
        ref = self.reference(scaling)
        if self.dimension == 0:
            return math.inf
        poly = self._gain_polynomial()
        if poly is None:
            return math.inf
        origin = [Fraction(float(x)) for x in ref]
        shifted = polynomial_shift(poly, origin)
        try:
            cleared = self.cleared_coefficients()
        except ParameterError:  # a denominator may vanish on the box: the certificate says so
            cleared = None
        # a rational model: every denominator must also keep its sign at the scale
        atoms = [polynomial_shift(a, origin) for a in cleared.atoms] if cleared is not None else []
        zero = (0,) * self.dimension
        k0 = shifted.get(zero, Fraction(0))
        lo = [Fraction(float(a)) - o for a, o in zip(self.lower, origin, strict=True)]
        hi = [Fraction(float(b)) - o for b, o in zip(self.upper, origin, strict=True)]
        if not atoms and all(sum(m) <= 1 for m in shifted):  # affine: k0 + m min of the linear part
            worst = Fraction(0)
            for mono, c in shifted.items():
                if mono == zero:
                    continue
                i = mono.index(1)
                worst += min(c * lo[i], c * hi[i])
            return math.inf if worst >= 0 else float(k0 / -worst)
        def positive(m: float) -> bool:
            mm = Fraction(m)
            a, b = [mm * x for x in lo], [mm * x for x in hi]
            return all(polynomial_range(p, a, b)[0] > 0 for p in (shifted, *atoms))
        a, b = 0.0, 1.0
        while positive(b):
            a, b = b, 2 * b
            if b > 1e6:
                return math.inf
        for _ in range(40):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if positive(mid) else (a, mid)
        return a

    # --------------------------------------------------------------- points
    def _point(self, values: Mapping[str, float] | Any, label: str = "values") -> np.ndarray:
        """A point as an array in :attr:`names` order (from a mapping or an array)."""
        if isinstance(values, Mapping):
            unknown = [k for k in values if k not in self.intervals]
            missing = [k for k in self.names if k not in values]
            if unknown or missing:
                problem = " and ".join(
                    ([f"has names {unknown} that are not in the box"] if unknown else [])
                    + ([f"lacks the names {missing}"] if missing else []))
                raise bad_value(label, dict(values), problem,
                           f"give exactly the names {list(self.names)}")
            arr = np.array([float(values[k]) for k in self.names], dtype=float)
        else:
            try:
                arr = np.atleast_1d(np.asarray(values, dtype=float))
            except (TypeError, ValueError) as exc:
                raise bad_value(label, values, "is neither a mapping nor a numeric array",
                           f"give {{name: value}} or an array in the order {list(self.names)}"
                           ) from exc
            if arr.shape != (self.dimension,):
                raise bad_value(label, arr.tolist(), f"has shape {arr.shape}, but the box has "
                           f"dimension {self.dimension}", f"give {self.dimension} values in "
                           f"the order {list(self.names)}", ShapeError)
        if not np.all(np.isfinite(arr)):
            raise bad_value(label, arr.tolist(), "contains NaN or infinity", "use finite values")
        return arr

    def vertices(self) -> np.ndarray:
        """All ``2^p`` corners of the box.

        Returns
        -------
        numpy.ndarray, shape (2**p, p)
            One corner per row, columns in :attr:`names` order; the first
            name varies slowest (``itertools.product`` order).  Degenerate
            intervals still give two (equal) entries.
        """
        corners = list(itertools.product(*self.intervals.values()))
        return np.array(corners, dtype=float).reshape(2**self.dimension, self.dimension)

    def centre(self) -> dict[str, float]:
        """Midpoint of every interval, ``{name: (lower + upper) / 2}``."""
        return {name: 0.5 * (lo + hi) for name, (lo, hi) in self.intervals.items()}

    def contains(self, values: Mapping[str, float] | Any, tol: float = 0.0) -> bool:
        """Whether a point lies in the box (bounds widened by ``tol``).

        Parameters
        ----------
        values : mapping or array_like
            ``{name: value}`` with exactly the box names, or an array of
            length ``p`` in :attr:`names` order.
        tol : float, optional
            Absolute tolerance, >= 0.

        Returns
        -------
        bool

        Raises
        ------
        ParameterError
            If names are missing or unknown, values are not finite, ``tol < 0``,
            or (``ShapeError``) an array has the wrong length.
        """
        if not (math.isfinite(tol) and tol >= 0):
            raise bad_value("tol", tol, "must be finite and >= 0", "give a non-negative tolerance")
        x = self._point(values)
        return bool(np.all(x >= self.lower - tol) and np.all(x <= self.upper + tol))

    def sample(self, n: int, seed: int) -> np.ndarray:
        """Points drawn uniformly in the box.

        Parameters
        ----------
        n : int
            Number of points, >= 1.
        seed : int
            Seed of ``numpy.random.default_rng`` (same seed, same points).

        Returns
        -------
        numpy.ndarray, shape (n, p)
            Columns in :attr:`names` order.

        Raises
        ------
        ParameterError
            If ``n`` is not a positive integer.
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n <= 0:
            raise bad_value("n", n, "must be a positive integer", "ask for at least one sample")
        unit = np.random.default_rng(seed).random((int(n), self.dimension))
        return self.lower + (self.upper - self.lower) * unit

    def point_dict(self, values: Mapping[str, float] | Any) -> dict[str, float]:
        """A point as ``{name: value}`` in :attr:`names` order.

        Parameters
        ----------
        values : mapping or array_like
            As in :meth:`contains`.

        Returns
        -------
        dict of str to float
        """
        return dict(zip(self.names, self._point(values).tolist(), strict=True))

    def plant_at(self, values: Mapping[str, float] | Any) -> Plant:
        """The plant at a point of the parameters.

        Parameters
        ----------
        values : mapping or array_like
            As in :meth:`contains`.  The point need not lie in the box.

        Returns
        -------
        Plant
            Coefficients (or fixed parameters) outside the box keep their nominal values.

        Raises
        ------
        ParameterError
            As :meth:`contains`, or if the plant there is invalid (e.g. ``R``
            not Hurwitz, ``k <= 0``).
        """
        point = self.point_dict(values)
        if self.model is None:
            return self.plant.with_coefficients(**point)
        return self.model.at({**self.nominal, **point})

    def valid_points(self, points: Any) -> np.ndarray:
        """Which points give a valid plant: ``plant_at`` would not raise there, shape (P,).

        For a coefficient box whose ``r_i`` are fixed this is decided on the whole array at
        once (finite values and ``k > 0``: the only conditions of :class:`Plant` a point can
        break there); otherwise point by point with :meth:`plant_at`.

        Parameters
        ----------
        points : array_like, shape (P, dimension)
            Points in :attr:`names` order.

        Returns
        -------
        ndarray of bool
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if self.model is None and not any(name.startswith("r") for name in self.names):
            ok = np.all(np.isfinite(pts), axis=1)
            if "k" in self.names:
                ok &= pts[:, self.names.index("k")] > 0
            return ok
        out = np.zeros(len(pts), dtype=bool)
        for i, p in enumerate(pts):
            try:
                self.plant_at(p)
            except QuietloopError:
                continue
            out[i] = True
        return out

    def to_dict(self) -> dict[str, Any]:
        """The scenario-file form: ``{"box": {...}}`` or ``{"parameters": {...}, "plant": {...}}``.

        Returns
        -------
        dict
            For a coefficient box ``{"box": {name: [lo, hi]}}``; for a physical box the
            ``[parameters]`` table (``{name: {"nominal": v, "range": [lo, hi]}}``, fixed
            parameters without a range) and the model's ``Q``, ``R``, ``k``.
        """
        if self.model is None:
            return {"box": {name: [float(lo), float(hi)] for name, (lo, hi) in self.intervals.items()}}
        params: dict[str, Any] = {}
        for name, value in self.nominal.items():
            entry: dict[str, Any] = {"nominal": float(value)}
            if name in self.intervals:
                entry["range"] = [float(x) for x in self.intervals[name]]
            params[name] = entry
        return {"parameters": params, "plant": self.model.to_dict()}
