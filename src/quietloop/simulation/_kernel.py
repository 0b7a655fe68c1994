"""Compiled inner loop of the fixed-step delay-system integrator.

The step is the linear recurrence

.. math::

    x_{k+1} = \\Phi x_k + F_k + \\sum_c \\sum_j \\Gamma^{(c)}_{j} s_c[a_{c,k} + j],

where ``Phi = expm(A dt)``, ``F_k`` is the exact contribution of the external
inputs over the step (precomputed), and the last term integrates the delayed
signals ``v_c(t) = s_c(t - tau_c)`` exactly *given* their piecewise-polynomial
interpolation through ``r`` stored grid values of ``s`` (the grid is aligned
with every delay, so these values are known): ``r = 4`` is cubic, ``r = 6``
quintic.  Stencils never straddle a breakpoint where ``s`` loses smoothness
(t = 0 and sums of delays); where a smooth piece is too short for ``r`` nodes,
the widest stencil that fits is used (``widths``, e.g. 6, then 4, then 2 =
linear on the interval itself).

For width ``w`` the weight set ``bases[w_index] + o + w - 2`` holds the
stencil whose first node is at offset ``o`` (``2 - w <= o <= 0``) from the
interval start.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["BLOCK", "abs_max_halves", "last_rough", "on_coarse_points", "run_kernel",
           "run_kernel_block", "run_kernel_stack", "saved_remainder", "stencil_offsets",
           "stencil_widths", "tone_sum", "window_columns"]


def stencil_offsets(r: int) -> tuple[int, ...]:
    """First-node offsets of the r-node stencils, in the order of the weight sets."""
    return tuple(range(2 - r, 1))


def stencil_widths(r: int) -> tuple[int, ...]:
    """Stencil widths tried in turn near breakpoints: r, then cubic, then linear."""
    return tuple(dict.fromkeys(w for w in (r, 4, 2) if w <= r))

STATUS_OK = 0
STATUS_DIVERGED = 1
STATUS_NONFINITE = 2


@njit(cache=True, nogil=True, inline="always")
def _history_stencil(i0: int, r: int) -> tuple[int, int]:
    """First node ``a`` (an index into the history, <= 0) and weight set of the stencil for an
    interval entirely in the history (t <= 0: smooth by assumption)."""
    a = i0 - (r // 2 - 1)
    if a > 1 - r:
        a = 1 - r
    return a, a - i0 + r - 2


@njit(cache=True, nogil=True, inline="always")
def _stencil(k: int, i0: int, lb: np.ndarray, rb: np.ndarray, widths: np.ndarray,
             bases: np.ndarray) -> tuple[int, int, int]:
    """First node ``a``, weight set and width of the stencil of step ``k`` for the interval
    starting at ``i0 >= 0``: the widest that fits between the breakpoints around it, centred
    where it can be (module docstring)."""
    lo = lb[i0]
    top = rb[i0]
    if top > k:
        top = k
    for iw in range(widths.shape[0]):
        w = widths[iw]
        up = top - (w - 1)
        if lo <= up or w == 2:
            a = i0 - (w // 2 - 1)
            if a < lo:
                a = lo
            if a > up:
                a = up
            return a, bases[iw] + a - i0 + w - 2, w
    return 0, 0, 0  # not reached: the last width (2) always fits


@njit(cache=True, nogil=True, inline="always")
def _saved(j: int, stride: int, save_from: int) -> bool:
    """Whether the state at index ``j`` has a row of the saved states."""
    return j >= save_from and (j - save_from) % stride == 0


@njit(cache=True, nogil=True)
def run_kernel(
    Phi: np.ndarray,  # (n, n)
    F: np.ndarray,  # (N, n) input contribution of each step
    Gam: np.ndarray,  # (variants, q, r, n) delay weights per variant, channel, node
    widths: np.ndarray,  # (nw,) stencil widths, widest first, last = 2
    bases: np.ndarray,  # (nw,) first weight set of each width
    m: np.ndarray,  # (q,) delays in steps, each >= 3
    C2: np.ndarray,  # (q, n)
    S_in: np.ndarray,  # (N + 1, q) D21 u at the grid points
    hist: np.ndarray,  # (L + 1, q) history of s at indices -L..0 (0 = left limit)
    lb: np.ndarray,  # (N + 1,) last breakpoint <= i
    rb: np.ndarray,  # (N + 1,) first breakpoint >= i + 1
    x0: np.ndarray,  # (n,)
    threshold: float,
    stride: int,
    save_from: int,  # row r of X_out is the state at index save_from + r stride
    X_out: np.ndarray,  # ((N - save_from) // stride + 1, n) saved states
    S: np.ndarray,  # (N + 1, q) delay-channel signal s at every grid point
) -> tuple[int, int]:
    """Integrate; return (status, last index reached)."""
    n = Phi.shape[0]
    q = m.shape[0]
    N = F.shape[0]
    L = hist.shape[0] - 1
    r = Gam.shape[2]
    x = x0.copy()
    xn = np.empty(n)
    for c in range(q):
        acc = S_in[0, c]
        for i in range(n):
            acc += C2[c, i] * x[i]
        S[0, c] = acc
    if save_from == 0:
        X_out[0, :] = x
    for k in range(N):
        for i in range(n):
            acc = F[k, i]
            for j in range(n):
                acc += Phi[i, j] * x[j]
            xn[i] = acc
        for c in range(q):
            i0 = k - m[c]
            if i0 + 1 <= 0:
                a, var = _history_stencil(i0, r)
                for jn in range(r):
                    val = hist[L + a + jn, c]
                    for i in range(n):
                        xn[i] += Gam[var, c, jn, i] * val
            else:
                a, var, w = _stencil(k, i0, lb, rb, widths, bases)
                for jn in range(w):
                    val = S[a + jn, c]
                    for i in range(n):
                        xn[i] += Gam[var, c, jn, i] * val
        big = 0.0
        for i in range(n):
            x[i] = xn[i]
            ax = abs(xn[i])
            if not ax < np.inf:
                if _saved(k + 1, stride, save_from):
                    X_out[(k + 1 - save_from) // stride, :] = x
                return STATUS_NONFINITE, k + 1
            if ax > big:
                big = ax
        for c in range(q):
            acc = S_in[k + 1, c]
            for i in range(n):
                acc += C2[c, i] * x[i]
            S[k + 1, c] = acc
        if _saved(k + 1, stride, save_from):
            X_out[(k + 1 - save_from) // stride, :] = x
        if big > threshold:
            return STATUS_DIVERGED, k + 1
    return STATUS_OK, N


#: plants advanced side by side by :func:`run_kernel_block` (the innermost loop: one SIMD lane
#: per plant, and a block's working set of about 2 KB a plant stays in the core's caches)
BLOCK = 32


@njit(cache=True, nogil=True)
def run_kernel_block(
    Phi: np.ndarray,  # (P, n, n)
    F: np.ndarray,  # (P or 1, N, n)
    Gam: np.ndarray,  # (P, variants, q, r, n)
    widths: np.ndarray,
    bases: np.ndarray,
    m: np.ndarray,  # (q,) shared
    C2: np.ndarray,  # (P, q, n)
    S_in: np.ndarray,  # (N + 1, q) shared
    hist: np.ndarray,  # (P or 1, L + 1, q)
    lb: np.ndarray,
    rb: np.ndarray,
    x0: np.ndarray,  # (P, n)
    threshold: float,
    stride: int,
    save_from: int,
    X_out: np.ndarray,  # (P, (N - save_from) // stride + 1, n)
    S_out: np.ndarray,  # (P, N + 1, q)
    status: np.ndarray,  # (P,) int64, written
    k_end: np.ndarray,  # (P,) int64, written
    p0: int,  # first plant of the block
    b: int,  # plants in the block (<= BLOCK)
) -> None:
    """:func:`run_kernel` for plants ``p0 .. p0 + b - 1`` side by side, plant index innermost.

    Every plant's arithmetic is :func:`run_kernel`'s, operation for operation in the same
    order (the grid, the delays and so the stencil chosen at each step are shared), so its
    numbers are bit for bit those of a run alone; only the loops are interchanged, which
    lets the compiler keep one plant per SIMD lane.  A plant whose run stops (diverged,
    non-finite) is frozen at zero and no longer written.
    """
    n = Phi.shape[1]
    q = m.shape[0]
    N = F.shape[1]
    L = hist.shape[1] - 1
    r = Gam.shape[3]
    nv = Gam.shape[1]
    PhiT = np.empty((n, n, b))
    GamT = np.empty((nv, q, r, n, b))
    C2T = np.empty((q, n, b))
    for p in range(b):
        for i in range(n):
            for j in range(n):
                PhiT[i, j, p] = Phi[p0 + p, i, j]
        for v in range(nv):
            for c in range(q):
                for jn in range(r):
                    for i in range(n):
                        GamT[v, c, jn, i, p] = Gam[p0 + p, v, c, jn, i]
        for c in range(q):
            for i in range(n):
                C2T[c, i, p] = C2[p0 + p, c, i]
    shared_f = F.shape[0] == 1
    shared_h = hist.shape[0] == 1
    x = np.empty((n, b))
    xn = np.empty((n, b))
    S = np.empty((N + 1, q, b))
    Fk = np.empty((n, b))
    alive = np.ones(b, np.bool_)
    for p in range(b):
        status[p0 + p] = STATUS_OK
        k_end[p0 + p] = N
        for i in range(n):
            x[i, p] = x0[p0 + p, i]
            if save_from == 0:
                X_out[p0 + p, 0, i] = x0[p0 + p, i]
    for c in range(q):
        for p in range(b):
            S[0, c, p] = S_in[0, c]
        for i in range(n):
            for p in range(b):
                S[0, c, p] += C2T[c, i, p] * x[i, p]
        for p in range(b):
            S_out[p0 + p, 0, c] = S[0, c, p]
    left = b
    for k in range(N):
        if shared_f:
            for i in range(n):
                for p in range(b):
                    Fk[i, p] = F[0, k, i]
        else:
            for i in range(n):
                for p in range(b):
                    Fk[i, p] = F[p0 + p, k, i]
        for i in range(n):
            for p in range(b):
                xn[i, p] = Fk[i, p]
            for j in range(n):
                for p in range(b):
                    xn[i, p] += PhiT[i, j, p] * x[j, p]
        for c in range(q):  # the stencils of run_kernel, shared by the block's plants
            i0 = k - m[c]
            if i0 + 1 <= 0:
                a, var = _history_stencil(i0, r)
                for jn in range(r):
                    for i in range(n):
                        for p in range(b):
                            val = hist[0 if shared_h else p0 + p, L + a + jn, c]
                            xn[i, p] += GamT[var, c, jn, i, p] * val
            else:
                a, var, w = _stencil(k, i0, lb, rb, widths, bases)
                for jn in range(w):
                    for i in range(n):
                        for p in range(b):
                            xn[i, p] += GamT[var, c, jn, i, p] * S[a + jn, c, p]
        for p in range(b):
            if not alive[p]:
                continue
            big = 0.0
            for i in range(n):
                ax = abs(xn[i, p])
                if not ax < np.inf:  # as run_kernel: the row saved holds x updated up to i
                    if _saved(k + 1, stride, save_from):
                        for i2 in range(n):
                            X_out[p0 + p, (k + 1 - save_from) // stride, i2] = (
                                xn[i2, p] if i2 <= i else x[i2, p])
                    status[p0 + p] = STATUS_NONFINITE
                    k_end[p0 + p] = k + 1
                    alive[p] = False
                    left -= 1
                    break
                if ax > big:
                    big = ax
            if alive[p] and big > threshold:
                status[p0 + p] = STATUS_DIVERGED
                k_end[p0 + p] = k + 1
        for i in range(n):
            for p in range(b):
                x[i, p] = xn[i, p] if alive[p] else 0.0
        for c in range(q):
            for p in range(b):
                S[k + 1, c, p] = S_in[k + 1, c]
            for i in range(n):
                for p in range(b):
                    S[k + 1, c, p] += C2T[c, i, p] * x[i, p]
        save = _saved(k + 1, stride, save_from)
        for p in range(b):
            if not alive[p]:
                continue
            for c in range(q):
                S_out[p0 + p, k + 1, c] = S[k + 1, c, p]
            if save:
                for i in range(n):
                    X_out[p0 + p, (k + 1 - save_from) // stride, i] = x[i, p]
            if status[p0 + p] == STATUS_DIVERGED:  # stopped after this step's rows, as run_kernel
                alive[p] = False
                left -= 1
                for i in range(n):
                    x[i, p] = 0.0
        if left == 0:
            return


@njit(cache=True, nogil=True)
def run_kernel_stack(
    Phi: np.ndarray,  # (P, n, n)
    F: np.ndarray,  # (P or 1, N, n): one row shared by every loop when its first axis is 1
    Gam: np.ndarray,  # (P, variants, q, r, n)
    widths: np.ndarray,
    bases: np.ndarray,
    m: np.ndarray,  # (q,) shared
    C2: np.ndarray,  # (P, q, n)
    S_in: np.ndarray,  # (N + 1, q) shared
    hist: np.ndarray,  # (P or 1, L + 1, q)
    lb: np.ndarray,
    rb: np.ndarray,
    x0: np.ndarray,  # (P, n)
    threshold: float,
    stride: int,
    save_from: int,  # row r of X_out: the state at index save_from + r stride
    X_out: np.ndarray,  # (P, (N - save_from) // stride + 1, n)
    S: np.ndarray,  # (P, N + 1, q)
    status: np.ndarray,  # (P,) int64, written
    k_end: np.ndarray,  # (P,) int64, written
) -> None:
    """:func:`run_kernel` for a stack of loops on one grid (same delays and breakpoints):
    a loop alone by :func:`run_kernel`, more in blocks of :data:`BLOCK` side by side
    (:func:`run_kernel_block`, the same numbers bit for bit)."""
    P = Phi.shape[0]
    if P == 1:
        st, ke = run_kernel(Phi[0], F[0], Gam[0], widths, bases, m, C2[0], S_in, hist[0], lb, rb,
                            x0[0], threshold, stride, save_from, X_out[0], S[0])
        status[0] = st
        k_end[0] = ke
        return
    for p0 in range(0, P, BLOCK):
        run_kernel_block(Phi, F, Gam, widths, bases, m, C2, S_in, hist, lb, rb, x0, threshold,
                         stride, save_from, X_out, S, status, k_end, p0, min(BLOCK, P - p0))


@njit(cache=True, nogil=True)
def tone_sum(Er: np.ndarray, Ei: np.ndarray, Zr: np.ndarray, Zi: np.ndarray,
             out: np.ndarray) -> None:
    """``out[p, t, c] += Re(sum_k E[t, k] Z[p, k, c])`` in a fixed order, one pass.

    ``Er, Ei`` (T, k) and ``Zr, Zi`` (P, k, c) are the real and imaginary parts.  Each
    element is summed tone by tone (from 0) and then added to ``out``, so a plant's numbers
    do not depend on the stack.  The times run innermost (over a transposed copy of ``E``),
    each with its own sum: independent sums the compiler vectorises, in the same order.
    """
    P, k, cols = Zr.shape
    T = Er.shape[0]
    ErT = np.ascontiguousarray(Er.T)
    EiT = np.ascontiguousarray(Ei.T)
    acc = np.empty(T)
    for p in range(P):
        for c in range(cols):
            acc[:] = 0.0
            for i in range(k):
                zr, zi = Zr[p, i, c], Zi[p, i, c]
                er, ei = ErT[i], EiT[i]
                for t in range(T):
                    acc[t] += er[t] * zr - ei[t] * zi
            for t in range(T):
                out[p, t, c] += acc[t]


@njit(cache=True, nogil=True, inline="always")
def window_columns(X: np.ndarray, r: int, start: int, stop: int, out: np.ndarray) -> None:
    """``out[i, t] = X[r, start + t, i]``: a run's window transposed, the times contiguous."""
    for t in range(stop - start):
        for i in range(X.shape[2]):
            out[i, t] = X[r, start + t, i]


