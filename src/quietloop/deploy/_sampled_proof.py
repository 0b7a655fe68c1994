"""Zero exclusion and the winding count of the sampled loop on a circle, over pieces of a box.

The loop's characteristic function on ``|z| = rho`` is ``z^{L n_s} T^{n + n_c} G(theta)``
(:mod:`~quietloop.deploy._sampled_terms`).  Two proofs are made of it, both in arb:

* **the winding count** of one member: arcs of ``theta in [0, pi]`` are split until ``G``'s ball
  over each arc excludes 0; then the argument's change over the arc is the principal argument of
  ``G(theta_hi) / G(theta_lo)`` (a disk that excludes 0 subtends less than pi), and the sum,
  doubled by conjugate symmetry, is ``2 pi`` times the number of zeros of ``G`` inside.  The
  loop is Schur stable (every eigenvalue inside ``|z| < rho``) exactly when that number is
  ``n + n_c``;
* **zero exclusion over a piece** of the box: with ``G(theta, q) in G(theta, q0) + sum_j
  dG/dq_j(theta, piece) (q_j - q0_j)`` (the integral form of the mean-value theorem; the
  gradient's ball encloses its values over the piece), plus the series' tail, 0 is excluded when
  ``Re(u G(q0)) > sum_j rho_j |Re(u dG/dq_j)| + tail`` for ``u`` the direction of ``G(q0)``
  (the zonotope of the linear part, projected).  A failing pair is split where it fails: the
  arc when the arc's own width dominates, else the piece across the parameter that moves ``G``
  most there.  Zeros move continuously with the parameters and ``det(zI - A_loop)`` is monic,
  so no member's eigenvalue crosses the circle: one member's count holds for all.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from flint import acb, acb_mat, arb, ctx

from .._uncertainty import ParameterBox
from ._sampled_plant import PieceTooWide, PlantEnclosure, plant_enclosure
from ._sampled_terms import ControllerTerms

__all__ = ["ExclusionResult", "exclude", "winding_count"]

#: working precision (bits): the delta polynomials at |delta| ~ 2/T hold products near 1e12
PREC = 128
#: narrowest arc before a piece is called undecidable there
MIN_ARC = 1e-12
#: arcs of the first partition, per unit of the buffer's length (the delays' oscillation in theta)
ARCS_PER_LAG = 6
MIN_ARCS = 64


@dataclass
class _Arcs:
    """Evaluations of the controller's part on arcs and at points of one circle (cached)."""

    terms: ControllerTerms
    rho: float
    ts: float
    cache: dict = field(default_factory=dict)

    def at(self, lo: float, hi: float) -> tuple:
        key = (lo, hi)
        got = self.cache.get(key)
        if got is None:
            theta = arb(0.5 * (lo + hi), 0.5 * (hi - lo)) if hi > lo else arb(lo)
            z = acb(0, theta).exp() * arb(self.rho)
            delta = (z - 1) / arb(self.ts)
            a, b = self.terms.at(z, delta)
            got = (delta, arb(delta.abs_upper()), a, b)
            self.cache[key] = got
        return got

    def row(self, lo: float, hi: float, n: int) -> tuple:
        """``[a delta^0 .. a delta^n, -b delta^0 .. -b delta^{n-1}]`` over the arc, with upper
        bounds of ``|delta|``, ``|a|``, ``|b|`` (floats)."""
        key = ("row", lo, hi)
        got = self.cache.get(key)
        if got is None:
            delta, abs_d, a, b = self.at(lo, hi)
            pw = [acb(1)]
            for _ in range(n):
                pw.append(pw[-1] * delta)
            entries = [a * x for x in pw] + [-(b * x) for x in pw[:n]]
            got = (entries, float(abs_d.upper()), float(arb(a.abs_upper()).upper()),
                   float(arb(b.abs_upper()).upper()))
            self.cache[key] = got
        return got


