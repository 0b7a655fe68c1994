"""Robust stability for every value of ``h`` (or ``mu``) in an interval, proved in ball arithmetic.

The certificate (:mod:`~quietloop.analysis._certificate._certificate`) proves a loop robustly stable at one
value of each design parameter.  Here ``h`` (the step of the delayed differences (22)) or ``mu``
(the time scale of the filter (3)) is an interval variable of the characteristic function.

**How h and mu enter.**  For the law (20) with the filter (3) and the differences (22), the
characteristic function of :mod:`~quietloop.analysis._characteristic._quasipoly` times the positive constant
``prod_j mu sigma_j`` (the same zeros) is

.. math::  \\tilde\\chi(\\lambda; \\delta, h, \\mu) = A_\\delta(\\lambda)\\, a_\\mu(\\lambda)
           + \\alpha B_\\delta(\\lambda)\\, D_h(\\lambda), \\qquad
           a_\\mu = \\prod_j (1 + \\mu \\sigma_j \\lambda), \\qquad
           D_h = \\sum_{i<\\gamma} d_i E_h(\\lambda)^i, \\qquad
           E_h(\\lambda) = \\frac{1 - e^{-\\lambda h}}{h},

with ``A_delta = Q`` and ``B_delta = k R`` of the plant (affine in the offsets ``delta`` of the
box, exact rational coefficients).  The delays ``e^{-lambda j h}`` and the powers ``h^{-i}`` of
(23) are those of ``E_h^i``; ``mu`` enters ``a_mu`` only (the filter's gain ``prod_j 1/(mu
sigma_j)`` is the factor taken out, which would otherwise scale the whole value set with
``mu``).  Without a filter ``a = 1``.  The derivatives, by hand:
``dE/dlambda = e^{-lambda h}``, ``dE/dh = (lambda e^{-lambda h} - E) / h``,
``da/dmu = sum_j sigma_j lambda prod_{k != j} (1 + mu sigma_k lambda)``; every quantity is
evaluated in ball arithmetic (arb, ``h`` and ``mu`` balls over the piece), so every rounding is
covered.

**The proof over a piece** ``P = [p_a, p_b]`` of the parameter, centre ``p_c``:

1. *A cutoff valid for all of P.*  For ``Re lambda >= 0`` and ``h > 0``,
   ``|E_h(lambda)| <= |lambda|`` (``1 - e^{-z} = z int_0^1 e^{-t z} dt``), so
   ``|D_h| <= sum_i |d_i| |lambda|^i`` whatever ``h``; the coefficients of ``a_mu`` (and the
   principal one, ``lead(A_delta) prod_j mu sigma_j``) are enclosed over the ball of ``mu``.
   With ``L`` the lower bound of the principal coefficient, ``L Omega^N > sum_i C_i Omega^i``
   (checked in arb) puts no zero of any member with ``Re >= 0`` at ``|lambda| >= Omega``.
2. *Zero exclusion on j[0, Omega] for every delta in the box and every p in P.*  On each
   frequency interval ``[omega]`` and a direction ``n``, each row's ``n . chi_r`` is enclosed by
   the mean-value form in both variables,
   ``n.chi_r(omega_m, p_c) + n.d_omega chi_r([omega], p_c) ([omega] - omega_m)
   + n.d_p chi_r([omega], P) (P - p_c)`` (a real function of two variables: the mean-value
   theorem holds for each), and the separation ``-n.c - sum_i max(w_i^+ n.g_i, -w_i^- n.g_i)``
   must be positive; an interval that fails is bisected.
3. *One member stable.*  The reference member at ``p_c`` has no zero with ``Re >= 0``: its phase
   change along the proved intervals (each keeps every value in an open half-plane) and the arc
   of radius ``Omega`` give its zero count, proved 0 in ball arithmetic.

The members ``(delta, p)`` form a connected set; a retarded quasi-polynomial's zeros move
continuously with its coefficients, none crosses the axis (2) and none comes in from infinity
(1), so the number of zeros right of the axis is the same for all members: 0 (3).  Every ``h``
(or ``mu``) of the piece gives a loop robustly stable over the whole box.

The pieces are laid from one end of the requested interval towards the other, each as wide as
the proof allows (the width doubles after a proved piece, and is cut after a failure); when the
budget (pieces tried, seconds) runs out, or no piece of a relative width 1e-9 can be proved,
:class:`IntervalProof` says which part was proved (``complete`` False).

What is proved is the loop with the exact parameters: ``h`` (or ``mu``) any real of the interval
and the other design values the exact rationals the floats store.  A law built in floating point
at one such ``h`` rounds its weights ``h^{-i}`` and its poles ``1/(mu sigma_j)``; that rounding is
not part of this proof (the point certificate certifies the family the floats define).
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from flint import acb, acb_poly, arb, arb_poly, fmpq_poly

from ..._errors import ParameterError, invalid
from ..._model import OutputFeedback, ParameterBox
from ...estimators import DelayedDifferences
from .._characteristic._balls import interval_ball, offset_ball
from .._characteristic._family import _family, characteristic_family
from .._characteristic._quasipoly import QuasiPolynomial
from .._characteristic._valueset import LineCertificate, best_direction
from .._characteristic._zero_count import winding_count_ball

__all__ = ["INTERVAL_PARAMETERS", "IntervalProof", "interval_proof_covers", "prove_parameter_interval"]

#: the design parameters an interval proof is written for
INTERVAL_PARAMETERS = ("h", "mu")
#: relative width below which a piece is not cut further (the proof is stuck there)
MIN_RELATIVE_WIDTH = 1e-9


def interval_proof_covers(law: OutputFeedback, parameter: str) -> bool:
    """True when :func:`prove_parameter_interval` is written for this law and parameter.

    The proof is the characteristic function of the delayed differences (22) with ``h`` or
    ``mu`` an interval variable (see the module's description); any other estimator gets the
    point certificate only.

    Parameters
    ----------
    law : OutputFeedback
    parameter : str

    Returns
    -------
    bool
    """
    return parameter in INTERVAL_PARAMETERS and isinstance(law.estimator, DelayedDifferences)


@dataclass(frozen=True)
class IntervalProof:
    """Outcome of :func:`prove_parameter_interval`.

    Attributes
    ----------
    parameter : str
        ``"h"`` or ``"mu"``.
    requested : (float, float)
        The interval asked for.
    proved : (float, float) or None
        Every value of it gives a loop robustly stable over the whole box (a proof); it holds
        the end the pieces started from.  None: not even the first piece was proved.
    complete : bool
        True when ``proved`` is all of ``requested``.
    pieces : int
        Pieces proved.
    tried : int
        Pieces tried (proved or not).
    intervals : int
        Frequency intervals checked, in total.
    omega_cut : float
        Largest cutoff used (rad/s).
    seconds : float
    reason : str
        Why the proof stopped short ('' when complete).
    """

    parameter: str
    requested: tuple[float, float]
    proved: tuple[float, float] | None
    complete: bool
    pieces: int
    tried: int
    intervals: int
    omega_cut: float
    seconds: float
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"parameter": self.parameter, "requested": list(self.requested),
                "proved": list(self.proved) if self.proved else None,
                "complete": self.complete, "pieces": self.pieces, "tried": self.tried,
                "intervals": self.intervals, "omega_cut": self.omega_cut,
                "seconds": self.seconds, "reason": self.reason}


def _poly(p: fmpq_poly) -> acb_poly:
    return acb_poly([arb(c) for c in p.coeffs()])


def _row_poly(q: QuasiPolynomial) -> fmpq_poly:
    return q.terms().get(0.0, fmpq_poly([]))


def _upper_of(a: arb, b: arb) -> arb:
    return a if a.upper() >= b.upper() else b


class _Loop:
    """``chi = A_delta a + B_delta b`` of one box and law, evaluated in balls at any ``h``, ``mu``."""

    def __init__(self, box: ParameterBox, law: OutputFeedback, parameter: str,
                 scaling: str) -> None:
        fa = _family(box, fmpq_poly([1]), QuasiPolynomial.from_terms({}), scaling, 1)
        fb = _family(box, fmpq_poly([]), QuasiPolynomial.from_terms({0.0: fmpq_poly([1])}),
                     scaling, 1)
        if not fa.affine:
            raise ParameterError(invalid(
                "box", dict(box.intervals), "enters the characteristic function non-affinely "
                f"(parameters {list(fa.nonlinear_names)} in products or powers)",
                "the interval proof in h and mu covers boxes of affine coefficients only; use "
                "the point certificate (certified_margin with interval=False)"))
        self.box, self.law, self.parameter, self.scaling = box, law, parameter, scaling
        self.A = [_row_poly(q) for q in (fa.nominal, *fa.generators)]
        self.B = [_row_poly(q) for q in (fb.nominal, *fb.generators)]
        self.names = fa.names
        self.w_plus = [arb(w) for w in fa.w_plus]
        self.w_minus = [arb(w) for w in fa.w_minus]
        self.n = box.plant.n
        self.r = law.filter.r if law.filter is not None else 0
        self.order = self.n + self.r
        self.Ab = [_poly(p) for p in self.A]
        self.Bb = [_poly(p) for p in self.B]
        self.dA = [p.derivative() for p in self.Ab]
        self.dB = [p.derivative() for p in self.Bb]
        self.alpha = arb(law.alpha)
        self.d = [arb(x) for x in law.d]
        self.sigma = [arb(s) for s in law.filter.sigma] if law.filter is not None else []
        self.h0 = float(law.estimator.h)
        self.mu0 = float(law.filter.mu) if law.filter is not None else None
        worst = max((p.degree() for p in self.B), default=-1) + len(self.d) - 1
        if worst >= self.order:  # pragma: no cover - a proper plant and law cannot reach it
            raise ParameterError(invalid("law", law, f"gives a delayed term of degree {worst} >= "
                                         f"N = {self.order} (a neutral loop)",
                                         "use a plant of relative degree len(d)"))

    def at(self, value: float) -> OutputFeedback:
        """The float law at one value of the parameter (for the float search of directions)."""
        if self.parameter == "h":
            return replace(self.law, estimator=replace(self.law.estimator, h=float(value)))
        return replace(self.law, filter=replace(self.law.filter, mu=float(value)))

    def _controller(self, s: acb, p: arb) -> tuple[acb, ...]:
        """``(a, da/dlambda, da/dp, b, db/dlambda, db/dp)`` at ``s`` and the parameter ``p``."""
        h = p if self.parameter == "h" else arb(self.h0)
        mu = p if self.parameter == "mu" else (arb(self.mu0) if self.mu0 is not None else None)
        if self.sigma:
            # a~ = prod_j (1 + mu sigma_j lambda): the factor prod_j (mu sigma_j) > 0 taken out,
            # so that mu does not scale chi as a whole (a radial change that would take up the
            # whole separation); b~ = alpha D
            fac = [1 + (mu * sg) * s for sg in self.sigma]
            r = len(fac)
            pre = [acb(1)]
            for f in fac:
                pre.append(pre[-1] * f)
            suf = [acb(1)] * (r + 1)
            for j in range(r - 1, -1, -1):
                suf[j] = suf[j + 1] * fac[j]
            others = [pre[j] * suf[j + 1] for j in range(r)]
            a = pre[r]
            a_s = sum((mu * self.sigma[j] * others[j] for j in range(r)), acb(0))
            a_mu = sum((self.sigma[j] * s * others[j] for j in range(r)), acb(0))
        else:
            a, a_s, a_mu = acb(1), acb(0), acb(0)
        x = s * h
        e = (-x).exp()
        E = -(-x).expm1() / h
        E_h = (s * e - E) / h
        D, DE = acb(0), acb(0)
        for i in range(len(self.d) - 1, -1, -1):
            D = D * E + self.d[i]
        for i in range(len(self.d) - 1, 0, -1):
            DE = DE * E + i * self.d[i]
        b, b_s = self.alpha * D, self.alpha * DE * e
        if self.parameter == "h":
            return a, a_s, acb(0), b, b_s, self.alpha * DE * E_h
        return a, a_s, a_mu, b, b_s, acb(0)

    def values(self, s: acb, p: arb, count: int | None = None) -> list[acb]:
        """Every row (or the first ``count``) at ``s`` and ``p``."""
        a, _, _, b, _, _ = self._controller(s, p)
        k = len(self.A) if count is None else count
        return [self.Ab[i](s) * a + self.Bb[i](s) * b for i in range(k)]

    def slopes(self, s: acb, p: arb) -> tuple[list[acb], list[acb]]:
        """``(d/dlambda, d/dp)`` of every row at ``s`` and ``p`` (balls: over all of them)."""
        a, a_s, a_p, b, b_s, b_p = self._controller(s, p)
        ds, dp = [], []
        for A, B, dA, dB in zip(self.Ab, self.Bb, self.dA, self.dB, strict=True):
            As, Bs = A(s), B(s)
            ds.append(dA(s) * a + As * a_s + dB(s) * b + Bs * b_s)
            dp.append(As * a_p + Bs * b_p)
        return ds, dp

    def cutoff(self, piece: arb, m: float) -> float:
        """``Omega`` for every member at scale <= ``m`` and every parameter value of ``piece``
        (``inf`` when the principal coefficient may vanish)."""
        mm = arb(m)
        weights = [arb(1)] + [mm * (wp if wp.upper() >= wm.upper() else wm)
                              for wp, wm in zip(self.w_plus, self.w_minus, strict=True)]
        mu = piece if self.parameter == "mu" else (arb(self.mu0) if self.mu0 is not None else None)
        a_poly, scale = arb_poly([1]), arb(1)
        for sg in self.sigma:
            a_poly, scale = a_poly * arb_poly([1, mu * sg]), scale * (mu * sg)
        N = self.order
        lead = _coef(self.A[0], self.n)
        for i in range(1, len(self.A)):
            g = _coef(self.A[i], self.n)
            lead -= mm * _upper_of(-self.w_plus[i - 1] * g, self.w_minus[i - 1] * g)
        lead *= scale
        if not lead.lower() > 0:
            return math.inf
        dsum = arb_poly([x.abs_upper() for x in self.d])
        C = [arb(0)] * N
        for wt, A, B in zip(weights, self.A, self.B, strict=True):
            prod = arb_poly([arb(x) for x in A.coeffs()]) * a_poly
            for k in range(min(N, prod.degree() + 1)):
                C[k] += wt * prod[k].abs_upper()
            bb = arb_poly([arb(x).abs_upper() for x in B.coeffs()]) * dsum
            for k in range(bb.degree() + 1):
                C[k] += wt * self.alpha * bb[k].abs_upper()
        Cf = [float((x / lead).upper()) for x in C]

        def excess(log_r: float) -> float:
            R = math.exp(log_r)
            return 1.0 - math.fsum(ci * R ** (i - N) for i, ci in enumerate(Cf))

        lo, hi = -50.0, 1.0
        while excess(hi) <= 0:
            hi += 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            lo, hi = (lo, mid) if excess(mid) > 0 else (mid, hi)
        omega = math.exp(hi) * 1.001 + 1e-9
        R = arb(omega)
        if not (lead * R**N - sum((C[i] * R**i for i in range(N)), arb(0))).lower() > 0:
            return math.inf  # pragma: no cover - the bracket above guarantees it
        return omega


def _coef(p: fmpq_poly, i: int) -> arb:
    c = p.coeffs()
    return arb(c[i]) if i < len(c) else arb(0)


def _separation(loop: _Loop, lo: float, hi: float, pa: float, pb: float, pc: float,
                direction: complex, m: float) -> tuple[arb, bool]:
    """Lower bound of the separation over ``[lo, hi] x [pa, pb] x box``, and whether the
    parameter's share alone (at the interval's centre) already closes it (no bisection in
    frequency can help then)."""
    mid = 0.5 * (lo + hi)
    half_w = offset_ball(lo, hi, mid)
    half_p = offset_ball(pa, pb, pc)
    s_mid = acb(0, arb(mid))
    s_box = acb(0, interval_ball(lo, hi))
    at_mid = loop.values(s_mid, arb(pc))
    ds, _ = loop.slopes(s_box, arb(pc))
    _, dp = loop.slopes(s_box, interval_ball(pa, pb))
    nr, ni = arb(direction.real), arb(direction.imag)
    mm = arb(m)

    def dot(z: acb) -> arb:
        return nr * z.real + ni * z.imag

    def gap(parts: list[arb]) -> arb:
        total = -parts[0]
        for i, x in enumerate(parts[1:]):
            total -= mm * _upper_of(loop.w_plus[i] * x, -loop.w_minus[i] * x)
        return total

    centre = [dot(v) for v in at_mid]
    share = [dot(v) * half_p for v in dp]
    full = gap([c + dot(acb(0, 1) * v) * half_w + q
                for c, v, q in zip(centre, ds, share, strict=True)])
    hopeless = not gap([c + q for c, q in zip(centre, share, strict=True)]).lower() > 0
    return full, hopeless


def _prove_piece(loop: _Loop, pa: float, pb: float, m: float, max_intervals: int
                 ) -> dict[str, Any]:
    """Steps 1-3 of the module's proof over the piece ``[pa, pb]``."""
    pc = 0.5 * (pa + pb)
    if not pa <= pc <= pb:  # pragma: no cover - a float midpoint of two floats lies between
        pc = pa
    omega_cut = loop.cutoff(interval_ball(pa, pb), m)
    out = {"ok": False, "intervals": 0, "omega_cut": omega_cut, "reason": ""}
    if not math.isfinite(omega_cut):
        out["reason"] = "the principal coefficient may vanish: no cutoff"
        return out
    fam_c = characteristic_family(loop.box, loop.at(pc), loop.scaling)
    edges = np.unique(np.concatenate([[0.0], np.geomspace(omega_cut * 1e-6, omega_cut, 24),
                                      np.linspace(0.0, omega_cut, 25)]))
    stack = [(float(a), float(b)) for a, b in itertools.pairwise(edges)][::-1]
    accepted: list[tuple[float, float]] = []
    tried = 0
    while stack:
        lo, hi = stack.pop()
        tried += 1
        out["intervals"] = tried
        if tried > max_intervals:
            out["reason"] = f"more than {max_intervals} frequency intervals"
            return out
        n = best_direction(fam_c, complex(0.0, 0.5 * (lo + hi)), m)[0]
        sep, hopeless = _separation(loop, lo, hi, pa, pb, pc, n, m)
        if sep.lower() > 0:
            accepted.append((lo, hi))
            continue
        if hopeless or hi - lo <= MIN_RELATIVE_WIDTH * max(hi, 1.0):
            out["reason"] = (f"zero exclusion not proved near omega = {0.5 * (lo + hi):.6g} rad/s"
                             + (" (the piece is too wide there)" if hopeless else ""))
            return out
        mid = 0.5 * (lo + hi)
        stack += [(mid, hi), (lo, mid)]
    pts = [accepted[0][0]] + [b for _, b in accepted]
    ends = [loop.values(acb(0, arb(w)), arb(pc), count=1)[0] for w in pts]
    turn = arb(0)
    for a, b in itertools.pairwise(ends):
        turn += (b / a).arg()
    line = LineCertificate(True, len(accepted), float(turn.mid()), None, complex(ends[-1].mid()),
                           turn, ends[-1], float(pts[-1]))
    count = winding_count_ball(fam_c, 0.0, line)
    if not (count.lower() > -0.25 and count.upper() < 0.25):
        out["reason"] = (f"the reference member at {loop.parameter} = {pc:.6g} has "
                         f"{float(count.mid()):.3f} zeros right of the axis, not proved 0")
        return out
    out["ok"] = True
    return out


