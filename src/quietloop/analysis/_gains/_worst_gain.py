"""Exact worst-case gains over the box: max over q of ``|H(j omega)|``, per frequency and over a band.

With ``u = K y``, ``K = N / a`` (the controller, :mod:`~quietloop.analysis._characteristic._quasipoly`),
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
of two quadratics in the edge parameter, maximized in closed form.

With ``k`` (or ``R``) uncertain too, or a box of physical parameters that
``Q(j omega)`` and ``k R(j omega)`` depend on affinely, ``H = n/d`` with ``n`` and
``d`` affine in the parameters, and the maximum over the box is still attained
on one of its edges (at an interior critical point of ``|H|`` some direction
leaves ``H`` constant, see :func:`_worst_affine`), where the same closed form
applies.  So the worst case per frequency is exact (up to float rounding),
unlike bounds of the ``wcgain`` kind; over a band it is found on a dense grid
refined by bounded Brent at the largest local maxima.  It assumes the family is
stable at every point (certify first): where ``chi`` vanishes on the box the
gain is unbounded and is reported as ``inf``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._expressions import polynomial_shift
from ..._model import OutputFeedback, ParameterBox
from ...estimators import estimate_names
from .._characteristic._balls import ball_values
from .._characteristic._quasipoly import check_law, controller_numerators, controller_polynomials
from .._frequency._band import check_band
from ._gain_kernel import rectangle_worst
from ._member_gain import member_cloud, member_gains, transfer_terms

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


@dataclass(frozen=True)
class _Loop:
    """What a worst-case computation needs that does not depend on the frequency (built once).

    ``N`` is the controller's numerator (``K = N / a``), ``M`` (for an estimate ``e<i>``) the
    numerator of the estimate's transfer from ``y`` over the same ``a``; both exact.
    ``X_coef`` and ``Y_coef`` (general form only) hold, per ascending power of ``lambda``, the
    nominal coefficient of ``Q`` and of ``k R`` and their slopes in each parameter.
    """

    box: ParameterBox
    kind: str
    index: int
    input: str
    a_desc: list[float]
    N: Any
    M: Any
    X_coef: np.ndarray | None
    Y_coef: np.ndarray | None
    cloud: np.ndarray | None = None  # members searched when the dependence is not affine


def _prepare(box: ParameterBox, law: OutputFeedback, output: str, input: str) -> _Loop:
    """Check the arguments and build the frequency-independent parts (see :class:`_Loop`)."""
    check_law(law)
    if input not in ("w", "f"):
        raise ParameterError(invalid("input", input, "is not an input of the loop",
                                     "use 'w' (noise) or 'f' (disturbance)"))
    kind, i = _parse_output(output, box.plant.gamma)
    M = None
    if kind == "e":  # the estimate's numerator over the same denominator as u's
        estimate = estimate_names(box.plant.gamma)[i]
        a, numerators = controller_numerators(law, ("u", estimate))
        N, M = numerators["u"], numerators[estimate]
    else:
        a, N = controller_polynomials(law)
    X_coef = Y_coef = None
    if not _rectangle_box(box):
        if box.dimension == 0:
            raise ParameterError(invalid("box", dict(box.intervals), "has no uncertain parameter",
                                         "give at least one interval"))
        try:
            X_coef, Y_coef = _affine_coefficients(box)
        except ParameterError:  # products, powers, quotients: a search over the box's members
            return _Loop(box, kind, i, input, [float(c) for c in a.coeffs()][::-1], N, M, None,
                         None, member_cloud(box))
    return _Loop(box, kind, i, input, [float(c) for c in a.coeffs()][::-1], N, M, X_coef, Y_coef)


def _affine_coefficients(box: ParameterBox) -> tuple[np.ndarray, np.ndarray]:
    """``Q`` and ``k R`` as ``c0 + sum_p delta_p c_p`` per power: arrays (power, 1 + p)."""
    polys = box.coefficient_polynomials()
    kR = box.gain_times_r()
    dim = box.dimension
    origin = [Fraction(float(x)) for x in box.nominal_point]
    shifted = {nm: None if p is None else polynomial_shift(p, origin) for nm, p in polys.items()}
    kr_shift = None if kR is None else [polynomial_shift(p, origin) for p in kR]
    if kr_shift is None or any(p is None or any(sum(m) > 1 for m in p) for p in
                               (*shifted.values(), *kr_shift)):
        raise ParameterError(invalid(
            "box", dict(box.intervals), "makes Q(j omega) or k R(j omega) depend on the parameters "
            "in a way that is not affine (e.g. k and a coefficient of R uncertain together, or a "
            "product of parameters)", "the exact worst case needs affine dependence: fix k or R, "
            "or write the coefficients as affine functions of the parameters"))
    zero = (0,) * dim
    units = [tuple(int(k == j) for k in range(dim)) for j in range(dim)]

    def table(coeffs: list[dict]) -> np.ndarray:
        return np.array([[float(p.get(zero, 0))] + [float(p.get(u, 0)) for u in units]
                         for p in coeffs])

    n = box.plant.n
    return table([*(shifted[f"q{i}"] for i in range(n)), {zero: Fraction(1)}]), table(kr_shift)


def _pieces(loop: _Loop, omega: np.ndarray) -> _Pieces:
    """The rectangle form (a box of Q's coefficients only)."""
    box = loop.box
    plant = box.plant
    kind, i, input = loop.kind, loop.index, loop.input
    s = 1j * omega
    av = np.polyval(loop.a_desc, s)
    Nv = loop.N(s)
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
    A, B, C, D = transfer_terms(kind, i, input, s, av, Nv, loop.M(s) if kind == "e" else None, kR)
    return _Pieces(omega, Qref, re_lo, re_hi, im_lo, im_hi, A, B, C, D)


def _rectangle_box(box: ParameterBox) -> bool:
    """A coefficient box of Q's coefficients only: ``Q(j omega)`` fills an axis-aligned rectangle."""
    return not box.is_physical and all(nm.startswith("q") for nm in box.names)


@dataclass(frozen=True)
class _Affine:
    """``H = (n0 + sum_p delta_p n_p) / (d0 + sum_p delta_p d_p)`` over the box of offsets."""

    omega: np.ndarray
    n0: np.ndarray  # (F,)
    n: np.ndarray  # (F, p)
    d0: np.ndarray
    d: np.ndarray
    lower: np.ndarray  # (p,) offsets of the box from the nominal point
    upper: np.ndarray


def _affine(loop: _Loop, omega: np.ndarray) -> _Affine:
    """The general form: ``Q(j omega)`` and ``k R(j omega)`` affine in the parameters.

    With ``X = Q(j omega)``, ``Y = k R(j omega)``: ``H = (alpha_X X + alpha_Y Y + alpha_0) /
    (a X - N Y)`` (the table of the module docstring).
    """
    s = 1j * omega
    powers = s[:, None] ** np.arange(max(len(loop.X_coef), len(loop.Y_coef)))[None, :]
    X = powers[:, : len(loop.X_coef)] @ loop.X_coef  # (F, 1 + p): value and slopes
    Y = powers[:, : len(loop.Y_coef)] @ loop.Y_coef
    av = np.polyval(loop.a_desc, s)
    Nv = loop.N(s)
    i = loop.index
    zero = np.zeros_like(s)
    if loop.kind in ("z", "e"):
        Mv = loop.M(s) if loop.kind == "e" else zero  # the estimate's transfer times a
        if loop.input == "w":
            aX, aY, a0 = -Mv, s**i * Nv, zero
        else:
            aX, aY, a0 = zero, zero, s**i * av - Mv
    else:
        aX, aY, a0 = (Nv, zero, zero) if loop.input == "w" else (zero, zero, Nv)
    num = aX[:, None] * X + aY[:, None] * Y
    den = av[:, None] * X - Nv[:, None] * Y
    ref = loop.box.nominal_point
    return _Affine(omega, num[:, 0] + a0, num[:, 1:], den[:, 0], den[:, 1:],
                   loop.box.lower - ref, loop.box.upper - ref)


def _worst_affine(p: _Affine) -> tuple[np.ndarray, np.ndarray]:
    """Worst |H| per frequency over the box of offsets, and the worst offsets (F, p).

    The maximum of ``|H| = |n/d|`` (``n``, ``d`` affine in the offsets, ``d != 0`` on the box)
    is attained on an edge of the box.  At a critical point of ``|H|`` inside a face, the
    derivative ``v -> dH(v)`` is real-linear with its image in the real line ``i H R`` (that is
    what ``d|H|^2 = 2 Re(conj(H) dH) = 0`` says), so it has a kernel: a direction ``v0`` with
    ``dH(v0) = 0``.  Along ``x + t v0``, ``H`` is a Moebius map of ``t`` with zero derivative,
    hence constant (``n_v0 d = n d_v0`` gives ``n(t) d = n d(t)``), up to the face's boundary.
    So the maximum over each face is taken on its boundary, and by induction on an edge,
    where ``|H|^2`` is a ratio of quadratics in the edge parameter, maximized in closed form.
    """
    F, dim = p.n.shape
    corners = np.array(list(itertools.product(*zip(p.lower, p.upper, strict=True)))).reshape(-1, dim)
    best = np.full(F, -1.0)
    arg = np.zeros((F, dim))
    for v in corners:
        base_n = p.n0 + p.n @ v
        base_d = p.d0 + p.d @ v
        for j in range(dim):
            if v[j] != p.lower[j]:
                continue  # each edge once: from its lower end
            width = p.upper[j] - p.lower[j]
            val, t = _edge_max(base_n, p.n[:, j] * width, base_d, p.d[:, j] * width)
            better = val > best
            best = np.where(better, val, best)
            pt = np.repeat(v[None], F, axis=0)
            pt[:, j] += t * width
            arg[better] = pt[better]
    if dim == 0:
        best = np.abs(p.n0 / p.d0) ** 2
    return np.sqrt(best), arg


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
    """Worst |H| per frequency and the worst Q(j omega) (compiled, :mod:`._gain_kernel`)."""
    c = np.ascontiguousarray
    return rectangle_worst(c(p.A, complex), c(p.B, complex), c(p.C, complex), c(p.D, complex),
                           c(p.Qref, complex), c(p.re_lo, float), c(p.re_hi, float),
                           c(p.im_lo, float), c(p.im_hi, float))


def _worst_numpy(p: _Pieces) -> tuple[np.ndarray, np.ndarray]:
    """Worst |H| per frequency and the worst Q(j omega): the numpy reference of :func:`_worst`."""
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


def _evaluate(loop: _Loop, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, Any]:
    """``(worst, nominal, where)`` per frequency; ``where(i)`` is a box point attaining ``worst[i]``."""
    box = loop.box
    if loop.cloud is not None:  # a search over the members (nonlinear dependence)
        gains = member_gains(loop, loop.cloud, omega)
        best = np.argmax(gains, axis=0)
        worst = gains[best, np.arange(gains.shape[1])]
        nominal = gains[0]  # the cloud's first member is the nominal point
        return worst, nominal, lambda i: box.point_dict(loop.cloud[best[i]])
    if loop.X_coef is None:
        p = _pieces(loop, omega)
        worst, q = _worst(p)
        nominal = np.abs((p.A + p.B * p.Qref) / (p.C + p.D * p.Qref))
        return worst, nominal, lambda i: _params_at(box, float(omega[i]), complex(q[i]))
    a = _affine(loop, omega)
    worst, arg = _worst_affine(a)
    nominal = np.abs(a.n0 / a.d0)
    ref = box.nominal_point
    return worst, nominal, lambda i: dict(zip(box.names, (ref + arg[i]).tolist(), strict=True))


def worst_case_curve(box: ParameterBox, law: OutputFeedback, output: str, input: str,
                     omega: Any) -> np.ndarray:
    """``max over the box of |H_{input -> output}(j omega)|`` at each frequency (rad/s).

    Parameters
    ----------
    box : ParameterBox
        Any box whose plant has ``Q(j omega)`` and ``k R(j omega)`` affine in the parameters
        (a coefficient box with k or R uncertain, not both; a physical box with affine
        coefficients).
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
    return _evaluate(_prepare(box, law, output, input), w)[0]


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
    upper : float
        With ``rigorous=True``: a proved upper bound of the gain over the whole box and the
        whole band (``inf`` when the proof did not succeed); NaN when not asked for.
    certified : bool
        True when ``upper`` is proved.
    cells : int
        Frequency-phase cells of the proof.
    members : int
        0: the worst case over the box is exact at each frequency (closed form); otherwise the
        parameters enter nonlinearly and it is a search over this many members (the vertices,
        the nominal point, Sobol points): ``gain`` is attained, not a bound.
    """

    output: str
    input: str
    band: tuple[float, float]
    gain: float
    omega: float
    params: dict[str, float]
    nominal_gain: float
    upper: float = math.nan
    certified: bool = False
    cells: int = 0
    members: int = 0

    @property
    def lower(self) -> float:
        """The attained gain (at :attr:`omega` and :attr:`params`): a lower bound of the worst case."""
        return self.gain

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"output": self.output, "input": self.input, "band": list(self.band),
                "gain": self.gain, "omega": self.omega, "params": self.params,
                "nominal_gain": self.nominal_gain, "lower": self.gain, "upper": self.upper,
                "certified": self.certified, "cells": self.cells, "members": self.members,
                "basis": ("exact per frequency" if not self.members else
                          f"search over {self.members} members")}


