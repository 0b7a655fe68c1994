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
(:mod:`~quietloop.analysis._characteristic._quasipoly`) has the principal term ``lambda^N``,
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
   covers negative frequencies) by :func:`~quietloop.analysis._characteristic._valueset.certify_line`,
   every interval enclosed with rounding included, ``omega = 0`` included;
3. that the reference member has no zero in ``Re lambda > -beta``, by the
   argument principle on the boundary of ``{Re lambda >= -beta, |lambda| <= Omega}``
   with the winding from the same intervals:
   ``Z = N (pi + 2 asin(beta/Omega)) / 2 pi + (phi_top - Delta arg) / pi`` must be 0.

The upper bound comes from a witness: the parameter point where the value
set first reaches 0 (from a small linear programme at the critical
frequency), pushed slightly outward, whose rightmost roots
(:func:`~quietloop.analysis._characteristic._roots.rightmost_roots`) lie at or right of the line.
When ``k`` and some ``r_i`` are uncertain together the family is bilinear;
the test then uses the convex hull of the vertex images (mapping theorem)
and is sufficient only, which the result's ``method`` says.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from ..._errors import ParameterError, invalid
from ..._model import OutputFeedback, ParameterBox, closed_loop
from .._characteristic._exclusion import M_SLACK, decay_bounds, margin_bounds
from .._characteristic._family import CharacteristicFamily, characteristic_family
from .._characteristic._quasipoly import controller_polynomials
from .._characteristic._valueset import margin_curve
from .._gains._worst_gain import worst_case_gain  # part of the certifier API the tuner uses
from ._decide import consistent_decay, decide
from ._member_search import search_members
from ._subdivision import MAX_BOXES, TIME_LIMIT, check_budget
from ._witness import Witness, witness_or_none

__all__ = [
    "CertificateResult",
    "DecayRateResult",
    "Verdict",
    "certify_family",
    "point_stability",
    "robust_decay_rate",
    "robust_stability_margin",
    "worst_case_gain",
]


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


def _slack(value: Any) -> float:
    out = _finite("slack", value, "use a small relative gap, e.g. 1e-3")
    if not 0 < out < 0.5:
        raise ParameterError(invalid("slack", value, "must lie in (0, 0.5)", "use e.g. 1e-3"))
    return out


def loop_abscissa_at(box: ParameterBox, law: OutputFeedback):
    """``params -> certified spectral abscissa`` of the closed loop, from the package's one verdict.

    Used to confirm witnesses (:func:`~quietloop.analysis._certificate._stability.loop_stability`, with one
    BLAS thread: small dense eigenproblems only lose from threads).

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback

    Returns
    -------
    callable
        ``params -> float``: the certified abscissa in 1/s, or NaN where it is unknown (the
        root search could not certify it, or there is no valid plant, e.g. ``k <= 0``).  NaN
        fails every comparison, so it confirms no witness.
    """

    def abscissa(params: dict[str, float]) -> float:
        from threadpoolctl import threadpool_limits

        from ._stability import loop_stability

        try:
            loop = closed_loop(box.plant_at(dict(params)), law)
        except ParameterError:  # e.g. a scaled box reaching k <= 0: no plant to check there
            return math.nan
        with threadpool_limits(1):
            res = loop_stability(loop)
        return float(res.abscissa) if res.certified else math.nan

    return abscissa


def slowest_controller_pole(law: OutputFeedback) -> float:
    """Decay rate (1/s) of the controller's slowest pole; ``inf`` for a static controller."""
    a, _ = controller_polynomials(law)
    if a.degree() < 1:
        return math.inf
    return float(np.min(-np.roots([float(c) for c in a.coeffs()][::-1]).real))