def _check(box: ParameterBox, law: OutputFeedback, parameter: str, lower: float,
           upper: float, start: str) -> None:
    if not isinstance(law, OutputFeedback):
        raise ParameterError(invalid("law", type(law).__name__, "is not an OutputFeedback",
                                     "pass quietloop.OutputFeedback(...)"))
    if parameter not in INTERVAL_PARAMETERS:
        raise ParameterError(invalid("parameter", parameter, "has no interval proof",
                                     f"use one of {list(INTERVAL_PARAMETERS)}"))
    if not isinstance(law.estimator, DelayedDifferences):
        raise ParameterError(invalid("law.estimator", type(law.estimator).__name__,
                                     "is not DelayedDifferences", "the interval proof is "
                                     "written for the delayed differences (22)"))
    if parameter == "mu" and law.filter is None:
        raise ParameterError(invalid("parameter", parameter, "needs a filter in the law",
                                     "give the law a LowPassCascade, or prove 'h'"))
    if not (math.isfinite(lower) and math.isfinite(upper) and 0 < lower <= upper):
        raise ParameterError(invalid(f"{parameter} interval", (lower, upper), "needs finite "
                                     "0 < lower <= upper", "give the ends in increasing order"))
    if start not in ("lower", "upper"):
        raise ParameterError(invalid("start", start, "is not an end of the interval",
                                     "use 'lower' or 'upper'"))


