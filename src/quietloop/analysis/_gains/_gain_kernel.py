"""Compiled worst case of a Moebius map over a rectangle, per frequency.

:func:`~quietloop.analysis._gains._worst_gain._worst` takes ``max |(A + B q) / (C + D q)|`` over the
rectangle of ``q = Q(j omega)`` on its four edges, where ``|H|^2`` is a ratio of quadratics in
the edge parameter, maximized in closed form.  In numpy that is some twenty array operations per
edge and frequency batch; :func:`rectangle_worst` does the same arithmetic in one compiled pass
(the numpy form :func:`~quietloop.analysis._gains._worst_gain._edge_max` stays as the readable
reference the tests compare with).  Floats only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["rectangle_worst"]


@njit(cache=True, nogil=True)
def _ratio(a0, a1, a2, b0, b1, b2, t):
    num = a0 + a1 * t + a2 * t * t
    den = b0 + b1 * t + b2 * t * t
    return num / den if den > 0 else math.inf


@njit(cache=True, nogil=True)
def _edge(alpha: complex, beta: complex, gamma: complex, delta: complex) -> tuple[float, float]:
    """Max over t in [0, 1] of |alpha + t beta|^2 / |gamma + t delta|^2, and its t."""
    a0 = alpha.real * alpha.real + alpha.imag * alpha.imag
    a1 = 2 * (alpha.real * beta.real + alpha.imag * beta.imag)
    a2 = beta.real * beta.real + beta.imag * beta.imag
    b0 = gamma.real * gamma.real + gamma.imag * gamma.imag
    b1 = 2 * (gamma.real * delta.real + gamma.imag * delta.imag)
    b2 = delta.real * delta.real + delta.imag * delta.imag
    qa, qb, qc = a2 * b1 - a1 * b2, 2 * (a2 * b0 - a0 * b2), a1 * b0 - a0 * b1
    best_v, best_t = -1.0, 0.0
    disc = math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))
    lin = -qc / qb if qb != 0 else 0.0
    for k in range(4):
        if k == 0:
            t = 0.0
        elif k == 1:
            t = 1.0
        else:
            sign = 1.0 if k == 2 else -1.0
            root = (-qb + sign * disc) / (2 * qa) if abs(qa) > 1e-300 else lin
            if root != root:  # nan
                root = 0.0
            t = min(max(root, 0.0), 1.0)
        v = _ratio(a0, a1, a2, b0, b1, b2, t)
        if v > best_v:
            best_v, best_t = v, t
    return best_v, best_t


@njit(cache=True, nogil=True)
def rectangle_worst(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                    Qref: np.ndarray, re_lo: np.ndarray, re_hi: np.ndarray, im_lo: np.ndarray,
                    im_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frequency, ``max |(A + B q) / (C + D q)|`` over the rectangle of ``q`` and its ``q``.

    Parameters
    ----------
    A, B, C, D : ndarray of complex
        The Moebius map's coefficients per frequency.
    Qref : ndarray of complex
        ``Q(j omega)`` at the reference point.
    re_lo, re_hi, im_lo, im_hi : ndarray
        The rectangle about ``Qref``.

    Returns
    -------
    (ndarray, ndarray)
        The worst gain, and the ``q`` attaining it.
    """
    F = A.size
    best = np.empty(F)
    where = np.empty(F, dtype=np.complex128)
    for f in range(F):
        q = Qref[f]
        corners = (q + complex(re_lo[f], im_lo[f]), q + complex(re_hi[f], im_lo[f]),
                   q + complex(re_hi[f], im_hi[f]), q + complex(re_lo[f], im_hi[f]))
        bv, bq = -1.0, corners[0]
        for k in range(4):
            q0 = corners[k]
            q1 = corners[(k + 1) % 4]
            v, t = _edge(A[f] + B[f] * q0, B[f] * (q1 - q0), C[f] + D[f] * q0, D[f] * (q1 - q0))
            if v > bv:
                bv, bq = v, q0 + t * (q1 - q0)
        best[f] = math.sqrt(bv) if bv >= 0 else math.nan
        where[f] = bq
    return best, where
