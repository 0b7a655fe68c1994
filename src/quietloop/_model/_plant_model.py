"""The plant as a function of named parameters: :class:`PlantModel`.

A model writes every coefficient of ``Q``, ``R`` and the gain ``k`` as an
:class:`~quietloop._expressions._expressions.Expression` in named parameters, e.g. a stiffness ``ks``
that enters both ``q2 = 2 ks`` and the gain ``k = ks``.  A physical
:class:`~quietloop._model._uncertainty.ParameterBox` gives its parameters intervals
(``ParameterBox.from_model``); a coefficient box is the model that maps each uncertain
coefficient to a parameter of the same name (:meth:`PlantModel.of_plant`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .._errors import ParameterError, bad_value
from .._expressions import Expression, Polynomial
from ._plant import Plant

__all__ = ["PlantModel"]

_ONE = Expression.parse(1.0)


@dataclass(frozen=True)
class PlantModel:
    """Plant ``Q(p) z = k R(p) u + f`` whose coefficients are expressions in parameters.

    Parameters
    ----------
    Q : sequence of Expression, str or float
        Coefficients of ``Q``, highest power first; the first must be the
        constant 1 (``Q`` monic).
    R : sequence of Expression, str or float, optional
        Coefficients of ``R``, highest power first, the first the constant 1
        (default ``[1]``).
    k : Expression, str or float, optional
        The gain (default 1).
    parameters : sequence of str, optional
        The names the expressions may use.

    Raises
    ------
    ParameterError
        For an expression that does not parse or uses an undeclared name, a
        leading coefficient that is not the constant 1, or ``deg R >= deg Q``.

    Examples
    --------
    Two unit masses joined by a spring of stiffness ``ks``, force on the first,
    position of the second measured: ``x2/u = ks / (s^4 + 2 ks s^2)``.

    >>> model = PlantModel(Q=[1, 0, "2*ks", 0, 0], k="ks", parameters=["ks"])
    >>> model.at({"ks": 0.5}).Q
    (1.0, 0.0, 1.0, 0.0, 0.0)
    """

    Q: tuple[Expression, ...]
    R: tuple[Expression, ...] = (_ONE,)
    k: Expression = _ONE
    parameters: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        names = tuple(str(p) for p in self.parameters)
        object.__setattr__(self, "parameters", names)
        for label in ("Q", "R"):
            raw = getattr(self, label)
            if isinstance(raw, str | bytes) or not isinstance(raw, Sequence) or not raw:
                raise bad_value(label, raw, "is not a non-empty list of coefficients",
                           "give the coefficients highest power first, e.g. [1, 0, '2*ks', 0, 0]")
            exprs = tuple(_expression(v, names, f"{label}[{i}]") for i, v in enumerate(raw))
            lead = exprs[0]
            if not lead.is_constant:
                raise bad_value(f"{label}[0]", lead.text, "depends on the parameters, but the method "
                           f"needs a monic {label} (leading coefficient 1; coefficients are "
                           "written highest power first)",
                           f"divide every coefficient of {label} by it and the gain k likewise "
                           "(quotients are fine: write e.g. '2*ks/m' for 2 ks / m)")
            if lead() != 1.0:
                raise bad_value(f"{label}[0]", lead(), "is not 1: the method needs a monic "
                           f"{label} (coefficients are written highest power first)",
                           f"divide every coefficient of {label} by {lead():g} "
                           f"and {'divide' if label == 'Q' else 'multiply'} k by it")
            object.__setattr__(self, label, exprs)
        object.__setattr__(self, "k", _expression(self.k, names, "k"))
        if len(self.Q) < 2:
            raise bad_value("Q", [e.text for e in self.Q], "has degree 0 (n = 0): there is no dynamics",
                       "give n + 1 >= 2 coefficients")
        if len(self.R) >= len(self.Q):
            raise bad_value("R", [e.text for e in self.R], f"has degree m = {len(self.R) - 1} >= n = "
                       f"{len(self.Q) - 1} (degree of Q)", "give R of degree at most n - 1")

    @classmethod
    def of_plant(cls, plant: Plant, uncertain: Sequence[str] = ()) -> PlantModel:
        """The model whose parameters are the plant coefficients named in ``uncertain``.

        Parameters
        ----------
        plant : Plant
        uncertain : sequence of str
            Coefficient names (``q0 …``, ``r0 …``, ``k``) that become parameters of the
            same name; the others are the plant's constants.

        Returns
        -------
        PlantModel
        """
        n, m = plant.n, plant.m

        def entry(name: str, value: float) -> Expression:
            return Expression(name, ("name", name)) if name in uncertain else Expression.parse(float(value))

        Q = [_ONE] + [entry(f"q{n - j}", plant.Q[j]) for j in range(1, n + 1)]
        R = [_ONE] + [entry(f"r{m - j}", plant.R[j]) for j in range(1, m + 1)]
        return cls(tuple(Q), tuple(R), entry("k", plant.k), tuple(uncertain))

    # ---------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        """Degree of ``Q``."""
        return len(self.Q) - 1

    @property
    def m(self) -> int:
        """Degree of ``R``."""
        return len(self.R) - 1

    def coefficients(self) -> dict[str, Expression]:
        """``{"q0": …, "q{n-1}": …, "r0": …, "k": …}`` (``q_i`` multiplies ``lambda^i``)."""
        out = {f"q{i}": self.Q[self.n - i] for i in range(self.n)}
        out.update({f"r{i}": self.R[self.m - i] for i in range(self.m)})
        out["k"] = self.k
        return out

    def at(self, values: Mapping[str, float]) -> Plant:
        """The plant at the given parameter values.

        Parameters
        ----------
        values : mapping of str to float
            A value for every parameter the expressions use.

        Returns
        -------
        Plant

        Raises
        ------
        ParameterError
            When a coefficient is not finite there, or the plant is invalid
            (``k <= 0``, ``R`` not Hurwitz); the message names the point.
        """
        missing = [p for p in self.parameters if p not in values]
        if missing:
            raise bad_value("values", dict(values), f"lacks the parameters {missing}",
                       f"give a value for each of {list(self.parameters)}")
        Q = [e(values) for e in self.Q]
        R = [e(values) for e in self.R]
        k = self.k(values)
        bad = [f"{lab}[{i}]" for lab, vals in (("Q", Q), ("R", R), ("k", [k]))
               for i, v in enumerate(vals) if not math.isfinite(v)]
        if bad:
            raise bad_value("values", dict(values), f"make {bad} non-finite", "stay where the expressions "
                       "are defined (no division by 0)")
        try:
            return Plant(Q=tuple(Q), R=tuple(R), k=k)
        except ParameterError as exc:
            raise ParameterError(f"at {dict(values)}: {exc}") from exc

    def polynomials(self, order: Sequence[str]) -> dict[str, Polynomial | None]:
        """Every coefficient as an exact polynomial in the parameters ``order`` (None if not one).

        Parameters
        ----------
        order : sequence of str
            Parameter order of the exponent tuples.

        Returns
        -------
        dict of str to (dict or None)
            Keys ``q0 …``, ``r0 …``, ``k``.
        """
        return {name: e.polynomial(order) for name, e in self.coefficients().items()}

    def to_dict(self) -> dict[str, Any]:
        """``{"Q": [...], "R": [...], "k": ...}`` as written in a scenario file."""
        return {"Q": [e.to_toml() for e in self.Q], "R": [e.to_toml() for e in self.R],
                "k": self.k.to_toml()}


def _expression(value: Any, names: Sequence[str], label: str) -> Expression:
    if isinstance(value, Expression):
        unknown = sorted(value.names - set(names))
        if unknown:
            raise bad_value(label, value.text, f"uses the name {unknown[0]!r}, which is not a parameter",
                       f"use one of {list(names)}")
        return value
    return Expression.parse(value, names=names, label=label)
