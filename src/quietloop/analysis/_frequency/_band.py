"""Worst cases of delay systems in a frequency band: the largest and smallest gains.

:func:`worst_case_band` samples ``|H|^2`` on a grid fine against the delays' phase and the
resonances of ``A``, then zooms on its best local extrema, all at once (the evaluator of
:mod:`~quietloop.analysis._frequency._frequency`); :func:`check_band` is the band's check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._systems import DelaySystem
from ._frequency import _MAX_CANDIDATES, _Evaluator, _names, _real, _system

__all__ = ["BandWorstCaseResult", "check_band", "worst_case_band"]


@dataclass(frozen=True)
class BandWorstCaseResult:
    """Largest and smallest gain ``|H_{input -> output}(j omega)|`` over a band.

    Attributes
    ----------
    band : tuple of float
        ``(lo, hi)`` in rad/s.
    input, outputs : str, tuple of str
        Signal names.
    omega_worst, gain_worst : dict of str to float
        Per output, the frequency (rad/s) of the largest gain and that gain.
    omega_min, gain_min : dict of str to float
        Per output, the frequency of the smallest gain (the deepest notch) and that gain.
    evaluations : int
        Frequencies at which ``H`` was evaluated (grid + refinements, all outputs).
    grid_points : int
        Size of the initial grid.
    tol : float
        Relative tolerance on the extremal frequencies.
    """

    band: tuple[float, float]
    input: str
    outputs: tuple[str, ...]
    omega_worst: dict[str, float]
    gain_worst: dict[str, float]
    omega_min: dict[str, float]
    gain_min: dict[str, float]
    evaluations: int
    grid_points: int
    tol: float

    def format(self) -> str:
        """Text table: one line per output."""
        lo, hi = self.band
        lines = [f"{self.input} -> output over [{lo:g}, {hi:g}] rad/s",
                 f"{'output':>8} {'max gain':>12} {'at (rad/s)':>12} {'min gain':>12} {'at (rad/s)':>12}"]
        lines += [f"{o:>8} {self.gain_worst[o]:12.5g} {self.omega_worst[o]:12.6g} "
                  f"{self.gain_min[o]:12.5g} {self.omega_min[o]:12.6g}" for o in self.outputs]
        return "\n".join(lines)


def check_band(band: Any) -> tuple[float, float]:
    """The band ``(lo, hi)`` as floats, checked.

    Parameters
    ----------
    band : pair of float
        ``(lo, hi)`` in rad/s.

    Returns
    -------
    tuple of float

    Raises
    ------
    ParameterError
        For a band that is not a pair of numbers, not finite, starts at or below 0, is empty
        or inverted.
    """
    fix = "give band=(lo, hi) in rad/s with 0 < lo < hi, both finite"
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid("band", band, "is not a pair of numbers", fix)) from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ParameterError(invalid("band", band, "has a non-finite end", fix))
    if lo <= 0:
        raise ParameterError(invalid("band", band, f"starts at {lo:g} <= 0 rad/s", fix))
    if lo == hi:
        raise ParameterError(invalid("band", band, "is empty (lo == hi)", fix))
    if lo > hi:
        raise ParameterError(invalid("band", band, "is inverted (lo > hi)", f"{fix}: swap the ends"))
    return lo, hi


def _grid(system: DelaySystem, lo: float, hi: float, max_points: int) -> np.ndarray:
    """Log grid: >= 200 points, >= 50 per decade, step <= 2 pi / (20 tau_max), plus the
    imaginary parts of the eigenvalues of A that fall in the band."""
    count = max(200, math.ceil(50 * math.log10(hi / lo)) + 1)
    if system.n_delays:
        dw = 2.0 * math.pi / (20.0 * float(np.max(system.tau)))
        if dw < hi:  # largest step of a log grid is its last: hi (1 - (lo/hi)^(1/(N-1)))
            count = max(count, math.ceil(math.log(hi / lo) / -math.log1p(-dw / hi)) + 1)
    if count > max_points:
        raise ParameterError(invalid("band", (lo, hi), f"needs {count} grid points (> max_points="
                                     f"{max_points}) to resolve the delay phase", "narrow the band"))
    grid = np.geomspace(lo, hi, count)
    grid[0], grid[-1] = lo, hi
    if system.n_states:
        im = np.abs(np.linalg.eigvals(system.A).imag)
        grid = np.union1d(grid, im[(im > lo) & (im < hi)])
    return grid


#: local grid of a refinement round of :func:`worst_case_band` (the bracket shrinks by
#: (ZOOM_POINTS - 1) / 2 a round) and the most rounds
ZOOM_POINTS = 33
ZOOM_ROUNDS = 8


def _candidates(grid: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The best sampled local minima of ``v`` (band ends included, the grid minimum always)."""
    n = v.size
    inner = np.flatnonzero((v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:])) + 1
    ends = [k for k, nb in ((0, 1), (n - 1, n - 2)) if v[k] < v[nb]]
    cand = np.union1d(np.concatenate([inner, ends]).astype(int), [int(np.argmin(v))])
    return cand[np.argsort(v[cand], kind="stable")[:_MAX_CANDIDATES]]


