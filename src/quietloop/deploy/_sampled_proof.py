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

from .._model import ParameterBox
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
#: most cached arc evaluations (each a few dozen balls)
MAX_CACHE = 100_000
#: most arcs split in one round for one piece (past it the failures go to the piece)
MAX_ARCS = 20_000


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
            if len(self.cache) > MAX_CACHE:  # a bound on memory: rows are rebuilt when needed
                self.cache.clear()
            theta = arb(0.5 * (lo + hi), 0.5 * (hi - lo)) if hi > lo else arb(lo)
            z = acb(0, theta).exp() * arb(self.rho)
            delta = (z - 1) / arb(self.ts)
            a, b = self.terms.at(z, delta)
            got = (delta, arb(delta.abs_upper()), a, b)
            self.cache[key] = got
        return got

    def row(self, lo: float, hi: float, n: int) -> tuple:
        """The rows of one arc for :func:`_batch_test`.

        ``[a delta^0 .. a delta^n, -b delta^0 .. -b delta^{n-1}]`` over the arc (for the
        gradients), at its midpoint, and their derivatives in ``theta`` over the arc (the
        centred form of ``G(q0)``: ``G(Theta) in G(theta_m) + G'(Theta) [-w/2, w/2]``), with
        the half-width and upper bounds of ``|delta|``, ``|a|``, ``|b|`` over the arc (floats).
        """
        key = ("row", lo, hi)
        got = self.cache.get(key)
        if got is None:
            delta, abs_d, a, b = self.at(lo, hi)
            if len(self.cache) > MAX_CACHE:
                self.cache.clear()
            over = _entries(a, b, delta, n)
            m = 0.5 * (lo + hi)
            zm = acb(0, arb(m)).exp() * arb(self.rho)
            dm = (zm - 1) / arb(self.ts)
            am, bm = self.terms.at(zm, dm)
            mid = _entries(am, bm, dm, n)
            if hi > lo:
                theta = arb(m, 0.5 * (hi - lo))
                z = acb(0, theta).exp() * arb(self.rho)
                _, _, da, db = self.terms.jet(z, delta)
                dz = z * acb(0, 1)  # dz / dtheta
                pw = [acb(1)]
                for _ in range(n):
                    pw.append(pw[-1] * delta)
                T = arb(self.ts)
                der = ([(da * pw[i] + (a * i * pw[i - 1] / T if i else acb(0))) * dz
                        for i in range(n + 1)]
                       + [-(db * pw[i] + (b * i * pw[i - 1] / T if i else acb(0))) * dz
                          for i in range(n)])
            else:
                der = [acb(0)] * (2 * n + 1)
            got = (over, mid, der, 0.5 * (hi - lo), float(abs_d.upper()),
                   float(arb(a.abs_upper()).upper()), float(arb(b.abs_upper()).upper()))
            self.cache[key] = got
        return got


def _entries(a: acb, b: acb, delta: acb, n: int) -> list[acb]:
    pw = [acb(1)]
    for _ in range(n):
        pw.append(pw[-1] * delta)
    return [a * x for x in pw] + [-(b * x) for x in pw[:n]]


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


