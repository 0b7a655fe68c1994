"""Certified stability of many plants of a box at once: the argument principle with a Taylor bound.

For each point ``p`` of the box the characteristic function of the loop is the
member ``chi_p = c + sum_i (p_i - p_i^ref) g_i`` of the affine family of
:mod:`~quietloop.analysis._characteristic._family`.  It has no zero in the closed right
half-plane iff (argument principle on the boundary of ``{Re >= 0, |s| <= Omega}``,
as in :mod:`~quietloop.analysis._certificate._certificate`)

.. math::  Z = N/2 + (\\varphi_\\Omega - \\Delta_{0 \\to \\Omega} \\arg \\chi_p(j\\omega)) / \\pi = 0 ,

and ``chi_p(j omega) != 0`` on ``[0, Omega]``.  The phase change is summed over a
frequency grid shared by all points; it is exact, and the grid misses no zero,
when on every grid interval ``[a, b]`` (``h = b - a``) one end, say ``a``, has

.. math::  |\\hat\\chi(a)| > (|\\hat\\chi'(a)| + E'(a)) h + M_2(b) h^2 / 2 + E(a),

where the hats are the float values, ``E`` and ``E'`` bound their rounding errors
(below) and ``M_2(b) = sum_{k,i} |c_{k,i}| (i (i-1) b^{i-2} + 2 i tau_k b^{i-1} + tau_k^2 b^i)``
bounds ``|d^2 chi / d omega^2|`` on the interval (it grows with omega).  Then
``chi(j omega)`` stays in a disc about ``chi(ja)`` that excludes 0, so the phase
moves by less than ``pi/2`` and the principal difference of the end values is the
phase change.  An interval passes *on the floats* when its margin exceeds
:data:`RECHECK` times the rounding terms; one that passes only with less margin is
decided in ball arithmetic (python-flint ``arb``/``acb`` at 128 bits, exact
coefficients and delays: no float bound enters), and one that fails is split in 8
(per point, :func:`_split`, recursively).  A point that still fails after the
splits is left undecided (``certified`` False), for the roots to decide.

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

The values, bounds and cutoff of all points come from the family's rows,
evaluated once on the grid: the cost per point is a few small sums per grid point.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import flint
import numpy as np
from flint import acb, acb_poly, arb, arb_poly
from numba import njit

from ..._model import OutputFeedback, ParameterBox
from .._characteristic._family import CharacteristicFamily, characteristic_family
from .._characteristic._zero_count import family_cutoff

__all__ = ["RECHECK", "TRIG_ULPS", "PointStabilityResult", "certified_points"]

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
#: bits of the ball arithmetic of the re-check
_PREC = 128


@dataclass(frozen=True)
class PointStabilityResult:
    """Outcome of :func:`certified_points`.

    Attributes
    ----------
    stable : ndarray of bool
        Certified: no characteristic root in ``Re >= 0``.
    certified : ndarray of bool
        The test decided (stable, or a certified count of right-half-plane roots).
    zeros : ndarray of float
        The zero count ``Z`` right of the axis (NaN where undecided).
    rechecked : ndarray of int, optional
        Intervals per point decided in ball arithmetic (their float margin was within
        :data:`RECHECK` times the rounding terms, or they failed on the floats).
    phase_error : ndarray of float, optional
        Bound on the rounding of ``pi Z`` (rad); a count is accepted only below ``pi/4``.
    """

    stable: np.ndarray
    certified: np.ndarray
    zeros: np.ndarray
    rechecked: np.ndarray | None = None
    phase_error: np.ndarray | None = None


# ------------------------------------------------------------------ float tables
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


#: grids and row tables of recent families (the batch asks for the same family chunk after chunk)
_SETUPS: dict[bytes, tuple] = {}


def _setup(fam: CharacteristicFamily, m_max: float,
           grid_points: int) -> tuple[float, np.ndarray, tuple[np.ndarray, ...]]:
    """Cutoff, frequency grid and the rows' values, slopes and bounds on it.

    Points inside the box (scale <= 1) share the cutoff at scale 1, valid for all of them
    (a cutoff for a scale holds for every smaller one), so one grid serves every chunk of
    a batch; it is kept for the family's numbers, which are the key.
    """
    m_cut = max(1.0, m_max)
    key = _key(fam, (m_cut, grid_points))
    hit = _SETUPS.get(key)
    if hit is None:
        # the points' scales are float quotients: the cutoff is checked a little beyond them
        omega_cut = family_cutoff(fam, m_cut * (1 + 1e-12), 0.0)
        grid = fam.frequency_grid(omega_cut, grid_points)
        tables = _row_tables(fam, grid)
        for a in (grid, *tables):
            a.flags.writeable = False
        hit = (omega_cut, grid, tables)
        if len(_SETUPS) >= 16:
            _SETUPS.pop(next(iter(_SETUPS)))
        _SETUPS[key] = hit
    return hit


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


# ------------------------------------------------------------------ ball arithmetic
class _Ball:
    """One member in ball arithmetic (exact coefficients, delays and offsets; 128 bits)."""

    def __init__(self, fam: CharacteristicFamily, point: np.ndarray, reference: np.ndarray) -> None:
        self.tau = [float(t) for t in fam.delays]
        with flint.ctx.workprec(_PREC):
            offsets = [arb(float(x)) - arb(float(r)) for x, r in zip(point, reference, strict=True)]
            rows = [q.terms() for q in (fam.nominal, *fam.generators)]
            self.polys, self.absolute = [], []
            for t in self.tau:
                coeffs: list[arb] = []
                for r, terms in enumerate(rows):
                    poly = terms.get(t)
                    if poly is None:
                        continue
                    scale = arb(1) if r == 0 else offsets[r - 1]
                    for i, c in enumerate(poly.coeffs()):
                        while len(coeffs) <= i:
                            coeffs.append(arb(0))
                        coeffs[i] += scale * arb(c)
                self.polys.append(acb_poly([acb(c) for c in coeffs]))
                self.absolute.append(arb_poly([c.abs_upper() for c in coeffs]))

    def values(self, omega: float) -> tuple[acb, acb]:
        """``chi(j omega)`` and ``d chi / d lambda`` there, as balls."""
        s = acb(0, arb(omega))
        val, der = acb(0), acb(0)
        for t, poly in zip(self.tau, self.polys, strict=True):
            e = (-s * arb(t)).exp() if t else acb(1)
            pv = poly(s)
            val += pv * e
            der += (poly.derivative()(s) - arb(t) * pv) * e
        return val, der

    def second(self, omega: float) -> arb:
        """Upper bound on ``|d^2 chi / d omega^2|`` on ``[0, omega]``."""
        x = arb(omega)
        total = arb(0)
        for t, A in zip(self.tau, self.absolute, strict=True):
            d1 = A.derivative()
            total += A.derivative().derivative()(x) + 2 * arb(t) * d1(x) + arb(t) ** 2 * A(x)
        return total

    def interval(self, a: float, b: float) -> tuple[float, float] | None:
        """The phase change over ``[a, b]`` and a bound on its rounding, or None.

        Proved in ball arithmetic: the Taylor disc about an end excludes 0 (so the phase
        change is the principal argument of ``chi(b) / chi(a)``).
        """
        with flint.ctx.workprec(_PREC):
            va, da = self.values(a)
            vb, db = self.values(b)
            h = arb(b) - arb(a)
            quad = self.second(b) * h * h / 2
            if not (abs(va) - abs(da) * h - quad > 0 or abs(vb) - abs(db) * h - quad > 0):
                return None
            phase = (vb * va.conjugate()).arg()
            mid = float(phase.mid())
            return mid, float(phase.rad()) + abs(mid) * _U + _TINY


class _Point:
    """One point's offsets, and its ball member when an interval needs it."""

    def __init__(self, fam: CharacteristicFamily, delta: np.ndarray, point: np.ndarray,
                 reference: np.ndarray) -> None:
        self.fam, self.delta, self.absd = fam, delta, np.abs(delta)
        self.point, self.reference = point, reference
        self._ball: _Ball | None = None
        self.rechecked = 0

    def ball(self) -> _Ball:
        if self._ball is None:
            self._ball = _Ball(self.fam, self.point, self.reference)
        return self._ball