def _values(enc: PlantEnclosure, arc: tuple, gradients: bool = True) -> tuple[acb, list[acb], arb]:
    """``G`` at the piece's centre over the arc, its gradients over the piece (when asked), and
    the tail."""
    delta, abs_d, a, b = arc
    n = enc.n
    pw = [acb(1)]
    for _ in range(n):
        pw.append(pw[-1] * delta)
    D = sum((c * pw[i] for i, c in enumerate(enc.D0)), acb(0))
    N = sum((c * pw[i] for i, c in enumerate(enc.N0)), acb(0))
    G0 = D * a - N * b
    grads = []
    for dDj, dNj in zip(enc.dD if gradients else (), enc.dN if gradients else (), strict=True):
        gD = sum((c * pw[i] for i, c in enumerate(dDj)), acb(0))
        gN = sum((c * pw[i] for i, c in enumerate(dNj)), acb(0))
        grads.append(gD * a - gN * b)
    eps_d, eps_n = enc.remainder(abs_d)
    tail = eps_d * arb(a.abs_upper()) + eps_n * arb(b.abs_upper())
    return G0, grads, tail


#: relative enlargement of the float projections, covering their rounding: each is a handful of
#: operations on float copies of arb's midpoints and radii, each exact to 2^-53 relative
SAFETY = 1e-12


def _piece_matrix(enc: PlantEnclosure) -> acb_mat:
    """Columns ``[D0; N0]`` then ``[dD_j; dN_j]``: ``W @ C`` gives ``G(q0)`` and each gradient."""
    n, p = enc.n, len(enc.dD)
    C = acb_mat(2 * n + 1, p + 1)
    for col, (D, N) in enumerate([(enc.D0, enc.N0), *zip(enc.dD, enc.dN, strict=True)]):
        for i, c in enumerate(D):
            C[i, col] = c
        for i, c in enumerate(N):
            C[n + 1 + i, col] = c
    return C


def _tails(enc: PlantEnclosure, abs_d: np.ndarray, abs_a: np.ndarray,
           abs_b: np.ndarray) -> np.ndarray:
    """The series' tail per arc (floats, enlarged): ``eps_D |a| + eps_N |b|``."""
    n = enc.n
    nf, ng, nc = (float(x.upper()) for x in (enc.norm_f, enc.norm_g, enc.norm_c))
    tf, tg = float(enc.tail_f.upper()), float(enc.tail_g.upper())
    m = abs_d + nf
    eps_d = m**n * np.expm1(n * np.log1p(tf / m))
    m2 = m + ng * nc
    eps_n = m2**n * np.expm1(n * np.log1p((tf + tg * nc) / m2)) + eps_d
    return (eps_d * abs_a + eps_n * abs_b) * (1 + 1e-9)


def _batch_test(enc: PlantEnclosure, C: acb_mat, rows: list[tuple]) -> tuple[np.ndarray, ...]:
    """Zero exclusion on each arc: ``ok``, the arc's share of the failure, each parameter's.

    ``G`` and its gradients come from one product of ball matrices (arb); the projection on
    the best of a few directions (that of ``G(q0)`` and those normal to each gradient) is in
    floats, enlarged by :data:`SAFETY`.
    """
    p = len(enc.dD)
    W = acb_mat([r[0] for r in rows])
    R = (W * C).tolist()
    k = len(rows)
    mid = np.empty((k, p + 1), dtype=complex)
    rad = np.empty((k, p + 1))
    for i, row in enumerate(R):
        for j, e in enumerate(row):
            mid[i, j] = complex(e)
            rad[i, j] = float(e.rad())
    info = np.array([r[1:] for r in rows])
    tail = _tails(enc, info[:, 0], info[:, 1], info[:, 2])
    radius = np.asarray(enc.radius, dtype=float)
    G0, g = mid[:, 0], mid[:, 1:]
    # candidate directions: G0's, and normal to each gradient (both sides of it)
    phis = [np.angle(G0)]
    for j in range(p):
        if radius[j]:
            base = np.angle(g[:, j])
            phis += [base + np.pi / 2, base - np.pi / 2]
    best = np.full(k, -np.inf)
    best_shares = np.zeros((k, p))
    for phi in phis:
        u = np.exp(-1j * phi)
        shares = radius * (np.abs((u[:, None] * g).real) + rad[:, 1:])
        val = (u * G0).real - rad[:, 0] - shares.sum(axis=1) - tail
        size = np.abs(G0) + rad[:, 0] + shares.sum(axis=1) + tail
        val = val - SAFETY * size
        better = val > best
        best = np.where(better, val, best)
        best_shares[better] = shares[better]
    ok = best > 0
    ok &= np.isfinite(best)
    arc_part = rad[:, 0] + tail
    return ok, arc_part, best_shares


