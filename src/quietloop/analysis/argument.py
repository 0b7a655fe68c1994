"""Certified stability of many plants of a box at once: the argument principle with a derivative bound.

For each point ``p`` of the box the characteristic function of the loop is the
member ``chi_p = c + sum_i (p_i - p_i^ref) g_i`` of the affine family of
:mod:`~quietloop.analysis.family`.  It has no zero in the closed right
half-plane iff (argument principle on the boundary of ``{Re >= 0, |s| <= Omega}``,
as in :mod:`~quietloop.analysis.certificate`)

.. math::  Z = N/2 + (\\varphi_\\Omega - \\Delta_{0 \\to \\Omega} \\arg \\chi_p(j\\omega)) / \\pi = 0 ,

and ``chi_p(j omega) != 0`` on ``[0, Omega]``.  The phase change is summed over a
frequency grid shared by all points; it is exact, and the grid misses no zero,
when on every grid interval ``[a, b]``

.. math::  |\\chi_p(ja)| > b_p'(b) (b - a) + e_p(a),

where ``b_p'(b) = sum_{k,i} |c_{p,k,i}| (i b^{i-1} + tau_k b^i)`` bounds
``|d chi_p / d omega|`` on the interval (it grows with omega) and ``e_p`` bounds the
floating-point error of the evaluation.  Then ``chi_p(j omega)`` stays in a disc
about ``chi_p(ja)`` that excludes 0, so the phase moves by less than ``pi/2``
and the principal difference of the end values is the phase change.  Intervals
that fail the test are split (per point); a point that still fails after the
splits is left undecided (``certified`` False), for the roots to decide.

The values, bounds and cutoff of all points come from the family's rows,
evaluated once on the grid: the cost per point is a few small matrix products.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from ..control import OutputFeedback
from ..uncertainty import ParameterBox
from .exclusion import _grid, family_cutoff
from .family import CharacteristicFamily, characteristic_family

__all__ = ["PointStabilityResult", "certified_points"]

#: generous bound on the relative rounding of one evaluation (unit roundoff times a term count)
_EPS = 2.0**-53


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
    """

    stable: np.ndarray
    certified: np.ndarray
    zeros: np.ndarray


