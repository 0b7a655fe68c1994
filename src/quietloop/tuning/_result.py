"""Results of :func:`quietloop.tuning._tune`: every local run and the certified outcome."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from .._lib import strict_json
from .._model import OutputFeedback
from .._scenario import Scenario
from ._objective import Evaluation
from ._spec import DesignSpec
from ._verdict import UNDECIDED, VIOLATED, bracket_text, decay_bracket_text

__all__ = ["StartRun", "TuneResult"]


def law_dict(law: OutputFeedback) -> dict[str, Any]:
    """JSON-able parameters of a law."""
    return {"alpha": law.alpha, "D": list(law.d)[::-1], "estimator": law.estimator.describe(),
            "filter": None if law.filter is None else {"r": law.filter.r, "mu": law.filter.mu,
                                                       "sigma": list(law.filter.sigma)}}


@dataclass(frozen=True)
class StartRun:
    """One local run.

    Attributes
    ----------
    r : int or None
        Filter order of the run (None: no filter or r not free).
    start : int
        Index of the start (0: the start design, others seeded random points).
    law : OutputFeedback
        Best design of the run.
    evaluation : Evaluation
        Its float evaluation (the optimizer's view).
    history : tuple of float
        Best merit after each evaluation.
    message : str
        Why the run stopped.
    polished : bool
        True for a continuation of an earlier run (the polish phase).
    from_global : bool
        True for a run started at a point of the global phase.
    """

    r: int | None
    start: int
    law: OutputFeedback
    evaluation: Evaluation
    history: tuple[float, ...]
    message: str
    polished: bool = False
    from_global: bool = False


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`~quietloop.tuning._tune`.

    Attributes
    ----------
    status : str
        ``"met"`` (every constraint holds in the final check: the provable lines -- the decay
        margin, the gain bounds -- proved, the time-domain lines by their search, each line's
        ``basis`` says which), ``"infeasible"`` (a line of the design reported is violated:
        ``violated``, a certificate line only on its witness) or ``"undecided"`` (no candidate
        met the spec and none had a line shown violated: the certificate was inconclusive on
        ``undecided``, and the design returned is the best candidate, not an answer).
    spec : DesignSpec
    start, tuned : Scenario
        The start scenario and the same scenario with the tuned law.
    start_evaluation, evaluation : Evaluation
        Rigorous evaluations of the start and the tuned design.
    runs : tuple of StartRun
        Every local run, in job order.
    best_run : int
        Index in ``runs`` of the tuned design.
    limits : dict of str to float
        Band-gain limits used (``"start"`` resolved).
    seconds, cpu_seconds : float
        Wall time and CPU time (this process and its worker processes that have ended: not
        those of an executor, which outlive the tune or run on other machines).
    workers : int
        Worker processes used (with an executor: the jobs it ran at once, its ``workers``,
        where it says; else 1).
    table : dict
        ``{"start": ..., "tuned": ...}`` from :func:`~quietloop.tuning._table.design_report`:
        rigorous margin and decay rate at beta = 0, band-worst gains, disturbance gain.
    candidates : tuple of dict
        The rigorous re-checks, in the order made: ``{"run", "status", "objective", "error",
        "violated", "undecided"}`` (``undecided``: ``{"name", "reason"}`` per line).
    optima : int
        Distinct local optima the runs ended at
        (:func:`~quietloop.tuning._global.distinct_optima`).
    global_evaluations : int
        Merit evaluations of the global phase (0 without it).
    executor : str
        Where the runs went: ``"this process"``, ``"local (N processes)"``, or the executor's
        description (e.g. ``"dask tcp://10.0.0.5:8786"``).
    """

    status: str
    spec: DesignSpec
    start: Scenario
    tuned: Scenario
    start_evaluation: Evaluation
    evaluation: Evaluation
    runs: tuple[StartRun, ...]
    best_run: int
    limits: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    workers: int = 1
    table: dict[str, Any] = field(default_factory=dict)
    candidates: tuple[dict[str, Any], ...] = ()
    optima: int = 0
    global_evaluations: int = 0
    executor: str = "this process"

    @property
    def violated(self) -> list[str]:
        """Names of the constraints the tuned design is shown to violate (a proof or a witness)."""
        return [c.name for c in self.evaluation.constraints if c.outcome == VIOLATED]

    @property
    def undecided(self) -> list[str]:
        """Names of the constraints whose test was inconclusive (and a failed evaluation)."""
        out = [c.name for c in self.evaluation.constraints if c.outcome == UNDECIDED]
        if self.evaluation.error:
            out.append(f"evaluation failed: {self.evaluation.error}")
        return out

    @property
    def binding(self) -> list[dict[str, Any]]:
        """The constraints that bound the tuned design, tightest first.

        Returns
        -------
        list of dict
            ``{"name", "value", "limit", "sense", "ratio", "met", "outcome", "reason", "basis",
            "where"}`` for every constraint: first the violated lines without a finite ratio,
            then the decided ones by how close they are to (or how far past) their limit,
            then the undecided ones.  ``ratio`` is ``value / limit`` for ``<=`` and
            ``limit / value`` for ``>=`` (above 1: violated by that factor); None for an
            undecided line (its value bounds nothing) and where it is not a finite number.
        """
        out = [{"name": c.name, "value": c.value, "limit": c.limit, "sense": c.sense,
                "ratio": _ratio(c), "met": c.met, "outcome": c.outcome, "reason": c.reason,
                "basis": c.basis, "where": c.where} for c in self.evaluation.constraints]

        def key(d: dict[str, Any]) -> tuple[int, float]:
            if d["outcome"] == UNDECIDED:
                return 2, 0.0
            if d["ratio"] is None:
                return (0, 0.0) if d["outcome"] == VIOLATED else (1, math.inf)
            return 1, -d["ratio"]

        return sorted(out, key=key)

    @property
    def evaluations(self) -> int:
        """Merit evaluations over all runs and the global phase."""
        return sum(len(r.history) for r in self.runs) + self.global_evaluations

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (laws, evaluations, histories, timing), strict JSON.

        No NaN or Infinity: a value that is not a finite number is ``null`` (an ``inf`` merit or
        objective: the design could not be evaluated; an ``inf`` proved bound: no proof; an
        ``inf`` upper end of a margin or decay rate: no witness), and each line's ``reason``
        says what is known.
        """
        return strict_json({
            "status": self.status, "violated": self.violated, "undecided": self.undecided,
            "candidates": list(self.candidates), "binding": self.binding,
            "spec": self.spec.to_dict(),
            "start": {"law": law_dict(self.start.law), **self.start_evaluation.to_dict()},
            "tuned": {"law": law_dict(self.tuned.law), **self.evaluation.to_dict()},
            "limits": self.limits, "seconds": self.seconds, "cpu_seconds": self.cpu_seconds,
            "workers": self.workers, "executor": self.executor, "evaluations": self.evaluations,
            "best_run": self.best_run, "optima": self.optima, "global_evaluations": self.global_evaluations,
            "table": self.table,
            "runs": [{"r": r.r, "start": r.start, "law": law_dict(r.law), "merit": r.evaluation.merit,
                      "objective": r.evaluation.objective, "feasible_float": r.evaluation.feasible,
                      "message": r.message, "polished": r.polished, "from_global": r.from_global,
                      "history": list(r.history)}
                     for r in self.runs],
        })

    def format(self) -> str:
        """A text table of the start design against the tuned one.

        Each line is marked ``met (basis)``, ``VIOLATED (basis, witness)`` or ``undecided
        (reason)``; no bracket is printed with its ends crossed, and no percentage is printed
        that is not a finite number.
        """
        s, t = self.start_evaluation, self.evaluation
        lines = [self._headline(), f"  what each line rests on -- {self._bases()}",
                 f"{'':28s}{'start':>14s}{'tuned':>14s}{'limit':>12s}"]
        kind = {"peak": "peak |{}|", "settling": "settling {}"}.get(self.spec.objective_type, "{}")
        for o in self.spec.objective_outputs:
            note = ""
            if o in t.objective_upper:
                up = t.objective_upper[o]
                note = f"  (proved <= {up:.5g})" if math.isfinite(up) else "  (not proved)"
            elif t.objective_basis != "estimate":
                note = f"  ({t.objective_basis} {self.spec.objective_over})"
            lines.append(f"{'objective ' + kind.format(o):28s}{s.gains.get(o, float('nan')):14.5g}"
                         f"{t.gains.get(o, float('nan')):14.5g}{'':>12s}{note}")
            found = (t.objective_search or {}).get(o) or {}
            if found.get("worst_point"):
                where = ", ".join(f"{k} = {v:.6g}" for k, v in found["worst_point"].items())
                lines.append(f"{'':28s}worst point found (search, {found['samples']} Sobol "
                             f"points, {found['runs']} runs): {where}")
        for cs, ct in zip(s.constraints, t.constraints, strict=False):
            lines.append(f"{ct.name:28s}{cs.value:14.5g}{ct.value:14.5g}{ct.sense:>4s}{ct.limit:8.4g}"
                         f"  {_mark(ct)}")
            if ct.where:
                where = ", ".join(f"{k} = {v:.6g}" for k, v in ct.where.items())
                how = (f" (search, {ct.search['samples']} Sobol points, {ct.search['runs']} runs)"
                       if ct.search else " (search)")
                lines.append(f"{'':28s}worst point found{how}: {where}")
        lines += self._binding_lines()
        if self.table:
            lines += self._table_lines()
        if len(self.candidates) > 1 or (self.candidates and self.status != "met"):
            lines.append("rigorous re-checks, best float first: " + "; ".join(
                f"run {c['run']} {c['status']}" for c in self.candidates))
        law = self.tuned.law
        lines.append(f"tuned law: {law_dict(law)}")
        lines.append(f"{len(self.runs)} runs, {self.evaluations} evaluations, {self.seconds:.1f} s "
                     f"wall, {self.cpu_seconds:.1f} s CPU on {self.workers} worker(s) "
                     f"({self.executor})")
        lines.append(f"{len(self.runs)} local runs ended at {self.optima} distinct optima"
                     + (f" ({sum(r.from_global for r in self.runs)} started by the global phase)"
                        if self.spec.global_method is not None else " (no global phase)"))
        return "\n".join(lines)

    def _headline(self) -> str:
        """``tune NAME: STATUS`` with the lines that decide it."""
        head = f"tune {self.start.name}: {self.status.upper()}"
        if self.status == "infeasible":
            also = f"; undecided: {', '.join(self.undecided)}" if self.undecided else ""
            return head + f" (violated: {', '.join(self.violated)}{also})"
        if self.status == "undecided":
            return (head + f" (undecided: {', '.join(self.undecided)}; no line was proved violated, "
                    "and the design below is the best candidate, not a certified answer)")
        return head

    def _bases(self) -> str:
        """What each line rests on, by basis (the undecided lines on their own)."""
        kinds: dict[str, list[str]] = {}
        for c in self.evaluation.constraints:
            kinds.setdefault(UNDECIDED if c.undecided else c.basis, []).append(c.name)
        return "; ".join(f"{basis}: {', '.join(names)}" for basis, names in sorted(kinds.items()))

    def _binding_lines(self) -> list[str]:
        """The tightest decided line and how far it is from its limit; each undecided line."""
        out = []
        decided = [b for b in self.binding if b["outcome"] != UNDECIDED]
        if decided:
            top = decided[0]
            out.append(f"binding constraint: {top['name']} = {top['value']:.5g} "
                       f"{top['sense']} {top['limit']:.5g} ({_how(top)}; {top['basis']})")
        for b in self.binding:
            if b["outcome"] == UNDECIDED:
                out.append(f"undecided: {b['name']} ({b['reason'] or 'the test was inconclusive'})")
        return out

    def _table_lines(self) -> list[str]:
        """The certificate at beta = 0 and the band-worst gains of the start and the tuned design."""
        a, b = self.table["start"], self.table["tuned"]
        lines = ["certificate over the box (rigorous, beta = 0):",
                 f"{'  verdict':28s}{a['verdict'][:13]:>14s}{b['verdict'][:13]:>14s}",
                 f"{'  margin m* (proved lower)':28s}{_lower(a, 'margin', True):>14s}"
                 f"{_lower(b, 'margin', True):>14s}",
                 f"{'  decay rate beta* (lower)':28s}"
                 f"{_lower(a, 'decay_rate', a.get('decay_rate_certified') is not False):>14s}"
                 f"{_lower(b, 'decay_rate', b.get('decay_rate_certified') is not False):>14s}"]
        for which, row in (("start", a), ("tuned", b)):
            margin = row.get("margin")
            text = "m* not computed" if not margin else bracket_text("m*", margin[0], margin[1])
            lines.append(f"  {which}: {text}; {decay_bracket_text(row)}")
            if row.get("reason"):
                lines.append(f"  ({which}: {row['verdict']}: {row['reason']})")
        lo, hi = self.spec.band
        lines.append(f"band-worst gains over {lo:g}-{hi:g} rad/s (nominal):")
        for o in a["band_worst"]:
            lines.append(f"{'  |w->' + o + '|':28s}{a['band_worst'][o]:14.5g}{b['band_worst'][o]:14.5g}")
        return lines

    def plot(self, ax: Any = None) -> Any:
        """Convergence: best merit against evaluations, one line per run (the chosen one bold).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).

        Returns
        -------
        matplotlib Axes
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(7, 4))
        finite = [v for run in self.runs for v in run.history if math.isfinite(v)]
        for i, run in enumerate(self.runs):
            bold = i == self.best_run
            what = f"r={run.r}, start {run.start}" + (", polished" if run.polished else "")
            ax.plot(range(1, len(run.history) + 1), run.history, lw=2.0 if bold else 0.8,
                    ls="--" if run.polished else "-", alpha=1.0 if bold else 0.5,
                    label=f"chosen: {what}" if bold else None)
        if finite:  # the penalties of unstable starts reach 100+: show the region that matters
            lo = min(finite)
            ax.set_ylim(lo - 0.5, min(max(finite), lo + 15.0) + 0.5)
        ax.set_xlabel("merit evaluations (dashed: polish runs)")
        ax.set_ylabel("best merit  log(objective) + penalty")
        ax.set_title(f"tune {self.start.name}: {self.status}")
        ax.grid(True, alpha=0.3)
        ax.legend()
        return ax


