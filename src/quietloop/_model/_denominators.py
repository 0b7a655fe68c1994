"""Clearing denominators: plant coefficients that are ratios of polynomials, made polynomial.

A physical model often divides: ``k = ks / (m1 m2)``, ``q2 = ks (1/m1 + 1/m2)``.  Where every
coefficient of ``Q`` and of ``k R`` is a ratio of polynomials in the parameters, and every
denominator keeps one sign over the box, the common denominator ``d(p)`` is a function of the
parameters alone, positive on the box, and

.. math::  d(p)\\,\\chi(\\lambda; p) = (d Q)(\\lambda; p)\\, a(\\lambda) + (d k R)(\\lambda; p)\\, b(\\lambda)

has the same zeros in ``lambda`` as ``chi`` for every member, and is polynomial in ``p``: the
certificate works on it.  Its principal term is ``d(p) lambda^N``, no longer of coefficient 1,
but of one sign (positive) over the box, which is all the cutoff and the argument principle
need (:meth:`~quietloop.analysis._characteristic._family.CharacteristicFamily.lead_lower`).

The denominators are kept as the *atoms* the expressions were written with (``m1 m2`` once,
not squared when two coefficients share it); the common denominator is the product of each
atom to the highest power any coefficient needs.  No polynomial gcd is taken: a common factor
left in a numerator changes no value where the denominator is non-zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

from .._errors import ParameterError, invalid
from .._expressions import Polynomial, Rational, polynomial_product, polynomial_range

__all__ = ["ClearedCoefficients", "clear_denominators", "coefficient_labels"]


@dataclass(frozen=True)
class ClearedCoefficients:
    """The plant's coefficients times the common denominator ``d``, exact.

    Attributes
    ----------
    denominator : dict
        ``d(p)``, positive on the box (``{zeros: 1}`` when nothing divides by a parameter).
    Q : tuple of dict
        ``d q_i`` for ``i = 0 … n`` (ascending powers; the last is ``d`` itself, Q monic).
    kR : tuple of dict
        ``d k r_i`` for ``i = 0 … m`` (ascending powers).
    atoms : tuple of dict
        The distinct denominators found (each positive on the box).
    """

    denominator: Polynomial
    Q: tuple[Polynomial, ...]
    kR: tuple[Polynomial, ...]
    atoms: tuple[Polynomial, ...]

    @property
    def rational(self) -> bool:
        """True when some coefficient divides by a parameter expression."""
        return bool(self.atoms)


def coefficient_labels(n: int, m: int) -> dict[str, str]:
    """The key path of each coefficient for messages: ``{"q2": "plant.Q[2]", "k": "plant.k"}``
    (``q_i`` multiplies ``lambda^i``; ``Q`` is written highest power first)."""
    return {**{f"q{i}": f"plant.Q[{n - i}]" for i in range(n)},
            **{f"r{i}": f"plant.R[{m - i}]" for i in range(m)}, "k": "plant.k"}


def _constant(p: Polynomial, dim: int) -> Fraction | None:
    zero = (0,) * dim
    if all(m == zero for m in p):
        return p.get(zero, Fraction(0))
    return None


def _power(p: Polynomial, k: int, dim: int) -> Polynomial:
    out: Polynomial = {(0,) * dim: Fraction(1)}
    for _ in range(k):
        out = polynomial_product(out, p)
    return out


def clear_denominators(rationals: Mapping[str, Rational | None], labels: Mapping[str, str],
                       texts: Mapping[str, str], n: int, m: int, lower: Sequence[float],
                       upper: Sequence[float]) -> ClearedCoefficients | None:
    """``d Q`` and ``d k R`` with ``d > 0`` on the box, or None where a coefficient is not rational.

    Parameters
    ----------
    rationals : mapping of str to (dict, dict) or None
        ``{"q0": (num, den), …, "r0": …, "k": …}`` in the box's parameter order.
    labels : mapping of str to str
        The key path of each coefficient for messages (``"plant.Q[2]"``, ``"plant.k"``).
    texts : mapping of str to str
        Each coefficient as written.
    n, m : int
        Degrees of ``Q`` and ``R``.
    lower, upper : sequence of float
        The box.

    Returns
    -------
    ClearedCoefficients or None
        None when some coefficient is not a ratio of polynomials (a non-integer power).

    Raises
    ------
    ParameterError
        When a denominator may vanish on the box (its Bernstein enclosure holds 0): the message
        names the coefficient's key path, its expression and the enclosure.
    """
    dim = len(lower)
    if any(v is None for v in rationals.values()):
        return None
    one: Polynomial = {(0,) * dim: Fraction(1)}
    atoms: list[Polynomial] = []
    needs: dict[str, dict[int, int]] = {}

    def atom_of(name: str, den: Polynomial) -> tuple[int, Fraction]:
        """Index of the atom ``den`` is (made positive), and the sign it was multiplied by."""
        lo, hi = polynomial_range(den, lower, upper)
        if lo > 0:
            sign = Fraction(1)
        elif hi < 0:
            sign = Fraction(-1)
        else:
            raise ParameterError(invalid(
                labels[name], texts[name], f"divides by an expression that may reach 0 on the box "
                f"(its enclosure there is [{float(lo):.6g}, {float(hi):.6g}])", "narrow the "
                "parameter ranges so that every denominator keeps one sign, or write the "
                "coefficient without that division"))
        den = {mono: sign * c for mono, c in den.items()}
        for i, a in enumerate(atoms):
            if a == den:
                return i, sign
        atoms.append(den)
        return len(atoms) - 1, sign

    nums: dict[str, Polynomial] = {}
    for name, (num, den) in rationals.items():
        const = _constant(den, dim)
        if const is not None:
            if const == 0:
                raise ParameterError(invalid(labels[name], texts[name], "divides by 0",
                                             "write the coefficient without that division"))
            nums[name], needs[name] = {mo: c / const for mo, c in num.items()}, {}
            continue
        i, sign = atom_of(name, den)
        nums[name], needs[name] = {mo: sign * c for mo, c in num.items()}, {i: 1}
    # k r_i: the numerators multiply, the atoms add up
    kr_nums, kr_needs = [], []
    for i in range(m + 1):
        rn, rneed = (one, {}) if i == m else (nums[f"r{i}"], needs[f"r{i}"])
        kr_nums.append(polynomial_product(nums["k"], rn))
        merged = dict(needs["k"])
        for a, c in rneed.items():
            merged[a] = merged.get(a, 0) + c
        kr_needs.append(merged)
    q_nums = [nums[f"q{i}"] for i in range(n)] + [one]
    q_needs = [needs[f"q{i}"] for i in range(n)] + [{}]
    top = {a: max(need.get(a, 0) for need in (*q_needs, *kr_needs)) for a in range(len(atoms))}

    def times_rest(num: Polynomial, need: dict[int, int]) -> Polynomial:
        out = num
        for a, k in top.items():
            if k - need.get(a, 0):
                out = polynomial_product(out, _power(atoms[a], k - need.get(a, 0), dim))
        return out

    d = times_rest(one, {})
    return ClearedCoefficients(
        denominator=d, Q=tuple(times_rest(p, nd) for p, nd in zip(q_nums, q_needs, strict=True)),
        kR=tuple(times_rest(p, nd) for p, nd in zip(kr_nums, kr_needs, strict=True)),
        atoms=tuple(atoms))