def _bounds(fam: CharacteristicFamily, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
    """Per row at ``omega``: second-derivative bound, and the |terms| sums of value and slope."""
    tau, P = fam.coefficients()
    A = np.abs(P)  # (rows, delays, N + 1)
    i = np.arange(P.shape[2], dtype=float)
    w = omega[:, None]
    p0 = w ** i[None, :]
    p1 = np.zeros_like(p0)
    p1[:, 1:] = i[1:] * w ** (i[1:] - 1)
    p2 = np.zeros_like(p0)
    p2[:, 2:] = i[2:] * (i[2:] - 1) * w ** (i[2:] - 2)
    S0, S1, S2 = (np.einsum("si,rki->srk", q, A) for q in (p0, p1, p2))
    second = np.einsum("srk->sr", S2) + 2 * S1 @ tau + S0 @ tau**2
    size = np.einsum("srk->sr", S0)
    slope = np.einsum("srk->sr", S1) + S0 @ tau
    return second, size, slope


def _combine(fam: CharacteristicFamily, delta: np.ndarray, absd: np.ndarray,
             w: np.ndarray) -> tuple[np.ndarray, ...]:
    """Member values, slopes (d/d omega), second-derivative bounds and rounding bounds."""
    p = delta.shape[-1]
    rows = fam.rows(1j * w)
    drows = 1j * fam.rows(1j * w, derivative=True)
    second, size, slope = _bounds(fam, w)
    val = rows[:, 0] + delta @ rows[:, 1:1 + p].T
    dval = drows[:, 0] + delta @ drows[:, 1:1 + p].T
    bound2 = (second[:, 0] + absd @ second[:, 1:1 + p].T) * (1 + 1e-12)
    gamma = 64.0 * (fam.order + len(fam.delays) + 4) * _EPS
    err = gamma * (size[:, 0] + absd @ size[:, 1:1 + p].T)
    derr = gamma * (slope[:, 0] + absd @ slope[:, 1:1 + p].T)
    return val, dval, bound2, err, derr


def _passes(val, dval, bound2, err, derr, h):
    """Per interval: the Taylor disc about either end excludes 0."""
    quad = bound2[..., 1:] * h**2 / 2
    left = np.abs(val[..., :-1]) > (np.abs(dval[..., :-1]) + derr[..., :-1]) * h + quad + err[..., :-1]
    right = np.abs(val[..., 1:]) > (np.abs(dval[..., 1:]) + derr[..., 1:]) * h + quad + err[..., 1:]
    return left | right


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
    tau, P = fam.coefficients()
    key = hashlib.blake2b(b"".join([
        np.ascontiguousarray(tau).tobytes(), np.ascontiguousarray(P).tobytes(),
        np.asarray(fam.w_minus, float).tobytes(), np.asarray(fam.w_plus, float).tobytes(),
        repr((m_cut, grid_points, fam.order, tuple(fam.names))).encode()])).digest()
    hit = _SETUPS.get(key)
    if hit is None:
        omega_cut = family_cutoff(fam, m_cut, 0.0)
        grid = _grid(fam, omega_cut, grid_points)
        tables = (fam.rows(1j * grid), 1j * fam.rows(1j * grid, derivative=True),
                  *_bounds(fam, grid))
        for a in (grid, *tables):
            a.flags.writeable = False
        hit = (omega_cut, grid, tables)
        if len(_SETUPS) >= 16:
            _SETUPS.pop(next(iter(_SETUPS)))
        _SETUPS[key] = hit
    return hit


def _scan_points(fam: CharacteristicFamily, delta: np.ndarray, absd: np.ndarray,
                 grid: np.ndarray, tables: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per point and grid interval: does the Taylor-disc test pass, and the summed phase
    change over the intervals that pass; the same quantities as :func:`_combine` and
    :func:`_passes`, computed point by point in one compiled pass (no P x grid arrays).
    ``tables`` are the rows' values, slopes and bounds on ``grid`` (:func:`_setup`)."""
    rows, drows, second, size, slope = tables
    gamma = 64.0 * (fam.order + len(fam.delays) + 4) * _EPS
    P = delta.shape[0]
    ok = np.zeros((P, grid.size - 1), dtype=np.bool_)
    winding = np.zeros(P)
    _scan_kernel(np.ascontiguousarray(rows), np.ascontiguousarray(drows),
                 np.ascontiguousarray(second), np.ascontiguousarray(size),
                 np.ascontiguousarray(slope), np.ascontiguousarray(delta),
                 np.ascontiguousarray(absd), np.diff(grid), gamma, ok, winding)
    return ok, winding


@njit(cache=True, nogil=True)
def _scan_kernel(rows, drows, second, size, slope, delta, absd, h, gamma, ok, winding):
    P, p = delta.shape
    G = rows.shape[0]
    for k in range(P):
        prev_v = 0j
        prev_d = 0.0
        prev_e = 0.0
        prev_de = 0.0
        prev_av2 = 0.0
        total = 0.0
        for g in range(G):
            v = rows[g, 0]
            dv = drows[g, 0]
            b2 = second[g, 0]
            e = size[g, 0]
            de = slope[g, 0]
            for i in range(p):
                v += delta[k, i] * rows[g, 1 + i]
                dv += delta[k, i] * drows[g, 1 + i]
                b2 += absd[k, i] * second[g, 1 + i]
                e += absd[k, i] * size[g, 1 + i]
                de += absd[k, i] * slope[g, 1 + i]
            b2 *= 1 + 1e-12
            e *= gamma
            de *= gamma
            ad = math.sqrt(dv.real * dv.real + dv.imag * dv.imag)
            av2 = v.real * v.real + v.imag * v.imag
            if g > 0:
                hh = h[g - 1]
                quad = b2 * hh * hh / 2  # the bound at the right end: it grows with omega
                # |v| > r as |v|^2 > r^2 (r >= 0): the few ulps this moves are far inside e
                lr = (prev_d + prev_de) * hh + quad + prev_e
                rr = (ad + de) * hh + quad + e
                if prev_av2 > lr * lr or av2 > rr * rr:
                    ok[k, g - 1] = True
                    # arg(v / prev_v) = arg(v conj(prev_v)), no division
                    re = v.real * prev_v.real + v.imag * prev_v.imag
                    im = v.imag * prev_v.real - v.real * prev_v.imag
                    total += math.atan2(im, re)
            prev_v, prev_d, prev_e, prev_de, prev_av2 = v, ad, e, de, av2
        winding[k] = total
    return


def certified_points(box: ParameterBox, law: OutputFeedback, points: Any, *,
                     grid_points: int = 1500, max_splits: int = 6,
                     family: CharacteristicFamily | None = None) -> PointStabilityResult:
    """Certified stability of the closed loop at each point of the box (argument principle).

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
        return PointStabilityResult(np.zeros(P, bool), np.zeros(P, bool), nan)
    names = list(box.names)
    ref = np.array([fam.reference[n] for n in fam.names])
    delta = pts[:, [names.index(n) for n in fam.names]] - ref  # (P, p)
    # scale of each point relative to the box widths, for a cutoff valid for every point
    wid = np.where(delta >= 0, np.where(fam.w_plus > 0, fam.w_plus, np.inf),
                   np.where(fam.w_minus > 0, fam.w_minus, np.inf))
    with np.errstate(invalid="ignore"):
        scale = np.nanmax(np.where(delta == 0, 0.0, np.abs(delta) / wid), axis=1)
    if not np.all(np.isfinite(scale)):
        raise ValueError("a point moves a coefficient whose interval has zero width")
    m_max = float(max(np.max(scale), 1e-12))
    omega_cut, grid, tables = _setup(fam, m_max, grid_points)
    N = fam.order
    absd = np.abs(delta)
    ok, winding = _scan_points(fam, delta, absd, grid, tables)
    decided = np.ones(P, bool)
    for pi_, j in zip(*np.nonzero(~ok), strict=True):
        if not decided[pi_]:
            continue
        phase = _split(fam, delta[pi_], absd[pi_], grid[j], grid[j + 1], max_splits)
        if phase is None:
            decided[pi_] = False
        else:
            winding[pi_] += phase
    top = complex(0.0, omega_cut)
    vtop = fam.rows(np.array([top]))[0]
    ctop = vtop[0] + delta @ vtop[1:1 + delta.shape[1]]
    phi = np.angle(ctop / top**N)
    Z = N / 2 + (phi - winding) / math.pi
    near = np.abs(Z - np.round(Z)) < 0.25
    certified = decided & near
    zeros = np.where(certified, np.round(Z), np.nan)
    return PointStabilityResult(stable=certified & (np.round(Z) == 0), certified=certified, zeros=zeros)


def _split(fam: CharacteristicFamily, delta: np.ndarray, absd: np.ndarray, a: float, b: float,
           depth: int) -> float | None:
    """Phase change of one member over ``[a, b]`` by recursive splitting, or None."""
    w = np.linspace(a, b, 9)
    val, dval, bound2, err, derr = _combine(fam, delta[None, :], absd[None, :], w)
    val, dval, bound2, err, derr = val[0], dval[0], bound2[0], err[0], derr[0]
    ok = _passes(val, dval, bound2, err, derr, np.diff(w))
    total = 0.0
    for k in range(8):
        if ok[k]:
            total += float(np.angle(val[k + 1] / val[k]))
        elif depth > 0:
            sub = _split(fam, delta, absd, w[k], w[k + 1], depth - 1)
            if sub is None:
                return None
            total += sub
        else:
            return None
    return total


#: the former name of :class:`PointStabilityResult`, kept so that existing code runs
PointVerdicts = PointStabilityResult