def _decide(pt: _Point, a: float, b: float, close: bool, depth: int) -> tuple[float, float, int] | None:
    """An interval the floats did not pass with room: ball arithmetic when it passed on the
    floats at all (``close``), else (or when that fails) splitting.  Returns the phase change,
    its rounding bound and the number of phase steps, or None."""
    if close:
        got = pt.ball().interval(a, b)
        if got is not None:
            pt.rechecked += 1
            return got[0], got[1], 1
    return _split(pt, a, b, depth)


def _split(pt: _Point, a: float, b: float, depth: int) -> tuple[float, float, int] | None:
    """Phase change of one member over ``[a, b]`` by recursive splitting in 8, or None."""
    if depth <= 0:
        return None
    w = np.linspace(a, b, 9)
    val, dval, b2, err, derr = (x[0] for x in _combine(pt.fam, pt.delta[None, :],
                                                         pt.absd[None, :], w))
    state = _passes(val, dval, b2, err, derr, np.diff(w))
    steps, bounds = _steps(val, err)
    total, bound, n = 0.0, 0.0, 0
    for k in range(8):
        if state[k] == 1:
            got = (float(steps[k]), float(bounds[k]), 1)
        else:
            got = _decide(pt, float(w[k]), float(w[k + 1]), state[k] == 2, depth - 1)
            if got is None:
                return None
        total += got[0]
        bound += got[1]
        n += got[2]
    return total, bound, n


