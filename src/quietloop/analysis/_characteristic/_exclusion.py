"""The zero-exclusion engine behind the certificate, independent of plants and laws.

Works on a :class:`~quietloop.analysis._characteristic._family.CharacteristicFamily` only; the
proof it implements is described in :mod:`quietloop.analysis._certificate._certificate`.

* :func:`family_cutoff` -- ``Omega`` beyond which no member has a root (ball-checked);
* :func:`float_margin` -- the float estimate of ``m*`` and its critical frequency;
* :func:`winding_count` -- the reference member's zeros right of ``-beta`` (argument principle,
  from the phase change the float sweep records);
* :func:`search_cutoff` -- the float counterpart of ``Omega`` for the float searches;
* :func:`proved_root` -- a witness's zero right of the line, proved (Krawczyk, ball arithmetic);
* :func:`prove` -- the rigorous check at one scale and shift;
* :func:`margin_bounds` -- estimate, certified lower bound and witness together;
* :func:`decay_bounds` -- the same for the decay rate ``beta*``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from flint import acb, arb
from scipy.optimize import linprog

from ..._errors import QuietloopError
from ._family import CharacteristicFamily
from ._float_margin import float_margin, search_cutoff
from ._margin_kernel import member_newton, rows_at
from ._valueset import _affine_margin, certify_line

__all__ = ["decay_bounds", "family_cutoff", "float_margin", "margin_bounds", "prove",
           "proved_root", "search_cutoff", "winding_count"]

#: largest scale searched; a family whose value sets never reach 0 reports this as a lower bound
M_CAP = 100.0
#: default relative gap between the certified lower bound and the float estimate of m*
M_SLACK = 1e-3

AbscissaFn = Callable[[dict[str, float]], float] | None

def family_cutoff(fam: CharacteristicFamily, m: float, beta: float) -> float:
    """``Omega``: no member at scale <= ``m`` has a root with ``Re >= -beta``, ``|lambda| >= Omega``.

    The inequality ``L Omega^N > sum_i C_i Omega^i`` is checked in ball arithmetic, ``L`` the
    lower bound of the principal coefficient (:meth:`~._family.CharacteristicFamily.lead_lower`);
    ``inf`` when ``L`` is not positive (no cutoff holds at that scale).
    """
    lead = fam.lead_lower(m)
    if not lead.lower() > 0:  # some member's principal term may vanish: no cutoff exists
        return math.inf
    C = [c / lead for c in fam.coefficient_bounds(m, beta)]
    N = fam.order
    Cf = [float(c.upper()) for c in C]
    # R^N - sum C_i R^i has one positive root (one sign change); bracket it on a log scale
    def excess(logR: float) -> float:
        R = math.exp(logR)
        return 1.0 - math.fsum(c * R ** (i - N) for i, c in enumerate(Cf))

    lo, hi = -50.0, 1.0
    while excess(hi) <= 0:
        hi += 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):  # adjacent floats: later steps change nothing
            break
        lo, hi = (lo, mid) if excess(mid) > 0 else (mid, hi)
    omega = math.exp(hi) * 1.001 + 1e-9
    R = arb(omega)
    rest = sum((C[i] * R**i for i in range(N)), arb(0))
    if not (R**N - rest).lower() > 0:  # pragma: no cover - the bracket above guarantees it
        raise QuietloopError(f"cutoff check failed at Omega={omega:g}")
    return omega


def winding_count(fam: CharacteristicFamily, beta: float, omega_cut: float,
                   winding: float, top_value: complex) -> float:
    """Zeros of the reference member in ``Re > -beta`` (argument principle, see module doc)."""
    N = fam.order
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    theta = math.asin(max(-1.0, min(1.0, beta / omega_cut)))
    s_top = complex(-beta, top)
    phi = float(np.angle(top_value / s_top**N))
    return N * (math.pi + 2 * theta) / (2 * math.pi) + (phi - winding) / math.pi


def winding_count_ball(fam: CharacteristicFamily, beta: float, line: Any) -> arb:
    """:func:`winding_count` in ball arithmetic from a :class:`~._valueset.LineCertificate`.

    The phase change up the line is the certificate's ball sum; the arc's share and the phase
    left at the top are taken at the top point itself (``-beta + j top``, its modulus the
    arc's radius), so no float rounding enters the count: 0 is proved when the ball lies in
    ``(-1/4, 1/4)``.
    """
    N = fam.order
    s_top = acb(arb(-beta), arb(line.top_point))
    radius = abs(s_top)
    theta = (arb(beta) / radius).asin()
    phi = (line.top_ball / s_top**N).arg()
    pi = arb.pi()
    return N * (pi + 2 * theta) / (2 * pi) + (phi - line.winding_ball) / pi


def reference_abscissa(fam: CharacteristicFamily, floor: float, *, tol: float = 1e-2) -> float:
    """The rightmost zero's real part of the reference member, known to be at least ``floor``.

    A float search on the characteristic function alone: bisection on the line ``Re = x``
    with the zero count right of it (the argument principle on the sweep's grid) to ``tol``,
    then Newton from the deepest dip of ``|chi|`` on the line just left of the zero.  A few
    milliseconds where the loop's rightmost roots (eigenvalues of a discretised generator)
    take 0.1-1 s; used to grade designs whose reference member is unstable (not a proof).

    Parameters
    ----------
    fam : CharacteristicFamily
    floor : float
        A value the abscissa is known to reach (e.g. ``-beta`` where zeros lie right of
        ``-beta``), 1/s.
    tol : float, optional
        Bisection width before Newton, 1/s (relative above 1).

    Returns
    -------
    float
        The abscissa, 1/s; NaN when no zero lies right of ``floor``.
    """
    tau, P = fam.coefficients()
    p = len(fam.generators)

    def right_of(x: float) -> tuple[float, np.ndarray, np.ndarray]:
        cut = search_cutoff(fam, 0.0, -x)
        top = math.sqrt(max(cut**2 - x**2, 1.0))
        w = fam.frequency_grid(top)
        c = rows_at(P[:1], tau, -x, w)[:, 0]
        if np.any(c == 0):
            return math.nan, w, c
        turn = float(np.sum(np.angle(c[1:] / c[:-1])))
        return winding_count(fam, -x, math.hypot(top, x), turn, complex(c[-1])), w, c

    lo = float(floor)
    count, w, c = right_of(lo)
    if not count >= 0.5:
        return math.nan
    hi = max(search_cutoff(fam, 0.0, 0.0), lo + 1.0)
    best = (w, c)
    while hi - lo > tol * max(1.0, abs(lo)):
        mid = 0.5 * (lo + hi)
        count, w, c = right_of(mid)
        if count >= 0.5 or not math.isfinite(count):
            lo, best = mid, (w, c)
        else:
            hi = mid
    w, c = best
    mag = np.abs(c)
    dips = np.flatnonzero((mag[1:-1] <= mag[:-2]) & (mag[1:-1] <= mag[2:])) + 1
    dips = np.union1d(dips, [0, int(np.argmin(mag))])
    slack = tol * max(1.0, abs(lo), abs(hi))
    found = []
    # rank the dips by the distance to a zero that the local slope predicts, |c| / |dc/domega|
    slope = np.abs(np.gradient(c, w))
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(slope > 0, mag / slope, np.inf)
    for j in dips[np.argsort(reach[dips], kind="stable")[:6]]:  # Newton from the nearest ones
        s, ok = member_newton(P[: 1 + p], tau, np.zeros(p), complex(lo, float(w[j])))
        # a zero counted just right of the line may lie just left of it (the grid resolves
        # the phase of a zero that close only roughly): any zero of the member from floor
        # to hi qualifies, and the rightmost one found is the answer
        if ok and float(floor) - slack <= s.real <= hi + slack:
            found.append(float(s.real))
    return max(found) if found else 0.5 * (lo + hi)


def witness_offsets(fam: CharacteristicFamily, beta: float, omega: float) -> dict | None:
    """The parameter offsets at the smallest scale where 0 enters the value set at one point.

    A linear programme: minimize m subject to ``c + sum delta_i g_i = 0``,
    ``-m w_i^- <= delta_i <= m w_i^+`` (affine part; the bilinear part is held
    at the nominal).  Returns ``{"scale": m, "offsets": {name: delta}}``.
    """
    vals = fam.evaluate(np.array([complex(-beta, omega)]))
    c, g = vals["c"][0], vals["g"][0]
    p = g.size
    if p == 0:
        return None
    closed = _edge_offsets(vals, fam)
    if closed is not None:
        return closed
    # variables: delta (p), m; minimize m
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


def _edge_offsets(vals: dict, fam: CharacteristicFamily) -> dict | None:
    """The LP of :func:`witness_offsets` in closed form, when the optimum is on an edge.

    With ``n`` the separating direction of the closed-form margin ``m`` (an edge normal,
    perpendicular to one generator ``g_k``), every other offset sits at the end of its
    interval that ``n`` picks, and ``delta_k`` closes the remaining (tangential) gap.  None
    when ``n`` is not an edge normal, ``delta_k`` falls outside its interval, or the residual
    is not at rounding level (the LP decides then).
    """
    m_arr, n_arr = _affine_margin(vals, fam)
    m, n = float(m_arr[0]), complex(n_arr[0])
    c, g = complex(vals["c"][0]), vals["g"][0]
    if not (0 < m < math.inf):
        return None
    pr = (np.conj(n) * g).real
    size = abs(c) + float(np.abs(g) @ np.maximum(fam.w_plus, fam.w_minus))
    k = int(np.argmin(np.abs(pr) / np.maximum(np.abs(g), 1e-300)))
    if abs(pr[k]) > 1e-9 * abs(g[k]):
        return None
    delta = np.where(pr > 0, m * fam.w_plus, -m * fam.w_minus)
    t = 1j * n
    tk = (np.conj(t) * g[k]).real
    if tk == 0:
        return None
    rest = np.delete(np.arange(g.size), k)
    need = -(np.conj(t) * c).real - float((np.conj(t) * g[rest]).real @ delta[rest])
    delta[k] = need / tk
    slack = 1e-9 * m * max(fam.w_plus[k], fam.w_minus[k], 1e-300)
    if not (-m * fam.w_minus[k] - slack <= delta[k] <= m * fam.w_plus[k] + slack):
        return None
    delta[k] = min(max(delta[k], -m * fam.w_minus[k]), m * fam.w_plus[k])
    if abs(c + complex(delta @ g)) > 1e-9 * size:
        return None
    return {"scale": m, "offsets": dict(zip(fam.names, delta.tolist(), strict=True))}


def newton_root(fam: CharacteristicFamily, offsets: np.ndarray, s0: complex) -> complex | None:
    """A root of the affine member ``c + offsets.g`` near ``s0`` (Newton, compiled), or None."""
    tau, P = fam.coefficients()
    p = len(fam.generators)
    s, ok = member_newton(P[: 1 + p], tau, np.asarray(offsets, dtype=float), complex(s0))
    return complex(s) if ok else None


#: intervals a first proof at the estimate less the slack may take before backing off (a proof
#: that succeeds takes a few hundred; one that cannot succeed would otherwise take 20,000)
FIRST_TRY_INTERVALS = 4000


def prove(fam: CharacteristicFamily, m: float, beta: float,
          max_intervals: int = 20000) -> dict[str, Any]:
    """Rigorous: every member at scale <= ``m`` has all roots in ``Re < -beta``."""
    omega_cut = family_cutoff(fam, m, beta)
    if not math.isfinite(omega_cut):
        return {"ok": False, "intervals": 0, "omega_cut": omega_cut, "failed_at": None,
                "reference_unstable": False,
                "reason": f"the principal coefficient may vanish at scale {m:.6g} (a denominator "
                          "of the model reaches 0)"}
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    line = certify_line(fam, m, beta, top, max_intervals=max_intervals)
    out = {"ok": False, "intervals": line.intervals, "omega_cut": omega_cut, "reason": "",
           "failed_at": line.failed_at, "reference_unstable": False}
    if not line.excluded:
        out["reason"] = (f"zero exclusion could not be proved near omega = {line.failed_at:.6g} "
                         "rad/s")
        return out
    count = winding_count_ball(fam, beta, line)
    if not (count.lower() > -0.25 and count.upper() < 0.25):
        mid = float(count.mid())
        out["reason"] = (f"the reference member's zero count right of -beta is {mid:.3f} "
                         f"(+/- {float(count.rad()):.2g}), not proved 0")
        # the line is proved free of zeros of every member: the count is an integer, and a
        # ball above 3/4 proves the reference member has zeros right of the line
        out["reference_unstable"] = bool(count.lower() > 0.75)
        return out
    out["ok"] = True
    return out


def proved_root(fam: CharacteristicFamily, params: dict[str, float], root: complex,
                beta: float | None) -> float | None:
    """Prove that the affine member at ``params`` has a zero near ``root`` (right of ``-beta``).

    Krawczyk's test in ball arithmetic on the square ``D`` of half-side ``r`` about ``root``:
    with ``F'`` an enclosure of ``chi'`` over ``D`` (a complex ball, so convex) and
    ``R ~ 1/chi'(root)``, the map ``z -> z - R chi(z)`` sends ``D`` into
    ``K = root - R chi(root) + (1 - R F') (D - root)``; ``K`` inside ``D`` proves a zero of
    ``chi`` in ``D`` (Brouwer), and ``D`` right of ``-beta`` puts it there.

    Parameters
    ----------
    fam : CharacteristicFamily
        An affine family.
    params : dict
        The member, by parameter name (the offsets are ``params - reference``, in balls).
    root : complex
        The float zero (e.g. from Newton).
    beta : float or None
        The zero must lie right of ``-beta`` (1/s); None: anywhere in the square.

    Returns
    -------
    float or None
        ``r`` when proved (a zero lies within ``r`` of ``root`` in each coordinate), else None.
    """
    size = 1e-9 * max(1.0, abs(root))
    if beta is None:
        radii = (size, 1e3 * size)
    else:
        gap = root.real + beta
        if not gap > 0:
            return None
        radii = (min(0.5 * gap, size), 0.25 * gap, 0.5 * gap)
    if not fam.affine:
        return None
    p = len(fam.generators)
    delta = [arb(params[nm]) - arb(fam.reference[nm]) for nm in fam.names]

    def member(s: acb, derivative: bool) -> acb:
        vals = fam.ball_rows(s, derivative, count=1 + p)
        return vals[0] + sum((d * v for d, v in zip(delta, vals[1:], strict=True)), acb(0))

    centre = acb(root.real, root.imag)
    slope = complex(member(centre, True).mid())
    if slope == 0:
        return None
    R = acb(1 / slope)
    for r in radii:
        D = acb(arb(root.real, r), arb(root.imag, r))
        K = centre - R * member(centre, False) + (1 - R * member(D, True)) * (D - centre)
        if D.contains(K) and (beta is None or D.real.lower() >= -beta):
            return float(r)
    return None


def _reference_witness(fam: CharacteristicFamily, beta: float, abscissa: AbscissaFn,
                       rigorous: bool = True) -> dict[str, Any]:
    """The reference member as the witness, when it has zeros right of ``-beta`` itself.

    ``proved``: the rigorous sweep at scale 0 excluded 0 from the line and its winding counts
    zeros right of it (the argument principle on certified intervals).  Without ``rigorous``
    the float count that found them is all there is (``proved`` False).
    """
    params = dict(fam.reference)
    if not rigorous:
        return {"params": params, "root": None, "scale": 0.0, "proved": False,
                "abscissa": abscissa(params) if abscissa else None}
    omega_cut = family_cutoff(fam, 0.0, beta)
    top = math.sqrt(max(omega_cut**2 - beta**2, 0.0))
    line = certify_line(fam, 0.0, beta, top, max_intervals=4000)
    proved = bool(line.excluded and abs(winding_count_ball(fam, beta, line)).lower() >= 0.75)
    return {"params": params, "root": None, "scale": 0.0, "proved": proved,
            "abscissa": abscissa(params) if abscissa else None}


def _witness(fam: CharacteristicFamily, beta: float, omega: float,
             pushes: tuple[float, ...], on_line: bool = False) -> dict[str, Any] | None:
    """Witness offsets at the critical point, pushed outward until a root reaches the line.

    The root is proved (:func:`proved_root`): ``root_radius`` is the half-side of the square
    about ``root`` that holds a zero of the member (None when the proof did not succeed).
    ``on_line``: the root may lie on the line itself (the decay rate's witness, whose bound is
    then taken from the square's left edge); otherwise the square must lie right of it.
    """
    wit = witness_offsets(fam, beta, omega) if fam.affine else None
    if wit is None:
        return None
    delta = np.array([wit["offsets"][nm] for nm in fam.names])
    for push in pushes:
        root = newton_root(fam, push * delta, complex(-beta, omega))
        if root is not None and root.real >= -beta:
            ref = fam.reference
            params = {nm: ref[nm] + push * wit["offsets"].get(nm, 0.0) for nm in ref}
            return {"params": params, "root": [float(root.real), float(root.imag)],
                    "scale": wit["scale"] * push,
                    "root_radius": (radius := proved_root(fam, params, root,
                                                          None if on_line else beta)),
                    "proved": radius is not None}
    return None


def margin_bounds(fam: CharacteristicFamily, beta: float, *, rigorous: bool = True,
                  slack: float = M_SLACK, abscissa: AbscissaFn = None,
                  scale_limit: float = math.inf) -> dict[str, Any]:
    """Float estimate, certified lower bound and witness of ``m*`` on the line ``-beta``.

    The lower bound is proved at ``estimate (1 - slack)``, backing off twice (10 and 100
    times the slack).  When the bounds would then straddle 1, the verdict is refined
    instead of left open: a scale of 1 (the box itself, or just above it) is proved when
    the estimate is above 1, and a witness is pushed just short of scale 1 when it is below.

    Parameters
    ----------
    fam : CharacteristicFamily
    beta : float
        Shift of the line, 1/s.
    rigorous : bool
        Prove the lower bound (else it is the float estimate).
    slack : float
        The lower bound tried first is ``estimate (1 - slack)``.
    abscissa : callable, optional
        ``params -> spectral abscissa`` used to confirm the witness.
    scale_limit : float
        The largest scale at which every member is a valid plant (e.g. ``k > 0``; see
        :meth:`~quietloop._model._uncertainty.ParameterBox.scale_limit`): the margin is capped there,
        and a witness past it is no witness.

    Returns
    -------
    dict
        ``estimate, lower, upper, omega_c, omega_cut, intervals, witness, reason, method,
        capped, note``.
    """
    out: dict[str, Any] = {"method": fam.method, "intervals": 0, "reason": "", "capped": False,
                           "note": ""}
    cap = min(M_CAP, scale_limit)
    omega_top = search_cutoff(fam, M_CAP, beta)
    m_scan = cap
    while not math.isfinite(omega_top) and m_scan > 1e-6:
        # a rational model's principal coefficient d(p) may vanish at large scales: scan the
        # frequencies up to the cutoff of the largest scale at which it keeps its sign
        omega_top, m_scan = search_cutoff(fam, m_scan, beta), 0.5 * m_scan
    top_cap = math.sqrt(max(omega_top**2 - beta**2, 1.0))
    # the sweep also counts the reference member's zeros right of the line (the cutoff of the
    # scaled family bounds the reference member's too)
    turn: list = []
    est, w_c = float_margin(fam, beta, top_cap, M_CAP, winding=turn)
    count0 = winding_count(fam, beta, math.hypot(top_cap, beta), turn[0], turn[1])
    if not abs(count0) < 0.5:  # the reference member itself has a root right of the line
        out.update(estimate=0.0, omega_c=float("nan"), omega_cut=search_cutoff(fam, 0.0, beta),
                   lower=0.0, upper=0.0, witness=_reference_witness(fam, beta, abscissa, rigorous))
        return out
    if est >= scale_limit * (1 - 1e-9):
        est = scale_limit
        out.update(capped=True, note=f"the box's geometry caps the scaling at m = {scale_limit:.6g} "
                   "(the gain k, or a denominator of the model, reaches 0 there)")
    m_lo = est * (1 - slack) if est < M_CAP else M_CAP
    # without a proof the "lower bound" is the float estimate itself (it is not a bound)
    out.update(estimate=est, omega_c=w_c,
               omega_cut=(family_cutoff if rigorous else search_cutoff)(fam, m_lo, beta),
               lower=est if not rigorous else 0.0, upper=math.inf, witness=None)
    if rigorous:
        total, proved, reason = 0, None, ""
        # the estimate less the slack, backing off twice (10 and 100 times the slack); then, if
        # that leaves the bounds straddling 1, the box itself (or just above it): a verdict
        # needs m* >= 1 proved, and a margin a little above 1 needs a proof at 1, not below it
        rounds = [[m_lo, est * (1 - slack * 10), est * (1 - slack * 100)],
                  [1.0 + 0.5 * (est - 1.0), 1.0] if est > 1.0 else []]
        for tries in rounds:
            if proved is not None and (proved >= 1.0 or not tries):
                break
            for m_try in tries:
                if m_try <= 0 or (proved is not None and m_try <= proved):
                    continue
                last = m_try == [x for r in rounds for x in r][-1]  # the last resort gets more
                proof = prove(fam, m_try, beta, 20000 if last else FIRST_TRY_INTERVALS)
                total += proof["intervals"]
                if proof["ok"]:
                    proved = m_try
                    out["omega_cut"] = proof["omega_cut"]
                    break
                reason = reason or proof["reason"]
        out["intervals"] = total
        if proved is not None:
            out["lower"] = proved
        else:
            out["reason"] = reason
    if est < cap:
        pushes = [1 + slack * 1e-3, 1 + slack * 1e-1, 1 + slack * 10]
        if est < 1.0:  # a witness inside the box (scale < 1) decides "unstable": push short of 1
            pushes = sorted({min(p, 1 + 0.5 * (1 / est - 1)) for p in pushes} | {1 + 0.5 * (1 / est - 1)})
        wit = _witness(fam, beta, w_c, tuple(pushes))
        if wit is not None and wit["scale"] < scale_limit:
            wit["abscissa"] = abscissa(wit["params"]) if abscissa else None
            out.update(upper=wit["scale"], witness=wit)
    if out["capped"] and out["upper"] == math.inf:
        out["upper"] = scale_limit
    return out


def decay_bounds(fam: CharacteristicFamily, *, limit: float = math.inf, rigorous: bool = True,
                 tol: float = 1e-4, slack: float = M_SLACK, abscissa: AbscissaFn = None,
                 known: dict[float, tuple[float, float]] | None = None,
                 upper_hint: float | None = None) -> dict[str, Any]:
    """Bounds on ``beta*``: all roots of all members (scale 1) lie left of ``-beta*``.

    Parameters
    ----------
    fam : CharacteristicFamily
    limit : float
        Largest shift considered (the controller's slowest pole).
    rigorous : bool
        Prove the lower bound.
    tol : float
        Width of the bracketing in beta, 1/s.
    slack : float
        The lower bound is proved at a shift whose float margin is at least ``1 + slack``.
    abscissa : callable, optional
        Confirms the witness.
    known : dict, optional
        ``{beta: (m*, omega_c)}`` float margins already computed (e.g. the margin's own, at
        the certificate's shift), used instead of sweeping those lines again.
    upper_hint : float, optional
        A proved upper bound of ``beta*`` (a member with a proved zero at ``Re >= -upper_hint``,
        e.g. from :func:`~quietloop.analysis._certificate._member_search.search_members`): the bracket starts
        just left of it instead of stepping out from 0, and the witness is the caller's.

    Returns
    -------
    dict
        ``lower, upper, certified, witness, reason``.
    """
    cache: dict[float, float] = {}
    critical: dict[float, tuple[float, float]] = dict(known or {})

    def excess(beta: float) -> float:
        """m*(beta) - 1 (float), -1 when the reference member has a root right of -beta."""
        if beta not in cache:
            if beta in critical:
                cache[beta] = min(critical[beta][0], 2.0) - 1.0
                return cache[beta]
            # one sweep gives both m*(beta) and the reference member's zero count right of
            # the line (the cutoff of the scale-1 family bounds the reference member's too)
            omega_cut = search_cutoff(fam, 1.0, beta)
            top = math.sqrt(max(omega_cut**2 - beta**2, 1.0))
            turn: list = []
            found = float_margin(fam, beta, top, 2.0, winding=turn)
            count = winding_count(fam, beta, math.hypot(top, beta), turn[0], turn[1])
            if not abs(count) < 0.5:  # nan too: a zero of the reference member on the grid
                cache[beta], critical[beta] = -1.0, (0.0, math.nan)
            else:
                cache[beta], critical[beta] = found[0] - 1.0, found
        return cache[beta]

    limit = limit * (1 - 1e-9)
    lo, step = 0.0, 0.25
    if upper_hint is not None and math.isfinite(upper_hint) and upper_hint < limit:
        # a member has a zero right of -upper_hint: m*(upper_hint) < 1 without a sweep
        hi = float(upper_hint)
        if excess(hi) > 0:  # the sweep missed a narrow dip: the proved member says otherwise
            cache[hi], critical[hi] = -1.0, (0.0, math.nan)
        gap = 0.02 * max(1.0, abs(hi))
        lo = hi - gap
        while excess(lo) <= 0:
            hi, lo, gap = lo, lo - 2 * gap, 2 * gap
    elif excess(lo) > 0:
        hi = min(step, limit)
        while excess(hi) > 0:
            if hi >= limit:
                return {"lower": hi, "upper": math.inf, "certified": False, "witness": None,
                        "reason": "stable up to the controller's slowest pole"}
            lo, hi = hi, min(2 * hi + step, limit)
    else:
        hi, lo = lo, -step
        while excess(lo) <= 0:
            hi, lo = lo, 2 * lo - step
    # m*(beta) is continuous (a minimum over omega of continuous functions): bracket its sign.
    # Secant steps (kept inside the bracket); when a step lands within a quarter of the
    # tolerance of where the secant puts the root, a probe half the tolerance across it
    # closes the bracket at once (m*(beta) is nearly linear there)
    f_lo, f_hi, kept = excess(lo), excess(hi), 0
    while hi - lo > tol:
        slope = (excess(lo) - excess(hi)) / (hi - lo)
        frac = 0.5 if hi - lo < 4 * tol else min(0.9, max(0.1, f_lo / (f_lo - f_hi)))
        mid = lo + (hi - lo) * frac
        f_mid = excess(mid)
        # Illinois: an end kept twice in a row has its value halved for the next secant, so
        # that a convex or concave m*(beta) does not pin the steps to one side
        if f_mid > 0:
            lo, f_lo = mid, f_mid
            f_hi, kept = (0.5 * f_hi if kept == 1 else f_hi), 1
        else:
            hi, f_hi = mid, f_mid
            f_lo, kept = (0.5 * f_lo if kept == -1 else f_lo), -1
        if hi - lo > tol and slope > 0 and abs(f_mid) / slope < 0.8 * tol:
            # the secant puts the root f_mid / slope from mid: probe a fifth of the tolerance
            # past it, which closes the bracket when the prediction holds
            probe = mid + math.copysign(abs(f_mid) / slope + 0.2 * tol, f_mid)
            if lo < probe < hi:
                f_probe = excess(probe)
                if f_probe > 0:
                    lo, f_lo = probe, f_probe
                else:
                    hi, f_hi = probe, f_probe
    out: dict[str, Any] = {"lower": lo, "upper": hi, "certified": False, "witness": None,
                           "reason": ""}
    if rigorous:
        # prove at a shift whose float margin has a little slack, so that few intervals suffice;
        # when that proof fails, back off twice before giving up.  Without a proof ``lower`` is
        # the float estimate, and ``certified`` (False) says so wherever the number goes
        target = lo
        for _ in range(30):
            if excess(target) >= slack:
                break
            target -= max(tol, 0.5 * (hi - target))
        for back in (0.0, 2.0, 10.0):
            shift = target - back * max(tol, hi - lo)
            proof = prove(fam, 1.0, shift)
            if proof["ok"]:
                out.update(lower=shift, certified=True, reason="")
                break
            out.update(reason=f"the lower bound is a float estimate: {proof['reason']}")
    # the witness: a member at scale <= 1 with a root on the line -hi (m*(hi) < 1)
    excess(hi)
    m_hi, w_hi = critical[hi]
    if upper_hint is not None and hi == upper_hint:
        pass  # the hint's member is the witness (the caller holds it)
    elif m_hi <= 0.0:
        out["witness"] = _reference_witness(fam, hi, abscissa, rigorous)
    else:
        # pushed to the box's boundary first (the root moves right of the line: a tighter
        # upper bound), else kept at the scale where the root is on the line
        edge = witness_offsets(fam, hi, w_hi) if fam.affine else None
        pushes = (1.0, 1.0 + 1e-9, 1.0 + 1e-7)
        if edge is not None and 0 < edge["scale"] < 1:
            pushes = ((1 - 1e-12) / edge["scale"], *pushes)
        wit = _witness(fam, hi, w_hi, pushes, on_line=True)
        if wit is not None and wit["scale"] <= 1.0:
            wit["abscissa"] = abscissa(wit["params"]) if abscissa else None
            # a member has a zero at Re >= root - r: beta* <= r - root (proved when ``proved``)
            out.update(witness=wit, upper=-wit["root"][0] + (wit["root_radius"] or 0.0))
    return out