@dataclass(frozen=True)
class DecayRateResult:
    """Certified bounds on ``beta* = -(worst spectral abscissa over the box)``, 1/s.

    Attributes
    ----------
    lower : float
        When :attr:`certified`: proved, every root of every member has ``Re lambda < -lower``.
        Otherwise the float estimate (not a bound), and every printout says so.
    upper : float
        From the witness: a member has a root with ``Re lambda >= -upper``.
    witness : Witness or None
        The member at the upper bound (its zero at ``Re lambda >= -upper``).
    certified : bool
        False when the lower bound could not be proved (it is then the float estimate).
    reason : str
        Why it is not certified (empty otherwise).
    """

    lower: float
    upper: float
    witness: Witness | None = None
    certified: bool = True
    reason: str = ""

    @property
    def upper_proved(self) -> bool:
        """True when the upper end rests on a witness whose zero is proved (ball arithmetic)."""
        return self.witness is not None and self.witness.proved

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"lower": self.lower, "upper": self.upper,
                "witness": None if self.witness is None else self.witness.to_dict(),
                "certified": self.certified, "upper_proved": self.upper_proved,
                "reason": self.reason}

    @property
    def message(self) -> str:
        """``beta* in [lower, upper] 1/s``, with each end that is not proved marked."""
        marks = ([] if self.certified else ["lower end a float estimate, not proved"]) + (
            [] if self.upper_proved or not math.isfinite(self.upper) else
            ["upper end not proved"])
        mark = f" ({'; '.join(marks)})" if marks else ""
        return f"beta* in [{self.lower:.5g}, {self.upper:.5g}] 1/s{mark}"


class Verdict(StrEnum):
    """What a certificate says of a family: a proof, a proved witness, or neither.

    A string enum: it compares equal to its value (``Verdict.UNSTABLE == "unstable"``) and is
    written as that string in JSON and printouts.
    """

    ROBUSTLY_STABLE = "robustly stable"
    UNSTABLE = "unstable"
    INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class CertificateResult:
    """Result of :func:`robust_stability_margin`.

    Attributes
    ----------
    verdict : Verdict
        ``"robustly stable"`` (proved: ``margin[0] >= 1``, every member of the closed box
        stable), ``"unstable"``
        (a witness in the box: ``margin[1] < 1`` with its roots confirming), or
        ``"inconclusive"`` with :attr:`reason`.
    margin : (float, float)
        Certified ``lower <= m* <= upper`` (``upper`` is ``inf`` without a witness).
    critical_omega : float
        Frequency (rad/s) where the value set first reaches 0.
    witness : Witness or None
        The member of the box (scaled) at the upper bound of ``m*``.
    decay_rate : DecayRateResult or None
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
    family : CharacteristicFamily or None
        The family the verdict is about (not part of comparisons).
    scale_limit : float
        Largest scale of the box at which every member is a valid plant (``inf`` when
        unlimited); the margin cannot exceed it.
    notes : tuple of str
        What else the verdict rests on (e.g. that the geometry caps the scaling, or that
        ``m* >= 1`` follows from the proved decay rate).
    subdivision : dict or None
        For a nonlinear family that the value sets alone did not decide: what the subdivision
        of the box did (``outcome``, ``boxes``, ``proved_boxes``, ``proved_fraction``,
        ``seconds``, ``reason``; :mod:`~quietloop.analysis._certificate._subdivision`).
    """

    verdict: Verdict
    margin: tuple[float, float]
    critical_omega: float
    witness: Witness | None
    decay_rate: DecayRateResult | None
    omega_cutoff: float
    intervals: int
    seconds: float
    method: str
    beta: float = 0.0
    scaling: str = "nominal"
    reason: str = ""
    rigorous: bool = True
    family: CharacteristicFamily | None = field(default=None, repr=False, compare=False)
    scale_limit: float = math.inf
    notes: tuple[str, ...] = ()
    subdivision: dict | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "verdict", Verdict(self.verdict))

    @property
    def robust(self) -> bool:
        """True only for a proved ``"robustly stable"`` verdict."""
        return self.verdict is Verdict.ROBUSTLY_STABLE

    @property
    def message(self) -> str:
        """One line for people."""
        lo, hi = self.margin
        text = f"{self.verdict}: stability margin m* in [{lo:.6g}, {hi:.6g}]"
        if self.critical_omega == self.critical_omega:
            text += f", critical at {self.critical_omega:.5g} rad/s"
        if self.decay_rate is not None:
            text += f"; decay rate {self.decay_rate.message}"
        if self.reason:
            text += f" ({self.reason})"
        for note in self.notes:
            text += f"; {note}"
        if not self.rigorous:
            text += " [float estimate, not a proof]"
        return text

    def to_dict(self) -> dict[str, Any]:
        """The JSON schema of ``quietloop certify``."""
        return {
            "verdict": self.verdict.value, "margin": list(self.margin),
            "critical_omega": self.critical_omega,
            "witness": None if self.witness is None else self.witness.to_dict(),
            "decay_rate": None if self.decay_rate is None else self.decay_rate.to_dict(),
            "omega_cutoff": self.omega_cutoff, "intervals": self.intervals,
            "seconds": self.seconds, "method": self.method, "beta": self.beta,
            "scaling": self.scaling, "reason": self.reason, "rigorous": self.rigorous,
            "scale_limit": self.scale_limit, "notes": list(self.notes),
            "subdivision": self.subdivision,
        }

    def margin_curve(self, omega: Any, m_max: float = 1e3) -> np.ndarray:
        """The float ``m*(omega)`` of this certificate's family on its line ``-beta + j omega``.

        The curve :meth:`plot` draws (and ``certificate.png``); its minimum is the estimate.

        Parameters
        ----------
        omega : array_like
            Frequencies, rad/s.
        m_max : float, optional
            Cap where no finite scale reaches 0.

        Returns
        -------
        ndarray
            Floats (not a proof).

        Raises
        ------
        ParameterError
            When the result carries no family (e.g. rebuilt from JSON).
        """
        if self.family is None:
            raise ParameterError(invalid("family", None, "is not part of this result",
                                         "compute the certificate with robust_stability_margin"))
        return margin_curve(self.family, np.asarray(omega, dtype=float), self.beta, m_max)

    def plot(self, ax: Any = None, omega: np.ndarray | None = None) -> Any:
        """``m*(omega)`` with the critical frequency and the level 1 marked.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).
        omega : ndarray, optional
            Frequencies (rad/s) to draw at (default: up to the family's cutoff).

        Returns
        -------
        matplotlib Axes
        """
        from ._certificate_plot import plot_margin_curve

        return plot_margin_curve(self, ax=ax, omega=omega)