#: times of a window of :func:`last_rough` (its work arrays stay in the core's first cache)
_ROUGH_WINDOW = 128


@njit(cache=True, nogil=True)
def last_rough(S: np.ndarray, r: int, tol: np.ndarray, last: np.ndarray) -> None:
    """Per run p: the last index k with ``max_c |Delta^r S[p, k, c]| > tol[p]`` (-1: none).

    ``Delta^r S[k] = sum_j (-1)^(r-j) C(r, j) S[k + j]`` (forward r-th difference, summed from
    ``j = 0``) over ``S`` (P, K, q); ``last`` (P,) is written.  The differences are formed a
    window of times at a time, from the end, over the window's channels transposed (the times
    contiguous): independent sums the compiler vectorises, where one difference after another
    would wait on each sum's additions.  The scan stops at the first window with a rough
    difference.
    """
    P, K, q = S.shape
    coef = np.empty(r + 1)
    b = 1.0
    for j in range(r + 1):  # C(r, j) (-1)^(r - j)
        coef[j] = b if (r - j) % 2 == 0 else -b
        b = b * (r - j) / (j + 1)
    W = _ROUGH_WINDOW
    acc, big, cols = np.empty(W), np.empty(W), np.empty((q, W + r))
    for p in range(P):
        last[p] = -1
        hi = K - r - 1  # the last difference's first index
        while hi >= 0 and last[p] < 0:
            lo = max(hi - W + 1, 0)
            w = hi - lo + 1
            window_columns(S, p, lo, lo + w + r, cols)
            big[:w] = 0.0
            for c in range(q):
                acc[:w] = 0.0
                for j in range(r + 1):
                    cj = coef[j]
                    for t in range(w):
                        acc[t] += cj * cols[c, t + j]
                for t in range(w):  # NaN never exceeds: as ``abs(acc) > tol`` channel by channel
                    a = abs(acc[t])
                    if a > big[t]:
                        big[t] = a
            for t in range(w - 1, -1, -1):
                if big[t] > tol[p]:
                    last[p] = lo + t
                    break
            hi = lo - 1