def certified_points(box: ParameterBox, law: OutputFeedback, points: Any, *,
                     grid_points: int = 1500, max_splits: int = 6,
                     family: CharacteristicFamily | None = None) -> PointStabilityResult:
    """Certified stability of the closed loop at each point of the box (argument principle).

    Every decisive inequality is proved: on the floats with the rounding bound of the
    module doc (and :data:`RECHECK` times its room), else in ball arithmetic.

    Parameters
    ----------
    box : ParameterBox
        The box; its plant is the reference point of the family.
    law : OutputFeedback
    points : array_like, shape (P, p)
        Parameter points in ``box.names`` order (inside or outside the box).
    grid_points : int
        Size of the shared frequency grid (a linear part dense against the delays is added).
    max_splits : int
        Rounds of splitting a failing interval in 8.
    family : CharacteristicFamily, optional
        Reuse a family already built for this box and law.

    Returns
    -------
    PointStabilityResult
    """

    fam = family or characteristic_family(box, law)
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    P = pts.shape[0]
    if not fam.affine:  # a k-and-r family: leave every point to the roots
        nan = np.full(P, np.nan)
        return PointStabilityResult(np.zeros(P, bool), np.zeros(P, bool), nan,
                                    np.zeros(P, int), nan.copy())
    names = list(box.names)
    ref = np.array([fam.reference[n] for n in fam.names])
    sel = pts[:, [names.index(n) for n in fam.names]]
    delta = sel - ref  # (P, p)
    # scale of each point relative to the box widths, for a cutoff valid for every point
    wid = np.where(delta >= 0, np.where(fam.w_plus > 0, fam.w_plus, np.inf),
                   np.where(fam.w_minus > 0, fam.w_minus, np.inf))
    with np.errstate(invalid="ignore"):
        scale = np.nanmax(np.where(delta == 0, 0.0, np.abs(delta) / wid), axis=1)
    if not np.all(np.isfinite(scale)):
        raise ValueError("a point moves a coefficient whose interval has zero width")
    m_max = float(max(np.max(scale), 1e-12))
    omega_cut, grid, tables = _setup(fam, m_max, grid_points)
    if grid[-1] != omega_cut:  # pragma: no cover - the grid ends at the cutoff
        raise ValueError(f"the grid ends at {grid[-1]!r}, not at the cutoff {omega_cut!r}")
    N = fam.order
    absd = np.abs(delta)
    state, winding, worst, count = _scan_points(fam, delta, absd, grid, tables)
    # the intervals that passed on the floats: both ends' phases off by at most pi/2 E/|chi|
    error = count * (math.pi * np.sqrt(worst) * _INFL + _ETA)
    steps = count.astype(float)
    decided = np.ones(P, bool)
    rechecked = np.zeros(P, int)
    plants: dict[int, _Point] = {}
    for pi_, j in zip(*np.nonzero(state != 1), strict=True):
        if not decided[pi_]:
            continue
        pt = plants.get(pi_)
        if pt is None:
            pt = plants[pi_] = _Point(fam, delta[pi_], sel[pi_], ref)
        got = _decide(pt, float(grid[j]), float(grid[j + 1]), state[pi_, j] == 2, max_splits + 1)
        if got is None:
            decided[pi_] = False
        else:
            winding[pi_] += got[0]
            error[pi_] += got[1]
            steps[pi_] += got[2]
    for pi_, pt in plants.items():
        rechecked[pi_] = pt.rechecked
    # the top of the grid is the cutoff: phi = arg(chi(j Omega) / (j Omega)^N), rotated exactly
    val, _, _, e, _ = _member(tuple(t[-1:] for t in tables), delta, absd)
    c = val[:, 0] * (1, -1j, -1, 1j)[N % 4]
    phi = np.arctan2(c.imag, c.real)
    mag = np.sqrt(c.real * c.real + c.imag * c.imag)
    with np.errstate(divide="ignore", invalid="ignore"):
        error += np.where(e[:, 0] < mag, math.pi / 2 * e[:, 0] / mag * _INFL, np.inf) + _ETA
    # the sums: the winding's (gamma of its count) and Z's own
    error += steps * steps * _U * math.pi * _INFL + 8 * _U * (np.abs(winding) + math.pi * (N + 2))
    Z = N / 2 + (phi - winding) / math.pi
    near = np.abs(Z - np.round(Z)) < 0.25
    certified = decided & near & (error < math.pi / 4)
    zeros = np.where(certified, np.round(Z), np.nan)
    return PointStabilityResult(stable=certified & (np.round(Z) == 0), certified=certified,
                                zeros=zeros, rechecked=rechecked, phase_error=error)
