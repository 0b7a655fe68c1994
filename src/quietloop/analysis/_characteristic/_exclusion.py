"""The zero-exclusion engine behind the certificate, independent of plants and laws.

Works on a :class:`~quietloop.analysis._characteristic._family.CharacteristicFamily` only; the
proof it implements is described in :mod:`quietloop.analysis._certificate._certificate`.  The
cutoff ``Omega`` and the zero counts it rests on are in
:mod:`~quietloop.analysis._characteristic._zero_count`, the float estimate of ``m*`` in
:mod:`~quietloop.analysis._characteristic._float_margin`, the witness's offsets in
:mod:`~quietloop.analysis._characteristic._valueset`.

* :func:`newton_root` -- a root of an affine member near a point (Newton, floats);
* :func:`prove` -- the rigorous check at one scale and shift;
* :func:`proved_root` -- a witness's zero right of the line, proved (Krawczyk, ball arithmetic);
* :func:`margin_bounds` -- estimate, certified lower bound and witness together;
* :func:`decay_bounds` -- the same for the decay rate ``beta*``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from flint import acb, arb

from ._decay_bracket import DecayExcess, decay_bracket, narrow_bracket
from ._family import CharacteristicFamily
from ._float_margin import float_margin, search_cutoff
from ._margin_kernel import member_newton
from ._valueset import certify_line, witness_offsets
from ._zero_count import family_cutoff, winding_count, winding_count_ball

__all__ = ["FIRST_TRY_INTERVALS", "M_SLACK", "decay_bounds", "margin_bounds", "newton_root",
           "prove", "proved_root"]

#: largest scale searched; a family whose value sets never reach 0 reports this as a lower bound
M_CAP = 100.0
#: default relative gap between the certified lower bound and the float estimate of m*
M_SLACK = 1e-3

AbscissaFn = Callable[[dict[str, float]], float] | None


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
    top_cap = _scan_top(fam, beta, cap)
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
        _prove_margin(fam, beta, est, m_lo, slack, out)
    if est < cap:
        _margin_witness(fam, beta, est, w_c, slack, abscissa, scale_limit, out)
    if out["capped"] and out["upper"] == math.inf:
        out["upper"] = scale_limit
    return out


def _scan_top(fam: CharacteristicFamily, beta: float, cap: float) -> float:
    """The top of the frequency range :func:`margin_bounds` sweeps, on the line ``-beta``.

    The float cutoff at the largest scale searched; where the principal coefficient may
    vanish there, that of the largest scale (halving from ``cap``) at which it keeps its sign.
    """
    omega_top = search_cutoff(fam, M_CAP, beta)
    m_scan = cap
    while not math.isfinite(omega_top) and m_scan > 1e-6:
        # a rational model's principal coefficient d(p) may vanish at large scales: scan the
        # frequencies up to the cutoff of the largest scale at which it keeps its sign
        omega_top, m_scan = search_cutoff(fam, m_scan, beta), 0.5 * m_scan
    return math.sqrt(max(omega_top**2 - beta**2, 1.0))


def _prove_margin(fam: CharacteristicFamily, beta: float, est: float, m_lo: float,
                  slack: float, out: dict[str, Any]) -> None:
    """The proved lower bound of :func:`margin_bounds`, into ``out``.

    Proofs at ``m_lo`` (the estimate less the slack), backing off twice, and then at the box
    itself where the bounds would straddle 1.  Sets ``intervals``, and ``lower`` (and
    ``omega_cut``) when a proof succeeds, else ``reason``.
    """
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


def _margin_witness(fam: CharacteristicFamily, beta: float, est: float, w_c: float,
                    slack: float, abscissa: AbscissaFn, scale_limit: float,
                    out: dict[str, Any]) -> None:
    """The witness of :func:`margin_bounds` (the upper bound), into ``out`` when one is found.

    The witness offsets at the critical frequency ``w_c``, pushed a little past the estimate
    (and, for an estimate below 1, just short of scale 1, so that it lies inside the box).
    """
    pushes = [1 + slack * 1e-3, 1 + slack * 1e-1, 1 + slack * 10]
    if est < 1.0:  # a witness inside the box (scale < 1) decides "unstable": push short of 1
        pushes = sorted({min(p, 1 + 0.5 * (1 / est - 1)) for p in pushes} | {1 + 0.5 * (1 / est - 1)})
    wit = _witness(fam, beta, w_c, tuple(pushes))
    if wit is not None and wit["scale"] < scale_limit:
        wit["abscissa"] = abscissa(wit["params"]) if abscissa else None
        out.update(upper=wit["scale"], witness=wit)


def decay_bounds(fam: CharacteristicFamily, *, limit: float = math.inf, rigorous: bool = True,
                 tol: float = 1e-4, slack: float = M_SLACK, abscissa: AbscissaFn = None,
                 known: dict[float, tuple[float, float]] | None = None,
                 upper_hint: float | None = None) -> dict[str, Any]:
    """Bounds on ``beta*``: all roots of all members (scale 1) lie left of ``-beta*``.

    In steps: a bracket of the sign change of ``m*(beta) - 1``
    (:func:`~._decay_bracket.decay_bracket`), narrowed to ``tol``
    (:func:`~._decay_bracket.narrow_bracket`), its lower end proved
    (:func:`_prove_decay`) and a witness at its upper end (:func:`_decay_witness`).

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
    excess = DecayExcess(fam, known)
    lo, hi, open_ended = decay_bracket(excess, limit * (1 - 1e-9), upper_hint)
    if open_ended:
        return {"lower": hi, "upper": math.inf, "certified": False, "witness": None,
                "reason": "stable up to the controller's slowest pole"}
    lo, hi = narrow_bracket(excess, lo, hi, tol)
    out: dict[str, Any] = {"lower": lo, "upper": hi, "certified": False, "witness": None,
                           "reason": ""}
    if rigorous:
        _prove_decay(fam, excess, lo, hi, tol, slack, out)
    _decay_witness(fam, excess, hi, upper_hint, abscissa, rigorous, out)
    return out


def _prove_decay(fam: CharacteristicFamily, excess: DecayExcess, lo: float, hi: float,
                 tol: float, slack: float, out: dict[str, Any]) -> None:
    """The proved lower bound of :func:`decay_bounds`, into ``out`` (``lower``, ``certified``,
    ``reason``)."""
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


def _decay_witness(fam: CharacteristicFamily, excess: DecayExcess, hi: float,
                   upper_hint: float | None, abscissa: AbscissaFn, rigorous: bool,
                   out: dict[str, Any]) -> None:
    """The witness of :func:`decay_bounds` (the upper bound), into ``out``.

    A member at scale <= 1 with a root on the line ``-hi``; none when ``hi`` is the caller's
    hint (the caller holds that member).
    """
    # the witness: a member at scale <= 1 with a root on the line -hi (m*(hi) < 1)
    excess(hi)
    m_hi, w_hi = excess.critical[hi]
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