def _first_arcs(terms: ControllerTerms) -> list[tuple[float, float]]:
    count = max(MIN_ARCS, ARCS_PER_LAG * max(terms.buffer_len, 1))
    edges = np.linspace(0.0, math.pi, count + 1)
    edges[-1] = math.pi
    return [(float(a), float(b)) for a, b in itertools.pairwise(edges)]


def winding_count(box: ParameterBox, terms: ControllerTerms, point: np.ndarray, rho: float,
                  max_arcs: int = 200_000) -> tuple[int | None, list[tuple[float, float]]]:
    """The proved number of zeros of ``G`` inside ``|z| < rho`` for one member.

    Parameters
    ----------
    box : ParameterBox
    terms : ControllerTerms
    point : ndarray
        The member, in the box's name order.
    rho : float
        The circle's radius.
    max_arcs : int, optional
        Give up (None) past this many arcs.

    Returns
    -------
    count : int or None
        None when a zero lies on (or too near) the circle.
    arcs : list of (float, float)
        The arcs on which ``G`` was proved nonzero.
    """
    old = ctx.prec
    ctx.prec = PREC
    try:
        enc = plant_enclosure(box, terms.ts, point, point)
        arcs = _Arcs(terms, rho, terms.ts)
        todo = list(reversed(_first_arcs(terms)))
        done: list[tuple[float, float]] = []
        while todo:
            lo, hi = todo.pop()
            G0, _, tail = _values(enc, arcs.at(lo, hi), gradients=False)
            if arb(G0.abs_lower()) > tail:
                done.append((lo, hi))
                continue
            if hi - lo < MIN_ARC or len(done) + len(todo) > max_arcs:
                return None, done
            mid = 0.5 * (lo + hi)
            todo.extend([(mid, hi), (lo, mid)])
        total = arb(0)
        for lo, hi in done:
            g_lo = _values(enc, arcs.at(lo, lo), gradients=False)[0]
            g_hi = _values(enc, arcs.at(hi, hi), gradients=False)[0]
            total += (g_hi / g_lo).arg()
        k = round(float(total.mid()) / math.pi)
        if not abs(total - k * arb.pi()) < arb.pi() / 4:
            return None, done
        return k, done
    finally:
        ctx.prec = old


@dataclass(frozen=True)
class ExclusionResult:
    """The outcome of zero exclusion over a box.

    Attributes
    ----------
    proved : bool
        0 excluded on the circle for every member of the box.
    pieces : int
        Pieces of the box checked.
    arcs : int
        (piece, arc) tests made.
    share_proved : float
        Share of the box's volume on which exclusion was proved (1 when ``proved``).
    budget : str or None
        What ran out, when not proved: ``"pieces"``, ``"time"`` or ``"undecidable"`` (an arc
        narrower than :data:`MIN_ARC` on a point-sized piece: a zero on the circle, likely).
    worst : ndarray or None
        The centre of the piece that failed last.
    """

    proved: bool
    pieces: int
    arcs: int
    share_proved: float
    budget: str | None
    worst: np.ndarray | None


