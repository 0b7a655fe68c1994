"""The grid intervals the floats do not pass with room: ball arithmetic, else splitting.

An interval of the argument-principle test
(:func:`~quietloop.analysis._certificate._argument.certified_points`) whose float margin is
within :data:`~._argument_taylor.RECHECK` times its rounding terms is decided in ball
arithmetic (:class:`_Ball`: python-flint ``arb``/``acb`` at 128 bits, exact coefficients,
delays and offsets; no float bound enters); one that fails there, or on the floats, is split in
8 (:func:`_split`), recursively.
"""

from __future__ import annotations

import flint
import numpy as np
from flint import acb, acb_poly, arb, arb_poly

from .._characteristic._family import CharacteristicFamily
from ._argument_taylor import _TINY, _U, _combine, _passes, _steps

#: bits of the ball arithmetic of the re-check
_PREC = 128


class _Ball:
    """One member in ball arithmetic (exact coefficients, delays and offsets; 128 bits)."""

    def __init__(self, fam: CharacteristicFamily, point: np.ndarray, reference: np.ndarray) -> None:
        self.tau = [float(t) for t in fam.delays]
        with flint.ctx.workprec(_PREC):
            offsets = [arb(float(x)) - arb(float(r)) for x, r in zip(point, reference, strict=True)]
            rows = [q.terms() for q in (fam.nominal, *fam.generators)]
            self.polys, self.absolute = [], []
            for t in self.tau:
                coeffs: list[arb] = []
                for r, terms in enumerate(rows):
                    poly = terms.get(t)
                    if poly is None:
                        continue
                    scale = arb(1) if r == 0 else offsets[r - 1]
                    for i, c in enumerate(poly.coeffs()):
                        while len(coeffs) <= i:
                            coeffs.append(arb(0))
                        coeffs[i] += scale * arb(c)
                self.polys.append(acb_poly([acb(c) for c in coeffs]))
                self.absolute.append(arb_poly([c.abs_upper() for c in coeffs]))

    def values(self, omega: float) -> tuple[acb, acb]:
        """``chi(j omega)`` and ``d chi / d lambda`` there, as balls."""
        s = acb(0, arb(omega))
        val, der = acb(0), acb(0)
        for t, poly in zip(self.tau, self.polys, strict=True):
            e = (-s * arb(t)).exp() if t else acb(1)
            pv = poly(s)
            val += pv * e
            der += (poly.derivative()(s) - arb(t) * pv) * e
        return val, der

    def second(self, omega: float) -> arb:
        """Upper bound on ``|d^2 chi / d omega^2|`` on ``[0, omega]``."""
        x = arb(omega)
        total = arb(0)
        for t, A in zip(self.tau, self.absolute, strict=True):
            d1 = A.derivative()
            total += A.derivative().derivative()(x) + 2 * arb(t) * d1(x) + arb(t) ** 2 * A(x)
        return total

    def interval(self, a: float, b: float) -> tuple[float, float] | None:
        """The phase change over ``[a, b]`` and a bound on its rounding, or None.

        Proved in ball arithmetic: the Taylor disc about an end excludes 0 (so the phase
        change is the principal argument of ``chi(b) / chi(a)``).
        """
        with flint.ctx.workprec(_PREC):
            va, da = self.values(a)
            vb, db = self.values(b)
            h = arb(b) - arb(a)
            quad = self.second(b) * h * h / 2
            if not (abs(va) - abs(da) * h - quad > 0 or abs(vb) - abs(db) * h - quad > 0):
                return None
            phase = (vb * va.conjugate()).arg()
            mid = float(phase.mid())
            return mid, float(phase.rad()) + abs(mid) * _U + _TINY


class _Point:
    """One point's offsets, and its ball member when an interval needs it."""

    def __init__(self, fam: CharacteristicFamily, delta: np.ndarray, point: np.ndarray,
                 reference: np.ndarray) -> None:
        self.fam, self.delta, self.absd = fam, delta, np.abs(delta)
        self.point, self.reference = point, reference
        self._ball: _Ball | None = None
        self.rechecked = 0

    def ball(self) -> _Ball:
        if self._ball is None:
            self._ball = _Ball(self.fam, self.point, self.reference)
        return self._ball


def _decide(pt: _Point, a: float, b: float, close: bool, depth: int) -> tuple[float, float, int] | None:
    """An interval the floats did not pass with room: ball arithmetic when it passed on the
    floats at all (``close``), else (or when that fails) splitting.  Returns the phase change,
    its rounding bound and the number of phase steps, or None."""
    if close:
        got = pt.ball().interval(a, b)
        if got is not None:
            pt.rechecked += 1
            return got[0], got[1], 1
    return _split(pt, a, b, depth)


def _split(pt: _Point, a: float, b: float, depth: int) -> tuple[float, float, int] | None:
    """Phase change of one member over ``[a, b]`` by recursive splitting in 8, or None."""
    if depth <= 0:
        return None
    w = np.linspace(a, b, 9)
    val, dval, b2, err, derr = (x[0] for x in _combine(pt.fam, pt.delta[None, :],
                                                         pt.absd[None, :], w))
    state = _passes(val, dval, b2, err, derr, np.diff(w))
    steps, bounds = _steps(val, err)
    total, bound, n = 0.0, 0.0, 0
    for k in range(8):
        if state[k] == 1:
            got = (float(steps[k]), float(bounds[k]), 1)
        else:
            got = _decide(pt, float(w[k]), float(w[k + 1]), state[k] == 2, depth - 1)
            if got is None:
                return None
        total += got[0]
        bound += got[1]
        n += got[2]
    return total, bound, n
