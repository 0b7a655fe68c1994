"""The plant under a zero-order hold, in the delta domain, enclosed over a piece of the box.

With the hold at ``Ts = T`` the plant ``x' = A x + B u``, ``y = c x`` becomes
``x_{k+1} = Phi x_k + Gam u_k`` with ``Phi = e^{AT}``, ``Gam = T phi1(AT) B`` and
``phi1(M) = (e^M - I) / M``.  In the delta variable ``delta = (z - 1) / T`` the same model is
``A_delta = A phi1(AT)``, ``Gam_delta = phi1(AT) B``, and

.. math::

    \\det(zI - \\Phi) = T^n D_\\delta(\\delta), \\qquad
    c\\,\\mathrm{adj}(zI - \\Phi)\\,\\Gamma = T^n N_\\delta(\\delta),

with ``D_delta(delta) = det(delta I - A_delta)`` (monic, degree ``n``) and ``N_delta(delta) =
det(delta I - A_delta + Gam_delta c) - D_delta(delta)``.  Near ``z = 1``, where every slow mode of
a sampled loop sits, the z-domain coefficients cancel to ``T^n``; the delta ones stay of the size
of the continuous ``Q`` and ``kR`` (``A_delta -> A`` as ``T -> 0``), which is why the certificate
works in delta.

How the enclosure is made, and why so.  ``A_delta`` is the series ``sum_k T^k A^{k+1} / (k+1)!``;
truncated after ``T^K`` it is a polynomial in the entries of the companion matrix ``A`` (the
monic ``q_i``), so ``D_delta`` and ``N_delta`` of the truncated model are exact polynomials in
``(q_0 .. q_{n-1}, c_0 .. c_{n-1})`` (:func:`delta_polynomials`, python-flint's ``fmpq_mpoly``,
once per ``n``, ``K`` and ``T``).  Their cancellations are done exactly: ``D_delta = q + O(T)``
keeps the continuous coefficients' linear part with no wrapping.  (An interval run of
Faddeev-LeVerrier on the box-wide companion matrix, or arb's matrix exponential of it, encloses
the same gradients far too wide on the paper's box, about 1 +- 14 where the exact gradient is
1, and no subdivision recovers from that.)  The gradients over a piece come from forward-mode
differentiation (:class:`Dual`) of these polynomials and of the plant's exact, possibly rational,
coefficients.  The series' tail is bounded in norm, ``||A_delta - A_K|| <= T^{K+1} ||A||^{K+2}
e^{T ||A||} / (K+2)!`` (Frobenius norms, sup over the piece, in the coordinates ``S^-1 A S``,
``S = diag(s^i)``, that make ``||A||`` smallest: a determinant is the same in any), likewise
for ``Gam_delta``; and a
determinant moves by at most ``(m + r)^n - m^n`` when a matrix of norm ``<= m`` is perturbed by
norm ``<= r`` (multilinearity in the rows and Hadamard's bound).
:meth:`PlantEnclosure.remainder` gives that bound at a given ``|delta|``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

from flint import arb, fmpq, fmpq_mpoly_ctx

from .._errors import ParameterError, invalid
from .._model import ParameterBox

__all__ = ["MAX_TA", "Dual", "PieceTooWide", "PlantEnclosure", "delta_polynomials",
           "plant_enclosure"]

#: largest ``T ||A||`` (sup over the piece) the truncated series serves: past it the sample time
#: is long against the plant's fastest mode, the series needs many terms, and the certificate
#: refuses (``ParameterError``)
MAX_TA = 2.0
#: largest truncation order tried
MAX_ORDER = 12
#: the series' tail is made smaller than this share of ``||A||``
TAIL = 1e-10


class Dual:
    """A value and its gradient, each an arb ball: forward-mode differentiation in arb.

    Parameters
    ----------
    value : arb
    grad : sequence of arb
        One entry per parameter.
    """

    __slots__ = ("grad", "value")

    def __init__(self, value: arb, grad: Sequence[arb]) -> None:
        self.value = value
        self.grad = tuple(grad)

    @staticmethod
    def const(value: arb | int | Fraction, size: int) -> Dual:
        """A constant (zero gradient)."""
        return Dual(_arb(value), (arb(0),) * size)

    def __add__(self, other: Dual | arb) -> Dual:
        if isinstance(other, Dual):
            return Dual(self.value + other.value, [a + b for a, b in zip(self.grad, other.grad,
                                                                         strict=True)])
        return Dual(self.value + other, self.grad)

    __radd__ = __add__

    def __neg__(self) -> Dual:
        return Dual(-self.value, [-g for g in self.grad])

    def __sub__(self, other: Dual | arb) -> Dual:
        return self + (-other)

    def __rsub__(self, other: arb) -> Dual:
        return (-self) + other

    def __mul__(self, other: Dual | arb) -> Dual:
        if isinstance(other, Dual):
            a, b = self.value, other.value
            return Dual(a * b, [a * gb + b * ga for ga, gb in zip(self.grad, other.grad,
                                                                  strict=True)])
        return Dual(self.value * other, [g * other for g in self.grad])

    __rmul__ = __mul__

    def __pow__(self, e: int) -> Dual:
        """An integer power, its value by :func:`ipow` (a square of a ball that straddles 0
        stays >= 0, where ``x * x`` would not)."""
        if e == 0:
            return Dual(arb(1), [arb(0)] * len(self.grad))
        d = ipow(self.value, e - 1) * e
        return Dual(ipow(self.value, e), [d * g for g in self.grad])

    def __truediv__(self, other: Dual | arb) -> Dual:
        if isinstance(other, Dual):
            b = other.value
            q = self.value / b
            return Dual(q, [(ga - q * gb) / b for ga, gb in zip(self.grad, other.grad,
                                                                strict=True)])
        return Dual(self.value / other, [g / other for g in self.grad])


class PieceTooWide(Exception):
    """A piece over which the plant's enclosure is not finite (a denominator's ball reaches 0, or
    ``T ||A||`` exceeds :data:`MAX_TA` somewhere in it): split it."""


def ipow(x: arb, e: int) -> arb:
    """``x^e`` for an integer ``e >= 0``, tight for a ball: from the bounds of ``|x|``, by
    monotonicity (arb's own ``**`` goes through exp and log, NaN for a ball that holds 0; and
    ``x * x`` of a wide ball may reach below 0)."""
    if e == 0:
        return arb(1)
    if not x.rad() > 1e-12 * x.abs_upper():  # a point, or nearly: a product wraps nothing
        out = arb(1)
        for _ in range(e):
            out = out * x
        return out
    lo, hi = ipow(x.abs_lower(), e), ipow(x.abs_upper(), e)
    if x > 0:
        return lo.union(hi)
    if x < 0:
        return lo.union(hi) * (1 if e % 2 == 0 else -1)
    return arb(0).union(hi) if e % 2 == 0 else (-hi).union(hi)


def _arb(value: arb | int | Fraction | fmpq) -> arb:
    if isinstance(value, arb):
        return value
    if isinstance(value, Fraction | fmpq):
        return arb(int(value.numerator)) / int(value.denominator)
    return arb(value)


def _evaluate(poly: dict, point: Sequence, one: object) -> object:
    """An exact polynomial ``{exponents: coefficient}`` at ``point`` (arb or :class:`Dual`
    entries, ``one`` the unit of their kind), with each variable's powers computed once."""
    degree = [0] * len(point)
    for mono in poly:
        for i, e in enumerate(mono):
            degree[i] = max(degree[i], e)
    powers = [[one] + [x**e if isinstance(x, Dual) else ipow(x, e) for e in range(1, d + 1)]
              for x, d in zip(point, degree, strict=True)]
    total = one * arb(0)
    for mono, coef in poly.items():
        term = one * (coef if isinstance(coef, arb) else _arb(coef))
        for i, e in enumerate(mono):
            if e:
                term = term * powers[i][e]
        total = total + term
    return total


