"""Ball arithmetic on a family's rows: enclosures of their values, and balls for intervals.

* :class:`BallRows` -- the rows of a
  :class:`~quietloop.analysis._characteristic._family.CharacteristicFamily` as ball
  polynomials per delay, built once and evaluated at complex balls;
* :func:`ball_values` -- the same enclosures from the coefficient balls directly;
* :func:`interval_ball`, :func:`offset_ball` -- a frequency interval, and its offsets from a
  midpoint, as balls built from the exact endpoints.
"""

from __future__ import annotations

from flint import acb, acb_poly, arb

__all__ = ["BallRows", "ball_values", "interval_ball", "offset_ball"]


def interval_ball(lo: float, hi: float) -> arb:
    """A ball holding every real of ``[lo, hi]``, built from the exact endpoints (no float
    midpoint or width enters: their rounding would be uncovered)."""
    return arb(lo).union(arb(hi))


def offset_ball(lo: float, hi: float, mid: float) -> arb:
    """A ball holding ``omega - mid`` for every ``omega`` in ``[lo, hi]``, for the mean-value form
    ``f(mid) + f'([lo, hi]) (omega - mid)``; ``mid`` is any float (its rounding is covered)."""
    return (arb(lo) - arb(mid)).union(arb(hi) - arb(mid))


class BallRows:
    """The rows of a family as ball polynomials per delay, for repeated ball evaluation.

    Row ``r`` is ``sum_k p_rk(lambda) e^{-lambda tau_k}``; its derivative is
    ``sum_k (p_rk' - tau_k p_rk)(lambda) e^{-lambda tau_k}``.  Both polynomials are built once
    (``acb_poly``, evaluated by Horner's rule in C), so that an evaluation costs a few
    microseconds per row instead of a Python loop over the coefficients.  The values
    enclose the same functions as :func:`ball_values` (the same coefficient balls); the
    radii differ by rounding only.

    Parameters
    ----------
    rows : list
        ``[row][delay][power]`` arb coefficients (:meth:`~._family.CharacteristicFamily.arb_coefficients`).
    tau : list of float
        The delays.
    """

    def __init__(self, rows: list[list[list[arb]]], tau: list[float]) -> None:
        self.tau = list(tau)
        self.count = len(rows)
        self.value: list[list[tuple[int, acb_poly]]] = []
        self.slope: list[list[tuple[int, acb_poly]]] = []
        for row in rows:
            vals, slopes = [], []
            for k, coeffs in enumerate(row):
                if not coeffs:
                    continue
                poly = acb_poly(list(coeffs))
                vals.append((k, poly))
                d = poly.derivative()
                slopes.append((k, d - poly * acb(arb(self.tau[k])) if self.tau[k] else d))
            self.value.append(vals)
            self.slope.append(slopes)

    def __call__(self, s: acb, derivative: bool = False, count: int | None = None) -> list[acb]:
        """Enclosures of the first ``count`` rows (all by default), or of their d/dlambda.

        Parameters
        ----------
        s : acb
            The point (a ball: the enclosure holds over all of it).
        derivative : bool, optional
            d/dlambda instead of the values.
        count : int, optional
            Only the first rows.

        Returns
        -------
        list of acb
        """
        exps = [(-s * arb(t)).exp() if t else acb(1) for t in self.tau]
        table = self.slope if derivative else self.value
        out = []
        for terms in table[: self.count if count is None else count]:
            total = acb(0)
            for k, poly in terms:
                total += poly(s) * exps[k]
            out.append(total)
        return out


def ball_values(rows: list[list[list[arb]]], tau: list[float], s: acb,
                derivative: bool = False) -> list[acb]:
    """Enclosures of every row (or its d/dlambda) at the complex ball ``s``."""
    deg = max((len(c) for row in rows for c in row), default=1)
    powers = [acb(1)]
    for _ in range(deg):
        powers.append(powers[-1] * s)
    exps = [(-s * arb(t)).exp() if t else acb(1) for t in tau]
    out = []
    for row in rows:
        total = acb(0)
        for k, coeffs in enumerate(row):
            if not coeffs:
                continue
            val = sum((c * powers[i] for i, c in enumerate(coeffs)), acb(0))
            if derivative:
                dval = sum((c * i * powers[i - 1] for i, c in enumerate(coeffs) if i), acb(0))
                val = dval - arb(tau[k]) * val if tau[k] else dval
            total += val * exps[k]
        out.append(total)
    return out
