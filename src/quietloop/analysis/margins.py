"""How small is "small"? Largest h and mu for which the worst case over Xi stays stable.

Theorem 3 says stabilising alpha, h, mu exist, not how large h or mu may be.
Here the worst-case spectral abscissa over a set of box points (the vertices
plus the worst points a full :func:`~quietloop.analysis.robust.robust_stability`
search found) is followed as h (or mu) grows from its design value, on a
geometric grid until it crosses zero, then bisected to a relative 1e-3.  The
curve is returned too, so a second crossing would be visible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control import OutputFeedback
from ..errors import ParameterError, invalid
from ..estimators import DelayedDifferences
from ..uncertainty import ParameterBox
from .robust import STABILITY_TOL, loop_abscissa, robust_stability, with_design

__all__ = ["SearchMarginResult", "abscissa_curve", "design_margin", "has_parameter"]


@dataclass(frozen=True)
class SearchMarginResult:
    """Largest value of a design parameter with a stable worst case.

    Attributes
    ----------
    parameter : str
        ``"h"`` or ``"mu"``.
    design_value : float
        The value in the design.
    value : float or None
        Largest stable value found (the lower end of the final bracket);
        None when no stable value was found down to ``design / limit_factor``.
    bracket : tuple of float
        (stable, unstable) values after bisection; the upper end is ``inf``
        when no instability was found up to ``limit``.
    limit : float
        Largest value tried.
    curve : list of (float, float)
        (parameter value, worst abscissa over the point set) for every value tried.
    confirmed : str
        Verdict of a fresh full search at ``value`` (vertices + samples + local search).
    """

    parameter: str
    design_value: float
    value: float | None
    bracket: tuple[float, float]
    limit: float
    curve: list[tuple[float, float]] = field(default_factory=list)
    confirmed: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"parameter": self.parameter, "design_value": self.design_value, "value": self.value,
                "bracket": list(self.bracket), "limit": self.limit,
                "curve": [list(c) for c in self.curve], "confirmed": self.confirmed}

    def plot(self, ax: Any = None) -> Any:
        """Worst abscissa against the parameter, with the margin marked."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4))
        c = np.array(sorted(self.curve))
        ax.semilogx(c[:, 0], c[:, 1], "o-", ms=3)
        ax.axhline(0, color="k", lw=0.8)
        ax.axvline(self.design_value, color="C2", ls="--", label=f"design {self.design_value:g}")
        if self.value is not None:
            ax.axvline(self.value, color="C3", ls=":", label=f"margin {self.value:.4g}")
        ax.set_xlabel(f"{self.parameter} [s]")
        ax.set_ylabel("worst spectral abscissa [1/s]")
        ax.legend(loc="best")
        ax.grid(True, alpha=0.3)
        return ax


def has_parameter(law: OutputFeedback, parameter: str) -> bool:
    """True when ``law`` has a difference step (``"h"``) or a filter scale (``"mu"``)."""
    if parameter == "h":
        return isinstance(law.estimator, DelayedDifferences)
    return law.filter is not None


def _worst(box: ParameterBox, law: OutputFeedback, points: np.ndarray) -> float:
    return max(loop_abscissa(box, law, p) for p in points)


def _bracket(worst: Any, design: float, limit: float, floor: float, growth: float,
             rtol: float) -> tuple[float, float] | None:
    """(stable, unstable) values around the crossing, scanning from the design value."""
    if worst(design) <= STABILITY_TOL:
        stable, unstable, v = design, np.inf, design
        while v < limit:
            v = min(v * growth, limit)
            if worst(v) > STABILITY_TOL:
                unstable = v
                break
            stable = v
    else:
        stable, unstable, v = None, design, design
        while v > floor:
            v = max(v / growth, floor)
            if worst(v) <= STABILITY_TOL:
                stable = v
                break
            unstable = v
        if stable is None:
            return None
    if np.isfinite(unstable):
        while (unstable - stable) > rtol * stable:
            mid = 0.5 * (stable + unstable)
            if worst(mid) > STABILITY_TOL:
                unstable = mid
            else:
                stable = mid
    return stable, unstable