@njit(cache=True, nogil=True)
def on_coarse_points(idx: np.ndarray, m: np.ndarray, K1: int, M: int) -> bool:
    """Whether every fine index ``idx[t]`` and every delayed one ``idx[t] - m[c]`` is a fine
    sample (``<= K1``) or a coarse point (``K1 + M j``): then the saved points are read off the
    samples, without interpolation (:func:`saved_remainder`)."""
    for t in range(idx.size):
        f = idx[t]
        if f > K1 and (f - K1) % M != 0:
            return False
        for c in range(m.size):
            j = f - m[c]
            if j > K1 and (j - K1) % M != 0:
                return False
    return True


@njit(cache=True, nogil=True)
def saved_remainder(idx: np.ndarray, m: np.ndarray, K1: int, M: int, X1: np.ndarray,
                    S1: np.ndarray, rows1: np.ndarray, X2: np.ndarray, S2: np.ndarray,
                    rows2: np.ndarray, hist: np.ndarray, x2_from: int, x2_stride: int,
                    X_out: np.ndarray, V_out: np.ndarray) -> bool:
    """The remainder's states and delayed signals at the saved fine indices ``idx``, read off
    the fine samples (index ``<= K1``) and the coarse ones (``K1 + M j``), in one pass.

    ``X_out[g, t]`` is the state of run ``g`` (row ``rows1[g]`` of ``X1``, ``rows2[g]`` of
    ``X2``) at ``idx[t]``; ``V_out[g, t, c]`` the channel ``c`` signal at ``idx[t] - m[c]``
    (``hist[c]`` before 0).  ``X2``'s row ``r`` is coarse index ``x2_from + r x2_stride`` (the
    rows the coarse phase kept); ``S2`` holds every coarse index.  Returns False, writing
    nothing, when some index lies between coarse points (those need interpolation:
    :func:`~quietloop.simulation._split.remainder_at`) or on a coarse state not kept.
    """
    T = idx.size
    q = m.size
    if not on_coarse_points(idx, m, K1, M):
        return False
    for t in range(T):
        f = idx[t]
        if f > K1 and not _saved((f - K1) // M, x2_stride, x2_from):
            return False
    n = X1.shape[2]
    for g in range(rows1.size):
        r1, r2 = rows1[g], rows2[g]
        for t in range(T):
            f = idx[t]
            if f <= K1:
                for i in range(n):
                    X_out[g, t, i] = X1[r1, f, i]
            else:
                jj = ((f - K1) // M - x2_from) // x2_stride
                for i in range(n):
                    X_out[g, t, i] = X2[r2, jj, i]
            for c in range(q):
                j = f - m[c]
                if j < 0:
                    V_out[g, t, c] = hist[c]
                elif j <= K1:
                    V_out[g, t, c] = S1[r1, j, c]
                else:
                    V_out[g, t, c] = S2[r2, (j - K1) // M, c]
    return True


@njit(cache=True, nogil=True, inline="always")
def _abs_max(a: np.ndarray, p: int, t0: int, t1: int) -> float:
    """``max |a[p, t0:t1, :]|``, NaN when one of them is NaN (as ``np.max``)."""
    best = 0.0
    for t in range(t0, t1):
        for i in range(a.shape[2]):
            v = abs(a[p, t, i])
            if v > best:
                best = v
            elif v != v:
                return np.nan
    return best


@njit(cache=True, nogil=True)
def abs_max_halves(a: np.ndarray, half: int) -> tuple[np.ndarray, np.ndarray]:
    """``max |a[p, :half, :]|`` and ``max |a[p, half:, :]|`` per run ``p`` of ``a`` (P, N, n).

    The values of ``np.max(np.abs(a[:, :half]), axis=(1, 2))`` and its second half, NaN
    included (a NaN anywhere in a half makes that half's maximum NaN), in one pass without
    the ``|a|`` array.  Both halves must be non-empty and ``n >= 1``.
    """
    P, N, _ = a.shape
    lo = np.empty(P)
    hi = np.empty(P)
    for p in range(P):
        lo[p] = _abs_max(a, p, 0, half)
        hi[p] = _abs_max(a, p, half, N)
    return lo, hi
