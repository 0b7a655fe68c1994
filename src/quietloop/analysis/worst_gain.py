"""Exact worst-case gains over the box: max over q of ``|H(j omega)|``, per frequency and over a band.

With ``u = K y``, ``K = N / a`` (the controller, :mod:`~quietloop.analysis.quasipoly`),
``chi = Q a - k R N`` and ``M_i`` the controller's ``y -> ybar_i``, every closed-loop
transfer function is a Moebius map of ``Q(j omega)``:

============  ====================================  =====================
 from -> to    numerator                            denominator
============  ====================================  =====================
 w -> z_i      (j omega)^i k R N                    chi
 f -> z_i      (j omega)^i a                        chi
 w -> e_i      (j omega)^i k R N - M_i a Q          chi
 f -> e_i      ((j omega)^i - M_i) a                chi
 w -> u        N Q                                  chi
 f -> u        N                                    chi
============  ====================================  =====================

Over a box of Q's coefficients, ``Q(j omega)`` fills an axis-aligned rectangle
(even coefficients move the real part, odd ones the imaginary part).  A
Moebius map is analytic where ``chi != 0``, so ``|H|`` is largest on the
rectangle's boundary (maximum modulus), and on each edge ``|H|^2`` is a ratio
of two quadratics in the edge parameter, maximised in closed form.  So the
worst case per frequency is exact (up to float rounding), unlike bounds of the
``wcgain`` kind; over a band it is found on a dense grid refined by bounded
Brent at the largest local maxima.  It assumes the family is stable at every
point (certify first): where ``chi`` vanishes on the rectangle the gain is
unbounded and is reported as ``inf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ..control import OutputFeedback
from ..errors import ParameterError, invalid
from ..estimators import estimate_names
from ..plant import ParameterBox
from .frequency import check_band
from .quasipoly import check_law, controller_polynomials, controller_system

__all__ = ["WorstCaseGainResult", "worst_case_curve", "worst_case_gain"]


@dataclass(frozen=True)
class _Pieces:
    """Everything but Q, at the frequencies asked for."""

    omega: np.ndarray
    Qref: np.ndarray
    re_lo: np.ndarray
    re_hi: np.ndarray
    im_lo: np.ndarray
    im_hi: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def _parse_output(output: str, gamma: int) -> tuple[str, int]:
    valid = [f"z{i}" for i in range(gamma)] + [f"e{i}" for i in range(gamma)] + ["u"]
    if not isinstance(output, str) or output not in valid:
        raise ParameterError(invalid("output", output, "is not an output of this loop",
                                     f"use one of {valid}"))
    return (output, 0) if output == "u" else (output[0], int(output[1:]))


def _pieces(box: ParameterBox, law: OutputFeedback, output: str, input: str,
            omega: np.ndarray) -> _Pieces:
    check_law(law)
    if input not in ("w", "f"):
        raise ParameterError(invalid("input", input, "is not an input of the loop",
                                     "use 'w' (noise) or 'f' (disturbance)"))
    plant = box.plant
    kind, i = _parse_output(output, plant.gamma)
    other = [nm for nm in box.names if not nm.startswith("q")]
    if other:
        raise ParameterError(invalid("box", dict(box.intervals), f"makes {other} uncertain: the "
                                     "worst-case gain is exact only for uncertain Q "
                                     "coefficients", "fix k and R at their nominal values"))
    s = 1j * omega
    a, N = controller_polynomials(law)
    av = np.polyval([float(c) for c in a.coeffs()][::-1], s)
    Nv = N(s)
    kR = plant.k * np.polyval(plant.R, s)
    Qref = np.polyval(plant.Q, s)
    # rectangle of Q(j omega) over the box: each q_i moves Re (i even) or Im (i odd)
    re_lo, re_hi = np.zeros_like(omega), np.zeros_like(omega)
    im_lo, im_hi = np.zeros_like(omega), np.zeros_like(omega)
    coeffs = plant.coefficients
    for nm, lo, hi in zip(box.names, box.lower, box.upper, strict=True):
        j = int(nm[1:])
        gen = s**j
        d_lo, d_hi = (lo - coeffs[nm]) * gen, (hi - coeffs[nm]) * gen
        if j % 2 == 0:
            re_lo += np.minimum(d_lo.real, d_hi.real)
            re_hi += np.maximum(d_lo.real, d_hi.real)
        else:
            im_lo += np.minimum(d_lo.imag, d_hi.imag)
            im_hi += np.maximum(d_lo.imag, d_hi.imag)
    zero = np.zeros_like(s)
    if kind in ("z", "e"):
        if kind == "e":
            M = controller_system(law, estimate_names(plant.gamma)).transfer_matrix(omega)[:, i, 0]
        if input == "w":
            A = s**i * kR * Nv
            B = -M * av if kind == "e" else zero
        else:
            A = (s**i - M) * av if kind == "e" else s**i * av
            B = zero
    else:
        A, B = (zero, Nv) if input == "w" else (Nv, zero)
    return _Pieces(omega, Qref, re_lo, re_hi, im_lo, im_hi, A, B, -kR * Nv, av)


def _edge_max(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray,
              delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max over t in [0, 1] of |alpha + t beta|^2 / |gamma + t delta|^2, and its t."""
    a0, a1, a2 = np.abs(alpha) ** 2, 2 * (np.conj(alpha) * beta).real, np.abs(beta) ** 2
    b0, b1, b2 = np.abs(gamma) ** 2, 2 * (np.conj(gamma) * delta).real, np.abs(delta) ** 2
    # derivative's numerator: (a1 b0 - a0 b1) + 2 (a2 b0 - a0 b2) t + (a2 b1 - a1 b2) t^2
    qa, qb, qc = a2 * b1 - a1 * b2, 2 * (a2 * b0 - a0 * b2), a1 * b0 - a0 * b1
    cands = [np.zeros_like(a0), np.ones_like(a0)]
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(np.maximum(qb**2 - 4 * qa * qc, 0.0))
        lin = np.where(qb != 0, -qc / qb, 0.0)
        for sign in (1.0, -1.0):
            root = np.where(np.abs(qa) > 1e-300, (-qb + sign * disc) / (2 * qa), lin)
            cands.append(np.clip(np.nan_to_num(root, nan=0.0), 0.0, 1.0))
    best_v, best_t = np.full(a0.shape, -1.0), np.zeros_like(a0)
    for t in cands:
        num = a0 + a1 * t + a2 * t**2
        den = b0 + b1 * t + b2 * t**2
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.where(den > 0, num / den, np.inf)
        better = v > best_v
        best_v, best_t = np.where(better, v, best_v), np.where(better, t, best_t)
    return best_v, best_t