def _band_grid(law: OutputFeedback, lo: float, hi: float, points: int) -> np.ndarray:
    w = np.geomspace(lo, hi, points)
    tau = law.estimator.largest_delay
    if tau > 0:
        step = 2 * math.pi / (40 * tau)
        w = np.union1d(w, np.arange(lo, hi, step)) if (hi - lo) / step < 2e5 else w
    return np.union1d(w, [hi])


def worst_case_gain(box: ParameterBox, law: OutputFeedback, output: str, input: str = "w",
                    band: tuple[float, float] = (400.0, 600.0), *, points: int = 400,
                    tol: float = 1e-6, rigorous: bool = False) -> WorstCaseGainResult:
    """Largest ``|H_{input -> output}(j omega)|`` over the whole box and a band together.

    Parameters
    ----------
    box : ParameterBox
        As in :func:`worst_case_curve`.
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
    rigorous : bool
        Also prove an upper bound over the whole box and band
        (:func:`~quietloop.analysis._gains._certified_gain.prove_gain_bound`), tried at
        ``PROOF_SLACKS`` above the attained gain (0.5 %, then 2 %, then 10 %).

    Returns
    -------
    WorstCaseGainResult
        ``gain`` is attained (a lower bound of the worst case, float); with ``rigorous``,
        ``upper`` is proved and ``certified`` says whether the proof succeeded.
    """
    result = _search(box, law, output, input, band, points, tol)
    return _proved(box, law, result) if rigorous else result


