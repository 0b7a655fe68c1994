"""Arithmetic expressions in named parameters, parsed safely (never ``eval``).

Scenario files may write plant coefficients as expressions in physical
parameters, e.g. ``"2*ks"`` or ``"(c + 1)/m"``.  The grammar is the usual one::

    expr   := term (("+" | "-") term)*
    term   := factor (("*" | "/") factor)*
    factor := ("+" | "-") factor | power
    power  := atom (("^" | "**") factor)?
    atom   := number | name | "(" expr ")"

Numbers are decimal (``1``, ``0.5``, ``2.5e-3``); names are identifiers
(``[A-Za-z_][A-Za-z0-9_]*``) that must be declared parameters.  Nothing else
is accepted: no function calls, attributes or indexing.

An :class:`Expression` evaluates in floats (:meth:`Expression.__call__`) and,
when it is a polynomial in its parameters (division only by constants,
powers only to constant non-negative integers), gives that polynomial with
exact rational coefficients (:meth:`Expression.polynomial`): the exact form
that the certificate works on.  A quotient of polynomials (division by a
parameter expression, e.g. ``"ks/(m1*m2)"``) gives its numerator and
denominator instead (:meth:`Expression.rational`): the certificate multiplies
the characteristic function through by the common denominator.

>>> e = Expression.parse("2*ks + 0.5", names=["ks"])
>>> e({"ks": 1.5})
3.5
>>> sorted(e.polynomial(("ks",)).items())
[((0,), Fraction(1, 2)), ((1,), Fraction(2, 1))]
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from .._errors import ParameterError, invalid

__all__ = ["Expression", "Polynomial", "Rational", "bernstein_monomial", "is_identifier",
           "polynomial_degrees", "polynomial_product", "polynomial_range", "polynomial_shift"]

#: a polynomial in parameters: exponent tuple (one entry per parameter, in a given order) -> coefficient
Polynomial = dict[tuple[int, ...], Fraction]
#: a quotient of two polynomials ``(numerator, denominator)`` in the same parameter order
Rational = tuple[Polynomial, Polynomial]

_TOKEN = re.compile(r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
                    r"|(?P<op>\*\*|[-+*/^()]))")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: largest integer power accepted (a polynomial of higher degree is not a physical model)
_MAX_POWER = 16


class _Syntax(Exception):
    """Internal: a syntax error at a position (turned into ParameterError by ``parse``)."""

    def __init__(self, position: int, problem: str) -> None:
        super().__init__(problem)
        self.position, self.problem = position, problem


def _tokens(text: str) -> list[tuple[str, str, int]]:
    out, pos = [], 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            start = pos + len(text[pos:]) - len(text[pos:].lstrip())
            raise _Syntax(start, f"the character {text[start]!r} is not allowed")
        kind = m.lastgroup or "op"
        out.append((kind, m.group(kind), m.start(kind)))
        pos = m.end()
    out.append(("end", "", len(text)))
    return out


class _Parser:
    """Recursive descent over the token list; nodes are tuples ``(kind, ...)``."""

    def __init__(self, text: str) -> None:
        self.tokens = _tokens(text)
        self.i = 0

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.i]

    def take(self) -> tuple[str, str, int]:
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def parse(self) -> tuple:
        node = self.expr()
        kind, value, pos = self.peek()
        if kind != "end":
            raise _Syntax(pos, f"unexpected {value!r}")
        return node

    def expr(self) -> tuple:
        node = self.term()
        while self.peek()[1] in ("+", "-") and self.peek()[0] == "op":
            op = self.take()[1]
            node = ("add" if op == "+" else "sub", node, self.term())
        return node

    def term(self) -> tuple:
        node = self.factor()
        while self.peek()[0] == "op" and self.peek()[1] in ("*", "/"):
            op = self.take()[1]
            node = ("mul" if op == "*" else "div", node, self.factor())
        return node

    def factor(self) -> tuple:
        kind, value, _ = self.peek()
        if kind == "op" and value in ("+", "-"):
            self.take()
            inner = self.factor()
            return inner if value == "+" else ("neg", inner)
        return self.power()

    def power(self) -> tuple:
        base = self.atom()
        if self.peek()[0] == "op" and self.peek()[1] in ("^", "**"):
            self.take()
            return ("pow", base, self.factor())
        return base

    def atom(self) -> tuple:
        kind, value, pos = self.take()
        if kind == "num":
            return ("num", float(value))
        if kind == "name":
            return ("name", value)
        if kind == "op" and value == "(":
            node = self.expr()
            k2, v2, p2 = self.take()
            if not (k2 == "op" and v2 == ")"):
                raise _Syntax(p2, f"expected ')' but found {v2 or 'the end'!r}")
            return node
        raise _Syntax(pos, f"unexpected {value or 'end of the expression'!r}")


def _names(node: tuple) -> set[str]:
    if node[0] == "name":
        return {node[1]}
    if node[0] == "num":
        return set()
    return set().union(*(_names(child) for child in node[1:]))


def _value(node: tuple, values: Mapping[str, float]) -> float:
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "name":
        return float(values[node[1]])
    if kind == "neg":
        return -_value(node[1], values)
    a, b = _value(node[1], values), _value(node[2], values)
    if kind == "add":
        return a + b
    if kind == "sub":
        return a - b
    if kind == "mul":
        return a * b
    if kind == "div":
        return a / b if b != 0 else math.copysign(math.inf, a) if a else math.nan
    try:
        return float(a**b)
    except (OverflowError, ZeroDivisionError):
        return math.inf
    except TypeError:  # a complex result (negative base, fractional power)
        return math.nan


# ------------------------------------------------------------------- polynomials
def _poly_add(p: Polynomial, q: Polynomial, sign: int = 1) -> Polynomial:
    out = dict(p)
    for mono, c in q.items():
        out[mono] = out.get(mono, Fraction(0)) + sign * c
    return {m: c for m, c in out.items() if c != 0}


def polynomial_product(p: Polynomial, q: Polynomial) -> Polynomial:
    """Product of two polynomials (same parameter order).

    Parameters
    ----------
    p, q : dict of tuple of int to Fraction
        Exponent tuples to coefficients.

    Returns
    -------
    dict of tuple of int to Fraction
    """
    out: Polynomial = {}
    for m1, c1 in p.items():
        for m2, c2 in q.items():
            mono = tuple(a + b for a, b in zip(m1, m2, strict=True))
            out[mono] = out.get(mono, Fraction(0)) + c1 * c2
    return {m: c for m, c in out.items() if c != 0}


def polynomial_shift(p: Polynomial, origin: Sequence[Fraction]) -> Polynomial:
    """``p(origin + delta)`` as a polynomial in ``delta`` (exact binomial expansion).

    Parameters
    ----------
    p : dict of tuple of int to Fraction
    origin : sequence of Fraction
        One value per parameter.

    Returns
    -------
    dict of tuple of int to Fraction
    """
    dim = len(origin)
    out: Polynomial = {}
    for mono, c in p.items():
        # prod_i (o_i + d_i)^{a_i} = prod_i sum_j C(a_i, j) o_i^{a_i - j} d_i^j
        terms: Polynomial = {(0,) * dim: c}
        for i, a in enumerate(mono):
            if a == 0:
                continue
            factor: Polynomial = {}
            for j in range(a + 1):
                coef = Fraction(math.comb(a, j)) * Fraction(origin[i]) ** (a - j)
                if coef:
                    factor[tuple(j if k == i else 0 for k in range(dim))] = coef
            terms = polynomial_product(terms, factor)
        out = _poly_add(out, terms)
    return out


def _polynomial(node: tuple, order: Sequence[str]) -> Polynomial | None:
    dim = len(order)
    zero = (0,) * dim
    kind = node[0]
    if kind == "num":
        return {zero: Fraction(node[1])} if node[1] else {}
    if kind == "name":
        if node[1] not in order:
            return None  # a name outside the order: not a polynomial in those parameters
        return {tuple(int(n == node[1]) for n in order): Fraction(1)}
    if kind == "neg":
        inner = _polynomial(node[1], order)
        return None if inner is None else {m: -c for m, c in inner.items()}
    a, b = _polynomial(node[1], order), _polynomial(node[2], order)
    if a is None or b is None:
        return None
    if kind == "add":
        return _poly_add(a, b)
    if kind == "sub":
        return _poly_add(a, b, -1)
    if kind == "mul":
        return polynomial_product(a, b)
    constant_b = all(m == zero for m in b)
    if kind == "div":
        if not constant_b or not b:
            return None
        return {m: c / b[zero] for m, c in a.items()}
    # power: only to a constant non-negative integer
    expo = b.get(zero, Fraction(0)) if constant_b else None
    if expo is None or expo.denominator != 1 or not 0 <= expo <= _MAX_POWER:
        return None
    out: Polynomial = {zero: Fraction(1)}
    for _ in range(int(expo)):
        out = polynomial_product(out, a)
    return out


def _is_constant_poly(p: Polynomial, zero: tuple[int, ...]) -> bool:
    return all(m == zero for m in p)


def _rational(node: tuple, order: Sequence[str]) -> Rational | None:
    """``(numerator, denominator)`` of an expression that is a ratio of polynomials, or None.

    Sums of quotients are put over one denominator (the same denominator is kept once, not
    squared); no polynomial gcd is taken, so the denominator may carry a common factor with
    the numerator, which changes no value where the denominator is non-zero.
    """
    dim = len(order)
    zero = (0,) * dim
    one: Polynomial = {zero: Fraction(1)}
    kind = node[0]
    if kind in ("num", "name"):
        p = _polynomial(node, order)
        return None if p is None else (p, one)
    if kind == "neg":
        inner = _rational(node[1], order)
        return None if inner is None else ({m: -c for m, c in inner[0].items()}, inner[1])
    a, b = _rational(node[1], order), _rational(node[2], order)
    if a is None or b is None:
        return None
    (an, ad), (bn, bd) = a, b
    if kind in ("add", "sub"):
        sign = 1 if kind == "add" else -1
        if ad == bd:
            return _poly_add(an, bn, sign), ad
        return (_poly_add(polynomial_product(an, bd), polynomial_product(bn, ad), sign),
                polynomial_product(ad, bd))
    if kind == "mul":
        return polynomial_product(an, bn), polynomial_product(ad, bd)
    if kind == "div":
        if not bn:
            return None  # a division by the zero polynomial
        if _is_constant_poly(bn, zero) and _is_constant_poly(bd, zero):
            scale = bd.get(zero, Fraction(0)) / bn[zero]
            return {m: c * scale for m, c in an.items()}, ad
        return polynomial_product(an, bd), polynomial_product(ad, bn)
    # power: only to a constant integer; a negative power of a parameter is a quotient
    if not (_is_constant_poly(bn, zero) and _is_constant_poly(bd, zero)):
        return None
    expo = bn.get(zero, Fraction(0)) / bd[zero]
    if expo.denominator != 1 or not abs(expo) <= _MAX_POWER:
        return None
    num, den = dict(one), dict(one)
    for _ in range(abs(int(expo))):
        num, den = polynomial_product(num, an), polynomial_product(den, ad)
    if expo < 0:
        if not num:
            return None
        num, den = den, num
    return num, den


@dataclass(frozen=True)
class Expression:
    """A parsed arithmetic expression in named parameters (immutable).

    Build it with :meth:`parse`; a plain number is the constant expression.

    Parameters
    ----------
    text : str
        The expression as written (a number is written with ``repr``).
    tree : tuple
        The parse tree (nested tuples ``(kind, ...)``).
    """

    text: str
    tree: tuple

    # ---------------------------------------------------------------- building
    @classmethod
    def parse(cls, value: Any, *, names: Iterable[str] = (), label: str = "expression") -> Expression:
        """Parse a number or a string.

        Parameters
        ----------
        value : float, int or str
            A number, or an expression such as ``"2*ks"``.
        names : iterable of str, optional
            The parameter names the expression may use.
        label : str, optional
            Where the value comes from (a key path), for error messages.

        Returns
        -------
        Expression

        Raises
        ------
        ParameterError
            For a bool, a non-finite number, a syntax error (the message names the
            position and the offending token) or an undeclared name.
        """
        allowed = list(names)
        if isinstance(value, bool) or not isinstance(value, int | float | str):
            raise ParameterError(invalid(label, value, "is neither a number nor an expression string",
                                         'write a number or an expression such as "2*ks"'))
        if not isinstance(value, str):
            x = float(value)
            if not math.isfinite(x):
                raise ParameterError(invalid(label, value, "is not finite", "use a finite number"))
            return cls(repr(x), ("num", x))
        text = value.strip()
        if not text:
            raise ParameterError(invalid(label, value, "is an empty expression",
                                         'write a number or an expression such as "2*ks"'))
        try:
            tree = _Parser(text).parse()
        except _Syntax as exc:
            raise ParameterError(invalid(
                label, value, f"is not a valid expression: {exc.problem} at position "
                f"{exc.position + 1}", "use numbers, declared parameter names, + - * / ^ and "
                "parentheses only")) from None
        except RecursionError:
            raise ParameterError(invalid(label, value, "is nested too deeply",
                                         "write a simpler expression")) from None
        unknown = sorted(_names(tree) - set(allowed))
        if unknown:
            fix = (f"declare it in [parameters] or use one of {allowed}" if allowed else
                   "declare the parameter in a [parameters] table, e.g. "
                   f"{unknown[0]} = {{ nominal = 1.0, range = [0.5, 2.0] }}")
            raise ParameterError(invalid(label, value, f"uses the name {unknown[0]!r}, which is not "
                                         "a declared parameter", fix))
        node_numbers = [n for n in _walk(tree) if n[0] == "num"]
        if any(not math.isfinite(n[1]) for n in node_numbers):
            raise ParameterError(invalid(label, value, "contains a number that overflows",
                                         "use numbers within double precision"))
        return cls(text, tree)

    # ------------------------------------------------------------- properties
    @property
    def names(self) -> frozenset[str]:
        """The parameter names the expression uses."""
        return frozenset(_names(self.tree))

    @property
    def is_constant(self) -> bool:
        """True when no parameter occurs."""
        return not self.names

    def __call__(self, values: Mapping[str, float] | None = None) -> float:
        """The value in floats at the given parameter values.

        Parameters
        ----------
        values : mapping of str to float, optional
            A value for every name the expression uses.

        Returns
        -------
        float
            May be inf or NaN (e.g. a division by 0); callers validate.
        """
        return _value(self.tree, values or {})

    def polynomial(self, order: Sequence[str]) -> Polynomial | None:
        """The expression as a polynomial with exact rational coefficients, or None.

        Parameters
        ----------
        order : sequence of str
            The parameters, in the order of the exponent tuples; an expression that uses
            another name is not a polynomial in them (None).

        Returns
        -------
        dict of tuple of int to Fraction or None
            ``{exponents: coefficient}``; None when the expression is not a
            polynomial (a division by a parameter, a power of a parameter to a
            non-integer or negative exponent).  Every number is taken as the
            exact rational value of its float.
        """
        return _polynomial(self.tree, tuple(order))

    def rational(self, order: Sequence[str]) -> Rational | None:
        """The expression as a quotient of exact polynomials, or None.

        Parameters
        ----------
        order : sequence of str
            The parameters, in the order of the exponent tuples.

        Returns
        -------
        (dict, dict) or None
            ``(numerator, denominator)``; the denominator is ``{zeros: 1}`` for a
            polynomial.  None for an expression that is not a ratio of polynomials in
            ``order`` (a non-integer power, another name).  Where the denominator is
            non-zero, numerator / denominator equals the expression.

        Examples
        --------
        >>> num, den = Expression.parse("ks/(m1*m2)", names=["ks", "m1", "m2"]).rational(
        ...     ("ks", "m1", "m2"))
        >>> sorted(num.items()), sorted(den.items())
        ([((1, 0, 0), Fraction(1, 1))], [((0, 1, 1), Fraction(1, 1))])
        """
        return _rational(self.tree, tuple(order))

    def substitute(self, values: Mapping[str, float]) -> Expression:
        """The expression with the named parameters replaced by numbers.

        Parameters
        ----------
        values : mapping of str to float
            Names to fix (others stay names).

        Returns
        -------
        Expression
            Same text (for messages), a tree in which those names are constants.
        """
        return Expression(self.text, _substitute(self.tree, values))

    def to_toml(self) -> float | str:
        """The value as written in a scenario file: a float when constant, else the text.

        Returns
        -------
        float or str
        """
        return self() if self.is_constant else self.text

    def __str__(self) -> str:
        return self.text


def _substitute(node: tuple, values: Mapping[str, float]) -> tuple:
    if node[0] == "name":
        return ("num", float(values[node[1]])) if node[1] in values else node
    if node[0] == "num":
        return node
    return (node[0], *(_substitute(child, values) for child in node[1:]))


def _walk(node: tuple) -> Iterable[tuple]:
    yield node
    if node[0] not in ("num", "name"):
        for child in node[1:]:
            yield from _walk(child)


def is_identifier(name: Any) -> bool:
    """True for a valid parameter name (``[A-Za-z_][A-Za-z0-9_]*``).

    Parameters
    ----------
    name : Any

    Returns
    -------
    bool
    """
    return isinstance(name, str) and _NAME.fullmatch(name) is not None


# -------------------------------------------------------------------- Bernstein form
def bernstein_monomial(power: int, index: int, degree: int, lower: Fraction, upper: Fraction) -> Fraction:
    """Bernstein coefficient ``index`` of ``t^power`` on ``[lower, upper]`` in degree ``degree``.

    With ``t = lower + (upper - lower) x`` and ``B_{i,d}(x) = C(d, i) x^i (1 - x)^(d - i)``,
    ``t^a = sum_i b_i B_{i,d}(x)`` with
    ``b_i = sum_{j <= min(a, i)} C(a, j) lower^(a - j) (upper - lower)^j C(i, j) / C(d, j)``.
    The ``B_{i,d}`` are >= 0 on the interval and sum to 1, so a polynomial's values lie in the
    convex hull of its Bernstein coefficients (exact in rationals).

    Parameters
    ----------
    power : int
        ``a <= degree``.
    index : int
        ``0 <= i <= degree``.
    degree : int
    lower, upper : Fraction

    Returns
    -------
    Fraction
    """
    lo, width = Fraction(lower), Fraction(upper) - Fraction(lower)
    return sum((Fraction(math.comb(power, j)) * lo ** (power - j) * width**j
                * Fraction(math.comb(index, j), math.comb(degree, j))
                for j in range(min(power, index) + 1)), Fraction(0))


def polynomial_degrees(poly: Polynomial, dimension: int) -> tuple[int, ...]:
    """Largest exponent of each parameter in ``poly``.

    Parameters
    ----------
    poly : dict of tuple of int to Fraction
    dimension : int
        Number of parameters.

    Returns
    -------
    tuple of int
    """
    return tuple(max((m[i] for m in poly), default=0) for i in range(dimension))


def polynomial_range(poly: Polynomial, lower: Sequence[float], upper: Sequence[float]
                     ) -> tuple[Fraction, Fraction]:
    """An enclosure ``[lo, hi]`` of a polynomial's values over a box (Bernstein form, exact).

    Parameters
    ----------
    poly : dict of tuple of int to Fraction
    lower, upper : sequence of float
        The box, one interval per parameter.

    Returns
    -------
    (Fraction, Fraction)
        Every value of ``poly`` on the box lies in it (the extreme Bernstein
        coefficients); the bounds are attained at vertices when the polynomial
        is multilinear.
    """
    import itertools

    dim = len(lower)
    lo = [Fraction(x) for x in lower]
    hi = [Fraction(x) for x in upper]
    deg = polynomial_degrees(poly, dim)
    values = []
    for index in itertools.product(*(range(d + 1) for d in deg)):
        total = Fraction(0)
        for mono, c in poly.items():
            term = c
            for p in range(dim):
                term *= bernstein_monomial(mono[p], index[p], deg[p], lo[p], hi[p])
            total += term
        values.append(total)
    if not values:
        return Fraction(0), Fraction(0)
    return min(values), max(values)