@lru_cache(maxsize=32)
def _symbolic(n: int, order: int) -> tuple[tuple[dict, ...], tuple[dict, ...]]:
    """``D_delta``, ``N_delta`` of the series truncated after ``T^order``, as exact polynomials in
    ``(a_0 .. a_{n-1}, c_0 .. c_{n-1}, T)`` (``a`` the monic ``Q``'s coefficients), ascending
    powers of ``delta``; as ``{exponents: fmpq}`` dicts."""
    ctx = fmpq_mpoly_ctx.get([f"a{i}" for i in range(n)] + [f"c{i}" for i in range(n)] + ["T"])
    gens = ctx.gens()
    a, c, T = gens[:n], gens[n: 2 * n], gens[2 * n]
    zero, one = ctx.from_dict({}), ctx.from_dict({(0,) * (2 * n + 1): 1})

    def mm(X: list, Y: list) -> list:
        return [[sum((X[i][k] * Y[k][j] for k in range(n)), zero) for j in range(n)]
                for i in range(n)]

    ident = [[one if i == j else zero for j in range(n)] for i in range(n)]
    A = [[zero] * n for _ in range(n)]
    for i in range(n - 1):
        A[i][i + 1] = one
    for j in range(n):
        A[n - 1][j] = -a[j]
    f = [row[:] for row in A]        # A phi1(AT), truncated
    g = [row[:] for row in ident]    # phi1(AT), truncated
    Ak, Tk = ident, one
    for k in range(1, order + 1):
        Tk = Tk * T
        Ak = mm(Ak, A)               # A^k
        Ak1 = mm(Ak, A)              # A^{k+1}
        w = fmpq(1, math.factorial(k + 1))
        for i in range(n):
            for j in range(n):
                f[i][j] += Tk * Ak1[i][j] * w
                g[i][j] += Tk * Ak[i][j] * w

    def charpoly(M: list) -> list:  # Faddeev-LeVerrier, exact
        co = [zero] * (n + 1)
        co[n] = one
        Mk = [[zero] * n for _ in range(n)]
        for k in range(1, n + 1):
            Mk = mm(M, Mk)
            for i in range(n):
                Mk[i][i] += co[n - k + 1]
            tr = sum((sum((M[i][j] * Mk[j][i] for j in range(n)), zero) for i in range(n)), zero)
            co[n - k] = -tr * fmpq(1, k)
        return co

    D = charpoly(f)
    gam = [g[i][n - 1] for i in range(n)]
    DK = charpoly([[f[i][j] - gam[i] * c[j] for j in range(n)] for i in range(n)])
    N = [DK[i] - D[i] for i in range(n)]
    return tuple(d.to_dict() for d in D), tuple(x.to_dict() for x in N)


