"""Results of :func:`quietloop.tuning._tune`: every local run and the certified outcome."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from .._control import OutputFeedback
from .._scenario import Scenario
from ._objective import Evaluation
from ._spec import DesignSpec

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
    """

    r: int | None
    start: int
    law: OutputFeedback
    evaluation: Evaluation
    history: tuple[float, ...]
    message: str
    polished: bool = False


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`~quietloop.tuning._tune`.

    Attributes
    ----------
    status : str
        ``"met"`` (every constraint holds in the final check: the provable lines -- the decay
        margin, the gain bounds -- proved, the time-domain lines by their search, each line's
        ``basis`` says which) or ``"infeasible"`` (the best design found violates ``violated``).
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
        Wall time and CPU time (this process and its workers).
    workers : int
        Worker processes used.
    table : dict
        ``{"start": ..., "tuned": ...}`` from :func:`~quietloop.tuning._table.design_report`:
        rigorous margin and decay rate at beta = 0, band-worst gains, disturbance gain.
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

    @property
    def violated(self) -> list[str]:
        """Names of the constraints the tuned design does not meet (empty when met)."""
        out = [c.name for c in self.evaluation.constraints if not c.met]
        if self.evaluation.error:
            out.append(f"evaluation failed: {self.evaluation.error}")
        return out

    @property
    def binding(self) -> list[dict[str, Any]]:
        """The constraints that bound the tuned design, tightest first.

        Returns
        -------
        list of dict
            ``{"name", "value", "limit", "sense", "ratio", "met", "basis", "where"}`` for every
            constraint, sorted by how close it is to (or how far past) its limit: ``ratio`` is
            ``value / limit`` for ``<=`` and ``limit / value`` for ``>=`` (above 1: violated by
            that factor).
        """
        out = []
        for c in self.evaluation.constraints:
            if c.sense == "<=":
                ratio = c.value / c.limit if c.limit else math.inf
            else:
                ratio = c.limit / c.value if c.value > 0 else math.inf
            out.append({"name": c.name, "value": c.value, "limit": c.limit, "sense": c.sense,
                        "ratio": ratio, "met": c.met, "basis": c.basis, "where": c.where})
        return sorted(out, key=lambda d: -d["ratio"] if math.isfinite(d["ratio"]) else -math.inf)

    @property
    def evaluations(self) -> int:
        """Merit evaluations over all runs."""
        return sum(len(r.history) for r in self.runs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (laws, evaluations, histories, timing)."""
        return {
            "status": self.status, "violated": self.violated, "binding": self.binding,
            "spec": self.spec.to_dict(),
            "start": {"law": law_dict(self.start.law), **self.start_evaluation.to_dict()},
            "tuned": {"law": law_dict(self.tuned.law), **self.evaluation.to_dict()},
            "limits": self.limits, "seconds": self.seconds, "cpu_seconds": self.cpu_seconds,
            "workers": self.workers, "evaluations": self.evaluations, "best_run": self.best_run,
            "table": self.table,
            "runs": [{"r": r.r, "start": r.start, "law": law_dict(r.law), "merit": r.evaluation.merit,
                      "objective": r.evaluation.objective, "feasible_float": r.evaluation.feasible,
                      "message": r.message, "polished": r.polished, "history": list(r.history)}
                     for r in self.runs],
        }

    def format(self) -> str:
        """A text table of the start design against the tuned one."""
        s, t = self.start_evaluation, self.evaluation
        kinds = {}
        for c in t.constraints:
            kinds.setdefault(c.basis, []).append(c.name)
        how = "; ".join(f"{basis}: {', '.join(names)}" for basis, names in sorted(kinds.items()))
        lines = [f"tune {self.start.name}: {self.status.upper()}"
                 + ("" if self.status == "met" else f" (violated: {', '.join(self.violated)})"),
                 f"  what each line rests on -- {how}",
                 f"{'':28s}{'start':>14s}{'tuned':>14s}{'limit':>12s}"]
        for o in self.spec.objective_outputs:
            note = ""
            if o in t.objective_upper:
                up = t.objective_upper[o]
                note = f"  (proved <= {up:.5g})" if math.isfinite(up) else "  (not proved)"
            lines.append(f"{'objective ' + o:28s}{s.gains.get(o, float('nan')):14.5g}"
                         f"{t.gains.get(o, float('nan')):14.5g}{'':>12s}{note}")
        for cs, ct in zip(s.constraints, t.constraints, strict=False):
            mark = ("ok" if ct.met else "VIOLATED") + f" ({ct.basis})"
            lines.append(f"{ct.name:28s}{cs.value:14.5g}{ct.value:14.5g}{ct.sense:>4s}{ct.limit:8.4g}"
                         f"  {mark}")
            if ct.where:
                where = ", ".join(f"{k} = {v:.6g}" for k, v in ct.where.items())
                lines.append(f"{'':28s}worst point found: {where}")
        if self.binding:
            top = self.binding[0]
            ratio = top["ratio"]
            how = (f"violated by {100 * (ratio - 1):.3g} %" if ratio > 1 else
                   f"{100 * (1 - ratio):.3g} % from its limit")
            lines.append(f"binding constraint: {top['name']} = {top['value']:.5g} "
                         f"{top['sense']} {top['limit']:.5g} ({how}; {top['basis']})")
        if self.table:
            a, b = self.table["start"], self.table["tuned"]
            lines.append("certificate over the box (rigorous, beta = 0):")
            lines.append(f"{'  verdict':28s}{a['verdict'][:13]:>14s}{b['verdict'][:13]:>14s}")
            rows = (("margin", "  margin m* (lower)"), ("decay_rate", "  decay rate beta* (lower)"))
            for key, label in rows:
                va, vb = a.get(key), b.get(key)
                lines.append(f"{label:28s}{(va[0] if va else float('nan')):14.5g}"
                             f"{(vb[0] if vb else float('nan')):14.5g}")
            for which, row in (("start", a), ("tuned", b)):
                if row.get("decay_rate_certified") is False:
                    lines.append(f"  ({which}: the decay rate's lower end is a float estimate, "
                                 "not proved)")
            lo, hi = self.spec.band
            lines.append(f"band-worst gains over {lo:g}-{hi:g} rad/s (nominal):")
            for o in a["band_worst"]:
                lines.append(f"{'  |w->' + o + '|':28s}{a['band_worst'][o]:14.5g}{b['band_worst'][o]:14.5g}")
        law = self.tuned.law
        lines.append(f"tuned law: {law_dict(law)}")
        lines.append(f"{len(self.runs)} runs, {self.evaluations} evaluations, {self.seconds:.1f} s "
                     f"wall, {self.cpu_seconds:.1f} s CPU on {self.workers} worker(s)")
        return "\n".join(lines)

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
