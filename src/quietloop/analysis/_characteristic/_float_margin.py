"""The float estimate of the stability margin ``m*`` of a family, and the cutoff it scans to.

* :func:`search_cutoff` -- the frequency range of the float searches (``Omega`` of
  :func:`~quietloop.analysis._characteristic._zero_count.family_cutoff`, in floats);
* :func:`float_margin` -- ``min m*(omega)`` and its critical frequency: a grid, the frequencies
  where a segment-like value set passes through 0, and Brent at the lowest minima.

Floats only: the proofs are in :mod:`quietloop.analysis._characteristic._exclusion` and
:mod:`quietloop.analysis._characteristic._valueset`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ._family import CharacteristicFamily
from ._margin_kernel import bounded_minimum, refine_crossings, sweep, sweep_candidates
from ._valueset import margin_curve

__all__ = ["float_margin", "search_cutoff"]

#: crossings refined per direction of a nonlinear family (the best ranked: the smallest scale
#: the offset along that direction alone would need)
MAX_CROSSINGS = 8


def search_cutoff(fam: CharacteristicFamily, m: float, beta: float) -> float:
    """``Omega`` as :func:`family_cutoff` bounds it, in floats: for the float searches.

    ``inf`` where the principal coefficient's lower bound is not positive at scale ``m``.

    The bound of :meth:`~._family.CharacteristicFamily.coefficient_bounds` evaluated in
    floats (each coefficient's magnitude, the widths at scale ``m``, ``e^{beta tau}``), its
    root found by bisection and raised by 0.1 %: the frequency range the float sweeps scan.
    It is not ball-checked (the proofs use :func:`family_cutoff`).
    """
    tau, P = fam.coefficients()
    N = fam.order
    p = len(fam.generators)
    A = np.abs(P[..., :N])  # (rows, delays, N)
    e = np.exp(beta * tau)[None, :, None]
    wmax = np.maximum(fam.w_minus, fam.w_plus)
    C = A[0] * e[0] + m * np.tensordot(wmax, A[1:1 + p], axes=1) * e[0] if p else A[0] * e[0]
    pieces, points, D = fam.shape
    if D:
        V = A[1 + p:].reshape(pieces * points, D, len(tau), N)
        powers = m ** np.arange(1, D + 1)
        C = C + np.max(np.tensordot(powers, V, axes=(0, 1)) * e[0], axis=0)
    Cf = C.sum(axis=0)
    # the principal coefficient's lower bound (1 unless a rational model made it d(p))
    k0 = int(np.flatnonzero(tau == 0.0)[0])
    g_lead = P[1:1 + p, k0, N]
    lead = P[0, k0, N] + m * float(np.minimum(fam.w_plus * g_lead, -fam.w_minus * g_lead).sum())
    if D:
        lead += float(np.min(P[1 + p:, k0, N].reshape(pieces * points, D) @ powers))
    if not lead > 0:
        return math.inf
    # L R^N - sum C_i R^i has one positive root (one sign change of its coefficients)
    roots = np.roots(np.concatenate([[lead], -Cf[::-1]]))
    real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots))].real
    top = float(np.max(real, initial=0.0))
    return top * 1.001 + 1e-9


def float_margin(fam: CharacteristicFamily, beta: float, top: float, cap: float,
                 winding: list | None = None) -> tuple[float, float]:
    """``(min m*(omega), argmin)`` over ``[0, top]``: a grid, then Brent at the lowest minima.

    An affine family runs through the compiled sweep of :mod:`._margin_kernel`; a family with a
    nonlinear part through the numpy one of :func:`~._valueset.margin_curve`.  ``winding``, a
    list, receives ``(phase change of the reference member over the grid, its value at top)``
    (the reference member's values are part of the sweep).
    """
    w = fam.frequency_grid(top)
    if fam.affine:
        tau, P = fam.coefficients()
        wp, wm = fam.w_plus, fam.w_minus
        m, vals_rows = sweep(P, tau, wp, wm, beta, w, cap)
        vals = {"c": vals_rows[:, 0], "g": vals_rows[:, 1:]}
    else:
        m = margin_curve(fam, w, beta, cap)
        vals = fam.evaluate(-beta + 1j * w)

        def at(x: float) -> float:
            return float(margin_curve(fam, np.array([x]), beta, cap)[0])
    if winding is not None:
        c = vals["c"]
        winding[:] = [float(np.sum(np.angle(c[1:] / c[:-1]))) if np.all(c != 0) else math.nan,
                      complex(c[-1])]
    rows = vals_rows if fam.affine else _directions(fam, vals)
    # the lowest grid minima; and, where the value set is (close to) a segment, m*(omega) is
    # finite only near the frequencies at which 0 lies on the segment's line: the sign changes
    # of cross(g_i, c).  Rounding makes the sign flicker where c and g_i are nearly parallel
    # (near omega = 0, where both are real), so the sign changes are ranked by the scale that
    # the offset along g_i alone would need there, and the most promising ones are refined
    wp, wm = fam.w_plus, fam.w_minus
    if not fam.affine:  # the control points' offsets at scale 1 are directions of unit width
        extra = np.ones(rows.shape[1] - 1 - wp.size)
        wp, wm = np.concatenate([wp, extra]), np.concatenate([wm, extra])
    # a nonlinear family has a direction per control point: fewer crossings refined per direction
    per = 64 if fam.affine else MAX_CROSSINGS
    cand_idx, gen, js = sweep_candidates(np.ascontiguousarray(m, dtype=float), rows, wp, wm, 4, per)
    cands = cand_idx.tolist()  # lowest first, ties by omega
    best_m, best_w = float(m[cands[0]]), float(w[cands[0]])
    if fam.affine and js.size:
        mx, x = refine_crossings(P, tau, fam.w_plus, fam.w_minus, beta, cap, gen, w[js], w[js + 1])
        if mx < best_m:
            best_m, best_w = float(mx), float(x)
    for i, j in ([] if fam.affine else zip(gen.tolist(), js.tolist(), strict=True)):
        def f(x: float, i: int = i) -> float:
            d = _directions(fam, fam.evaluate(np.array([complex(-beta, x)])))[0]
            return float((np.conj(d[1 + i]) * d[0]).imag)

        fa, fb = f(w[j]), f(w[j + 1])
        if fa == 0.0 or fb == 0.0 or np.sign(fa) == np.sign(fb):
            x = w[j] if abs(fa) <= abs(fb) else w[j + 1]  # no bracket in the single-point rounding
        else:
            x = brentq(f, w[j], w[j + 1], xtol=1e-14 * max(1.0, w[j + 1]))
        mx = at(x)
        if mx < best_m:
            best_m, best_w = mx, float(x)
    for i in cands:
        a, b = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        if b <= a:
            continue
        if fam.affine:
            fun, x = bounded_minimum(P, tau, fam.w_plus, fam.w_minus, beta, cap, a, b,
                                     1e-9 * max(1.0, b))
        else:
            res = minimize_scalar(at, bounds=(a, b), method="bounded",
                                  options={"xatol": 1e-9 * max(1.0, b)})
            fun, x = res.fun, res.x
        if fun < best_m:
            best_m, best_w = float(fun), float(x)
    return best_m, best_w


def _directions(fam: CharacteristicFamily, vals: dict) -> np.ndarray:
    """``[c, g_1 … g_p, v_1(1) … v_K(1)]`` per point: the reference value and the directions the
    value set extends along (generators, and each control point's offset at scale 1).

    Where the value set is (close to) a segment, 0 can reach it only near the frequencies at
    which these directions turn parallel to ``c``: for a nonlinear family too (e.g. a plant
    whose ``Q(j omega)`` and ``k`` are real, where every member's value is a real combination
    of the same two complex numbers), which a grid alone misses.
    """
    hull = fam.hull(vals["v"], 1.0).reshape(len(vals["c"]), -1)
    return np.column_stack([vals["c"], vals["g"], hull])
