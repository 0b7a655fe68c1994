"""The closed loop's outputs from its saved samples, by one compiled sum on every path.

``Y = X C1^T + U D11^T + V D12^T`` for states ``X``, inputs ``U`` and delayed signals ``V`` at the
saved points: each of the three products summed from its first term, and the three added in
that order.  A single run (:func:`~quietloop.simulation.simulate`) forms its outputs with
:func:`output_values`, a batch task its late sups with :func:`output_sups` without forming the
outputs; both take the same sums, so a plant's outputs and sups are the same numbers to the bit
whichever path computed them (a campaign's retried chunk, run point by point, included).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._kernel import window_columns

__all__ = ["output_sups", "output_values"]


@njit(cache=True, nogil=True, inline="always")
def _add_product(MT: np.ndarray, W: np.ndarray, p: int, o: int, y: np.ndarray) -> None:
    """``y[t] += MT[k, t] W[p, o, k]``, k from 0 up, for every t."""
    for k in range(MT.shape[0]):
        w = W[p, o, k]
        for t in range(y.size):
            y[t] += MT[k, t] * w


@njit(cache=True, nogil=True, inline="always")
def _output_sums(XT: np.ndarray, UT: np.ndarray, VT: np.ndarray, C1: np.ndarray,
                 D11: np.ndarray, D12: np.ndarray, p: int, o: int, y: np.ndarray,
                 acc: np.ndarray) -> None:
    """``y[t]``, output ``o`` of plant ``p`` at every time of the transposed window ``XT``
    (n, T), ``UT`` (u, T), ``VT`` (q, T): ``X C1^T``, ``U D11^T`` and ``V D12^T`` each summed
    from its first term, then added in that order.  The times run innermost: independent
    sums the compiler vectorises, each in that fixed order."""
    y[:] = 0.0
    _add_product(XT, C1, p, o, y)
    acc[:] = 0.0
    _add_product(UT, D11, p, o, acc)
    for t in range(y.size):
        y[t] += acc[t]
    acc[:] = 0.0
    _add_product(VT, D12, p, o, acc)
    for t in range(y.size):
        y[t] += acc[t]


@njit(cache=True, nogil=True)
def output_sups(X: np.ndarray, U: np.ndarray, V: np.ndarray, C1: np.ndarray, D11: np.ndarray,
                D12: np.ndarray, rows: np.ndarray, plants: np.ndarray, start: int, stop: int,
                sup: np.ndarray) -> None:
    """``sup[g, o] = max_t |Y_g[t, o]|`` over the saved points ``start <= t < stop``, without
    forming the outputs.

    Run ``g`` is row ``rows[g]`` of ``X`` (R, T, n) and ``V`` (R, T, q) and of ``U``
    (R, T, u), or ``U``'s only row when it has one (shared inputs); its matrices are plant
    ``plants[g]`` of ``C1`` (P, o, n), ``D11`` (P, o, u) and ``D12`` (P, o, q).  The outputs
    are :func:`output_values`' numbers, to the bit (the same sums, :func:`_output_sums`).  A
    NaN makes its maximum NaN.
    """
    T = stop - start
    shared_u = U.shape[0] == 1
    XT, UT, VT = np.empty((X.shape[2], T)), np.empty((U.shape[2], T)), np.empty((V.shape[2], T))
    y, acc = np.empty(T), np.empty(T)
    for g in range(rows.size):
        r, p = rows[g], plants[g]
        window_columns(X, r, start, stop, XT)
        window_columns(V, r, start, stop, VT)
        if g == 0 or not shared_u:
            window_columns(U, 0 if shared_u else r, start, stop, UT)
        for o in range(C1.shape[1]):
            _output_sums(XT, UT, VT, C1, D11, D12, p, o, y, acc)
            best = 0.0
            for t in range(T):
                v = abs(y[t])
                if v > best:
                    best = v
                elif v != v:
                    best = np.nan
                    break
            sup[g, o] = best


@njit(cache=True, nogil=True)
def output_values(X: np.ndarray, U: np.ndarray, V: np.ndarray, C1: np.ndarray,
                  D11: np.ndarray, D12: np.ndarray, Y: np.ndarray) -> None:
    """``Y[r, t, o]``, the outputs of every run ``r`` of ``X`` (R, T, n), ``V`` (R, T, q) and
    ``U`` (R or 1, T, u) with plant ``r``'s ``C1``, ``D11``, ``D12`` (R, o, .): the numbers
    :func:`output_sups` takes the maxima of."""
    T = X.shape[1]
    shared_u = U.shape[0] == 1
    XT, UT, VT = np.empty((X.shape[2], T)), np.empty((U.shape[2], T)), np.empty((V.shape[2], T))
    y, acc = np.empty(T), np.empty(T)
    for r in range(X.shape[0]):
        window_columns(X, r, 0, T, XT)
        window_columns(V, r, 0, T, VT)
        if r == 0 or not shared_u:
            window_columns(U, 0 if shared_u else r, 0, T, UT)
        for o in range(C1.shape[1]):
            _output_sums(XT, UT, VT, C1, D11, D12, r, o, y, acc)
            for t in range(T):
                Y[r, t, o] = y[t]
