"""The float side of the argument-principle test: the rows on a grid, their rounding, the Taylor test.

For :func:`~quietloop.analysis._certificate._argument.certified_points`, whose module doc
describes the test: the rows ``c, g_i`` of the family and their bounds on a frequency grid
(:func:`_row_tables`), a member's values from them (:func:`_member`), the Taylor-disc test of
each grid interval (:func:`_passes`; compiled point by point in :func:`_scan_kernel`) and the
phase steps (:func:`_steps`).

Rounding.  The float values come from :func:`_row_tables` (the rows ``c, g_i`` of
the family on the grid, once per family) and the member sums of :func:`_scan_kernel`
/ :func:`_member`.  Assumed: IEEE binary64 with rounding to nearest and no
underflow or overflow (``u = 2^-53``, ``gamma_n = n u / (1 - n u)``); a sum or dot
product of ``n`` terms, in any order and with or without fused multiply-adds
(BLAS), is off by at most ``gamma_n`` times the sum of the terms' moduli (Higham,
*Accuracy and Stability of Numerical Algorithms*, sec. 3.1); ``math.cos`` and
``math.sin`` (the C library's) are within :data:`TRIG_ULPS` ulps for every finite
argument, reduced exactly (glibc documents 1 ulp).  Then, per row ``r`` with float
coefficients ``P_{r,k,i}`` (rounded from the exact ones with relative error at most
``rho``, bounded in ``arb`` per family), ``S_r = sum_{k,i} |P_{r,k,i}| omega^i`` and
``T_r = sum_k tau_k sum_i |P_{r,k,i}| omega^i``, the errors of the steps are

* ``omega^i`` by repeated multiplication: ``gamma_{i-1}``, so at most ``(N-1) u`` relative;
* ``sum_i P_i j^i omega^i`` (real and imaginary parts, dot products of ``N + 1``): ``(N+1) u S``;
* ``theta = fl(omega tau_k)``: ``|theta - omega tau_k| <= u omega tau_k``, and ``e^{-j theta}`` from
  ``cos``/``sin``: ``2 sqrt(2) TRIG_ULPS u``; the phase error ``u omega tau_k`` of the
  argument is the term ``u omega T_r`` (it grows with ``omega tau``: 4e-13 relative at
  ``omega tau = 4000``);
* the complex product with ``e^{-j theta}``: ``3 u``, the sum over the ``K`` delays:
  ``1.5 (K - 1) u``; the member ``c + sum_i delta_i g_i`` (``p`` generators, each
  offset ``delta_i`` one rounding from the point): ``(1.5 (p + 1) + 1) u``;

to first order in ``u``.  So ``|hat chi - chi| <= E = u (n S + omega T)`` summed over
the rows with weights ``|delta_r|``, where ``n = rho/u + 2N + 3 TRIG_ULPS + 2 (K + p) + 8``
(the 8 and the rounding-up of the halves leave room); the slope adds three roundings
(``i P_i``, ``tau_k P``, the difference) and uses ``S'``, ``T'`` with ``i omega^{i-1} +
tau_k omega^i`` for ``omega^i``.  Every bound is multiplied by ``1 + 1e-10``, which covers
the second-order terms and the rounding of the bounds' own (positive) sums, and each
comparison ``|v|^2 > r^2`` by ``1 + 2^-44``.  The winding's rounding is bounded as well:
the true value lies within ``E`` of the float one, so each end's phase is off by at most
``asin(E / |hat chi|) <= pi/2 E / |hat chi|``, each step's product and ``atan2`` by 16 u,
and the sum of the steps by ``gamma`` of their count.  (A run of steps whose principal
phase change is exactly the difference of the ends' args, :func:`_telescopes`, is summed as
that difference: two ``atan2`` of values, each within the per-step allowance, so the same
bound holds.)  The zero count is accepted only
when that bound stays below ``pi/4`` (and the float count within 0.25 of an integer),
so its rounding is the integer.  The cutoff ``Omega`` is ball-checked
(:func:`~quietloop.analysis._characteristic._zero_count.family_cutoff`) for the points' scale, raised by
1e-12 against the rounding of the scale.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from flint import arb
from numba import njit

from .._characteristic._family import CharacteristicFamily

__all__ = ["RECHECK", "TRIG_ULPS"]

_U = 2.0**-53
#: ulps of error allowed for ``math.cos`` and ``math.sin`` (glibc documents at most 1)
TRIG_ULPS = 2
#: an interval that passes on the floats by less than this many times its rounding terms is
#: decided in ball arithmetic instead (a safety factor on the derived bound, see the module doc)
RECHECK = 8.0
#: factor on every bound: second-order terms of the rounding and the bounds' own rounding
_INFL = 1.0 + 1e-10
#: factor on ``r^2`` in ``|v|^2 > r^2``: the rounding of the two squares and of ``r``
_CMP = 1.0 + 2.0**-44
#: factor on a float step ``b - a``: at least the true difference
_HINFL = 1.0 + 2.0**-50
#: absolute floor of every error bound (gradual underflow of the terms)
_TINY = 2.0**-1000
#: phase error of one step besides the ends' values: the product and ``atan2``
_ETA = 16 * _U


def _key(fam: CharacteristicFamily, extra: Any = ()) -> bytes:
    tau, P = fam.coefficients()
    return hashlib.blake2b(b"".join([
        np.ascontiguousarray(tau).tobytes(), np.ascontiguousarray(P).tobytes(),
        np.asarray(fam.w_minus, float).tobytes(), np.asarray(fam.w_plus, float).tobytes(),
        repr((fam.order, tuple(fam.names), extra)).encode()])).digest()


#: the rounding count ``n`` of recent families (see the module doc)
_COUNTS: dict[bytes, float] = {}


def _round_count(fam: CharacteristicFamily) -> float:
    """``n`` of the bound ``E = u (n S + omega T)``; ``rho`` is bounded in ball arithmetic."""
    key = _key(fam)
    hit = _COUNTS.get(key)
    if hit is not None:
        return hit
    _, P = fam.coefficients()
    rho = 0.0
    for r, q in enumerate((fam.nominal, *fam.generators)):
        terms = q.terms()
        for k, t in enumerate(fam.delays):
            poly = terms.get(float(t))
            for i, c in enumerate(poly.coeffs() if poly is not None else []):
                f = float(P[r, k, i])
                if c == 0:
                    continue
                if f == 0.0:  # a coefficient lost to underflow: no relative bound
                    rho = math.inf
                    continue
                rho = max(rho, float((abs(arb(c) - arb(f)) / abs(arb(f))).upper()))
    N, K, p = fam.order, len(fam.delays), len(fam.generators)
    n = rho / _U + 2 * N + 3 * TRIG_ULPS + 2 * (K + p) + 8
    if len(_COUNTS) >= 64:
        _COUNTS.pop(next(iter(_COUNTS)))
    _COUNTS[key] = n
    return n


def _trig(theta: np.ndarray, f: Callable[[float], float]) -> np.ndarray:
    """``f`` (``math.cos`` or ``math.sin``, the C library's) elementwise."""
    return np.fromiter(map(f, theta.ravel().tolist()), float, theta.size).reshape(theta.shape)


def _row_tables(fam: CharacteristicFamily, omega: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per frequency and row: value and d/d omega at ``j omega``, and their bounds.

    Returns ``(rows, drows, second, err, derr)``, each of shape (len(omega), rows):
    ``second`` bounds ``|d^2 row / d omega^2|`` and ``err``/``derr`` the rounding of ``rows`` /
    ``drows`` (module doc: ``u (n S + omega T)``, ``u ((n + 3) S' + omega T')``), each times
    ``1 + 1e-10``.  The algorithm is the one the module doc's error analysis is of.
    """
    tau, P = fam.coefficients()
    R, K, n1 = P.shape
    w = np.ascontiguousarray(omega, dtype=float).reshape(-1)
    G = w.size
    pw = np.empty((G, n1))
    pw[:, 0] = 1.0
    for i in range(1, n1):
        pw[:, i] = pw[:, i - 1] * w
    m = np.arange(n1)
    sre = np.array([1.0, 0.0, -1.0, 0.0])[m % 4]  # Re j^m
    sim = np.array([0.0, 1.0, 0.0, -1.0])[m % 4]  # Im j^m
    flat = P.reshape(R * K, n1)
    d1 = np.zeros_like(flat)
    d1[:, :-1] = flat[:, 1:] * m[1:]  # coefficients of d/dlambda (one rounding each)
    d2 = np.zeros_like(flat)
    d2[:, :-2] = np.abs(flat[:, 2:]) * (m[2:] * (m[2:] - 1))

    def at(c: np.ndarray) -> np.ndarray:
        return (pw @ c.T).reshape(G, R, K)

    qre, qim = at(flat * sre), at(flat * sim)
    t = tau[None, None, :]
    fre, fim = at(d1 * sre) - t * qre, at(d1 * sim) - t * qim  # (p' - tau p) for d/dlambda
    theta = w[:, None] * tau[None, :]
    cos, sin = _trig(theta, math.cos)[:, None, :], _trig(theta, math.sin)[:, None, :]
    cos[..., tau == 0] = 1.0
    sin[..., tau == 0] = 0.0
    # (a + jb)(cos - j sin), summed over the delays
    rows = (qre * cos + qim * sin).sum(axis=2) + 1j * (qim * cos - qre * sin).sum(axis=2)
    dre, dim = (fre * cos + fim * sin).sum(axis=2), (fim * cos - fre * sin).sum(axis=2)
    drows = -dim + 1j * dre  # d/domega = j d/dlambda (exact)
    S0 = at(np.abs(flat))
    A1 = at(np.abs(d1))
    S1 = A1 + t * S0
    S2 = at(d2) + 2 * t * A1 + t * t * S0
    n = _round_count(fam)
    ww = w[:, None]
    err = _U * (n * S0.sum(axis=2) + ww * (t * S0).sum(axis=2)) * _INFL + _TINY
    derr = _U * ((n + 3) * S1.sum(axis=2) + ww * (t * S1).sum(axis=2)) * _INFL + _TINY
    return rows, drows, S2.sum(axis=2) * _INFL, err, derr


def _member(tables: tuple[np.ndarray, ...], delta: np.ndarray,
            absd: np.ndarray) -> tuple[np.ndarray, ...]:
    """Member values, slopes, second-derivative and rounding bounds, shape (points, len(omega))."""
    rows, drows, second, err, derr = tables
    p = delta.shape[-1]
    val = np.repeat(rows[None, :, 0], len(delta), axis=0)
    dval = np.repeat(drows[None, :, 0], len(delta), axis=0)
    for i in range(p):  # real times complex: one rounding per part, as in the kernel
        val = val + delta[:, i, None] * rows[None, :, 1 + i]
        dval = dval + delta[:, i, None] * drows[None, :, 1 + i]
    b2 = np.repeat(second[None, :, 0], len(delta), axis=0)
    e = np.repeat(err[None, :, 0], len(delta), axis=0)
    de = np.repeat(derr[None, :, 0], len(delta), axis=0)
    for i in range(p):  # the kernel's order of the sums
        b2 = b2 + absd[:, i, None] * second[None, :, 1 + i]
        e = e + absd[:, i, None] * err[None, :, 1 + i]
        de = de + absd[:, i, None] * derr[None, :, 1 + i]
    return val, dval, b2, e, de


def _combine(fam: CharacteristicFamily, delta: np.ndarray, absd: np.ndarray,
             w: np.ndarray) -> tuple[np.ndarray, ...]:
    """Member values, slopes (d/d omega), second-derivative bounds and rounding bounds at ``w``."""
    return _member(_row_tables(fam, w), delta, absd)


def _passes(val, dval, bound2, err, derr, h, kappa=None):
    """Per interval: 1 where the Taylor disc about either end excludes 0 with ``kappa`` times
    the rounding terms, 2 where it does only with less (ball arithmetic decides), else 0.
    The same operations as :func:`_scan_kernel`."""
    kappa = RECHECK if kappa is None else kappa
    hh = h * _HINFL
    quad = bound2[..., 1:] * hh * hh / 2
    ad = np.sqrt(dval.real * dval.real + dval.imag * dval.imag)
    av2 = val.real * val.real + val.imag * val.imag
    l0 = ad[..., :-1] * hh + quad
    r0 = ad[..., 1:] * hh + quad
    lk = l0 + kappa * (derr[..., :-1] * hh + err[..., :-1])
    rk = r0 + kappa * (derr[..., 1:] * hh + err[..., 1:])
    sure = (av2[..., :-1] > lk * lk * _CMP) | (av2[..., 1:] > rk * rk * _CMP)
    close = (av2[..., :-1] > l0 * l0 * _CMP) | (av2[..., 1:] > r0 * r0 * _CMP)
    return np.where(sure, 1, np.where(close, 2, 0)).astype(np.int8)


def _steps(val: np.ndarray, err: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Phase steps between neighbouring values and the bound on each step's rounding."""
    a, b = val[..., :-1], val[..., 1:]
    re = b.real * a.real + b.imag * a.imag
    im = b.imag * a.real - b.real * a.imag
    mag = np.sqrt(val.real * val.real + val.imag * val.imag)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(err < mag, err / mag, np.inf)
    bound = math.pi / 2 * (ratio[..., :-1] + ratio[..., 1:]) * _INFL + _ETA
    return np.arctan2(im, re), bound


def _scan_points(fam: CharacteristicFamily, delta: np.ndarray, absd: np.ndarray,
                 grid: np.ndarray, tables: tuple[np.ndarray, ...],
                 kappa: float | None = None) -> tuple[np.ndarray, ...]:
    """Per point and grid interval the state of the Taylor-disc test (:func:`_passes`), and per
    point the phase change summed over the intervals that pass on the floats, the largest
    ``(E / |chi|)^2`` at their ends and their count; computed point by point in one compiled
    pass (no P x grid arrays).  ``tables`` come from :func:`_row_tables` on ``grid``."""
    rows, drows, second, err, derr = tables
    P = delta.shape[0]
    state = np.zeros((P, grid.size - 1), dtype=np.int8)
    winding = np.zeros(P)
    worst = np.zeros(P)
    count = np.zeros(P, dtype=np.int64)
    _scan_kernel(np.ascontiguousarray(rows), np.ascontiguousarray(drows),
                 np.ascontiguousarray(second), np.ascontiguousarray(err),
                 np.ascontiguousarray(derr), np.ascontiguousarray(delta),
                 np.ascontiguousarray(absd), np.diff(grid) * _HINFL,
                 float(RECHECK if kappa is None else kappa), state, winding, worst, count)
    return state, winding, worst, count


@njit(cache=True, nogil=True, inline="always")
def _telescopes(ar: float, ai: float, br: float, bi: float) -> bool:
    """True when the principal phase change from ``a`` to ``b`` is ``arg b - arg a`` exactly.

    With ``arg`` in ``(-pi, pi]``, that holds when both imaginary parts have the same strict
    sign (both args in ``(0, pi)`` or in ``(-pi, 0)``) or both real parts are positive (both
    in ``(-pi/2, pi/2)``): the difference then lies in ``(-pi, pi)``, so it is the principal
    value itself.  Sign tests on the float values: exact.  A run of such steps sums to the
    args at its two ends, two ``atan2`` instead of one a step; every other step keeps its own.
    """
    return (ai > 0 and bi > 0) or (ai < 0 and bi < 0) or (ar > 0 and br > 0)


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 is inf (an unbounded error), not a raise
def _scan_kernel(rows, drows, second, err, derr, delta, absd, h, kappa, state, winding, worst,
                 count):
    P, p = delta.shape
    G = rows.shape[0]
    for k in range(P):
        pre, pim = 0.0, 0.0
        prev_d = 0.0
        prev_e = 0.0
        prev_de = 0.0
        prev_av2 = 0.0
        total = 0.0
        rmax = 0.0
        n_acc = 0
        # the phase changes of a run of passing intervals whose ends stay off the negative
        # real axis telescope: their sum is arg(last) - arg(first) (see _telescopes)
        run_open = False
        theta0 = 0.0
        for g in range(G):
            vre = rows[g, 0].real
            vim = rows[g, 0].imag
            dre = drows[g, 0].real
            dim = drows[g, 0].imag
            b2 = second[g, 0]
            e = err[g, 0]
            de = derr[g, 0]
            for i in range(p):
                d = delta[k, i]
                a = absd[k, i]
                vre += d * rows[g, 1 + i].real
                vim += d * rows[g, 1 + i].imag
                dre += d * drows[g, 1 + i].real
                dim += d * drows[g, 1 + i].imag
                b2 += a * second[g, 1 + i]
                e += a * err[g, 1 + i]
                de += a * derr[g, 1 + i]
            ad = math.sqrt(dre * dre + dim * dim)
            av2 = vre * vre + vim * vim
            if g > 0:
                hh = h[g - 1]
                quad = b2 * hh * hh / 2  # the bound at the right end: it grows with omega
                l0 = prev_d * hh + quad
                r0 = ad * hh + quad
                lk = l0 + kappa * (prev_de * hh + prev_e)
                rk = r0 + kappa * (de * hh + e)
                passes = prev_av2 > lk * lk * _CMP or av2 > rk * rk * _CMP
                telescopes = passes and _telescopes(pre, pim, vre, vim)
                if run_open and not telescopes:  # the run ends at the previous point
                    total += math.atan2(pim, pre) - theta0
                    run_open = False
                if passes:
                    state[k, g - 1] = 1
                    if telescopes and not run_open:
                        run_open, theta0 = True, math.atan2(pim, pre)
                    elif not telescopes:
                        # arg(v / prev_v) = arg(v conj(prev_v)), no division
                        re = vre * pre + vim * pim
                        im = vim * pre - vre * pim
                        total += math.atan2(im, re)
                    n_acc += 1
                    if prev_e * prev_e > rmax * prev_av2:
                        rmax = prev_e * prev_e / prev_av2
                    if e * e > rmax * av2:
                        rmax = e * e / av2
                elif prev_av2 > l0 * l0 * _CMP or av2 > r0 * r0 * _CMP:
                    state[k, g - 1] = 2
            pre, pim, prev_d, prev_e, prev_de, prev_av2 = vre, vim, ad, e, de, av2
        if run_open:
            total += math.atan2(pim, pre) - theta0
        winding[k] = total
        worst[k] = rmax
        count[k] = n_acc
    return