def certify_family(fam: CharacteristicFamily, beta: float = 0.0, *, rigorous: bool = True,
                   decay_rate: bool = True, slack: float = M_SLACK, abscissa: Any = None,
                   beta_limit: float = math.inf, scaling: str = "nominal",
                   scale_limit: float = math.inf,
                   decay_hint: float | None = None) -> CertificateResult:
    """CertificateResult of any :class:`CharacteristicFamily` (see :func:`robust_stability_margin`).

    Parameters
    ----------
    fam : CharacteristicFamily
        E.g. from :func:`~quietloop.analysis._characteristic._family.characteristic_family` or
        :func:`~quietloop.analysis._characteristic._family.quasi_polynomial_family`.
    beta : float
        Shift of the line, 1/s.
    rigorous, decay_rate : bool
        As in :func:`robust_stability_margin`.
    slack : float
        Relative gap between the certified lower bound and the estimate (smaller:
        tighter bounds, more intervals).
    abscissa : callable, optional
        ``params -> spectral abscissa``, to confirm witnesses.
    beta_limit : float
        Largest shift of the decay-rate search.
    scaling : str
        Recorded in the result.
    scale_limit : float
        Largest scale at which every member is a valid plant (the box's geometry, e.g. where
        an uncertain gain reaches 0); the margin is capped there.
    decay_hint : float, optional
        A proved upper bound of ``beta*`` (a member with a proved zero), where the decay
        rate's bracket starts.

    Returns
    -------
    CertificateResult
    """
    start = time.perf_counter()
    beta = _finite("beta", beta, "give a finite decay rate in 1/s (0 for plain stability)")
    slack = _slack(slack)
    core = margin_bounds(fam, beta, rigorous=rigorous, slack=slack, abscissa=abscissa,
                         scale_limit=scale_limit)
    dec = None
    if decay_rate:
        known = {beta: (core["estimate"], core["omega_c"])} if core["estimate"] > 0 else None
        d = decay_bounds(fam, limit=beta_limit, rigorous=rigorous, tol=max(1e-10, 0.1 * slack),
                         slack=slack, abscissa=abscissa, known=known, upper_hint=decay_hint)
        dec = consistent_decay(DecayRateResult(d["lower"], d["upper"], witness_or_none(d["witness"]),
                                               d["certified"], d["reason"]))
    lo, hi, reason = core["lower"], core["upper"], core["reason"]
    wit = witness_or_none(core["witness"])
    notes = [core["note"]] if core["note"] else []
    if rigorous and dec is not None and dec.certified and dec.lower > beta and lo < 1.0:
        # every member of the box (scale 1) has its roots left of -beta*, -beta* < -beta: that
        # is the proof of m* >= 1 on this line, whatever the margin's own sweep managed
        lo = 1.0
        notes.append(f"m* >= 1 follows from the proved decay rate beta* >= {dec.lower:.6g} 1/s")
        reason = ""
    # a witness confirms when its unstable zero is proved (ball arithmetic), or when its
    # rightmost roots (witness_roots=True) put it right of the line; roots that put it left
    # of the line refute it
    absc = None if wit is None else wit.abscissa
    confirmed = (wit is not None and not (absc is not None and absc < -beta - 1e-9)
                 and (wit.proved or absc is not None))
    if not rigorous:  # floats throughout: a witness that the roots do not refute will do
        found = wit is not None and not (absc is not None and absc < -beta - 1e-9)
        verdict = Verdict.UNSTABLE if hi < 1.0 and found else Verdict.INCONCLUSIVE
        reason = reason or "float estimate only (rigorous=False)"
    elif lo >= 1.0:
        verdict = Verdict.ROBUSTLY_STABLE
    elif hi < 1.0 and confirmed:
        verdict = Verdict.UNSTABLE
    else:
        verdict = Verdict.INCONCLUSIVE
        if not reason:
            reason = ("the margin's bounds straddle 1" if hi >= 1.0 > lo else
                      "the witness's roots did not confirm an unstable member")
    return CertificateResult(
        verdict=verdict, margin=(float(lo), float(hi)), critical_omega=float(core["omega_c"]),
        witness=wit, decay_rate=dec, omega_cutoff=float(core["omega_cut"]),
        intervals=int(core["intervals"]), seconds=time.perf_counter() - start,
        method=core["method"], beta=beta, scaling=scaling, reason=reason,
        rigorous=rigorous, family=fam, scale_limit=float(scale_limit), notes=tuple(notes),
    )


