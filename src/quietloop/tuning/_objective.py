"""What a design is worth: the objective, the constraints and the merit the optimizers see.

Gains come from the exact frequency response of the closed loop (delays as
``e^{-j omega tau}``): the band peak from
:func:`quietloop.analysis._frequency._band.worst_case_band`, the RMS gain from the trapezoidal
rule on a grid fine enough for the delay phase.  The robust constraints come from the
injected certifier (by default :mod:`quietloop.analysis._certificate._certificate`): a float sweep
(``rigorous=False``) inside the optimizer, the rigorous one for a design that is reported.

The merit is ``log(objective) + RHO * sum(violations)``, each violation a log ratio
(``max(0, log(value / limit))``) or, for the decay rate, ``max(0, MARGIN_SAFETY - m*)``
with ``m*`` the certified margin of the box at the shift ``beta_min``; when ``m* = 0``
(the nominal loop itself is too slow) the nominal spectral abscissa plus ``beta_min`` is
added, so that the merit still points back to the feasible region.

For a reported design each line tested by the certificate carries a verdict
(:mod:`~quietloop.tuning._verdict`): ``"met"`` only on a proof, ``"violated"`` only on a
witness, ``"undecided"`` (with the certificate's reason) otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._errors import ParameterError, QuietloopError, invalid
from .._model import OutputFeedback, ParameterBox, closed_loop
from .._scenario import Scenario
from ..analysis import certifier as default_certifier
from ..analysis import worst_case_band
from ._spec import DesignSpec
from ._verdict import MET, UNDECIDED, VIOLATED, decay_verdict, gain_verdict

__all__ = ["Constraint", "Evaluation", "Evaluator", "certifier_handle", "resolve_certifier"]

#: weight of a unit violation against one e-fold of the objective
RHO = 30.0
#: the float sweep must show m* >= this inside the optimizer, so that the rigorous check
#: (whose lower bound sits a little below the float value) still passes at the end
MARGIN_SAFETY = 1.01


def resolve_certifier(certifier: Any) -> Any:
    """The certifier to call: the default module for None, else ``certifier`` as it is.

    A certifier provides ``robust_stability_margin``, ``robust_decay_rate`` and (for the
    objectives and proofs over the box) ``worst_case_gain`` with the API of
    :mod:`quietloop.analysis._certificate._certificate`, the default, imported here as any module is.  A
    stand-in is given as the object itself (a module or any object with that API), never by
    name: nothing is imported from a name at run time.

    Parameters
    ----------
    certifier : module, object or None
        None for the default.

    Returns
    -------
    module or object

    Raises
    ------
    ParameterError
        For a string (a module's name).
    """
    if certifier is None:
        return default_certifier
    if isinstance(certifier, str):
        raise ParameterError(invalid(
            "certifier", certifier, "is a name; a certifier is the module itself or an object "
            "with its API", "import the module and pass it (certifier=module), or leave "
            "certifier out for the default (quietloop.analysis._certificate._certificate)"))
    return certifier


def certifier_handle(certifier: Any) -> Any:
    """What the jobs of a tune carry: None for the default certifier, else the certifier itself.

    None travels to any worker process (each resolves it to the default module, which it
    imports as this process does); any other certifier (a stand-in module or object) keeps the
    jobs in this process, since a module does not travel by value and none is imported by name.

    Parameters
    ----------
    certifier : module, object or None
        As given to :func:`~quietloop.tuning._tune.tune` (the default module itself counts as
        the default).

    Returns
    -------
    module, object or None

    Raises
    ------
    ParameterError
        For a string (see :func:`resolve_certifier`).
    """
    resolved = resolve_certifier(certifier)
    return None if resolved is default_certifier else resolved


@dataclass(frozen=True)
class Constraint:
    """One constraint at one design.

    Attributes
    ----------
    name : str
        What is bounded, e.g. ``"decay_rate"``, ``"|f->z0|"``, ``"band |w->u|"``.
    value : float
        Its value at the design (for ``decay_rate``: the margin ``m*`` at ``beta_min``).
    limit : float
        The bound (``decay_rate``: 1, the margin needed).
    sense : str
        ``"<="`` or ``">="``.
    violation : float
        0 when met, else the normalised excess.
    certified : bool or None
        For the margin line of a reported design: whether the certificate proves it (the
        verdict "robustly stable" at ``beta_min``, or a certified ``beta* >= beta_min``); for
        a gain with a proof attempt: whether an upper bound was proved (at or below the limit
        or not); None otherwise.
    basis : str
        What the value rests on: ``"proved"`` (a checked certificate: for the margin, its
        proved lower end), ``"estimate"`` (a float evaluation of a closed form),
        ``"simulation"`` (one run) or ``"search"`` (the worst of the box points tried: not a
        bound).
    where : dict or None
        The box point a search found the value at.
    search : dict or None
        For a ``"search"`` line: what the search did (``{"method", "samples", "runs",
        "worst_point"}``, :meth:`~quietloop.tuning._timedomain.TimeDomainValue.search_record`).
    verdict : str or None
        For a line tested by the certificate (a reported design): ``"met"`` (proved),
        ``"violated"`` (a witness shows it) or ``"undecided"`` (the test was inconclusive);
        None for the other lines, whose outcome is read from ``violation``.
    reason : str
        What the verdict rests on: why the line is undecided (the certificate's reason), or
        the witness of a violation; empty for a proof.
    """

    name: str
    value: float
    limit: float
    sense: str
    violation: float
    certified: bool | None = None
    basis: str = "estimate"
    where: dict[str, float] | None = None
    verdict: str | None = None
    reason: str = ""
    search: dict[str, Any] | None = None

    @property
    def outcome(self) -> str:
        """``"met"``, ``"violated"`` or ``"undecided"`` (only a tested line can be undecided)."""
        if self.verdict is not None:
            return self.verdict
        if self.certified is False:  # a certificate line without a verdict: nothing proved
            return UNDECIDED
        return MET if self.violation == 0.0 else VIOLATED

    @property
    def met(self) -> bool:
        """Whether the constraint holds (for a certified line: the certificate proves it)."""
        return self.outcome == MET

    @property
    def undecided(self) -> bool:
        """Whether the line's test was inconclusive (neither met nor violated is known)."""
        return self.outcome == UNDECIDED

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (non-finite values kept: :func:`~quietloop._lib._strict_json.strict_json`)."""
        return {"name": self.name, "value": self.value, "limit": self.limit, "sense": self.sense,
                "met": self.met, "outcome": self.outcome, "reason": self.reason,
                "certified": self.certified, "basis": self.basis, "where": self.where,
                "search": self.search}


@dataclass(frozen=True)
class Evaluation:
    """A design's objective, gains and constraints.

    Attributes
    ----------
    objective : float
        ``max_o weight_o gain_o`` (inf when the design cannot be built).
    gains : dict of str to float
        The objective's gain per output.
    constraints : tuple of Constraint
    merit : float
        What the optimizers minimize.
    error : str or None
        Why the design could not be evaluated.
    objective_upper : dict of str to float
        For a reported design (rigorous evaluation): per objective output, a proved upper bound
        of its gain (``inf`` where the proof did not succeed); empty otherwise.
    objective_basis : str
        What the objective rests on: ``"estimate"`` (a band gain, a float evaluation),
        ``"simulation"`` (a time-domain figure at the nominal plant: one run) or ``"search"``
        (a time-domain figure over the box: the worst of the points tried, not a bound).
    objective_search : dict or None
        For a searched objective: per output, what the search did and its worst point
        (:meth:`~quietloop.tuning._timedomain.TimeDomainValue.search_record`).
    """

    objective: float
    gains: dict[str, float]
    constraints: tuple[Constraint, ...]
    merit: float
    error: str | None = None
    objective_upper: dict[str, float] = field(default_factory=dict)
    objective_basis: str = "estimate"
    objective_search: dict[str, Any] | None = None

    @property
    def feasible(self) -> bool:
        """Every constraint met."""
        return self.error is None and all(c.met for c in self.constraints)

    @property
    def status(self) -> str:
        """``"met"`` (every line met), ``"infeasible"`` (a line is violated) or ``"undecided"``.

        Undecided: no line is violated, but at least one is undecided, or the evaluation
        failed (nothing is known then).
        """
        if self.feasible:
            return "met"
        if any(c.outcome == VIOLATED for c in self.constraints):
            return "infeasible"
        return "undecided"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"objective": self.objective, "gains": dict(self.gains), "merit": self.merit,
                "feasible": self.feasible, "status": self.status, "error": self.error,
                "objective_upper": dict(self.objective_upper),
                "objective_basis": self.objective_basis, "objective_search": self.objective_search,
                "constraints": [c.to_dict() for c in self.constraints]}


def _log_excess(value: float, limit: float) -> float:
    """``max(0, log(value / limit))``; a diverged run (inf) is a large finite violation."""
    if not math.isfinite(value):
        return 50.0
    return max(0.0, math.log(max(value, 1e-300) / limit))


def band_rms(loop: Any, band: tuple[float, float], input: str, output: str) -> float:
    """RMS gain ``sqrt(int_band |H|^2 d omega / (omega2 - omega1))`` (trapezoidal rule).

    The grid has at least 400 points and 40 per ``2 pi / tau_max`` of delay phase, so the
    comb of the delayed differences is resolved.
    """
    lo, hi = band
    n = 400
    if loop.n_delays:
        n = max(n, math.ceil((hi - lo) * 40 * float(np.max(loop.tau)) / (2 * math.pi)) + 1)
    w = np.linspace(lo, hi, n)
    sel = loop.select(inputs=[input], outputs=[output])
    m2 = np.abs(sel.transfer_matrix(w)[:, 0, 0]) ** 2
    return math.sqrt(float(np.trapezoid(m2, w)) / (hi - lo))


@dataclass
class Evaluator:
    """Evaluates designs of one problem.

    Parameters
    ----------
    scenario : Scenario
        Plant (nominal), box and start design.
    spec : DesignSpec
    certifier : module or object, optional
        Provides ``robust_stability_margin``, ``robust_decay_rate`` and ``worst_case_gain``
        with the API of :mod:`quietloop.analysis._certificate._certificate` (the default, for None).
    limits : dict, optional
        Resolved band-gain limits (``"start"`` replaced by the start design's value);
        computed on first use when omitted.
    """

    scenario: Scenario
    spec: DesignSpec
    certifier: Any = None
    limits: dict[str, float] = field(default_factory=dict)
    evaluations: int = 0

    def __post_init__(self) -> None:
        self._cert = resolve_certifier(self.certifier)
        over_box = (self.spec.objective_over == "box" and self.spec.objective_type
                    not in ("peak", "settling")) or (
            self.spec.disturbance is not None and self.spec.disturbance["over"] == "box")
        if over_box and not hasattr(self._cert, "worst_case_gain"):
            raise ParameterError(invalid(
                "over", "box", f"needs the exact worst case over the box, which the certifier "
                f"{getattr(self._cert, '__name__', type(self._cert).__name__)} does not provide "
                "(no worst_case_gain)", 'use over = "nominal" for the objective and the disturbance'))
        if not self.limits:
            self.limits = self.resolve_limits()

    def resolve_limits(self) -> dict[str, float]:
        """Band-gain limits with ``"start"`` replaced by the start design's nominal band worst."""
        start = [o for o, v in self.spec.band_gain.items() if v == "start"]
        out = {o: float(v) for o, v in self.spec.band_gain.items() if v != "start"}
        if start:
            loop = closed_loop(self.scenario.plant, self.scenario.law)
            wc = worst_case_band(loop, self.spec.band, "w", start)
            out.update({o: float(wc.gain_worst[o]) for o in start})
        return out

    # ----------------------------------------------------------------- pieces
    def _objective(self, law: OutputFeedback, loop: Any) -> tuple[dict[str, float], Any]:
        """The objective's gains, and the nominal band worst when it was computed (it holds
        the limits' outputs too: one grid and one set of refinement rounds for all of them)."""
        spec = self.spec
        outs = list(spec.objective_outputs)
        if spec.objective_type in ("peak", "settling"):
            return {o: got.value for o, got in self._time_objective(law, False).items()}, None
        if spec.objective_over == "box":
            return {o: float(self._cert.worst_case_gain(self.scenario.box, law, output=o, input="w",
                                                         band=spec.band).gain) for o in outs}, None
        if spec.objective_type == "band_rms":
            return {o: band_rms(loop, spec.band, "w", o) for o in outs}, None
        both = list(dict.fromkeys([*outs, *self.limits]))
        wc = worst_case_band(loop, spec.band, "w", both, notches=False)
        return {o: float(wc.gain_worst[o]) for o in outs}, wc

    def _time_objective(self, law: OutputFeedback, thorough: bool) -> dict[str, Any]:
        """The time-domain objective's figure per output (a :class:`TimeDomainValue` each)."""
        from ._timedomain import peak_search, settling_search

        spec, td = self.spec, self.spec.objective_time or {}
        samples = td.get("samples", 0)
        if spec.objective_type == "settling":
            return {td["output"]: settling_search(self.scenario, law, td, spec.objective_over,
                                                  samples, thorough, spec.seed)}
        return {o: peak_search(self.scenario, law, o, spec.objective_over, samples, thorough,
                               spec.seed) for o in spec.objective_outputs}

    def _proved_gain(self, law: OutputFeedback, output: str, input: str, band: tuple[float, float],
                     over: str) -> Any:
        """The certifier's worst case with a proved upper bound, or None if it has none."""
        wcg = getattr(self._cert, "worst_case_gain", None)
        if wcg is None:
            return None
        box = self.scenario.box if over == "box" else ParameterBox(self.scenario.plant, {})
        try:
            return wcg(box, law, output=output, input=input, band=band, rigorous=True)
        except TypeError:  # a stand-in certifier without the rigorous option
            return None
        except ParameterError:  # no proof for this box (nonlinear dependence): the search's
            # result, not certified, so the line is met only if a proof says so (undecided)
            return wcg(box, law, output=output, input=input, band=band, rigorous=False)

    def _gain_line(self, name: str, value: float, limit: float, proof: Any) -> Constraint:
        """A gain constraint: from its proved upper bound when there is one (a reported design).

        With a proof attempt the line is met only when the upper bound is proved at or below
        the limit, violated when the gain attained exceeds it, and undecided otherwise
        (:func:`~quietloop.tuning._verdict.gain_verdict`).
        """
        if proof is None:
            return Constraint(name, value, limit, "<=", _log_excess(value, limit))
        upper = float(proof.upper) if proof.certified else math.inf
        verdict, reason = gain_verdict(value, limit, proof)
        proved = verdict == MET
        viol = 0.0 if proved else max(_log_excess(value if verdict == VIOLATED else upper, limit), 1e-6)
        return Constraint(name, upper if proved else value, limit, "<=", viol,
                          certified=bool(proof.certified), basis="proved" if proved else "estimate",
                          verdict=verdict, reason=reason)

    def _disturbance(self, law: OutputFeedback, loop: Any) -> float:
        d = self.spec.disturbance
        lo, hi = d["band"]
        if d["over"] == "box":
            return float(self._cert.worst_case_gain(self.scenario.box, law, output="z0", input="f",
                                                     band=(lo, hi)).gain)
        if lo == hi:
            sel = loop.select(inputs=["f"], outputs=["z0"])
            return float(abs(sel.transfer_matrix([lo])[0, 0, 0]))
        return float(worst_case_band(loop, (lo, hi), "f", "z0").gain_worst["z0"])

    def decay_constraint(self, law: OutputFeedback, rigorous: bool) -> Constraint:
        """Certified margin of the box at ``beta_min``: ``m* >= 1`` means every member decays
        at least at ``beta_min`` (inside the optimizer ``m* >= MARGIN_SAFETY`` is asked).

        Rigorously, the line is met only when the certificate proves it, violated only when
        its witness shows a member with a root right of ``-beta_min``, and undecided (with the
        certificate's reason) otherwise (:func:`~quietloop.tuning._verdict.decay_verdict`).

        Parameters
        ----------
        law : OutputFeedback
            The design.
        rigorous : bool
            Ball arithmetic and witness roots (a design that is reported), else the float
            sweep (inside the optimizer).

        Returns
        -------
        Constraint
        """
        beta = 0.0 if self.spec.decay_rate is None else self.spec.decay_rate
        cert = self._cert.robust_stability_margin(self.scenario.box, law, beta=beta,
                                                  scaling="nominal", rigorous=rigorous,
                                                  decay_rate=False, witness_roots=rigorous)
        m = float(cert.margin[0])
        name = f"margin at beta = {beta:g}"
        if rigorous:
            # only a proof meets the line and only a witness violates it (_verdict.decay_verdict)
            verdict, reason = decay_verdict(cert, beta)
            viol = 0.0 if verdict == MET else max(1.0 - min(m, 1.0), 1e-6)
            return Constraint(name, m, 1.0, ">=", viol, certified=verdict == MET, basis="proved",
                              verdict=verdict, reason=reason)
        ok = m >= MARGIN_SAFETY
        viol = 0.0 if ok else max(MARGIN_SAFETY - min(m, MARGIN_SAFETY), 1e-6)
        if m <= 0.0:
            # the nominal loop itself decays slower than beta: m* = 0 is flat, so grade the
            # violation by how far its rightmost root is right of -beta (continuous)
            viol += self._nominal_excess(law, beta)
        return Constraint(name, m, 1.0, ">=", viol, basis="estimate")

    def time_domain(self, law: OutputFeedback, thorough: bool) -> list[Constraint]:
        """The peak and settling constraints of the scenario's own run (time domain).

        Parameters
        ----------
        law : OutputFeedback
        thorough : bool
            Over the box: vertices, scrambled Sobol points and a local search (a reported design);
            else the vertices and the nominal point (inside the optimizer).

        Returns
        -------
        list of Constraint
        """
        from ._timedomain import peak_search, settling_search

        out = []
        spec = self.spec
        if spec.peak is not None:
            for o, lim in spec.peak["limits"].items():
                got = peak_search(self.scenario, law, o, spec.peak["over"], spec.peak["samples"],
                                  thorough, spec.seed)
                out.append(Constraint(f"peak |{o}| {spec.peak['over']}", got.value, lim, "<=",
                                      _log_excess(got.value, lim), basis=got.basis, where=got.point,
                                      search=got.search_record()))
        if spec.settling is not None:
            st = spec.settling
            got = settling_search(self.scenario, law, st, st["over"], st["samples"], thorough,
                                  spec.seed)
            out.append(Constraint(f"settling {st['output']} to +-{st['band']:g} {st['over']}",
                                  got.value, st["time"], "<=", _log_excess(got.value, st["time"]),
                                  basis=got.basis, where=got.point, search=got.search_record()))
        return out

    def _nominal_excess(self, law: OutputFeedback, beta: float) -> float:
        """How far right of ``-beta`` the nominal loop's rightmost zero lies (0 when left).

        From the characteristic function alone (:func:`~quietloop.analysis._characteristic._zero_count.
        reference_abscissa`, a few ms; the loop's rightmost roots take 0.1-1 s at r = 8).
        """
        from ..analysis import characteristic_family, reference_abscissa

        fam = characteristic_family(self.scenario.box, law, "nominal")
        a = reference_abscissa(fam, -beta) if fam.affine else math.nan
        if not math.isfinite(a):  # no zero found right of -beta: grade it as far off
            return 1.0
        return max(0.0, a + beta)

    # ----------------------------------------------------------------- whole
    def evaluate(self, law: OutputFeedback, rigorous: bool = False) -> Evaluation:
        """Objective, constraints and merit of one design.

        Parameters
        ----------
        law : OutputFeedback
        rigorous : bool, optional
            Certify the decay constraint rigorously (for a reported design).

        Returns
        -------
        Evaluation
        """
        self.evaluations += 1
        try:
            loop = closed_loop(self.scenario.plant, law)
            cons = [self.decay_constraint(law, rigorous)]
            basis, searched = "estimate", None
            if rigorous and self.spec.objective_type in ("peak", "settling"):
                # a reported design: the thorough search over the box (Sobol points, local search)
                figures = self._time_objective(law, True)
                gains, band = {o: got.value for o, got in figures.items()}, None
                basis = next(iter(figures.values())).basis
                searched = {o: got.search_record() for o, got in figures.items()} if \
                    basis == "search" else None
            else:
                gains, band = self._objective(law, loop)
                if self.spec.objective_type in ("peak", "settling"):
                    basis = "simulation" if self.spec.objective_over == "nominal" else "search"
            upper: dict[str, float] = {}
            if rigorous and self.spec.objective_type == "band_peak":
                for o in gains:
                    proof = self._proved_gain(law, o, "w", self.spec.band, self.spec.objective_over)
                    if proof is not None:
                        upper[o] = float(proof.upper) if proof.certified else math.inf
            if self.spec.disturbance is not None:
                d = self.spec.disturbance
                g = self._disturbance(law, loop)
                proof = (self._proved_gain(law, "z0", "f", tuple(d["band"]), d["over"])
                         if rigorous else None)
                cons.append(self._gain_line(f"|f->z0| {d['over']}", g, d["max"], proof))
            if self.limits:
                wc = band if band is not None else worst_case_band(
                    loop, self.spec.band, "w", list(self.limits), notches=False)
                for o, lim in self.limits.items():
                    g = float(wc.gain_worst[o])
                    proof = (self._proved_gain(law, o, "w", self.spec.band, "nominal")
                             if rigorous else None)
                    cons.append(self._gain_line(f"band |w->{o}|", g, lim, proof))
            cons += self.time_domain(law, thorough=rigorous)
        except (QuietloopError, np.linalg.LinAlgError, ValueError, ZeroDivisionError) as exc:
            return Evaluation(math.inf, {}, (), math.inf, error=f"{type(exc).__name__}: {exc}")
        obj = max(self.spec.objective_outputs[o] * g for o, g in gains.items())
        merit = math.log(max(obj, 1e-300)) + RHO * sum(c.violation for c in cons)
        if not math.isfinite(merit):
            merit = math.inf
        return Evaluation(obj, gains, tuple(cons), merit, objective_upper=upper,
                          objective_basis=basis, objective_search=searched)