def delta_polynomials(n: int, order: int, ts: float) -> tuple[list[dict], list[dict]]:
    """``D_delta`` and ``N_delta`` of the series truncated after ``T^order``, at ``T = ts``.

    Parameters
    ----------
    n : int
        The plant's order.
    order : int
        ``K``: the last power of ``T`` kept in ``A_delta``'s series.
    ts : float
        Sample time, s (taken as the exact binary number).

    Returns
    -------
    D, N : list of dict
        ``D[i]``, ``N[i]``: the coefficient of ``delta^i`` as ``{exponents: arb}``, exponents over
        ``(a_0 .. a_{n-1}, c_0 .. c_{n-1})``: the monic plant's ``Q`` coefficients and its output
        row ``c`` (``kR`` over ``Q``'s leading coefficient).
    """
    Ds, Ns = _symbolic(n, order)
    t = fmpq(Fraction(ts).numerator, Fraction(ts).denominator)

    def at(poly: dict) -> dict:
        out: dict = {}
        for mono, coef in poly.items():
            key = tuple(mono[:-1])
            out[key] = out.get(key, fmpq(0)) + coef * t ** int(mono[-1])
        return {k: _arb(v) for k, v in out.items() if v != 0}

    return [at(d) for d in Ds], [at(x) for x in Ns]


