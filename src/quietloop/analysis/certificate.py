"""Certified robust stability over the whole box: margin, decay rate, witness.

:func:`robust_stability_margin` returns certified bounds
``lower <= m* <= upper`` on the largest scaling ``m*`` of the box about the
nominal point (or the centre), ``p = p_ref + m (p - p_ref)`` with one-sided
widths, for which every member of the family is stable: ``m* > 1`` means
robustly stable over the box (MATLAB ``robstab``'s stability margin, here for
delay loops).  With ``beta != 0`` it certifies that every root of every
member has ``Re lambda < -beta``.

Why it is a proof (zero exclusion, Fu-Olbrot-Polis 1989;
Kharitonov-Zhabko 1994).  The characteristic function
``chi(lambda; p) = Q(lambda) a(lambda) + k R(lambda) b(lambda)``
(:mod:`~quietloop.analysis.quasipoly`) has the principal term ``lambda^N``,
``N = n + deg a``, with coefficient 1 for every member (Q and a monic, k R b
of lower degree) and no exponential in it: the family is retarded with an
invariant principal term.  Its roots depend continuously on ``p`` and cannot
come from infinity in ``Re lambda >= -beta``: there, with
``|e^{-lambda tau}| <= e^{beta tau}``,

.. math::  |\\chi(\\lambda) - \\lambda^N| \\le \\sum_{i<N} C_i |\\lambda|^i
           < |\\lambda|^N \\quad \\text{for } |\\lambda| \\ge \\Omega ,

where ``C_i`` sums the absolute coefficients of ``lambda^i`` over every
delay, the generators taken at their largest offsets (for the paper's
loops this is the inequality ``|1 - e^{-lambda h}| <= 2``,
``|mu sigma lambda + 1| <= 1 + mu sigma |lambda|`` expanded coefficient by
coefficient, with the leading term dominating).  So, the box being
connected, every member is stable iff one member is and no member has a
root on the line ``Re lambda = -beta`` with ``|omega| <= Omega``, i.e. iff 0
is outside the value set on that segment (edges decide, not vertices: the
value set is the whole zonotope).  The certificate checks

1. the cutoff inequality at ``Omega`` in ball arithmetic;
2. zero exclusion at scale ``m_lower`` on ``[0, Omega]`` (conjugate symmetry
   covers negative frequencies) by :func:`~quietloop.analysis.valueset.certify_line`,
   every interval enclosed with rounding included, ``omega = 0`` included;
3. that the reference member has no zero in ``Re lambda > -beta``, by the
   argument principle on the boundary of ``{Re lambda >= -beta, |lambda| <= Omega}``
   with the winding from the same intervals:
   ``Z = N (pi + 2 asin(beta/Omega)) / 2 pi + (phi_top - Delta arg) / pi`` must be 0.

The upper bound comes from a witness: the parameter point where the value
set first reaches 0 (from a small linear programme at the critical
frequency), pushed slightly outward, whose rightmost roots
(:func:`~quietloop.analysis.roots.rightmost_roots`) lie at or right of the line.
When ``k`` and some ``r_i`` are uncertain together the family is bilinear;
the test then uses the convex hull of the vertex images (mapping theorem)
and is sufficient only, which the result's ``method`` says.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from flint import arb
from scipy.optimize import linprog, minimize_scalar

from ..control import OutputFeedback, closed_loop
from ..errors import ParameterError, QuietloopError, invalid
from ..plant import ParameterBox
from .family import CharacteristicFamily, characteristic_family
from .roots import RootSearchError, spectral_abscissa
from .valueset import certify_line, margin_curve

__all__ = [
    "Certificate",
    "DecayRate",
    "family_cutoff",
    "robust_decay_rate",
    "robust_stability_margin",
]

#: largest scale searched; a family whose value sets never reach 0 reports this as a lower bound
M_CAP = 100.0
#: relative gap between the certified lower bound and the float estimate of m*
M_SLACK = 1e-3


def _finite(name: str, value: Any, fix: str) -> float:
    if isinstance(value, bool):
        raise ParameterError(invalid(name, value, "is a bool, not a number", fix))
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid(name, value, "is not a number", fix)) from exc
    if not math.isfinite(out):
        raise ParameterError(invalid(name, value, "must be finite", fix))
    return out


def family_cutoff(fam: CharacteristicFamily, m: float, beta: float) -> float:
    """``Omega``: no member at scale <= ``m`` has a root with ``Re >= -beta``, ``|lambda| >= Omega``.

    The inequality ``Omega^N > sum_i C_i Omega^i`` is checked in ball arithmetic.
    """
    C = fam.coefficient_bounds(m, beta)
    N = fam.order
    Cf = np.array([float(c.upper()) for c in C])
    # R^N - sum C_i R^i has one positive root (one sign change); bracket it on a log scale
    def excess(logR: float) -> float:
        R = math.exp(logR)
        return 1.0 - float(np.sum(Cf * R ** (np.arange(N) - N)))

    lo, hi = -50.0, 1.0
    while excess(hi) <= 0:
        hi += 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if excess(mid) > 0 else (mid, hi)
    omega = math.exp(hi) * 1.001 + 1e-9
    R = arb(omega)
    rest = sum((C[i] * R**i for i in range(N)), arb(0))
    if not (R**N - rest).lower() > 0:  # pragma: no cover - the bracket above guarantees it
        raise QuietloopError(f"cutoff check failed at Omega={omega:g}")
    return omega


def _grid(fam: CharacteristicFamily, top: float, points: int = 1500) -> np.ndarray:
    taus = fam.delays
    tmax = float(taus[-1]) if taus.size else 0.0
    dense = int(min(20000, max(points, top * tmax / 0.08)))
    return np.unique(np.concatenate([[0.0], np.geomspace(top * 1e-7, top, points),
                                     np.linspace(0.0, top, dense)]))


def _float_margin(fam: CharacteristicFamily, beta: float, top: float,
                  cap: float) -> tuple[float, float]:
    """``(min m*(omega), argmin)`` over ``[0, top]``: a grid, then Brent at the lowest minima."""
    w = _grid(fam, top)
    m = margin_curve(fam, w, beta, cap)
    interior = np.flatnonzero((m[1:-1] <= m[:-2]) & (m[1:-1] <= m[2:])) + 1
    cands = sorted(set(interior.tolist()) | {0, int(np.argmin(m)), len(w) - 1},
                   key=lambda i: m[i])[:4]
    best_m, best_w = float(m[cands[0]]), float(w[cands[0]])
    for i in cands:
        a, b = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        if b <= a:
            continue
        res = minimize_scalar(lambda x: float(margin_curve(fam, np.array([x]), beta, cap)[0]),
                              bounds=(a, b), method="bounded",
                              options={"xatol": 1e-9 * max(1.0, b)})
        if res.fun < best_m:
            best_m, best_w = float(res.fun), float(res.x)
    return best_m, best_w


def _winding_count(fam: CharacteristicFamily, beta: float, omega_cut: float,
                   winding: float, top_value: complex) -> float:
    """Zeros of the reference member in ``Re > -beta`` (argument principle, see module doc)."""
    N = fam.order
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    theta = math.asin(max(-1.0, min(1.0, beta / omega_cut)))
    s_top = complex(-beta, top)
    phi = float(np.angle(top_value / s_top**N))
    return N * (math.pi + 2 * theta) / (2 * math.pi) + (phi - winding) / math.pi


def _float_winding(fam: CharacteristicFamily, beta: float, omega_cut: float) -> float:
    """Float zero count of the reference member right of ``-beta`` (fine grid)."""
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    w = _grid(fam, top, 3000)
    c = fam.nominal(-beta + 1j * w)
    if np.any(c == 0):
        return float("nan")
    return _winding_count(fam, beta, omega_cut, float(np.sum(np.angle(c[1:] / c[:-1]))),
                          complex(c[-1]))


def _witness(fam: CharacteristicFamily, beta: float, omega: float, m_hint: float) -> dict | None:
    """The parameter offsets at the smallest scale where 0 enters the value set at one point.

    A linear programme: minimise m subject to ``c + sum delta_i g_i = 0``,
    ``-m w_i^- <= delta_i <= m w_i^+`` (affine part; the bilinear part is held
    at the nominal).  Returns ``{"scale": m, "offsets": {name: delta}}``.
    """
    vals = fam.evaluate(np.array([complex(-beta, omega)]))
    c, g = vals["c"][0], vals["g"][0]
    p = g.size
    if p == 0:
        return None
    # variables: delta (p), m; minimise m
    A_eq = np.vstack([np.concatenate([g.real, [0.0]]), np.concatenate([g.imag, [0.0]])])
    b_eq = -np.array([c.real, c.imag])
    scale = np.max(np.abs(A_eq)) or 1.0
    A_ub = np.zeros((2 * p, p + 1))
    A_ub[:p, :p] = np.eye(p)
    A_ub[:p, p] = -fam.w_plus
    A_ub[p:, :p] = -np.eye(p)
    A_ub[p:, p] = -fam.w_minus
    res = linprog(np.concatenate([np.zeros(p), [1.0]]), A_ub=A_ub, b_ub=np.zeros(2 * p),
                  A_eq=A_eq / scale, b_eq=b_eq / scale, bounds=[(None, None)] * p + [(0, None)],
                  method="highs")
    if not res.success:
        return None
    return {"scale": float(res.x[p]), "offsets": dict(zip(fam.names, res.x[:p].tolist(),
                                                          strict=True))}


def _point_abscissa(box: ParameterBox, law: OutputFeedback, params: dict[str, float]) -> float:
    """Spectral abscissa of the loop at one parameter point (certified rightmost roots)."""
    from threadpoolctl import threadpool_limits

    loop = closed_loop(box.plant.with_coefficients(**dict(params)), law)
    with threadpool_limits(1):  # small dense eigenproblems: threads only add overhead
        if loop.is_delay_free:
            return float(np.max(np.linalg.eigvals(loop.A).real))
        try:
            return float(spectral_abscissa(loop))
        except RootSearchError as exc:  # a near-multiple root on the axis: report the estimate
            return float(exc.spectrum.abscissa) if exc.spectrum is not None else float("nan")


def _newton_root(fam: CharacteristicFamily, offsets: np.ndarray, s0: complex) -> complex | None:
    """A root of the affine member ``c + offsets.g`` near ``s0`` (Newton), or None."""
    s = complex(s0)
    for _ in range(50):
        f = fam.member(offsets, np.array([s]))[0]
        d = fam.member(offsets, np.array([s]), derivative=True)[0]
        if d == 0:
            return None
        step = f / d
        s -= step
        if abs(step) <= 1e-13 * max(1.0, abs(s)):
            return s
    return None


def _witness_point(box: ParameterBox, law: OutputFeedback, fam: CharacteristicFamily,
                   wit: dict, push: float) -> dict[str, float]:
    ref = fam.reference
    params = {nm: ref[nm] + push * wit["offsets"].get(nm, 0.0) for nm in box.names}
    coeffs = box.plant.coefficients
    return {nm: params.get(nm, coeffs[nm]) for nm in box.names}


@dataclass(frozen=True)
class DecayRate:
    """Certified bounds on ``beta* = -(worst spectral abscissa over the box)``, 1/s.

    Attributes
    ----------
    lower : float
        Proved: every root of every member has ``Re lambda < -lower``.
    upper : float
        From the witness: a member has a root with ``Re lambda >= -upper``.
    witness : dict or None
        ``{"params": {...}, "abscissa": float}`` at the upper bound.
    certified : bool
        False when the lower bound could not be proved (it is then the float estimate).
    """

    lower: float
    upper: float
    witness: dict | None = None
    certified: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"lower": self.lower, "upper": self.upper, "witness": self.witness,
                "certified": self.certified}


@dataclass(frozen=True)
class Certificate:
    """Result of :func:`robust_stability_margin`.

    Attributes
    ----------
    verdict : str
        ``"robustly stable"`` (proved: ``margin[0] > 1``), ``"unstable"``
        (a witness in the box: ``margin[1] < 1`` with its roots confirming), or
        ``"inconclusive"`` with :attr:`reason`.
    margin : (float, float)
        Certified ``lower <= m* <= upper`` (``upper`` is ``inf`` without a witness).
    critical_omega : float
        Frequency (rad/s) where the value set first reaches 0.
    witness : dict or None
        ``{"params": {name: value}, "abscissa": float}`` at the upper bound.
    decay_rate : DecayRate or None
        Certified bounds on ``beta*`` (when requested).
    omega_cutoff : float
        ``Omega`` of the module docstring, rad/s.
    intervals : int
        Frequency intervals of the rigorous sweep.
    seconds : float
        Wall time.
    method : str
        ``"zero exclusion (exact)"`` or ``"mapping theorem (sufficient)"``.
    beta : float
        The shift the margin was computed on.
    scaling : str
    reason : str
        Why the verdict is inconclusive (empty otherwise).
    rigorous : bool
        False when computed with ``rigorous=False`` (floats only: not a proof).
    """

    verdict: str
    margin: tuple[float, float]
    critical_omega: float
    witness: dict | None
    decay_rate: DecayRate | None
    omega_cutoff: float
    intervals: int
    seconds: float
    method: str
    beta: float = 0.0
    scaling: str = "nominal"
    reason: str = ""
    rigorous: bool = True
    family: CharacteristicFamily | None = field(default=None, repr=False, compare=False)

    @property
    def robust(self) -> bool:
        """True only for a proved ``"robustly stable"`` verdict."""
        return self.verdict == "robustly stable"

    @property
    def message(self) -> str:
        """One line for people."""
        lo, hi = self.margin
        text = f"{self.verdict}: stability margin m* in [{lo:.6g}, {hi:.6g}]"
        if self.critical_omega == self.critical_omega:
            text += f", critical at {self.critical_omega:.5g} rad/s"
        if self.decay_rate is not None:
            text += f"; decay rate beta* in [{self.decay_rate.lower:.5g}, {self.decay_rate.upper:.5g}] 1/s"
        if self.reason:
            text += f" ({self.reason})"
        if not self.rigorous:
            text += " [float estimate, not a proof]"
        return text

    def to_dict(self) -> dict[str, Any]:
        """The JSON schema of ``quietloop certify``."""
        return {
            "verdict": self.verdict, "margin": list(self.margin),
            "critical_omega": self.critical_omega, "witness": self.witness,
            "decay_rate": ([self.decay_rate.lower, self.decay_rate.upper]
                           if self.decay_rate else None),
            "omega_cutoff": self.omega_cutoff, "intervals": self.intervals,
            "seconds": self.seconds, "method": self.method, "beta": self.beta,
            "scaling": self.scaling, "reason": self.reason, "rigorous": self.rigorous,
        }

    def plot(self, ax: Any = None, omega: np.ndarray | None = None) -> Any:
        """``m*(omega)`` with the critical frequency and the level 1 marked; returns the axes."""
        from .certificate_plot import plot_margin_curve

        return plot_margin_curve(self, ax=ax, omega=omega)


def _check_inputs(box: Any, law: Any, beta: Any) -> float:
    return _finite("beta", beta, "give a finite decay rate in 1/s (0 for plain stability)")


def _check_beta_range(fam: CharacteristicFamily, law: OutputFeedback, beta: float) -> None:
    """Refuse shifts at or past the controller's slowest pole."""
    from .quasipoly import controller_polynomials

    a, _ = controller_polynomials(law)
    if a.degree() < 1:
        return
    roots = np.roots([float(c) for c in a.coeffs()][::-1])
    slowest = float(np.min(-roots.real))
    if beta >= slowest:
        raise ParameterError(invalid(
            "beta", beta, f"is at or beyond the controller's slowest pole (decay {slowest:.6g} "
            "1/s, e.g. the filter's 1/(mu sigma_max)): no loop built on this controller decays "
            "faster than its filter lets the measured signal through, and the certificate is "
            "stated left of that pole", f"ask for beta < {slowest:.6g}"))


