"""Compiled float sweep of the stability margin ``m*(omega)`` of an affine family.

The float estimate of the certificate (:func:`~quietloop.analysis._characteristic._float_margin.float_margin`)
evaluates the family's characteristic function on a grid of some thousand frequencies, then
refines the lowest minima and the frequencies where a segment-like value set passes through 0.
In numpy each refinement step is a call on arrays of one element, and the estimate cost
0.1-0.3 s; here the same computation is one compiled pass per stage:

* :func:`rows_at` -- every row (the reference member ``c`` and the generators ``g_i``) at
  ``-beta + j omega``: the powers of ``lambda`` shared by every row and delay, times
  ``e^{-lambda tau}`` per delay;
* :func:`margins_at` -- the closed-form ``m*(omega)`` of the zonotope at each point (the
  formula of :func:`~quietloop.analysis._characteristic._valueset._affine_margin`, which stays as the readable
  reference the tests compare with);
* :func:`refine_crossings` -- the root of ``Im(conj(g_i) c)`` in each bracket (bisection with
  the Illinois step) and the margin there;
* :func:`bounded_minimum` -- the bounded Brent minimisation of scipy's
  ``minimize_scalar(method="bounded")``, step for step, on the compiled margin;
* :func:`sweep_candidates` -- after the sweep, the lowest grid minima and the sign changes of
  ``Im(conj(g_i) c)`` that the two refinements start from.

Only floats: nothing here is a proof (the rigorous sweep is
:func:`~quietloop.analysis._characteristic._valueset.certify_line`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["bounded_minimum", "margins_at", "refine_crossings", "rows_at", "sweep", "sweep_candidates"]


@njit(cache=True, nogil=True, inline="always")
def _magnitude(zr: float, zi: float) -> float:
    """``|zr + j zi|``: the square root of the sum of squares, ``math.hypot`` where the squares
    would overflow or underflow (the same value to the last bit or two, at a third of the cost)."""
    a = math.sqrt(zr * zr + zi * zi)
    if a > 1e-150 and a < 1e150:
        return a
    return math.hypot(zr, zi)


@njit(cache=True, nogil=True)
def _scratch(P: np.ndarray) -> np.ndarray:
    """Scratch for :func:`_rows_point` and :func:`_margin`: the powers of ``s`` (real and
    imaginary parts), then the generators' parts and magnitudes (rows 4 to 6)."""
    return np.empty((7, max(P.shape[2], P.shape[0])))


@njit(cache=True, nogil=True)
def _rows_point(P: np.ndarray, tau: np.ndarray, s: complex, out: np.ndarray,
                work: np.ndarray) -> None:
    """Every row at ``s`` into ``out`` (``work`` from :func:`_scratch`).

    The powers of ``s`` are formed once and shared by every row and delay: each polynomial is
    then two real dot products with its real coefficients (instead of a complex Horner step a
    coefficient, three times the flops), summed in increasing powers.
    """
    R, K, n1 = P.shape
    pr, pi = work[0], work[1]
    pr[0], pi[0] = 1.0, 0.0
    sr, si = s.real, s.imag
    for i in range(1, n1):
        pr[i] = pr[i - 1] * sr - pi[i - 1] * si
        pi[i] = pr[i - 1] * si + pi[i - 1] * sr
    for r in range(R):
        out[r] = 0.0
    # a delay that is an exact integer multiple j of the first nonzero one (the estimator's
    # h, 2h, 3h) takes its exponential as the j-th power of that one's
    base = 0.0
    z = 1.0 + 0.0j
    for k in range(K):
        if tau[k] == 0.0:
            e = 1.0 + 0.0j
        elif base == 0.0:
            base = tau[k]
            z = np.exp(-s * base)
            e = z
        else:
            j = round(tau[k] / base)
            if j >= 2 and j <= 8 and tau[k] == j * base:
                e = z
                for _ in range(j - 1):
                    e = e * z
            else:
                e = np.exp(-s * tau[k])
        for r in range(R):
            ar, ai = 0.0, 0.0
            for i in range(n1):
                c = P[r, k, i]
                ar += c * pr[i]
                ai += c * pi[i]
            out[r] += complex(ar, ai) * e