#: local grid of each refinement round of the band search, and the rounds at most (the
#: bracket shrinks by a factor (ZOOM_POINTS - 1) / 2 per round, to the tolerance ``tol``)
ZOOM_POINTS = 33
ZOOM_ROUNDS = 6

#: relative margins above the attained gain at which an upper bound is tried, in turn
PROOF_SLACKS = (5e-3, 2e-2, 1e-1)


def _proved(box: ParameterBox, law: OutputFeedback, res: WorstCaseGainResult) -> WorstCaseGainResult:
    """``res`` with a proved upper bound (see :mod:`~quietloop.analysis._gains._certified_gain`)."""
    from dataclasses import replace

    from flint import acb, arb

    from ._certified_gain import gain_family, prove_gain_bound

    fam = gain_family(box, law, res.output, res.input)
    offsets = np.array([res.params[n] for n in box.names]) - box.nominal_point
    tau, rows = fam.arb_rows
    at = ball_values(rows, tau, acb(0, arb(res.omega)))
    p = fam.dimension
    n = at[0] + sum((arb(float(o)) * at[1 + k] for k, o in enumerate(offsets)), acb(0))
    d = at[p + 1] + sum((arb(float(o)) * at[p + 2 + k] for k, o in enumerate(offsets)), acb(0))
    cells = 0
    for slack in PROOF_SLACKS:
        gamma = res.gain * (1 + slack)
        # the attained point must lie strictly inside: |n| < gamma |d| there, in balls
        if not (abs(n) - arb(gamma) * abs(d)).upper() < 0:
            continue
        proof = prove_gain_bound(fam, res.band, gamma)
        cells += proof.cells
        if proof.proved:
            return replace(res, upper=gamma, certified=True, cells=cells)
    return replace(res, upper=math.inf, certified=False, cells=cells)