def _worst(p: _Pieces) -> tuple[np.ndarray, np.ndarray]:
    """Worst |H| per frequency and the worst Q(j omega)."""
    corners = [p.Qref + (p.re_lo + 1j * p.im_lo), p.Qref + (p.re_hi + 1j * p.im_lo),
               p.Qref + (p.re_hi + 1j * p.im_hi), p.Qref + (p.re_lo + 1j * p.im_hi)]
    best, where = np.full(p.omega.shape, -1.0), np.array(corners[0])
    for k in range(4):
        q0, q1 = corners[k], corners[(k + 1) % 4]
        v, t = _edge_max(p.A + p.B * q0, p.B * (q1 - q0), p.C + p.D * q0, p.D * (q1 - q0))
        better = v > best
        best, where = np.where(better, v, best), np.where(better, q0 + t * (q1 - q0), where)
    return np.sqrt(best), where


def _params_at(box: ParameterBox, omega: float, Q: complex) -> dict[str, float]:
    """A box point whose Q(j omega) equals the given value on the rectangle's boundary."""
    coeffs = box.plant.coefficients
    s = 1j * omega
    Qref = complex(np.polyval(box.plant.Q, s))
    target = Q - Qref
    out = {}
    for part, parity in ((target.real, 0), (target.imag, 1)):
        names = [nm for nm in box.names if int(nm[1:]) % 2 == parity]
        lo_pt, hi_pt, lo_v, hi_v = {}, {}, 0.0, 0.0
        for nm in names:
            j = int(nm[1:])
            lo, hi = box.intervals[nm]
            gen = (s**j).real if parity == 0 else (s**j).imag
            a, b = (lo, hi) if gen >= 0 else (hi, lo)
            lo_pt[nm], hi_pt[nm] = a, b
            lo_v += (a - coeffs[nm]) * gen
            hi_v += (b - coeffs[nm]) * gen
        t = 0.0 if hi_v == lo_v else min(1.0, max(0.0, (part - lo_v) / (hi_v - lo_v)))
        for nm in names:
            out[nm] = lo_pt[nm] + t * (hi_pt[nm] - lo_pt[nm])
    return {nm: out[nm] for nm in box.names}