def _prove(fam: CharacteristicFamily, m: float, beta: float) -> dict[str, Any]:
    """Rigorous: every member at scale <= ``m`` has all roots in ``Re < -beta``."""
    omega_cut = family_cutoff(fam, m, beta)
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    line = certify_line(fam, m, beta, top)
    out = {"ok": False, "intervals": line.intervals, "omega_cut": omega_cut, "reason": ""}
    if not line.excluded:
        out["reason"] = (f"zero exclusion could not be proved near omega = {line.failed_at:.6g} "
                         "rad/s")
        return out
    count = _winding_count(fam, beta, omega_cut, line.winding, line.top_value)
    if abs(count) > 0.25:
        out["reason"] = f"the reference member's zero count right of -beta is {count:.3f}, not 0"
        return out
    out["ok"] = True
    return out


def _margin_core(box: ParameterBox, law: OutputFeedback, fam: CharacteristicFamily,
                 beta: float, rigorous: bool, witness_roots: bool) -> dict[str, Any]:
    """Float estimate, rigorous lower bound and witness for one shift ``beta``."""
    omega0 = family_cutoff(fam, 0.0, beta)
    count0 = _float_winding(fam, beta, omega0)
    method = "zero exclusion (exact)" if fam.affine else "mapping theorem (sufficient)"
    out: dict[str, Any] = {"method": method, "intervals": 0, "reason": ""}
    if not abs(count0) < 0.5:  # the reference member itself is unstable (or on the line)
        out.update(estimate=0.0, omega_c=float("nan"), omega_cut=omega0, lower=0.0, upper=0.0,
                   witness={"params": dict(fam.reference), "abscissa": (
                       _point_abscissa(box, law, fam.reference) if witness_roots else None)})
        return out
    top_cap = math.sqrt(max(family_cutoff(fam, M_CAP, beta) ** 2 - beta**2, 1.0))
    est, w_c = _float_margin(fam, beta, top_cap, M_CAP)
    m_lo = est * (1 - M_SLACK) if est < M_CAP else M_CAP
    omega_cut = family_cutoff(fam, m_lo, beta)
    out.update(estimate=est, omega_c=w_c, omega_cut=omega_cut, lower=m_lo, upper=math.inf,
               witness=None)
    if rigorous:
        proof = _prove(fam, m_lo, beta)
        for attempt in range(2):
            if proof["ok"]:
                break
            m_lo *= 1 - 10 ** (attempt - 2)
            retry = _prove(fam, m_lo, beta)
            retry["intervals"] += proof["intervals"]
            proof = retry
        out["intervals"] = proof["intervals"]
        if proof["ok"]:
            out.update(lower=m_lo, omega_cut=proof["omega_cut"])
        else:
            out.update(lower=0.0, reason=proof["reason"])
    if est < M_CAP:
        wit = _witness(fam, beta, w_c, est) if fam.affine else None
        if wit is not None:
            delta = np.array([wit["offsets"][nm] for nm in fam.names])
            chosen = None
            for push in (1.0 + 1e-6, 1.0 + 1e-4, 1.0 + 1e-2):
                root = _newton_root(fam, push * delta, complex(-beta, w_c))
                if root is not None and root.real >= -beta:
                    chosen = (push, root)
                    break
            if chosen is not None:
                push, root = chosen
                params = _witness_point(box, law, fam, wit, push)
                absc = _point_abscissa(box, law, params) if witness_roots else None
                out.update(upper=wit["scale"] * push, witness={
                    "params": params, "root": [float(root.real), float(root.imag)],
                    "abscissa": absc, "scale": wit["scale"] * push})
    return out