def _search(box: ParameterBox, law: OutputFeedback, output: str, input: str,
            band: tuple[float, float], points: int, tol: float) -> WorstCaseGainResult:
    """The float search of :func:`worst_case_gain`: the attained worst case and its point."""
    try:
        single = float(band[0]) == float(band[1]) and float(band[0]) > 0
    except (TypeError, ValueError, IndexError):
        single = False
    loop = _prepare(box, law, output, input)
    if single:  # one frequency: the exact worst case over the box there
        w = float(band[0])
        worst, nominal, where = _evaluate(loop, np.array([w]))
        return WorstCaseGainResult(output=output, input=input, band=(w, w), gain=float(worst[0]),
                                   omega=w, params=where(0), nominal_gain=float(nominal[0]),
                                   members=_members(loop))
    lo, hi = check_band(band)
    grid = _band_grid(law, lo, hi, points)
    worst, nominal, _ = _evaluate(loop, grid)

    # the largest local maxima of the worst and of the nominal gain, refined together: each
    # bracket (a grid point and its neighbours) is zoomed ZOOM_ROUNDS times on a local grid of
    # ZOOM_POINTS, all brackets in one evaluation per round
    brackets, kinds, best = [], [], []
    for kind, values in ((0, worst), (1, nominal)):
        i_best = int(np.argmax(values))
        best.append((float(values[i_best]), float(grid[i_best])))
        peaks = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
        for i in sorted(set(peaks.tolist()) | {i_best}, key=lambda k: -values[k])[:12]:
            a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
            if b > a:
                brackets.append((a, b))
                kinds.append(kind)
    if brackets:
        lo_b = np.array([a for a, _ in brackets])
        hi_b = np.array([b for _, b in brackets])
        kinds_a = np.array(kinds)
        frac = np.linspace(0.0, 1.0, ZOOM_POINTS)
        for _ in range(ZOOM_ROUNDS):
            pts = lo_b[:, None] + (hi_b - lo_b)[:, None] * frac[None, :]
            w_all, n_all, _ = _evaluate(loop, pts.reshape(-1))
            vals = np.where(kinds_a[:, None] == 0, w_all.reshape(pts.shape),
                            n_all.reshape(pts.shape))
            k = np.argmax(vals, axis=1)
            for j in range(len(brackets)):
                v, x = float(vals[j, k[j]]), float(pts[j, k[j]])
                if v > best[kinds[j]][0]:
                    best[kinds[j]] = (v, x)
            step = (hi_b - lo_b) / (ZOOM_POINTS - 1)
            centre = pts[np.arange(len(brackets)), k]
            lo_b, hi_b = np.maximum(centre - step, lo_b), np.minimum(centre + step, hi_b)
            if np.all(hi_b - lo_b <= tol * hi_b):
                break
    (g_star, w_star), (g_nom, _) = best
    where = _evaluate(loop, np.array([w_star]))[2]
    return WorstCaseGainResult(output=output, input=input, band=(lo, hi), gain=g_star, omega=w_star,
                               params=where(0), nominal_gain=g_nom, members=_members(loop))


def _members(loop: _Loop) -> int:
    return 0 if loop.cloud is None else len(loop.cloud)