def abscissa_curve(box: ParameterBox, law: OutputFeedback, parameter: str, values: Any,
                   points: np.ndarray | None = None) -> list[tuple[float, float]]:
    """Worst abscissa over ``points`` (default: the vertices) for each value of h or mu."""
    pts = box.vertices() if points is None else points
    return [(float(v), _worst(box, with_design(law, **{parameter: float(v)}), pts)) for v in values]


def design_margin(
    box: ParameterBox,
    law: OutputFeedback,
    parameter: str,
    *,
    points: np.ndarray | None = None,
    growth: float = 1.25,
    limit_factor: float = 50.0,
    rtol: float = 1e-2,
    confirm_samples: int = 16,
    max_rounds: int = 4,
) -> SearchMarginResult:
    """Largest ``h`` (difference step) or ``mu`` (filter scale) keeping the worst case stable.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    parameter : {"h", "mu"}
    points : ndarray, optional
        Box points to check at each value (default: the vertices); pass the
        worst points of a robust search to follow them too.
    growth : float
        Ratio of the geometric scan.
    limit_factor : float
        Scan up to ``limit_factor`` times the design value.
    rtol : float
        Relative width of the final bracket.
    confirm_samples : int
        Samples of the confirming full search at the margin.  When it finds
        an unstable point, that point joins the followed set and the margin is
        searched again (at most ``max_rounds`` times), so the value returned
        has passed a full search.
    max_rounds : int
        Rounds of that refinement.

    Returns
    -------
    SearchMarginResult

    Raises
    ------
    ParameterError
        When the design has no such parameter (no delayed differences for
        ``h`` -- an observer design has no delay to vary -- or no filter for ``mu``).
    """
    if parameter not in ("h", "mu"):
        raise ParameterError(invalid("parameter", parameter, "is not a design parameter",
                                     "use 'h' or 'mu'"))
    if not has_parameter(law, parameter):
        what = "delayed differences (no difference step h)" if parameter == "h" else "no filter (no mu)"
        raise ParameterError(invalid(
            "parameter", parameter, f"does not exist in this design: its estimator is "
            f"{type(law.estimator).__name__} with {what}",
            "ask for the h margin of a DelayedDifferences design, the mu margin of a filtered one"))
    design = law.estimator.h if parameter == "h" else law.filter.mu
    pts = box.vertices() if points is None else np.asarray(points)
    curve: list[tuple[float, float]] = []

    def worst(v: float) -> float:
        a = _worst(box, with_design(law, **{parameter: v}), pts)
        curve.append((v, a))
        return a

    limit = design * limit_factor
    floor = design / limit_factor
    for _ in range(max_rounds):
        found = _bracket(worst, design, limit, floor, growth, rtol)
        if found is None:
            return SearchMarginResult(parameter, design, None, (0.0, design), limit, sorted(curve),
                                      f"unstable for every value down to {floor:.3g}")
        stable, unstable = found
        check = robust_stability(box, with_design(law, **{parameter: stable}),
                                 samples=confirm_samples, search_starts=1, search_budget=20)
        if not check.unstable:
            break
        # the followed points missed the worst case at this value: add the witness, start again
        witness = np.array([check.worst_params[n] for n in box.names])
        pts = np.vstack([pts, witness])
    else:
        return SearchMarginResult(parameter, design, None, (0.0, stable), limit, sorted(curve),
                                  f"not settled after {max_rounds} rounds: {check.message}")
    return SearchMarginResult(parameter, design, stable, (stable, unstable), limit, sorted(curve),
                              check.message)


#: the former name of :class:`SearchMarginResult`, kept so that existing code runs
Margin = SearchMarginResult