def _refine_all(ev: _Evaluator, grid: np.ndarray, m2: np.ndarray, tol: float,
                notches: bool = True) -> list[tuple[float, float, float, float]]:
    """Per output ``(omega_max, gain_max, omega_min, gain_min)``, every extremum refined at once.

    Each candidate's bracket (its two grid neighbours) is zoomed: ``ZOOM_POINTS`` points, the
    best of them and its neighbours the next bracket, until the bracket is ``tol * omega``
    wide; all brackets of all outputs in one evaluation per round.  A last parabolic step
    through the best point and its neighbours lands on a smooth extremum of ``|H|^2`` (exactly
    on a notch, where ``|H|^2`` is quadratic).
    """
    n, outs = m2.shape
    jobs = []  # (output, sign, lo, hi, centre)
    best: dict[tuple[int, float], tuple[float, float]] = {}
    for j in range(outs):
        for sign in (-1.0, 1.0) if notches else (-1.0,):
            v = sign * m2[:, j]
            cand = _candidates(grid, v)
            best[(j, sign)] = (float(v[cand[0]]), float(grid[cand[0]]))
            for k in cand:
                jobs.append((j, sign, grid[max(k - 1, 0)], grid[min(k + 1, n - 1)], grid[k]))
    jobs = [job for job in jobs if job[3] > job[2]]
    if jobs:
        out_j = np.array([job[0] for job in jobs])
        sign = np.array([job[1] for job in jobs])
        lo = np.array([job[2] for job in jobs], dtype=float)
        hi = np.array([job[3] for job in jobs], dtype=float)
        width = tol * np.array([job[4] for job in jobs], dtype=float)
        frac = np.linspace(0.0, 1.0, ZOOM_POINTS)
        rows = np.arange(len(jobs))

        def values(pts: np.ndarray) -> np.ndarray:
            h = ev(pts.reshape(-1))  # (points, outputs, 1)
            m = np.abs(h[:, :, 0]).reshape(*pts.shape, outs) ** 2
            return sign[:, None] * m[rows, :, out_j]

        for _ in range(ZOOM_ROUNDS):
            pts = lo[:, None] + (hi - lo)[:, None] * frac[None, :]
            v = values(pts)
            k = np.argmin(v, axis=1)
            step = (hi - lo) / (ZOOM_POINTS - 1)
            centre = pts[rows, k]
            for r in rows:
                key = (int(out_j[r]), float(sign[r]))
                if v[r, k[r]] < best[key][0]:
                    best[key] = (float(v[r, k[r]]), float(centre[r]))
            lo, hi = np.maximum(centre - step, lo), np.minimum(centre + step, hi)
            if np.all(hi - lo <= 2 * width):
                break
        # the parabola through (centre - step, centre, centre + step)
        left, mid, right = lo, 0.5 * (lo + hi), hi
        three = values(np.stack([left, mid, right], axis=1))
        d = 0.5 * (hi - lo)
        curv = three[:, 0] - 2 * three[:, 1] + three[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(curv > 0, 0.5 * d * (three[:, 0] - three[:, 2]) / curv, 0.0)
        x = np.clip(mid + np.nan_to_num(shift), lo, hi)
        vx = values(x[:, None])[:, 0]
        for r in rows:
            key = (int(out_j[r]), float(sign[r]))
            for val, at in ((three[r, 1], mid[r]), (vx[r], x[r])):
                if val < best[key][0]:
                    best[key] = (float(val), float(at))
    out = []
    for j in range(outs):
        (vmax, wmax), (vmin, wmin) = best[(j, -1.0)], best.get((j, 1.0), (math.nan, math.nan))
        out.append((wmax, math.sqrt(max(-vmax, 0.0)), wmin, math.sqrt(max(vmin, 0.0))))
    return out


def worst_case_band(
    system: DelaySystem,
    band: tuple[float, float],
    input: str,
    outputs: str | Sequence[str],
    *,
    tol: float = 1e-4,
    max_points: int = 2_000_000,
    notches: bool = True,
) -> BandWorstCaseResult:
    """Largest gain ``max_{lo <= omega <= hi} |H_{input -> output}(j omega)|`` per output,
    and the smallest (the deepest notch).

    Parameters
    ----------
    system : DelaySystem
        The system.
    band : tuple of float
        ``(lo, hi)`` in rad/s, ``0 < lo < hi``, both finite.
    input, outputs : str, str or sequence of str
        Input name and output name(s).
    tol : float, optional
        Relative tolerance on the frequency of each extremum (default 1e-4),
        in ``(0, 0.1)``; below ~1e-8 Brent's own floor ``sqrt(eps) |omega|`` applies.
    max_points : int, optional
        Largest initial grid accepted (default 2e6).
    notches : bool, optional
        Also refine the smallest gains (default); False leaves ``omega_min`` and ``gain_min``
        NaN and costs about half (an optimizer that needs the peaks only).

    Returns
    -------
    BandWorstCaseResult

    Raises
    ------
    ParameterError
        For a band that is empty (lo == hi), inverted (lo > hi), starts at or
        below 0 or is not finite (the message names ``band`` and its value);
        an unknown name; or a bad ``tol``.

    Notes
    -----
    1. Grid: log-spaced, >= 200 points, >= 50 per decade and a step
       ``<= 2 pi / (20 tau_max)`` (>= 20 points per 2 pi of the fastest delay
       phase rotation ``omega tau_max``), plus the imaginary parts of the
       eigenvalues of ``A`` in the band (the delay-free resonances); one batched call.
    2. Refinement: per output, the 20 largest local maxima of the sampled
       ``|H|^2`` (band ends included, and always the grid maximum) are zoomed on the
       bracket of their two grid neighbours: 33 points, the best and its neighbours
       the next bracket, until it is ``tol * omega`` wide (all brackets of all outputs
       in one batched call per round), then one parabolic step through the best
       point and its neighbours; so the extremal frequency is known to ``tol``
       relative.  Notches: the same on ``|H|^2``, smooth (quadratic) at a zero of H,
       where the parabolic step is exact.  A smooth peak's gain is then accurate to
       ~``(tol omega / half-width)^2 / 2``.

    A peak narrower than the grid step that is not the largest sample of its
    bracket could still be missed (the eigenvalue points guard the resonances of A).
    """
    system = _system(system)
    lo, hi = check_band(band)
    input = _names("input", input, system.inputs, single=True)[0]
    outs = _names("outputs", outputs, system.outputs)
    if not _real(tol) or not 0 < tol < 0.1:
        raise ParameterError(invalid("tol", tol, "must be a number in (0, 0.1)", "use e.g. 1e-4"))
    ev = _Evaluator(system, [input], outs)
    grid = _grid(system, lo, hi, max_points)
    m2 = np.abs(ev(grid)[:, :, 0]) ** 2
    w_max, g_max, w_min, g_min = {}, {}, {}, {}
    for o, (a, b, c, d) in zip(outs, _refine_all(ev, grid, m2, float(tol), bool(notches)),
                               strict=True):
        w_max[o], g_max[o], w_min[o], g_min[o] = a, b, c, d
    return BandWorstCaseResult((lo, hi), input, tuple(outs), w_max, g_max, w_min, g_min,
                         ev.calls, int(grid.size), float(tol))