def robust_stability_margin(box: ParameterBox, law: OutputFeedback, beta: float = 0.0,
                            scaling: str = "nominal", *, rigorous: bool = True,
                            decay_rate: bool = True, witness_roots: bool = False,
                            slack: float = M_SLACK, splits: int = 1,
                            max_boxes: int = MAX_BOXES, time_limit: float = TIME_LIMIT,
                            progress: bool = False) -> CertificateResult:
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
        float estimate, faster, for optimizers; it is never a proof.
    decay_rate : bool, optional
        Also bound the robust decay rate ``beta*`` (:func:`robust_decay_rate`).
    witness_roots : bool, optional
        Also confirm the witness with its rightmost characteristic roots (eigenvalues of the
        loop at the witness, :func:`~quietloop.analysis.loop_stability`; ~0.1 s each): an
        independent check beside the proof that always runs, the unstable zero of the
        witness's characteristic function proved in ball arithmetic (``witness.proved``,
        ``witness.root_radius``).
    slack : float, optional
        Relative gap between the certified lower bound and the float estimate.
    splits : int, optional
        For a family whose parameters enter nonlinearly (``k`` and some ``r_i`` together, or
        physical parameters in products, powers or quotients): pieces per nonlinear parameter
        of the Bernstein enclosure (more pieces, a tighter sufficient test, more work).
    max_boxes, time_limit : int, float, optional
        For a nonlinear family that the value sets alone do not decide: after a search for an
        unstable member (vertices, Sobol points, a local search; a member found, its zero
        proved, is the witness), the box is subdivided (branch and bound) into at most
        ``max_boxes`` pieces within ``time_limit`` seconds (:mod:`._decide`); "inconclusive"
        then means the budget ran out, and :attr:`CertificateResult.subdivision` says how much
        of the box was proved.  ``max_boxes=0``: no subdivision.
    progress : bool, optional
        A progress bar of the subdivision on stderr.

    Returns
    -------
    CertificateResult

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
    beta = _finite("beta", beta, "give a finite decay rate in 1/s (0 for plain stability)")
    fam = characteristic_family(box, law, scaling, splits=splits)
    limit = slowest_controller_pole(law)
    if beta >= limit:
        raise ParameterError(invalid(
            "beta", beta, f"is at or beyond the controller's slowest pole (decay {limit:.6g} 1/s, "
            "the filter's 1/(mu sigma_max) for the proposed loop): the certificate is stated for "
            "shifts left of the controller's own poles", f"ask for beta < {limit:.6g}"))
    check_budget(max_boxes, time_limit)
    start = time.perf_counter()
    found, hint = None, None
    if rigorous and not fam.affine:  # the search first: its worst member bounds beta* at once
        # zeros resolved from 7.5 1/s left of the line to 0.5 right of it: enough for the
        # decay rate of most loops, and anything further right is unstable all the same
        found = search_members(box, law, fam, beta=beta, depth=7.5)
        if found.proved and decay_rate:
            hint = -(found.root[0] - found.root_radius)
    cert = certify_family(fam, beta, rigorous=rigorous, decay_rate=decay_rate, slack=slack,
                          abscissa=loop_abscissa_at(box, law) if witness_roots else None,
                          beta_limit=limit, scaling=scaling, scale_limit=box.scale_limit(scaling),
                          decay_hint=hint)
    cert = decide(cert, box, law, max_boxes=max_boxes, time_limit=time_limit, progress=progress,
                  found=found)
    return dataclasses.replace(cert, seconds=time.perf_counter() - start)