def _batch_test(enc: PlantEnclosure, C: acb_mat, c0: acb_mat,
                rows: list[tuple]) -> tuple[np.ndarray, ...]:
    """Zero exclusion on each arc: ``ok``, the arc's share of the failure, each parameter's.

    ``G(q0)`` (centred in ``theta``) and the gradients come from products of ball matrices
    (arb); the projection on the best of a few directions (that of ``G(q0)`` and those normal to
    each gradient) is in floats, enlarged by :data:`SAFETY`.
    """
    p = len(enc.dD)
    R = (acb_mat([r[0] for r in rows]) * C).tolist()
    Rm = (acb_mat([r[1] for r in rows]) * C).tolist()
    Rd = (acb_mat([r[2] for r in rows]) * c0).tolist()
    k = len(rows)
    g = np.empty((k, p), dtype=complex)
    rad = np.empty((k, p + 1))
    rad_mid = np.empty((k, p))
    G0 = np.empty(k, dtype=complex)
    for i in range(k):
        e = Rm[i][0]
        G0[i] = complex(e)
        rad[i, 0] = float(e.rad()) + float(Rd[i][0].abs_upper()) * rows[i][3]
        for j, e in enumerate(R[i][1:]):
            g[i, j] = complex(e)
            rad[i, j + 1] = float(e.rad())
            rad_mid[i, j] = float(Rm[i][j + 1].rad())
    info = np.array([r[4:] for r in rows])
    tail = _tails(enc, info[:, 0], info[:, 1], info[:, 2])
    radius = np.asarray(enc.radius, dtype=float)
    # candidate directions: G0's, and normal to each gradient (both sides of it)
    phis = [np.angle(G0)]
    for j in range(p):
        if radius[j]:
            base = np.angle(g[:, j])
            phis += [base + np.pi / 2, base - np.pi / 2]
    best = np.full(k, -np.inf)
    best_shares = np.zeros((k, p))
    # the gradients' balls at the arc's midpoint are the piece's; what the arc adds is the arc's
    arc_spread = (radius * np.maximum(rad[:, 1:] - rad_mid, 0.0)).sum(axis=1)
    for phi in phis:
        u = np.exp(-1j * phi)
        lean = radius * (np.abs((u[:, None] * g).real) + rad_mid)  # the parameters' share
        spread = arc_spread
        val = (u * G0).real - rad[:, 0] - lean.sum(axis=1) - spread - tail
        size = np.abs(G0) + rad[:, 0] + lean.sum(axis=1) + spread + tail
        val = val - SAFETY * size
        better = val > best
        best = np.where(better, val, best)
        best_shares[better] = lean[better]
    ok = best > 0
    ok &= np.isfinite(best)
    # what a narrower arc would shrink: G(q0)'s ball, the tail, the gradients' balls
    arc_part = rad[:, 0] + tail + arc_spread
    return ok, arc_part, best_shares


def _centre_column(C: acb_mat) -> acb_mat:
    c0 = acb_mat(C.nrows(), 1)
    for i in range(C.nrows()):
        c0[i, 0] = C[i, 0]
    return c0


def _first_arcs(terms: ControllerTerms) -> list[tuple[float, float]]:
    count = max(MIN_ARCS, ARCS_PER_LAG * max(terms.buffer_len, 1))
    edges = np.linspace(0.0, math.pi, count + 1)
    edges[-1] = math.pi
    return [(float(a), float(b)) for a, b in itertools.pairwise(edges)]


def winding_count(box: ParameterBox, terms: ControllerTerms, point: np.ndarray, rho: float,
                  max_arcs: int = 200_000, deadline: float = math.inf,
                  ) -> tuple[int | None, list[tuple[float, float]]]:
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
    deadline : float, optional
        ``time.perf_counter()`` value past which it gives up (None).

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
        C = _piece_matrix(enc)
        c0 = _centre_column(C)
        arcs = _Arcs(terms, rho, terms.ts)
        batch = _first_arcs(terms)
        done: list[tuple[float, float]] = []
        while batch:
            ok, _, _ = _batch_test(enc, C, c0, [arcs.row(a, b, enc.n) for a, b in batch])
            nxt = []
            for (a, b), good in zip(batch, ok, strict=True):
                if good:
                    done.append((a, b))
                    continue
                if b - a < MIN_ARC or len(done) + len(nxt) > max_arcs:
                    return None, sorted(done)
                if time.perf_counter() > deadline:
                    return None, sorted(done)
                m = 0.5 * (a + b)
                nxt.extend([(a, m), (m, b)])
            batch = nxt
        done.sort()
        # G at the arcs' ends (balls), and the principal argument of each arc's ratio
        ends = sorted({t for arc in done for t in arc})
        vals = (acb_mat([arcs.row(t, t, enc.n)[1] for t in ends]) * c0).tolist()
        at = {t: v[0] for t, v in zip(ends, vals, strict=True)}
        total = arb(0)
        for lo, hi in done:
            total += (at[hi] / at[lo]).arg()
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
        c0 = _centre_column(C)
        failed: list[tuple[float, float]] = []
        blame = np.zeros(len(lo))
        batch = list(todo)
        while batch:
            if time.perf_counter() > deadline:
                return ExclusionResult(False, pieces, tests, proved_volume / volume, "time", worst)
            tests += len(batch)
            ok, arc_part, shares = _batch_test(enc, C, c0, [arcs.row(a, b, enc.n) for a, b in batch])
            nxt = []
            for (a, b), good, part, sh in zip(batch, ok, arc_part, shares, strict=True):
                if good:
                    continue
                if part >= sh.sum() and b - a > MIN_ARC and len(nxt) < MAX_ARCS:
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
