"""Zero exclusion on a vertical line: the stability margin per frequency, float and rigorous.

On the line ``lambda = -beta + j omega`` the value set of a
:class:`~quietloop.analysis._characteristic._family.CharacteristicFamily` at scale ``m``
excludes 0 iff some unit direction ``n`` gives
``-n.c > m sum_i max(w_i^+ n.g_i, -w_i^- n.g_i) + max_j n.v_j(m)``.

* :func:`margin_curve` evaluates the largest excluded scale ``m*(omega)`` in
  floats (closed form for an affine family, bisection on ``m`` otherwise).
* :func:`certify_line` proves exclusion at one scale over a whole frequency
  range with ball arithmetic: each interval ``[omega]`` is enclosed in
  centred (mean-value) form, ``f([omega]) in f(omega_m) + f'([omega]) [-d, d]``,
  with ``f'`` evaluated on the interval; an interval whose lower bound of the
  separation is not positive is bisected.  The same intervals give the
  winding of the reference member's ``chi`` (the separating direction keeps
  it in an open half-plane, so each interval's phase change is the principal
  difference of its end values).
* :func:`witness_offsets` gives the parameter offsets at the smallest scale where 0 enters
  the value set at one point (a linear programme, or its closed form on an edge).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from flint import acb, arb
from scipy.optimize import linprog

from ._balls import interval_ball, offset_ball
from ._family import CharacteristicFamily
from ._margin_kernel import best_direction_at

__all__ = ["LineCertificate", "certify_line", "margin_curve", "support_candidates",
           "witness_offsets"]


def support_candidates(c: np.ndarray, g: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
    """Unit directions to try, shape (len(c), K), with their negatives.

    The normals of every edge of the value set are among them, so that the test "some
    direction separates" is exact: the zonotope's edges are normal to its generators ``g``,
    and the edges of the hull of the control points ``extra`` are normal to differences of
    two of them (the value set is their Minkowski sum, whose edges are the parts' edges).
    Also tried: the generators and points themselves, ``-c``, 1 and j.
    """
    cols = [np.ones_like(c), 1j * np.ones_like(c), -c]
    for i in range(g.shape[1]):
        cols += [1j * g[:, i], g[:, i]]
    if extra is not None:
        for i in range(extra.shape[1]):
            cols += [1j * extra[:, i], extra[:, i]]
        for i, j in itertools.combinations(range(extra.shape[1]), 2):
            cols.append(1j * (extra[:, i] - extra[:, j]))
    n = np.stack(cols, axis=1)
    mag = np.abs(n)
    n = np.where(mag > 0, n / np.where(mag > 0, mag, 1), 1.0)
    return np.concatenate([n, -n], axis=1)


def _proj(n: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``n . z`` for complex numbers seen as plane vectors."""
    return (np.conj(n) * z).real


def _affine_margin(vals: dict, fam: CharacteristicFamily) -> tuple[np.ndarray, np.ndarray]:
    c, g = vals["c"], vals["g"]
    n = support_candidates(c, g)
    num = -_proj(n, c[:, None])
    pr = _proj(n[:, :, None], g[:, None, :])
    h = np.maximum(fam.w_plus * pr, -fam.w_minus * pr).sum(axis=2)
    # a direction along which the set has no extent separates only with a real gap: at the
    # frequency where a segment-like set passes through 0, such an edge normal gives 0/0
    size = (np.abs(c) + np.abs(g) @ np.maximum(fam.w_plus, fam.w_minus))[:, None]
    flat = h <= 1e-13 * size
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(~flat, num / h, np.where(num > 1e-12 * size, np.inf, -np.inf))
    best = np.argmax(ratio, axis=1)
    m = np.maximum(ratio[np.arange(len(c)), best], 0.0)
    m = np.where(np.abs(c) == 0, 0.0, m)
    return m, n[np.arange(len(c)), best]


def _pieces(vals: dict, fam: CharacteristicFamily, m: np.ndarray | float) -> list[np.ndarray]:
    """The nonlinear part's control points at scale ``m``, one (len, points) array per piece.

    An affine family has one piece with no points.
    """
    if fam.affine:
        return [np.zeros((len(vals["c"]), 0), dtype=complex)]
    hull = fam.hull(vals["v"], m)
    return [hull[:, j, :] for j in range(hull.shape[1])]


def _excluded(vals: dict, fam: CharacteristicFamily, m: np.ndarray) -> np.ndarray:
    """Float test at per-point scale ``m``: for every piece some candidate direction separates."""
    c, g = vals["c"], vals["g"]
    out = np.ones(len(c), dtype=bool)
    wide = np.abs(g) @ np.maximum(fam.w_plus, fam.w_minus)
    for v in _pieces(vals, fam, m):
        n = support_candidates(c, g, v)
        num = -_proj(n, c[:, None])
        pr = _proj(n[:, :, None], g[:, None, :])
        h = m[:, None] * np.maximum(fam.w_plus * pr, -fam.w_minus * pr).sum(axis=2)
        if v.shape[1]:
            h = h + np.max(_proj(n[:, :, None], v[:, None, :]), axis=2)
        # separation by a rounding-level gap is no separation: where the set is (nearly) a
        # segment through 0, the direction normal to it gives num and h both at rounding level
        size = np.abs(c) + m * wide + (np.max(np.abs(v), axis=1) if v.shape[1] else 0.0)
        out &= np.any(num > h + 1e-12 * size[:, None], axis=1)
    return out


def margin_curve(fam: CharacteristicFamily, omega: np.ndarray, beta: float = 0.0,
                 m_max: float = 1e6) -> np.ndarray:
    """``m*(omega)``: the largest scale whose value set at ``-beta + j omega`` excludes 0.

    Parameters
    ----------
    fam : CharacteristicFamily
    omega : ndarray
        Frequencies in rad/s.
    beta : float
        Shift of the line (decay rate), 1/s.
    m_max : float
        Cap for frequencies where no finite scale reaches 0.

    Returns
    -------
    ndarray
        Float values (not rigorous); ``m_max`` where the cap is reached.
    """
    s = -beta + 1j * np.asarray(omega, dtype=float)
    vals = fam.evaluate(s)
    if fam.affine:
        return np.minimum(_affine_margin(vals, fam)[0], m_max)
    lo, hi = np.zeros(s.size), np.full(s.size, m_max)
    ok0 = _excluded(vals, fam, lo)
    okmax = _excluded(vals, fam, hi)
    lo = np.where(ok0, lo, 0.0)
    # bisection to 1e-8 absolute (the proofs start a relative 1e-3 below the estimate)
    for _ in range(min(60, max(20, math.ceil(math.log2(max(m_max, 1.0) / 1e-8))))):
        mid = np.where(np.isfinite(hi), 0.5 * (lo + hi), 2 * lo + 1)
        ok = _excluded(vals, fam, mid)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    out = np.where(okmax, m_max, lo)
    return np.where(ok0, out, 0.0)


def best_direction(fam: CharacteristicFamily, s: complex, m: float) -> list[complex]:
    """Per piece, the candidate direction with the most slack at one point (float)."""
    if fam.affine:
        tau, P = fam.coefficients()
        return [best_direction_at(P, tau, fam.w_plus, fam.w_minus, -s.real, s.imag, m)]
    vals = fam.evaluate(np.array([s]))
    c, g = vals["c"], vals["g"]
    out = []
    for v in _pieces(vals, fam, m):
        n = support_candidates(c, g, v)[0]
        num = -_proj(n, c[0])
        pr = _proj(n[:, None], g[0][None, :])
        h = m * np.maximum(fam.w_plus * pr, -fam.w_minus * pr).sum(axis=1)
        if v.shape[1]:
            h = h + np.max(_proj(n[:, None], v[0][None, :]), axis=1)
        scale = np.abs(c[0]) + m * np.sum(np.abs(g[0]) * np.maximum(fam.w_plus, fam.w_minus)) + 1e-300
        out.append(complex(n[np.argmax((num - h) / scale)]))
    return out


@dataclass(frozen=True)
class LineCertificate:
    """Outcome of :func:`certify_line`.

    Attributes
    ----------
    excluded : bool
        True when every interval was proved free of zeros of the value set.
    intervals : int
        Intervals accepted (or tried, when it failed).
    winding : float
        Phase change of the reference member's ``chi`` from ``omega = 0`` to
        the top of the range (valid when ``excluded``).
    failed_at : float or None
        Centre of an interval that could not be certified.
    top_value : complex
        ``chi`` of the reference member at the top point.
    winding_ball : arb or None
        The same phase change as a ball: each interval's principal difference of ball
        values of the reference member at its ends, summed in ball arithmetic (rounding of
        the values, the divisions, the arguments and the sum all covered).
    top_ball : acb or None
        ``chi`` of the reference member at the top point, as a ball.
    """

    excluded: bool
    intervals: int
    winding: float
    failed_at: float | None
    top_value: complex
    winding_ball: arb | None = None
    top_ball: acb | None = None
    top_point: float = 0.0


def _lower_separation(fam: CharacteristicFamily, tau: list[float], rows: list, beta: float,
                      lo: float, hi: float, directions: list[complex], m: float) -> arb:
    """Rigorous lower bound of ``min over pieces of -n_j.c - h_j(n_j, m)`` over ``omega in [lo, hi]``."""
    mid = 0.5 * (lo + hi)
    half = offset_ball(lo, hi, mid)  # omega - mid, exactly from the endpoints
    s_mid = acb(arb(-beta), arb(mid))
    s_box = acb(arb(-beta), interval_ball(lo, hi))
    at_mid = fam.ball_rows(s_mid)
    slope = fam.ball_rows(s_box, derivative=True)
    p = len(fam.generators)
    _, points, D = fam.shape
    mm = arb(m)
    worst_total = None
    for j, n in enumerate(directions):
        nr, ni = arb(n.real), arb(n.imag)

        def dot(z: acb, nr: arb = nr, ni: arb = ni) -> arb:
            return nr * z.real + ni * z.imag

        # d/d omega = j d/d lambda: the mean-value enclosure of n.f over the interval
        def val(r: int, dot=dot) -> arb:
            return dot(at_mid[r]) + dot(acb(0, 1) * slope[r]) * half

        total = -val(0)
        for i in range(p):
            x = val(1 + i)
            t1, t2 = arb(fam.w_plus[i]) * x, -arb(fam.w_minus[i]) * x
            total -= mm * (t1 if t1.upper() >= t2.upper() else t2)
        worst = None
        for point in range(points):
            first = 1 + p + (j * points + point) * D
            y = mm * val(first)
            for k in range(2, D + 1):
                y += mm**k * val(first + k - 1)
            if worst is None or y.upper() > worst.upper():
                worst = y
        if worst is not None:
            total -= worst
        if worst_total is None or total.lower() < worst_total.lower():
            worst_total = total
    return worst_total


def certify_line(fam: CharacteristicFamily, m: float, beta: float, omega_top: float, *,
                 start: int = 48, max_intervals: int = 20000,
                 min_width: float = 1e-12) -> LineCertificate:
    """Prove 0 outside the value set at scale ``m`` on ``-beta + j[0, omega_top]``.

    Parameters
    ----------
    fam : CharacteristicFamily
    m : float
        Scale of the box about the reference point (0: the reference member only).
    beta : float
        Shift of the line, 1/s.
    omega_top : float
        Top of the frequency range, rad/s.
    start : int
        Initial number of intervals (geometric near 0, then uniform).
    max_intervals : int
        Give up (``excluded=False``) after this many intervals.
    min_width : float
        Relative width below which an interval is not split further.

    Returns
    -------
    LineCertificate
    """
    tau, rows = fam.arb_coefficients()
    edges = np.unique(np.concatenate([
        [0.0], np.geomspace(omega_top * 1e-6, omega_top, start // 2),
        np.linspace(0.0, omega_top, start // 2 + 1)]))
    stack = [(float(a), float(b)) for a, b in itertools.pairwise(edges)][::-1]
    accepted: list[tuple[float, float]] = []
    tried = 0
    while stack:
        lo, hi = stack.pop()
        tried += 1
        if tried > max_intervals:
            return LineCertificate(False, tried, float("nan"), 0.5 * (lo + hi), 0j)
        n = best_direction(fam, complex(-beta, 0.5 * (lo + hi)), m)
        sep = _lower_separation(fam, tau, rows, beta, lo, hi, n, m)
        if sep.lower() > 0:
            accepted.append((lo, hi))
            continue
        if hi - lo <= min_width * max(hi, 1.0):
            return LineCertificate(False, tried, float("nan"), 0.5 * (lo + hi), 0j)
        mid = 0.5 * (lo + hi)
        stack += [(mid, hi), (lo, mid)]
    pts = np.array([accepted[0][0]] + [b for _, b in accepted])
    c = fam.nominal(-beta + 1j * pts)
    dphi = np.angle(c[1:] / c[:-1])
    # the separating direction keeps chi of every member, the reference's too, in an open
    # half-plane over each interval: its phase change there is the principal difference of its
    # end values, here enclosed in balls (an end value near 0 gives a wide ball, never a wrong one)
    ends = [fam.ball_rows(acb(arb(-beta), arb(float(w))), count=1)[0] for w in pts]
    turn = arb(0)
    for a, b in itertools.pairwise(ends):
        turn += (b / a).arg()
    return LineCertificate(True, len(accepted), float(np.sum(dphi)), None, complex(c[-1]),
                           turn, ends[-1], float(pts[-1]))


def witness_offsets(fam: CharacteristicFamily, beta: float, omega: float) -> dict | None:
    """The parameter offsets at the smallest scale where 0 enters the value set at one point.

    A linear programme: minimize m subject to ``c + sum delta_i g_i = 0``,
    ``-m w_i^- <= delta_i <= m w_i^+`` (affine part; the bilinear part is held
    at the nominal).  Returns ``{"scale": m, "offsets": {name: delta}}``.
    """
    vals = fam.evaluate(np.array([complex(-beta, omega)]))
    c, g = vals["c"][0], vals["g"][0]
    p = g.size
    if p == 0:
        return None
    closed = _edge_offsets(vals, fam)
    if closed is not None:
        return closed
    # variables: delta (p), m; minimize m
    A_eq = np.vstack([np.concatenate([g.real, [0.0]]), np.concatenate([g.imag, [0.0]])])
    b_eq = -np.array([c.real, c.imag])
    scale = np.max(np.abs(A_eq)) or 1.0
    A_ub = np.zeros((2 * p, p + 1))
    A_ub[:p, :p] = np.eye(p)
    A_ub[:p, p] = -fam.w_plus
    A_ub[p:, :p] = -np.eye(p)
    A_ub[p:, p] = -fam.w_minus
    res = linprog(np.concatenate([np.zeros(p), [1.0]]), A_ub=A_ub, b_ub=np.zeros(2 * p),
                  A_eq=A_eq / scale, b_eq=b_eq / scale, bounds=[(None, None)] * p + [(0, None)],
                  method="highs")
    if not res.success:
        return None
    return {"scale": float(res.x[p]), "offsets": dict(zip(fam.names, res.x[:p].tolist(),
                                                          strict=True))}


def _edge_offsets(vals: dict, fam: CharacteristicFamily) -> dict | None:
    """The LP of :func:`witness_offsets` in closed form, when the optimum is on an edge.

    With ``n`` the separating direction of the closed-form margin ``m`` (an edge normal,
    perpendicular to one generator ``g_k``), every other offset sits at the end of its
    interval that ``n`` picks, and ``delta_k`` closes the remaining (tangential) gap.  None
    when ``n`` is not an edge normal, ``delta_k`` falls outside its interval, or the residual
    is not at rounding level (the LP decides then).
    """
    m_arr, n_arr = _affine_margin(vals, fam)
    m, n = float(m_arr[0]), complex(n_arr[0])
    c, g = complex(vals["c"][0]), vals["g"][0]
    if not (0 < m < math.inf):
        return None
    pr = (np.conj(n) * g).real
    size = abs(c) + float(np.abs(g) @ np.maximum(fam.w_plus, fam.w_minus))
    k = int(np.argmin(np.abs(pr) / np.maximum(np.abs(g), 1e-300)))
    if abs(pr[k]) > 1e-9 * abs(g[k]):
        return None
    delta = np.where(pr > 0, m * fam.w_plus, -m * fam.w_minus)
    t = 1j * n
    tk = (np.conj(t) * g[k]).real
    if tk == 0:
        return None
    rest = np.delete(np.arange(g.size), k)
    need = -(np.conj(t) * c).real - float((np.conj(t) * g[rest]).real @ delta[rest])
    delta[k] = need / tk
    slack = 1e-9 * m * max(fam.w_plus[k], fam.w_minus[k], 1e-300)
    if not (-m * fam.w_minus[k] - slack <= delta[k] <= m * fam.w_plus[k] + slack):
        return None
    delta[k] = min(max(delta[k], -m * fam.w_minus[k]), m * fam.w_plus[k])
    if abs(c + complex(delta @ g)) > 1e-9 * size:
        return None
    return {"scale": m, "offsets": dict(zip(fam.names, delta.tolist(), strict=True))}