@dataclass(frozen=True)
class PlantEnclosure:
    """The delta-domain plant of a piece of the box.

    Attributes
    ----------
    D0, N0 : list of arb
        Coefficients (ascending) of the truncated ``D_delta`` (length n + 1) and ``N_delta``
        (length n) at the piece's centre.
    dD, dN : list of list of arb
        ``dD[j][i]`` encloses ``d D_delta[i] / d p_j`` of the truncated model over the piece.
    centre, radius : tuple of float
        The piece's centre and half-widths, in the box's name order.
    norm_f, norm_g, norm_c, tail_f, tail_g : arb
        Upper bounds over the piece: ``||A_K||``, ``||Gam_K||``, ``||c||`` and the tails
        ``||A_delta - A_K||``, ``||Gam_delta - Gam_K||`` (Frobenius).
    order : int
        ``K``.
    """

    D0: list
    N0: list
    dD: list
    dN: list
    centre: tuple[float, ...]
    radius: tuple[float, ...]
    norm_f: arb
    norm_g: arb
    norm_c: arb
    tail_f: arb
    tail_g: arb
    order: int

    @property
    def n(self) -> int:
        """The plant's order."""
        return len(self.N0)

    def remainder(self, abs_delta: arb) -> tuple[arb, arb]:
        """Upper bounds of ``|D_delta - D_K|`` and ``|N_delta - N_K|`` where ``|delta| <= abs_delta``.

        Parameters
        ----------
        abs_delta : arb
            An upper bound of ``|delta|`` (its upper end is used).

        Returns
        -------
        eps_D, eps_N : arb
            Non-negative upper bounds, valid for every member of the piece.
        """
        n = self.n
        d = arb(abs_delta.abs_upper())
        m = d + self.norm_f
        eps_d = (m + self.tail_f) ** n - m**n
        m2 = m + self.norm_g * self.norm_c
        r2 = self.tail_f + self.tail_g * self.norm_c
        eps_n = (m2 + r2) ** n - m2**n + eps_d
        return arb(eps_d.abs_upper()), arb(eps_n.abs_upper())


def _coefficients(box: ParameterBox) -> tuple[list, list]:
    cleared = box.cleared_coefficients()
    if cleared is None:
        raise ParameterError(invalid(
            "plant", box.plant, "has a coefficient that is not a ratio of polynomials in the "
            "parameters, which the sampled certificate needs", "write the coefficients with "
            "+, -, *, / and integer powers of the parameters"))
    return list(cleared.Q), list(cleared.kR)


def _monic(Q: list, kR: list, n: int) -> list:
    """``(a_0 .. a_{n-1}, c_0 .. c_{n-1})``: ``Q`` made monic and ``kR`` over its leading term."""
    lead = Q[n]
    return [Q[j] / lead for j in range(n)] + [kR[i] / lead if i < len(kR) else lead * arb(0)
                                              for i in range(n)]


def _order(norm_a: arb, ts: float, point: bool) -> int:
    x = norm_a * arb(ts)
    if not x < MAX_TA:
        if not point:
            raise PieceTooWide
        raise ParameterError(invalid(
            "ts", ts, f"is long against the plant's fastest mode (T ||A|| = "
            f"{float(x.upper()):.3g}, more than {MAX_TA:g})", "use a smaller sample time"))
    for K in range(2, MAX_ORDER + 1):
        if x ** (K + 1) * x.exp() / math.factorial(K + 2) < TAIL:
            return K
    return MAX_ORDER


def _scaled_norm(a: Sequence, n: int, s: float) -> arb:
    """Frobenius norm (upper bound) of ``S^-1 A S`` for the companion ``A`` of ``a`` (the
    superdiagonal ``s``, the last row ``-a_j / s^(n-1-j)``)."""
    total = arb(n - 1) * ipow(arb(s), 2)
    for j, v in enumerate(a):
        total += ipow(arb(v.value.abs_upper()) / ipow(arb(s), n - 1 - j), 2)
    return arb(total.sqrt().abs_upper())