def worst_case_curve(box: ParameterBox, law: OutputFeedback, output: str, input: str,
                     omega: Any) -> np.ndarray:
    """``max over the box of |H_{input -> output}(j omega)|`` at each frequency (rad/s).

    Parameters
    ----------
    box : ParameterBox
        Uncertain Q coefficients only.
    law : OutputFeedback
    output : str
        ``z<i>``, ``e<i>`` or ``u``.
    input : str
        ``"w"`` or ``"f"``.
    omega : array_like
        Frequencies in rad/s, > 0.

    Returns
    -------
    ndarray
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ParameterError(invalid("omega", np.asarray(omega).tolist(), "must be finite "
                                     "frequencies >= 0", "give rad/s values"))
    return _worst(_pieces(box, law, output, input, w))[0]


@dataclass(frozen=True)
class WorstCaseGainResult:
    """Worst case of ``|H_{input -> output}(j omega)|`` over the box and a band.

    Attributes
    ----------
    output, input : str
    band : (float, float)
        rad/s.
    gain : float
        The worst gain.
    omega : float
        Where it occurs, rad/s.
    params : dict of str to float
        A box point attaining it.
    nominal_gain : float
        The nominal plant's largest gain over the band (same grid and refinement).
    """

    output: str
    input: str
    band: tuple[float, float]
    gain: float
    omega: float
    params: dict[str, float]
    nominal_gain: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"output": self.output, "input": self.input, "band": list(self.band),
                "gain": self.gain, "omega": self.omega, "params": self.params,
                "nominal_gain": self.nominal_gain}


def _band_grid(law: OutputFeedback, lo: float, hi: float, points: int) -> np.ndarray:
    w = np.geomspace(lo, hi, points)
    taus = [float(law.estimator.h) * (law.order - 1)] if hasattr(law.estimator, "h") else []
    if taus and taus[0] > 0:
        step = 2 * math.pi / (40 * taus[0])
        w = np.union1d(w, np.arange(lo, hi, step)) if (hi - lo) / step < 2e5 else w
    return np.union1d(w, [hi])


def worst_case_gain(box: ParameterBox, law: OutputFeedback, output: str, input: str = "w",
                    band: tuple[float, float] = (400.0, 600.0), *, points: int = 400,
                    tol: float = 1e-6) -> WorstCaseGainResult:
    """Largest ``|H_{input -> output}(j omega)|`` over the whole box and a band together.

    Parameters
    ----------
    box : ParameterBox
        Uncertain Q coefficients only (see the module docstring).
    law : OutputFeedback
    output : str
        ``z<i>``, ``e<i>`` or ``u``.
    input : {"w", "f"}
    band : (float, float)
        rad/s, ``0 < lo < hi``; ``(w, w)`` asks for the single frequency ``w``.
    points : int
        Log grid size (a linear grid dense against the delays' phase is added).
    tol : float
        Relative tolerance of the refined frequency.

    Returns
    -------
    WorstCaseGainResult
    """
    try:
        single = float(band[0]) == float(band[1]) and float(band[0]) > 0
    except (TypeError, ValueError, IndexError):
        single = False
    if single:  # one frequency: the exact worst case over the box there
        w = float(band[0])
        q = _pieces(box, law, output, input, np.array([w]))
        worst, where = _worst(q)
        nominal = float(np.abs((q.A + q.B * q.Qref) / (q.C + q.D * q.Qref))[0])
        return WorstCaseGainResult(output=output, input=input, band=(w, w), gain=float(worst[0]),
                             omega=w, params=_params_at(box, w, complex(where[0])),
                             nominal_gain=nominal)
    lo, hi = check_band(band)
    grid = _band_grid(law, lo, hi, points)
    p = _pieces(box, law, output, input, grid)
    worst, _ = _worst(p)
    nominal = np.abs((p.A + p.B * p.Qref) / (p.C + p.D * p.Qref))

    def refine(values: np.ndarray, f) -> tuple[float, float]:
        i_best = int(np.argmax(values))
        best_w, best_v = float(grid[i_best]), float(values[i_best])
        peaks = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
        for i in sorted(set(peaks.tolist()) | {i_best}, key=lambda k: -values[k])[:12]:
            a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
            if b <= a:
                continue
            r = minimize_scalar(lambda x: -f(x), bounds=(a, b), method="bounded",
                                options={"xatol": tol * b})
            if -r.fun > best_v:
                best_w, best_v = float(r.x), float(-r.fun)
        return best_w, best_v

    def worst_at(x: float) -> float:
        return float(_worst(_pieces(box, law, output, input, np.array([x])))[0][0])

    def nominal_at(x: float) -> float:
        q = _pieces(box, law, output, input, np.array([x]))
        return float(np.abs((q.A + q.B * q.Qref) / (q.C + q.D * q.Qref))[0])

    w_star, g_star = refine(worst, worst_at)
    _, g_nom = refine(nominal, nominal_at)
    q = _pieces(box, law, output, input, np.array([w_star]))
    _, where = _worst(q)
    return WorstCaseGainResult(output=output, input=input, band=(lo, hi), gain=g_star, omega=w_star,
                         params=_params_at(box, w_star, complex(where[0])), nominal_gain=g_nom)


#: the former name of :class:`WorstCaseGainResult`, kept so that existing code runs
WorstCaseGain = WorstCaseGainResult