def prove_parameter_interval(box: ParameterBox, law: OutputFeedback, parameter: str,
                             lower: float, upper: float, *, start: str = "lower",
                             m: float = 1.0, max_pieces: int = 200,
                             time_limit: float | None = None, max_intervals: int = 4000,
                             scaling: str = "nominal") -> IntervalProof:
    """Prove that every value of ``parameter`` in ``[lower, upper]`` gives a robustly stable loop.

    See the module's description for the proof.  The pieces are laid from ``start`` towards the
    other end; with the budget spent, the part proved so far is returned.

    Parameters
    ----------
    box : ParameterBox
        The uncertain plant (an affine box: the coefficients affine in the parameters).
    law : OutputFeedback
        The law with the delayed differences (22) (and the filter (3) for ``mu``); its other
        design values are held fixed.
    parameter : {"h", "mu"}
    lower, upper : float
        The interval (``0 < lower <= upper``).
    start : {"lower", "upper"}
        The end the pieces start from (the one with the larger margin is the faster).
    m : float
        Scale of the box (1: the box itself).
    max_pieces : int
        Pieces tried at most.
    time_limit : float, optional
        Seconds after which no new piece is started.
    max_intervals : int
        Frequency intervals one piece may take.
    scaling : {"nominal", "center"}

    Returns
    -------
    IntervalProof

    Raises
    ------
    ParameterError
        For a parameter other than h and mu, a law without the delayed differences (or
        without a filter, for mu), a bad interval, or a box that enters non-affinely.
    """
    lower, upper = float(lower), float(upper)
    _check(box, law, parameter, lower, upper, start)
    began = time.perf_counter()
    loop = _Loop(box, law, parameter, scaling)
    up = start == "lower"
    pos, goal = (lower, upper) if up else (upper, lower)
    width = 0.25 * (upper - lower)
    pieces = tried = intervals = 0
    cut, reason = 0.0, ""
    while pos != goal:
        if tried >= max_pieces:
            reason = f"the budget of {max_pieces} pieces ran out"
            break
        if time_limit is not None and time.perf_counter() - began > time_limit:
            reason = f"the time limit of {time_limit:g} s ran out"
            break
        nxt = min(pos + width, goal) if up else max(pos - width, goal)
        pa, pb = (pos, nxt) if up else (nxt, pos)
        tried += 1
        res = _prove_piece(loop, pa, pb, m, max_intervals)
        intervals += res["intervals"]
        if res["ok"]:
            pieces += 1
            cut = max(cut, res["omega_cut"])
            pos, width = nxt, 2.0 * width
            continue
        reason = res["reason"]
        width = 0.25 * abs(nxt - pos)
        if width <= MIN_RELATIVE_WIDTH * abs(pos):
            reason = f"no piece of relative width {MIN_RELATIVE_WIDTH:g} proved at {pos:.8g}: {reason}"
            break
    if lower == upper and tried == 0:  # one point: a piece of width 0
        res = _prove_piece(loop, lower, upper, m, max_intervals)
        tried, intervals, cut = 1, res["intervals"], res["omega_cut"]
        pieces, pos, reason = int(res["ok"]), (goal if res["ok"] else lower), res["reason"]
        proved = (lower, upper) if res["ok"] else None
        return IntervalProof(parameter, (lower, upper), proved, bool(res["ok"]), pieces, tried,
                             intervals, cut, time.perf_counter() - began, reason)
    start_value = lower if up else upper
    proved = None
    if pieces:
        proved = (start_value, pos) if up else (pos, start_value)
    complete = pos == goal
    return IntervalProof(parameter, (lower, upper), proved, complete, pieces, tried, intervals,
                         cut, time.perf_counter() - began, "" if complete else reason)