@njit(cache=True, nogil=True)
def rows_at(P: np.ndarray, tau: np.ndarray, beta: float, omega: np.ndarray) -> np.ndarray:
    """Every row of the family at ``-beta + j omega``, shape ``(len(omega), rows)``.

    Parameters
    ----------
    P : ndarray, shape (rows, delays, N + 1)
        Float coefficients
        (:meth:`~quietloop.analysis._characteristic._family.CharacteristicFamily.coefficients`).
    tau : ndarray
        The delays, s.
    beta : float
        Shift of the line, 1/s.
    omega : ndarray
        Frequencies, rad/s.

    Returns
    -------
    ndarray of complex
    """
    out = np.empty((omega.size, P.shape[0]), dtype=np.complex128)
    work = _scratch(P)
    for j in range(omega.size):
        _rows_point(P, tau, complex(-beta, omega[j]), out[j], work)
    return out


@njit(cache=True, nogil=True, inline="always")
def _split(v: np.ndarray, p: int, work: np.ndarray) -> tuple[float, float, float]:
    """The generators' real and imaginary parts and magnitudes into ``work[4:7]``; returns
    ``(Re c, Im c, |c|)`` of the reference member ``c = v[0]``."""
    c = v[0]
    for i in range(p):
        g = v[1 + i]
        work[4, i] = g.real
        work[5, i] = g.imag
        work[6, i] = _magnitude(g.real, g.imag)
    return c.real, c.imag, _magnitude(c.real, c.imag)


@njit(cache=True, nogil=True, inline="always")
def _direction(d: int, cr: float, ci: float, cm: float, work: np.ndarray) -> tuple[float, float]:
    """Candidate direction ``d``: ``1, j, -c/|c|`` and ``j g_i/|g_i|, g_i/|g_i|``
    (``d = 0, 1, 2`` and ``3 + 2 i``, ``4 + 2 i``); the zonotope's edge normals are among them.
    A zero vector gives ``1``."""
    if d == 0:
        return 1.0, 0.0
    if d == 1:
        return 0.0, 1.0
    if d == 2:
        return (-cr / cm, -ci / cm) if cm > 0 else (1.0, 0.0)
    k = (d - 3) >> 1
    a = work[6, k]
    if not a > 0:
        return 1.0, 0.0
    if (d - 3) & 1 == 0:
        return -work[5, k] / a, work[4, k] / a  # j g
    return work[4, k] / a, work[5, k] / a


@njit(cache=True, nogil=True, inline="always")
def _support(nr: float, ni: float, wp: np.ndarray, wm: np.ndarray,
             work: np.ndarray) -> tuple[float, float]:
    """``(h(n), h(-n))``: the support of the zonotope's generator part at unit scale."""
    h_pos, h_neg = 0.0, 0.0
    for i in range(wp.size):
        proj = nr * work[4, i] + ni * work[5, i]
        if proj >= 0:
            h_pos += wp[i] * proj
            h_neg += wm[i] * proj
        else:
            h_pos -= wm[i] * proj
            h_neg -= wp[i] * proj
    return h_pos, h_neg


@njit(cache=True, nogil=True)
def _margin(v: np.ndarray, wp: np.ndarray, wm: np.ndarray, m_max: float,
            work: np.ndarray) -> float:
    """``m*`` at one point from its row values ``v = (c, g_1, ..., g_p)``.

    The directions tried are those of :func:`_direction`, each with its negative (the edge
    normals of the zonotope are among them); the negative of a direction has the opposite
    projections, so both are scored from one pass.  ``work`` as from :func:`_scratch`.
    """
    p = wp.size
    cr, ci, cm = _split(v, p, work)
    size = cm
    for i in range(p):
        size += work[6, i] * max(wp[i], wm[i])
    flat_tol, gap_tol = 1e-13 * size, 1e-12 * size
    best = -math.inf
    for d in range(3 + 2 * p):
        nr, ni = _direction(d, cr, ci, cm, work)
        num = -(nr * cr + ni * ci)
        h_pos, h_neg = _support(nr, ni, wp, wm, work)
        if h_pos <= flat_tol:
            ratio = math.inf if num > gap_tol else -math.inf
        else:
            ratio = num / h_pos
        best = max(best, ratio)
        if h_neg <= flat_tol:
            ratio = math.inf if -num > gap_tol else -math.inf
        else:
            ratio = -num / h_neg
        best = max(best, ratio)
    m = max(best, 0.0)
    if cr == 0.0 and ci == 0.0:
        m = 0.0
    return min(m, m_max)


