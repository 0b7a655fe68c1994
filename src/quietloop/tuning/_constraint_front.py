"""The price of a constraint: re-tune at several levels of it and plot the objective reached.

Each point of the front is a full :func:`~quietloop.tuning._tune` at one level of the
disturbance bound ``g`` (or of ``beta_min``), so every point is a certified design or is
marked infeasible; none is interpolated.  The levels are tuned tightest first, each
warm-started from the last certified design (which is feasible for every looser level), so
a looser level never reports a worse design.  The factor bounds of ``d`` and of the
observer gains are relative to the start, so they move with the warm start.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._scenario import Scenario
from . import _tune
from ._result import TuneResult
from ._spec import DesignSpec

__all__ = ["ConstraintFront", "constraint_front"]

_KINDS = ("disturbance", "decay_rate")


@dataclass(frozen=True)
class ConstraintFront:
    """Objective reached against the level of one constraint.

    Attributes
    ----------
    constraint : str
        ``"disturbance"`` (the bound ``g`` on ``|f -> z0|``) or ``"decay_rate"`` (``beta_min``).
    levels : tuple of float
        The constraint levels, in the order given.
    objectives : tuple of float
        Objective of the tuned design at each level.
    met : tuple of bool
        Whether each tuned design was certified to meet the spec.
    results : tuple of TuneResult
        The full results (each one's ``status``: ``"met"``, ``"infeasible"`` or
        ``"undecided"``, see :attr:`statuses`).
    """

    constraint: str
    levels: tuple[float, ...]
    objectives: tuple[float, ...]
    met: tuple[bool, ...]
    results: tuple[TuneResult, ...]

    @property
    def statuses(self) -> tuple[str, ...]:
        """The status of each level's result: ``"met"``, ``"infeasible"`` or ``"undecided"``."""
        return tuple(r.status for r in self.results)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (levels, objectives, status, tuned laws), strict JSON (no inf: null)."""
        from .._lib import strict_json
        from ._result import law_dict

        return strict_json({"constraint": self.constraint, "levels": list(self.levels),
                            "objectives": list(self.objectives), "met": list(self.met),
                            "status": list(self.statuses),
                            "laws": [law_dict(r.tuned.law) for r in self.results],
                            "seconds": [r.seconds for r in self.results]})

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """Objective (log scale) against the constraint level; infeasible points hollow.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).
        label : str, optional
            Legend entry of the front.

        Returns
        -------
        matplotlib Axes
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6, 4))
        x, y, ok = np.array(self.levels), np.array(self.objectives), np.array(self.met)
        order = np.argsort(x)
        line = ax.semilogy(x[order][ok[order]], y[order][ok[order]], "o-", label=label)[0]
        if (~ok).any():
            ax.semilogy(x[~ok], y[~ok], "o", mfc="none", color=line.get_color(),
                        label="infeasible or undecided")
        ax.set_xlabel("disturbance bound g on |f→z(jω)| (z per unit f)" if self.constraint ==
                      "disturbance" else "required decay rate β_min (1/s)")
        ax.set_ylabel("band-worst noise gain of the tuned design")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[1]:
            ax.legend()
        return ax


def constraint_front(scenario: Scenario, spec: DesignSpec, levels: Any,
                     constraint: str = "disturbance", **tune_kwargs: Any) -> ConstraintFront:
    """Tune at each level of one constraint (the price of the constraint in the objective).

    The front of two objectives is :func:`~quietloop.tuning._front.pareto_front`.

    Parameters
    ----------
    scenario : Scenario
        Start design, plant and box.
    spec : DesignSpec
        The problem; its constraint ``constraint`` is replaced at each level.
    levels : sequence of float
        The levels of the constraint (``g > 0`` for the disturbance bound, any ``beta_min``
        for the decay rate).
    constraint : str, optional
        ``"disturbance"`` (needs a disturbance constraint in ``spec``) or ``"decay_rate"``.
    **tune_kwargs
        Passed to :func:`~quietloop.tuning._tune` (``seed``, ``workers``, ``certifier``, ...).

    Returns
    -------
    ConstraintFront

    Raises
    ------
    ParameterError
        For an unknown constraint, an empty list of levels, or a disturbance sweep on a spec
        without a disturbance constraint.
    """
    if constraint not in _KINDS:
        raise ParameterError(invalid("constraint", constraint, "is not known", f"use one of {list(_KINDS)}"))
    levels = [float(v) for v in np.atleast_1d(np.asarray(levels, dtype=float))]
    if not levels:
        raise ParameterError(invalid("levels", levels, "is empty", "give at least one level"))
    if constraint == "disturbance" and spec.disturbance is None:
        raise ParameterError(invalid("constraint", constraint, "is not in the spec",
                                     "add [design.constraints.disturbance] or sweep decay_rate"))
    # tightest first, each level warm-started from the previous tuned design: that design is
    # feasible for the looser level, so the front is monotone by construction
    order = sorted(range(len(levels)), key=lambda i: levels[i], reverse=constraint == "decay_rate")
    results: list[TuneResult] = [None] * len(levels)  # type: ignore[list-item]
    start = scenario
    for i in order:
        lev = levels[i]
        if constraint == "disturbance":
            if not lev > 0:
                raise ParameterError(invalid("levels", lev, "must be > 0 for a disturbance bound",
                                             "give positive gains"))
            s = replace(spec, disturbance={**spec.disturbance, "max": lev})
        else:
            s = replace(spec, decay_rate=lev)
        results[i] = _tune.tune(start, s, **tune_kwargs)
        if results[i].status == "met":
            start = scenario.with_(law=results[i].tuned.law)
    return ConstraintFront(constraint, tuple(levels), tuple(r.evaluation.objective for r in results),
                       tuple(r.status == "met" for r in results), tuple(results))