def robust_decay_rate(box: ParameterBox, law: OutputFeedback, *, scaling: str = "nominal",
                      rigorous: bool = True, witness_roots: bool = False,
                      tol: float = 1e-4) -> DecayRateResult:
    """Certified bounds on ``beta*``: every root of every member has ``Re < -beta*``.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    scaling : {"nominal", "center"}
    rigorous : bool
        Prove the lower bound with ball arithmetic (else a float estimate).
    witness_roots : bool
        Also confirm the upper bound with the witness's rightmost roots (the witness's zero
        is proved in ball arithmetic in any case).
    tol : float
        Width of the bracketing in beta, 1/s.

    Returns
    -------
    DecayRateResult
    """
    fam = characteristic_family(box, law, scaling)
    tol = _finite("tol", tol, "use e.g. 1e-4")
    d = decay_bounds(fam, limit=slowest_controller_pole(law), rigorous=rigorous, tol=tol,
                     abscissa=loop_abscissa_at(box, law) if witness_roots else None)
    return DecayRateResult(d["lower"], d["upper"], witness_or_none(d["witness"]), d["certified"],
                           d["reason"])


def point_stability(box: ParameterBox, law: OutputFeedback, points: Any) -> np.ndarray:
    """Certified stability of the loop at each box point (argument principle), as booleans.

    True where the argument principle with an explicit derivative bound proves that
    no root lies in ``Re >= 0`` (:func:`~quietloop.analysis._certificate._argument.certified_points`);
    where that test cannot decide, the certified rightmost roots do
    (:func:`~quietloop.analysis._certificate._stability.loop_stability`).

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    points : array_like, shape (P, p)
        Points in ``box.names`` order.

    Returns
    -------
    ndarray of bool, shape (P,)
    """
    from ._stability import points_stability

    return np.array([v.stable for v in points_stability(box, law, points)], dtype=bool)