@njit(cache=True, nogil=True)
def sweep(P: np.ndarray, tau: np.ndarray, wp: np.ndarray, wm: np.ndarray, beta: float,
          omega: np.ndarray, m_max: float) -> tuple[np.ndarray, np.ndarray]:
    """``m*(omega)`` and the row values at each frequency, in one pass.

    Parameters
    ----------
    P, tau, wp, wm, beta, omega, m_max
        As in :func:`margins_at`.

    Returns
    -------
    (ndarray, ndarray)
        The margins, and the rows as :func:`rows_at` gives them.
    """
    m = np.empty(omega.size)
    rows = np.empty((omega.size, P.shape[0]), dtype=np.complex128)
    work = _scratch(P)
    for j in range(omega.size):
        _rows_point(P, tau, complex(-beta, omega[j]), rows[j], work)
        m[j] = _margin(rows[j], wp, wm, m_max, work)
    return m, rows


@njit(cache=True, nogil=True)
def margins_at(P: np.ndarray, tau: np.ndarray, wp: np.ndarray, wm: np.ndarray, beta: float,
               omega: np.ndarray, m_max: float) -> np.ndarray:
    """``m*(omega)`` of an affine family at each frequency (floats, capped at ``m_max``).

    Parameters
    ----------
    P, tau : ndarray
        As in :func:`rows_at`.
    wp, wm : ndarray
        One-sided widths of the parameters (upper, lower).
    beta : float
        Shift of the line, 1/s.
    omega : ndarray
        Frequencies, rad/s.
    m_max : float
        Cap.

    Returns
    -------
    ndarray
    """
    out = np.empty(omega.size)
    v = np.empty(P.shape[0], dtype=np.complex128)
    work = _scratch(P)
    for j in range(omega.size):
        _rows_point(P, tau, complex(-beta, omega[j]), v, work)
        out[j] = _margin(v, wp, wm, m_max, work)
    return out


@njit(cache=True, nogil=True)
def _margin_one(P, tau, wp, wm, beta, x, m_max, v, work):
    _rows_point(P, tau, complex(-beta, x), v, work)
    return _margin(v, wp, wm, m_max, work)


@njit(cache=True, nogil=True)
def _cross(P, tau, beta, x, i, v, work):
    _rows_point(P, tau, complex(-beta, x), v, work)
    g = v[1 + i]
    c = v[0]
    return (g.real * c.imag - g.imag * c.real)  # Im(conj(g) c)


@njit(cache=True, nogil=True)
def refine_crossings(P: np.ndarray, tau: np.ndarray, wp: np.ndarray, wm: np.ndarray,
                     beta: float, m_max: float, gen: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray) -> tuple[float, float]:
    """The lowest margin at the zeros of ``Im(conj(g_i) c)`` in the brackets ``[lo, hi]``.

    Parameters
    ----------
    P, tau, wp, wm, beta, m_max
        As in :func:`margins_at`.
    gen : ndarray of int
        The generator ``i`` of each bracket.
    lo, hi : ndarray
        The brackets (a sign change of the grid values).

    Returns
    -------
    (float, float)
        ``(m, omega)`` of the lowest margin found (``(inf, nan)`` for no bracket).
    """
    v = np.empty(P.shape[0], dtype=np.complex128)
    work = _scratch(P)
    best_m, best_w = math.inf, math.nan
    for b in range(lo.size):
        a, c = lo[b], hi[b]
        i = gen[b]
        fa, fc = _cross(P, tau, beta, a, i, v, work), _cross(P, tau, beta, c, i, v, work)
        if fa == 0.0 or fc == 0.0 or (fa > 0) == (fc > 0):
            x = a if abs(fa) <= abs(fc) else c  # no bracket in the single-point rounding
        else:
            xtol = 1e-14 * max(1.0, c)
            side = 0
            x = a
            for _ in range(200):
                if c - a <= xtol:
                    break
                x = (a * fc - c * fa) / (fc - fa)
                if not (a < x < c):
                    x = 0.5 * (a + c)
                fx = _cross(P, tau, beta, x, i, v, work)
                if fx == 0.0:
                    break
                if (fx > 0) == (fc > 0):
                    c, fc = x, fx
                    if side == -1:
                        fa *= 0.5
                    side = -1
                else:
                    a, fa = x, fx
                    if side == 1:
                        fc *= 0.5
                    side = 1
        mx = _margin_one(P, tau, wp, wm, beta, x, m_max, v, work)
        if mx < best_m:
            best_m, best_w = mx, x
    return best_m, best_w