def _bounds(ac: Sequence, n: int, ts: float, point: bool) -> tuple[int, tuple[arb, ...]]:
    """The truncation order and ``(norm_f, norm_g, norm_c, tail_f, tail_g)`` over the piece, in
    the coordinates ``S^-1 A S``, ``S = diag(s^i)``, ``s`` the power of 2 that makes the tail's
    bound at ``delta = 0`` smallest (a determinant is the same in any coordinates; a companion
    matrix with small roots and large coefficients has a large norm that balancing removes)."""
    best = None
    for k in range(-8, 12):
        s = 2.0**k
        norm_a = _scaled_norm(ac[:n], n, s)
        if not norm_a.is_finite():
            raise PieceTooWide
        x = norm_a * arb(ts)
        if not x < MAX_TA:
            continue
        K = _order(norm_a, ts, point)
        shrink = arb(s) ** (n - 1)
        tail_g = x ** (K + 1) * x.exp() / math.factorial(K + 2) / shrink
        tail_f = x ** (K + 1) * x.exp() / math.factorial(K + 2) * norm_a
        norm_f = norm_a * x.exp()
        norm_g = x.exp() * arb(n).sqrt() / shrink
        norm_c = _frobenius([v.value * arb(s) ** i for i, v in enumerate(ac[n:])])
        up = [arb(v.abs_upper()) for v in (norm_f, norm_g, norm_c, tail_f, tail_g)]
        m = up[0]
        m2 = m + up[1] * up[2]
        cost = ((m + up[3]) ** n - m**n) + ((m2 + up[3] + up[4] * up[2]) ** n - m2**n)
        if best is None or float(cost.upper()) < best[0]:
            best = (float(cost.upper()), K, tuple(up))
    if best is None:  # no scaling brings T ||A|| under MAX_TA: the plain one says why
        _order(_scaled_norm(ac[:n], n, 1.0), ts, point)
        raise PieceTooWide
    return best[1], best[2]


def _frobenius(values: Sequence[arb], extra: int = 0) -> arb:
    total = arb(extra)
    for v in values:
        total += ipow(arb(v.abs_upper()), 2)
    return arb(total.sqrt().abs_upper())


def plant_enclosure(box: ParameterBox, ts: float, lower: Sequence[float],
                    upper: Sequence[float]) -> PlantEnclosure:
    """The delta-domain plant at the centre of ``[lower, upper]`` and its gradients over it.

    Parameters
    ----------
    box : ParameterBox
        The plant model and its parameters (the piece may lie outside the box, for a scaled box).
    ts : float
        Sample time, s.
    lower, upper : sequence of float
        The piece, in the box's name order.

    Returns
    -------
    PlantEnclosure

    Raises
    ------
    ParameterError
        If a coefficient is not rational in the parameters, or ``ts`` is too long against the
        plant's fastest mode at a point (see :data:`MAX_TA`).
    PieceTooWide
        When the enclosure over a piece is not finite, or ``T ||A||`` may pass :data:`MAX_TA`
        in it: a smaller piece may do.
    """
    Qp, kRp = _coefficients(box)
    n, p = box.plant.n, box.dimension
    lo = [Fraction(float(a)) for a in lower]
    hi = [Fraction(float(b)) for b in upper]
    mid = [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
    rad = [(b - a) / 2 for a, b in zip(lo, hi, strict=True)]
    # the piece, as balls with unit gradients
    balls = [arb(_arb(m), _arb(r)) if r else _arb(m) for m, r in zip(mid, rad, strict=True)]
    one = Dual.const(1, p)
    duals = [Dual(b, [arb(1) if j == i else arb(0) for j in range(p)]) for i, b in enumerate(balls)]
    ac = _monic([_evaluate(q, duals, one) for q in Qp], [_evaluate(r, duals, one) for r in kRp], n)
    point = not any(rad)
    K, bounds = _bounds(ac, n, ts, point)
    Dp, Np = delta_polynomials(n, K, ts)
    Dd = [_evaluate(d, ac, one) for d in Dp]
    Nd = [_evaluate(x, ac, one) for x in Np]
    dD = [[Dd[i].grad[j] for i in range(n + 1)] for j in range(p)]
    dN = [[Nd[i].grad[j] for i in range(n)] for j in range(p)]
    # the centre, as exact points
    centre = [_arb(m) for m in mid]
    ac0 = _monic([_evaluate(q, centre, arb(1)) for q in Qp],
                 [_evaluate(r, centre, arb(1)) for r in kRp], n)
    D0 = [_evaluate(d, ac0, arb(1)) for d in Dp]
    N0 = [_evaluate(x, ac0, arb(1)) for x in Np]
    return PlantEnclosure(D0, N0, dD, dN, tuple(float(m) for m in mid),
                          tuple(float(r) for r in rad), *bounds, K)
