"""Where a family's zeros can lie, and how many the reference member has right of a line.

Works on a :class:`~quietloop.analysis._characteristic._family.CharacteristicFamily` only:

* :func:`family_cutoff` -- ``Omega`` beyond which no member has a root (ball-checked);
* :func:`winding_count` -- the reference member's zeros right of ``-beta`` (argument principle,
  from the phase change the float sweep records);
* :func:`winding_count_ball` -- the same count in ball arithmetic, from a line certificate;
* :func:`reference_abscissa` -- the reference member's rightmost zero, by bisection on that
  count (a float search, not a proof).

The zero-exclusion engine that uses them is :mod:`quietloop.analysis._characteristic._exclusion`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from flint import acb, arb

from ..._errors import QuietloopError
from ._family import CharacteristicFamily
from ._float_margin import search_cutoff
from ._margin_kernel import member_newton, rows_at

__all__ = ["family_cutoff", "reference_abscissa", "winding_count", "winding_count_ball"]


def family_cutoff(fam: CharacteristicFamily, m: float, beta: float) -> float:
    """``Omega``: no member at scale <= ``m`` has a root with ``Re >= -beta``, ``|lambda| >= Omega``.

    The inequality ``L Omega^N > sum_i C_i Omega^i`` is checked in ball arithmetic, ``L`` the
    lower bound of the principal coefficient (:meth:`~._family.CharacteristicFamily.lead_lower`);
    ``inf`` when ``L`` is not positive (no cutoff holds at that scale).
    """
    lead = fam.lead_lower(m)
    if not lead.lower() > 0:  # some member's principal term may vanish: no cutoff exists
        return math.inf
    C = [c / lead for c in fam.coefficient_bounds(m, beta)]
    N = fam.order
    Cf = [float(c.upper()) for c in C]
    # R^N - sum C_i R^i has one positive root (one sign change); bracket it on a log scale
    def excess(logR: float) -> float:
        R = math.exp(logR)
        return 1.0 - math.fsum(c * R ** (i - N) for i, c in enumerate(Cf))

    lo, hi = -50.0, 1.0
    while excess(hi) <= 0:
        hi += 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):  # adjacent floats: later steps change nothing
            break
        lo, hi = (lo, mid) if excess(mid) > 0 else (mid, hi)
    omega = math.exp(hi) * 1.001 + 1e-9
    R = arb(omega)
    rest = sum((C[i] * R**i for i in range(N)), arb(0))
    if not (R**N - rest).lower() > 0:  # pragma: no cover - the bracket above guarantees it
        raise QuietloopError(f"cutoff check failed at Omega={omega:g}")
    return omega


def winding_count(fam: CharacteristicFamily, beta: float, omega_cut: float,
                   winding: float, top_value: complex) -> float:
    """Zeros of the reference member in ``Re > -beta`` (argument principle, see module doc)."""
    N = fam.order
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    theta = math.asin(max(-1.0, min(1.0, beta / omega_cut)))
    s_top = complex(-beta, top)
    phi = float(np.angle(top_value / s_top**N))
    return N * (math.pi + 2 * theta) / (2 * math.pi) + (phi - winding) / math.pi


def winding_count_ball(fam: CharacteristicFamily, beta: float, line: Any) -> arb:
    """:func:`winding_count` in ball arithmetic from a :class:`~._valueset.LineCertificate`.

    The phase change up the line is the certificate's ball sum; the arc's share and the phase
    left at the top are taken at the top point itself (``-beta + j top``, its modulus the
    arc's radius), so no float rounding enters the count: 0 is proved when the ball lies in
    ``(-1/4, 1/4)``.
    """
    N = fam.order
    s_top = acb(arb(-beta), arb(line.top_point))
    radius = abs(s_top)
    theta = (arb(beta) / radius).asin()
    phi = (line.top_ball / s_top**N).arg()
    pi = arb.pi()
    return N * (pi + 2 * theta) / (2 * pi) + (phi - line.winding_ball) / pi


def reference_abscissa(fam: CharacteristicFamily, floor: float, *, tol: float = 1e-2) -> float:
    """The rightmost zero's real part of the reference member, known to be at least ``floor``.

    A float search on the characteristic function alone: bisection on the line ``Re = x``
    with the zero count right of it (the argument principle on the sweep's grid) to ``tol``,
    then Newton from the deepest dip of ``|chi|`` on the line just left of the zero.  A few
    milliseconds where the loop's rightmost roots (eigenvalues of a discretised generator)
    take 0.1-1 s; used to grade designs whose reference member is unstable (not a proof).

    Parameters
    ----------
    fam : CharacteristicFamily
    floor : float
        A value the abscissa is known to reach (e.g. ``-beta`` where zeros lie right of
        ``-beta``), 1/s.
    tol : float, optional
        Bisection width before Newton, 1/s (relative above 1).

    Returns
    -------
    float
        The abscissa, 1/s; NaN when no zero lies right of ``floor``.
    """
    tau, P = fam.coefficients()
    p = len(fam.generators)

    def right_of(x: float) -> tuple[float, np.ndarray, np.ndarray]:
        cut = search_cutoff(fam, 0.0, -x)
        top = math.sqrt(max(cut**2 - x**2, 1.0))
        w = fam.frequency_grid(top)
        c = rows_at(P[:1], tau, -x, w)[:, 0]
        if np.any(c == 0):
            return math.nan, w, c
        turn = float(np.sum(np.angle(c[1:] / c[:-1])))
        return winding_count(fam, -x, math.hypot(top, x), turn, complex(c[-1])), w, c

    lo = float(floor)
    count, w, c = right_of(lo)
    if not count >= 0.5:
        return math.nan
    hi = max(search_cutoff(fam, 0.0, 0.0), lo + 1.0)
    best = (w, c)
    while hi - lo > tol * max(1.0, abs(lo)):
        mid = 0.5 * (lo + hi)
        count, w, c = right_of(mid)
        if count >= 0.5 or not math.isfinite(count):
            lo, best = mid, (w, c)
        else:
            hi = mid
    w, c = best
    mag = np.abs(c)
    dips = np.flatnonzero((mag[1:-1] <= mag[:-2]) & (mag[1:-1] <= mag[2:])) + 1
    dips = np.union1d(dips, [0, int(np.argmin(mag))])
    slack = tol * max(1.0, abs(lo), abs(hi))
    found = []
    # rank the dips by the distance to a zero that the local slope predicts, |c| / |dc/domega|
    slope = np.abs(np.gradient(c, w))
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(slope > 0, mag / slope, np.inf)
    for j in dips[np.argsort(reach[dips], kind="stable")[:6]]:  # Newton from the nearest ones
        s, ok = member_newton(P[: 1 + p], tau, np.zeros(p), complex(lo, float(w[j])))
        # a zero counted just right of the line may lie just left of it (the grid resolves
        # the phase of a zero that close only roughly): any zero of the member from floor
        # to hi qualifies, and the rightmost one found is the answer
        if ok and float(floor) - slack <= s.real <= hi + slack:
            found.append(float(s.real))
    return max(found) if found else 0.5 * (lo + hi)