def _ratio(c: Any) -> float | None:
    """``value / limit`` (``<=``) or ``limit / value`` (``>=``); None when undecided or not finite."""
    if c.outcome == UNDECIDED:
        return None
    if c.sense == "<=":
        r = c.value / c.limit if c.limit > 0 else math.nan
    else:
        r = c.limit / c.value if c.value > 0 else math.nan
    return r if math.isfinite(r) else None


def _how(entry: dict[str, Any]) -> str:
    """How far a decided line is from its limit, in words (never a non-finite percentage)."""
    ratio = entry["ratio"]
    if ratio is None:
        what = "violated" if entry["outcome"] == VIOLATED else "met"
        return f"{what}: {entry['reason']}" if entry["reason"] else what
    if ratio > 1:
        return f"violated by {100 * (ratio - 1):.3g} %"
    return f"{100 * (1 - ratio):.3g} % from its limit"


def _mark(c: Any) -> str:
    """``met (proved)``, ``VIOLATED (proved, witness ...)`` or ``undecided (reason)``."""
    if c.outcome == UNDECIDED:
        return f"undecided ({c.reason or 'the test was inconclusive'})"
    if c.outcome == VIOLATED:
        return f"VIOLATED ({c.basis}{', ' + c.reason if c.reason else ''})"
    return f"met ({c.basis})"


def _lower(row: dict[str, Any], key: str, proved: bool) -> str:
    """The lower end of a certificate bracket for one table cell ("not proved" for an estimate)."""
    pair = row.get(key)
    if not pair:
        return "-"
    if not proved:
        return "not proved"
    return f"{float(pair[0]):.5g}"