@njit(cache=True, nogil=True)
def bounded_minimum(P: np.ndarray, tau: np.ndarray, wp: np.ndarray, wm: np.ndarray,
                    beta: float, m_max: float, x1: float, x2: float,
                    xatol: float) -> tuple[float, float]:
    """Minimum of ``m*(omega)`` on ``[x1, x2]``: scipy's bounded Brent method, compiled.

    Parameters
    ----------
    P, tau, wp, wm, beta, m_max
        As in :func:`margins_at`.
    x1, x2 : float
        The bounds.
    xatol : float
        Absolute tolerance in omega.

    Returns
    -------
    (float, float)
        ``(m, omega)`` at the minimum found.
    """
    v = np.empty(P.shape[0], dtype=np.complex128)
    work = _scratch(P)
    sqrt_eps = math.sqrt(2.2e-16)
    golden = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = x1, x2
    fulc = a + golden * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = _margin_one(P, tau, wp, wm, beta, x, m_max, v, work)
    fu = math.inf
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    for _ in range(500):
        if abs(xf - xm) <= (tol2 - 0.5 * (b - a)):
            break
        golden_step = True
        if abs(e) > tol1:
            golden_step = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if (abs(p) < abs(0.5 * q * r)) and (p > q * (a - xf)) and (p < q * (b - xf)):
                rat = p / q
                x = xf + rat
                if ((x - a) < tol2) or ((b - x) < tol2):
                    si = 1.0 if xm - xf >= 0 else -1.0
                    rat = tol1 * si
            else:
                golden_step = True
        if golden_step:
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden * e
        si = 1.0 if rat >= 0 else -1.0
        x = xf + si * max(abs(rat), tol1)
        fu = _margin_one(P, tau, wp, wm, beta, x, m_max, v, work)
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if (fu <= fnfc) or (nfc == xf):
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif (fu <= ffulc) or (fulc == xf) or (fulc == nfc):
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
    return fx, xf


@njit(cache=True, nogil=True)
def best_direction_at(P: np.ndarray, tau: np.ndarray, wp: np.ndarray, wm: np.ndarray,
                      beta: float, x: float, m: float) -> complex:
    """The candidate direction with the most slack at ``-beta + j x`` and scale ``m``.

    The candidates of :func:`margins_at`; the slack is ``(-n.c - m h(n)) / size``.  Used by
    the rigorous sweep to pick the direction it then checks in ball arithmetic (any direction
    is sound there; this one is the likeliest to succeed).

    Parameters
    ----------
    P, tau, wp, wm, beta
        As in :func:`margins_at`.
    x : float
        Frequency, rad/s.
    m : float
        Scale.

    Returns
    -------
    complex
        A unit direction.
    """
    v = np.empty(P.shape[0], dtype=np.complex128)
    work = _scratch(P)
    _rows_point(P, tau, complex(-beta, x), v, work)
    p = wp.size
    cr, ci, cm = _split(v, p, work)
    best, best_n = -math.inf, 1.0 + 0.0j
    for d in range(3 + 2 * p):
        nr, ni = _direction(d, cr, ci, cm, work)
        num = -(nr * cr + ni * ci)
        h_pos, h_neg = _support(nr, ni, wp, wm, work)
        if num - m * h_pos > best:
            best, best_n = num - m * h_pos, complex(nr, ni)
        if -num - m * h_neg > best:
            best, best_n = -num - m * h_neg, complex(-nr, -ni)
    return best_n


@njit(cache=True, nogil=True)
def member_newton(P: np.ndarray, tau: np.ndarray, offsets: np.ndarray, s0: complex,
                  max_steps: int = 50) -> tuple[complex, bool]:
    """Newton's method for a zero of the affine member ``c + sum_i offsets_i g_i`` from ``s0``.

    Parameters
    ----------
    P, tau
        As in :func:`rows_at` (the affine rows only: reference member, then generators).
    offsets : ndarray
        The member's offsets, one per generator.
    s0 : complex
        Start.
    max_steps : int, optional
        Steps at most.

    Returns
    -------
    (complex, bool)
        The last iterate, and whether it converged: a step below ``1e-13 max(1, |s|)``, or
        the last step below ``1e-10 max(1, |s|)`` (rounding-level oscillation).
    """
    _, K, n1 = P.shape
    p = offsets.size
    # the member's own coefficients: one polynomial per delay
    C = np.empty((K, n1))
    for k in range(K):
        for i in range(n1):
            acc = P[0, k, i]
            for j in range(p):
                acc += offsets[j] * P[1 + j, k, i]
            C[k, i] = acc
    s = s0
    for _ in range(max_steps):
        f = 0.0 + 0.0j
        d = 0.0 + 0.0j
        for k in range(K):
            val = C[k, n1 - 1] + 0.0j
            der = 0.0 + 0.0j
            for i in range(n1 - 2, -1, -1):
                der = der * s + val
                val = val * s + C[k, i]
            e = np.exp(-s * tau[k]) if tau[k] != 0.0 else 1.0 + 0.0j
            f += val * e
            d += (der - tau[k] * val) * e
        if d == 0:
            return s, False
        step = f / d
        s = s - step
        if abs(step) <= 1e-13 * max(1.0, abs(s)):
            return s, True
    # rounding can keep the last steps just above 1e-13: settled is settled
    return s, bool(abs(step) <= 1e-10 * max(1.0, abs(s)))


