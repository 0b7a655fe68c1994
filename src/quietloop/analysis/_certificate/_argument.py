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
(:mod:`~quietloop.analysis._certificate._argument_taylor`) and
``M_2(b) = sum_{k,i} |c_{k,i}| (i (i-1) b^{i-2} + 2 i tau_k b^{i-1} + tau_k^2 b^i)``
bounds ``|d^2 chi / d omega^2|`` on the interval (it grows with omega).  Then
``chi(j omega)`` stays in a disc about ``chi(ja)`` that excludes 0, so the phase
moves by less than ``pi/2`` and the principal difference of the end values is the
phase change.  An interval passes *on the floats* when its margin exceeds
:data:`~._argument_taylor.RECHECK` times the rounding terms; one that passes only with less margin is
decided in ball arithmetic (python-flint ``arb``/``acb`` at 128 bits, exact
coefficients and delays: no float bound enters), and one that fails is split in 8
(per point, :func:`~._argument_intervals._split`, recursively).  A point that still fails after the
splits is left undecided (``certified`` False), for the roots to decide.

The float side (the rows' tables, the rounding bounds of the test and their derivation, the
compiled scan) is :mod:`~quietloop.analysis._certificate._argument_taylor`; the ball re-check
and the splitting are :mod:`~quietloop.analysis._certificate._argument_intervals`.

The values, bounds and cutoff of all points come from the family's rows,
evaluated once on the grid: the cost per point is a few small sums per grid point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._model import OutputFeedback, ParameterBox
from .._characteristic._family import CharacteristicFamily, characteristic_family
from .._characteristic._zero_count import family_cutoff
from ._argument_intervals import _decide, _Point
from ._argument_taylor import _ETA, _INFL, _U, _key, _member, _row_tables, _scan_points

__all__ = ["PointStabilityResult", "certified_points"]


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
        :data:`~._argument_taylor.RECHECK` times the rounding terms, or they failed on the floats).
    phase_error : ndarray of float, optional
        Bound on the rounding of ``pi Z`` (rad); a count is accepted only below ``pi/4``.
    """

    stable: np.ndarray
    certified: np.ndarray
    zeros: np.ndarray
    rechecked: np.ndarray | None = None
    phase_error: np.ndarray | None = None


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


def certified_points(box: ParameterBox, law: OutputFeedback, points: Any, *,
                     grid_points: int = 1500, max_splits: int = 6,
                     family: CharacteristicFamily | None = None) -> PointStabilityResult:
    """Certified stability of the closed loop at each point of the box (argument principle).

    Every decisive inequality is proved: on the floats with the rounding bound of the
    module doc (and :data:`~._argument_taylor.RECHECK` times its room), else in ball arithmetic.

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