def robust_decay_rate(box: ParameterBox, law: OutputFeedback, *, scaling: str = "nominal",
                      rigorous: bool = True, witness_roots: bool = True,
                      tol: float = 1e-4) -> DecayRate:
    """Certified bounds on ``beta*``: every root of every member has ``Re < -beta*``.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    scaling : {"nominal", "center"}
    rigorous : bool
        Prove the lower bound with ball arithmetic (else a float estimate).
    witness_roots : bool
        Confirm the upper bound with the witness's rightmost roots.
    tol : float
        Absolute width of the bisection on beta, 1/s.

    Returns
    -------
    DecayRate
    """
    fam = characteristic_family(box, law, scaling)
    return _decay(box, law, fam, rigorous, witness_roots, tol)


def _slowest_pole(law: OutputFeedback) -> float:
    from .quasipoly import controller_polynomials

    a, _ = controller_polynomials(law)
    if a.degree() < 1:
        return math.inf
    return float(np.min(-np.roots([float(c) for c in a.coeffs()][::-1]).real))


def _decay(box: ParameterBox, law: OutputFeedback, fam: CharacteristicFamily, rigorous: bool,
           witness_roots: bool, tol: float) -> DecayRate:
    limit = _slowest_pole(law) * (1 - 1e-9)

    cache: dict[float, float] = {}

    def excess(beta: float) -> float:
        """m*(beta) - 1 (float), -1 when the reference member has a root right of -beta."""
        if beta not in cache:
            omega0 = family_cutoff(fam, 0.0, beta)
            if not abs(_float_winding(fam, beta, omega0)) < 0.5:
                cache[beta] = -1.0
            else:
                top = math.sqrt(max(family_cutoff(fam, 1.0, beta) ** 2 - beta**2, 1.0))
                cache[beta] = _float_margin(fam, beta, top, 2.0)[0] - 1.0
        return cache[beta]

    lo, step = 0.0, 0.25
    if excess(lo) > 0:
        hi = min(step, limit)
        while excess(hi) > 0:
            if hi >= limit:
                return DecayRate(hi, math.inf, None, not rigorous)
            lo, hi = hi, min(2 * hi + step, limit)
    else:
        hi, lo = lo, -step
        while excess(lo) <= 0:
            hi, lo = lo, 2 * lo - step
    # m*(beta) is continuous (a minimum over omega of continuous functions): bracket on the sign
    while hi - lo > tol:
        f_lo, f_hi = excess(lo), excess(hi)
        mid = lo + (hi - lo) * min(0.9, max(0.1, f_lo / (f_lo - f_hi)))  # regula falsi, safeguarded
        if hi - lo < 4 * tol:
            mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if excess(mid) > 0 else (lo, mid)
    certified = not rigorous
    if rigorous:
        # prove at a shift whose float margin has a little slack, so that few intervals suffice
        target = lo
        for _ in range(30):
            if excess(target) >= M_SLACK:
                break
            target -= max(tol, 0.5 * (hi - target))
        proof = _prove(fam, 1.0, target)
        certified = proof["ok"]
        lo = target
    up = _margin_core(box, law, fam, hi, False, witness_roots)
    witness = up["witness"]
    return DecayRate(lower=lo, upper=hi, witness=witness, certified=certified)