@njit(cache=True, nogil=True, inline="always")
def _sign_change(rows: np.ndarray, i: int, j: int) -> bool:
    """``Im(conj(g_i) c)`` changes its strict sign between grid points ``j`` and ``j + 1``."""
    a = rows[j, 1 + i].real * rows[j, 0].imag - rows[j, 1 + i].imag * rows[j, 0].real
    b = rows[j + 1, 1 + i].real * rows[j + 1, 0].imag - rows[j + 1, 1 + i].imag * rows[j + 1, 0].real
    return (a > 0 and b < 0) or (a < 0 and b > 0)


@njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _scale_needed(rows: np.ndarray, i: int, j: int, wp: np.ndarray, wm: np.ndarray) -> float:
    """The scale the offset along ``g_i`` alone would need to reach 0 from ``c`` at grid point
    ``j`` (``inf`` where ``g_i`` vanishes or the quotient is undefined)."""
    c, g = rows[j, 0], rows[j, 1 + i]
    den = g.real * g.real + g.imag * g.imag
    along = -(c.real * g.real + c.imag * g.imag) / den  # -Re(c / g)
    x = along / wp[i] if along >= 0 else -along / wm[i]
    return math.inf if (math.isnan(x) or den == 0.0) else x


@njit(cache=True, nogil=True, error_model="numpy")
def sweep_candidates(m: np.ndarray, rows: np.ndarray, wp: np.ndarray, wm: np.ndarray,
                     keep: int, per_generator: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the float estimate refines after the sweep, in one compiled pass over its grid.

    Parameters
    ----------
    m : ndarray
        ``m*`` on the grid (:func:`sweep`).
    rows : ndarray of complex, shape (len(m), 1 + p)
        The row values there (reference member, then generators).
    wp, wm : ndarray
        One-sided widths of the parameters.
    keep : int
        Minima to return.
    per_generator : int
        Sign changes to return at most per generator.

    Returns
    -------
    (ndarray, ndarray, ndarray)
        * the ``keep`` lowest grid minima, lowest first, ties by index: among the interior
          points no higher than both neighbours, the two ends and the lowest point;
        * for each sign change of ``Im(conj(g_i) c)`` between grid points ``j`` and ``j + 1``
          (the value set's line passes through 0 there), its generator ``i``, and
        * its index ``j``; per generator the ``per_generator`` with the smallest scale that
          the offset along ``g_i`` alone would need at either end, in generator order.
    """
    F = m.size
    p = wp.size
    # the pool of minima, ranked by (m, index)
    lo = int(np.argmin(m))
    pool = np.zeros(F, dtype=np.bool_)
    pool[0] = True
    pool[F - 1] = True
    pool[lo] = True
    for j in range(1, F - 1):
        if m[j] <= m[j - 1] and m[j] <= m[j + 1]:
            pool[j] = True
    where = np.flatnonzero(pool)
    order = np.argsort(m[where], kind="mergesort")
    cands = where[order[:keep]]
    gens = np.empty(p * per_generator, dtype=np.int64)
    idx = np.empty(p * per_generator, dtype=np.int64)
    count = 0
    js = np.empty(max(F - 1, 0), dtype=np.int64)
    rank = np.empty(max(F - 1, 0))
    for i in range(p):
        changes = 0
        for j in range(F - 1):
            if _sign_change(rows, i, j):
                js[changes] = j
                rank[changes] = min(_scale_needed(rows, i, j, wp, wm),
                                    _scale_needed(rows, i, j + 1, wp, wm))
                changes += 1
        best = np.argsort(rank[:changes], kind="mergesort")[:per_generator]
        for t in range(best.size):
            gens[count] = i
            idx[count] = js[best[t]]
            count += 1
    return cands, gens[:count], idx[:count]