def exclude(box: ParameterBox, terms: ControllerTerms, lower: np.ndarray, upper: np.ndarray,
            rho: float, arcs0: list[tuple[float, float]], *, max_pieces: int, deadline: float,
            tick: Callable[[int], None] | None = None) -> ExclusionResult:
    """Prove that no member of ``[lower, upper]`` has a loop zero on ``|z| = rho``.

    Parameters
    ----------
    box : ParameterBox
    terms : ControllerTerms
    lower, upper : ndarray
        The (possibly scaled) box, in the box's name order.
    rho : float
    arcs0 : list of (float, float)
        The first partition of ``[0, pi]`` (e.g. the nominal member's winding arcs).
    max_pieces : int
        Pieces allowed.
    deadline : float
        ``time.perf_counter()`` value past which the proof gives up.
    tick : callable, optional
        Called with 1 per piece (a progress bar).

    Returns
    -------
    ExclusionResult
    """
    old = ctx.prec
    ctx.prec = PREC
    try:
        return _exclude(box, terms, np.asarray(lower, float), np.asarray(upper, float), rho,
                        arcs0, max_pieces, deadline, tick)
    finally:
        ctx.prec = old


def _exclude(box: ParameterBox, terms: ControllerTerms, lower: np.ndarray, upper: np.ndarray,
             rho: float, arcs0: list, max_pieces: int, deadline: float,
             tick: Callable[[int], None] | None) -> ExclusionResult:
    arcs = _Arcs(terms, rho, terms.ts)
    volume = float(np.prod(np.where(upper > lower, upper - lower, 1.0)))
    stack = [(lower, upper, list(arcs0))]
    pieces = tests = 0
    proved_volume = 0.0
    worst = None
    while stack:
        lo, hi, todo = stack.pop()
        pieces += 1
        if tick is not None:
            tick(1)
        if pieces > max_pieces or time.perf_counter() > deadline:
            return ExclusionResult(False, pieces - 1, tests, proved_volume / volume,
                                   "pieces" if pieces > max_pieces else "time", worst)
        try:
            enc = plant_enclosure(box, terms.ts, lo, hi)
        except PieceTooWide:  # split across the widest parameter, relative to its size
            rel = (hi - lo) / np.maximum(np.abs(hi + lo), 1e-300)
            stack.extend(_halves(lo, hi, int(np.argmax(rel)), todo))
            continue
        C = _piece_matrix(enc)
        failed: list[tuple[float, float]] = []
        blame = np.zeros(len(lo))
        batch = list(todo)
        while batch:
            tests += len(batch)
            ok, arc_part, shares = _batch_test(enc, C, [arcs.row(a, b, enc.n) for a, b in batch])
            nxt = []
            for (a, b), good, part, sh in zip(batch, ok, arc_part, shares, strict=True):
                if good:
                    continue
                if part >= sh.sum() and b - a > MIN_ARC:
                    m = 0.5 * (a + b)
                    nxt.extend([(a, m), (m, b)])
                    continue
                if not sh.any():  # a point-sized piece and an arc too narrow to split
                    return ExclusionResult(False, pieces, tests, proved_volume / volume,
                                           "undecidable", 0.5 * (lo + hi))
                failed.append((a, b))
                blame += sh
            batch = nxt
        if not failed:
            proved_volume += float(np.prod(np.where(hi > lo, hi - lo, 1.0)))
            continue
        worst = 0.5 * (lo + hi)
        stack.extend(_halves(lo, hi, int(np.argmax(blame)), failed))
    return ExclusionResult(True, pieces, tests, 1.0, None, None)


def _halves(lo: np.ndarray, hi: np.ndarray, j: int, arcs: list) -> list[tuple]:
    """The two halves of a piece across parameter ``j`` (the lower half last: popped first)."""
    mid = 0.5 * (lo[j] + hi[j])
    hi1, lo2 = hi.copy(), lo.copy()
    hi1[j], lo2[j] = mid, mid
    return [(lo2, hi, arcs), (lo, hi1, arcs)]
