"""The float bracket of a family's decay rate ``beta*``: where ``m*(beta)`` crosses 1.

``m*(beta)``, the largest scale whose value sets exclude 0 on the line ``-beta``, is
continuous in ``beta``; ``beta*`` is where it falls to 1.  :class:`DecayExcess` sweeps each
line once (floats: :func:`~quietloop.analysis._characteristic._float_margin.float_margin`),
:func:`decay_bracket` finds a sign change of ``m*(beta) - 1`` and :func:`narrow_bracket`
narrows it.  The proof of its lower end and the witness at its upper end are
:func:`~quietloop.analysis._characteristic._exclusion.decay_bounds`'s.
"""

from __future__ import annotations

import math

from ._family import CharacteristicFamily
from ._float_margin import float_margin, search_cutoff
from ._zero_count import winding_count

__all__ = ["DecayExcess", "decay_bracket", "narrow_bracket"]


class DecayExcess:
    """``m*(beta) - 1`` in floats for :func:`~._exclusion.decay_bounds`, each line swept once.

    Parameters
    ----------
    fam : CharacteristicFamily
    known : dict, optional
        ``{beta: (m*, omega_c)}`` float margins already computed.

    Attributes
    ----------
    critical : dict of float to tuple
        ``{beta: (m*, omega_c)}`` of every line swept; ``(0, nan)`` where the reference
        member has a zero right of the line.
    """

    def __init__(self, fam: CharacteristicFamily,
                 known: dict[float, tuple[float, float]] | None) -> None:
        self.fam = fam
        self.cache: dict[float, float] = {}
        self.critical: dict[float, tuple[float, float]] = dict(known or {})

    def __call__(self, beta: float) -> float:
        """m*(beta) - 1 (float), -1 when the reference member has a root right of -beta."""
        fam, cache, critical = self.fam, self.cache, self.critical
        if beta not in cache:
            if beta in critical:
                cache[beta] = min(critical[beta][0], 2.0) - 1.0
                return cache[beta]
            # one sweep gives both m*(beta) and the reference member's zero count right of
            # the line (the cutoff of the scale-1 family bounds the reference member's too)
            omega_cut = search_cutoff(fam, 1.0, beta)
            top = math.sqrt(max(omega_cut**2 - beta**2, 1.0))
            turn: list = []
            found = float_margin(fam, beta, top, 2.0, winding=turn)
            count = winding_count(fam, beta, math.hypot(top, beta), turn[0], turn[1])
            if not abs(count) < 0.5:  # nan too: a zero of the reference member on the grid
                cache[beta], critical[beta] = -1.0, (0.0, math.nan)
            else:
                cache[beta], critical[beta] = found[0] - 1.0, found
        return cache[beta]

    def overrule(self, beta: float) -> None:
        """Record that a member has a zero right of ``-beta`` (``m*(beta) < 1``), swept or not."""
        self.cache[beta], self.critical[beta] = -1.0, (0.0, math.nan)


def decay_bracket(excess: DecayExcess, limit: float,
                   upper_hint: float | None) -> tuple[float, float, bool]:
    """``(lo, hi, open_ended)``: shifts with ``m* > 1`` at ``lo`` and ``m* <= 1`` at ``hi``.

    From the hint, stepping left until ``m* > 1``; else from 0, stepping right (or left, when
    ``m*(0) <= 1``).  ``open_ended``: ``m* > 1`` up to ``limit`` itself, which ``hi`` is then.
    """
    lo, step = 0.0, 0.25
    if upper_hint is not None and math.isfinite(upper_hint) and upper_hint < limit:
        # a member has a zero right of -upper_hint: m*(upper_hint) < 1 without a sweep
        hi = float(upper_hint)
        if excess(hi) > 0:  # the sweep missed a narrow dip: the proved member says otherwise
            excess.overrule(hi)
        gap = 0.02 * max(1.0, abs(hi))
        lo = hi - gap
        while excess(lo) <= 0:
            hi, lo, gap = lo, lo - 2 * gap, 2 * gap
    elif excess(lo) > 0:
        hi = min(step, limit)
        while excess(hi) > 0:
            if hi >= limit:
                return lo, hi, True
            lo, hi = hi, min(2 * hi + step, limit)
    else:
        hi, lo = lo, -step
        while excess(lo) <= 0:
            hi, lo = lo, 2 * lo - step
    return lo, hi, False


def narrow_bracket(excess: DecayExcess, lo: float, hi: float,
                    tol: float) -> tuple[float, float]:
    """The bracket of :func:`decay_bracket` narrowed to ``tol`` (Illinois secant steps)."""
    # m*(beta) is continuous (a minimum over omega of continuous functions): bracket its sign.
    # Secant steps (kept inside the bracket); when a step lands within a quarter of the
    # tolerance of where the secant puts the root, a probe half the tolerance across it
    # closes the bracket at once (m*(beta) is nearly linear there)
    f_lo, f_hi, kept = excess(lo), excess(hi), 0
    while hi - lo > tol:
        slope = (excess(lo) - excess(hi)) / (hi - lo)
        frac = 0.5 if hi - lo < 4 * tol else min(0.9, max(0.1, f_lo / (f_lo - f_hi)))
        mid = lo + (hi - lo) * frac
        f_mid = excess(mid)
        # Illinois: an end kept twice in a row has its value halved for the next secant, so
        # that a convex or concave m*(beta) does not pin the steps to one side
        if f_mid > 0:
            lo, f_lo = mid, f_mid
            f_hi, kept = (0.5 * f_hi if kept == 1 else f_hi), 1
        else:
            hi, f_hi = mid, f_mid
            f_lo, kept = (0.5 * f_lo if kept == -1 else f_lo), -1
        if hi - lo > tol and slope > 0 and abs(f_mid) / slope < 0.8 * tol:
            # the secant puts the root f_mid / slope from mid: probe a fifth of the tolerance
            # past it, which closes the bracket when the prediction holds
            probe = mid + math.copysign(abs(f_mid) / slope + 0.2 * tol, f_mid)
            if lo < probe < hi:
                f_probe = excess(probe)
                if f_probe > 0:
                    lo, f_lo = probe, f_probe
                else:
                    hi, f_hi = probe, f_probe
    return lo, hi