def robust_stability_margin(box: ParameterBox, law: OutputFeedback, beta: float = 0.0,
                            scaling: str = "nominal", *, rigorous: bool = True,
                            decay_rate: bool = True, witness_roots: bool = True) -> Certificate:
    """Certified stability margin of the closed loop over the box.

    Parameters
    ----------
    box : ParameterBox
        The uncertain plant coefficients (any of ``q_i``, ``r_i``, ``k``); its
        plant is the nominal point and must lie in the box.
    law : OutputFeedback
        The controller, with any estimator.
    beta : float, optional
        Certify ``Re lambda < -beta`` instead of ``Re lambda < 0`` (1/s); a
        negative value is allowed (it is how an unstable family's decay rate is
        reported).  Must stay below the controller's slowest pole.
    scaling : {"nominal", "center"}, optional
        Scale the box about the nominal point or about its centre.
    rigorous : bool, optional
        Prove the lower bound in ball arithmetic (default).  False gives the
        float estimate, faster, for optimisers; it is never a proof.
    decay_rate : bool, optional
        Also bound the robust decay rate ``beta*`` (:func:`robust_decay_rate`).
    witness_roots : bool, optional
        Confirm the witness with its rightmost characteristic roots.

    Returns
    -------
    Certificate

    Raises
    ------
    ParameterError
        For an empty box, a box that does not contain the nominal point, a
        non-finite ``beta``, ``beta`` at or past the controller's slowest pole,
        or an unknown ``scaling``.
    DelayStructureError
        For a controller outside the theorem's conditions (delays feeding its
        own states).
    """
    start = time.perf_counter()
    beta = _check_inputs(box, law, beta)
    fam = characteristic_family(box, law, scaling)
    _check_beta_range(fam, law, beta)
    core = _margin_core(box, law, fam, beta, rigorous, witness_roots)
    dec = _decay(box, law, fam, rigorous, witness_roots, 1e-4) if decay_rate else None
    lo, hi = core["lower"], core["upper"]
    reason = core["reason"]
    wit = core["witness"]
    wit_unstable = wit is not None and wit.get("abscissa") is not None and \
        wit["abscissa"] >= -beta - 1e-9
    if not rigorous:
        verdict = "robustly stable" if core["estimate"] > 1 else "unstable"
        lo = core["estimate"]
        reason = reason or "float estimate only (rigorous=False)"
        verdict = "inconclusive" if verdict == "robustly stable" else verdict
    elif lo > 1.0:
        verdict = "robustly stable"
    elif hi < 1.0 and (wit_unstable or not witness_roots):
        verdict = "unstable"
    else:
        verdict = "inconclusive"
        if not reason:
            reason = ("the margin's bounds straddle 1" if hi >= 1.0 > lo else
                      "the witness's roots did not confirm an unstable member")
    return Certificate(
        verdict=verdict, margin=(float(lo), float(hi)), critical_omega=float(core["omega_c"]),
        witness=wit, decay_rate=dec, omega_cutoff=float(core["omega_cut"]),
        intervals=int(core["intervals"]), seconds=time.perf_counter() - start,
        method=core["method"], beta=beta, scaling=scaling, reason=reason,
        rigorous=rigorous, family=fam,
    )
