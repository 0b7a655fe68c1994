"""Robust stability of the real loop (filter, delays, observer) over the whole box Xi.

The paper's Theorem 3 only says that suitable alpha, h, mu *exist*.  Here the
spectral abscissa of the closed loop (rightmost characteristic root, delays
exact) is evaluated

1. at every vertex of the box,
2. at seeded uniform samples,
3. then by a local worst-case search (bounded Nelder-Mead on the abscissa)
   started from the worst points found,

and the verdict claims no more than that: either *unstable at q = ...* with
the witness, or *no instability found in N vertices + M samples + search*.
A sampled search cannot prove stability over a continuum; for the ideal loop
the exact verdict is :func:`quietloop.analysis._certificate._polynomial.ideal_loop_robustness`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ..._errors import ParameterError, invalid
from ..._lib import progress_bar
from ..._model import OutputFeedback, ParameterBox, closed_loop
from ._stability import STABILITY_TOL, loop_stability

__all__ = ["STABILITY_TOL", "RobustSearchResult", "loop_abscissa", "robust_stability"]


def loop_abscissa(box: ParameterBox, law: OutputFeedback, point: np.ndarray) -> float:
    """Certified spectral abscissa (1/s) of the closed loop at one point of the box.

    Parameters
    ----------
    box : ParameterBox
    law : OutputFeedback
    point : ndarray
        Parameter values in ``box.names`` order.

    Returns
    -------
    float
        NaN when the root search could not certify the rightmost root: the value is
        unknown, and a caller must decide neither "stable" nor "unstable" from it (NaN
        fails every comparison; take maxima with ``np.nanmax`` and count the NaNs).

    Raises
    ------
    ParameterError
        When the plant itself is invalid there (e.g. R not Hurwitz).
    """
    loop = closed_loop(box.plant_at(np.asarray(point, dtype=float)), law)
    res = loop_stability(loop)  # the package's one verdict and its tolerance
    return float(res.abscissa) if res.certified else float("nan")


@dataclass(frozen=True)
class RobustSearchResult:
    """Outcome of :func:`robust_stability`.

    Attributes
    ----------
    verdict : str
        ``"unstable"`` (a certified abscissa above ``STABILITY_TOL``), ``"no instability
        found"``, or ``"undecided"`` when no point's abscissa could be certified.
    worst_params : dict of str to float
        Parameter point with the largest certified abscissa found (the witness when
        unstable; the first point when none was certified).
    worst_abscissa : float
        Its spectral abscissa in 1/s (NaN when none was certified).
    vertices, samples, search_evaluations : int
        How many points each stage evaluated.
    points : ndarray, shape (N, p)
        Every point evaluated, in ``names`` order.
    abscissae : ndarray, shape (N,)
        Their abscissae (NaN where the root search failed: unknown).
    names : tuple of str
        Parameter names.
    undecided : int
        Points whose abscissa could not be certified; they decide nothing.
    """

    verdict: str
    worst_params: dict[str, float]
    worst_abscissa: float
    vertices: int
    samples: int
    search_evaluations: int
    points: np.ndarray = field(repr=False)
    abscissae: np.ndarray = field(repr=False)
    names: tuple[str, ...] = ()
    undecided: int = 0

    @property
    def unstable(self) -> bool:
        """True when an unstable point was found."""
        return self.verdict == "unstable"

    @property
    def message(self) -> str:
        """The verdict in words, claiming no more than was checked."""
        where = ", ".join(f"{k} = {v:.6g}" for k, v in self.worst_params.items())
        total = self.vertices + self.samples + self.search_evaluations
        unknown = (f"; {self.undecided} of {total} points undecided (root search not certified)"
                   if self.undecided else "")
        if self.unstable:
            return f"unstable at {where} (abscissa {self.worst_abscissa:.4g} 1/s){unknown}"
        if self.verdict == "undecided":
            return (f"undecided: no abscissa of the {total} points evaluated could be certified "
                    "(root search failed)")
        return (f"no instability found in {self.vertices} vertices + {self.samples} samples + "
                f"{self.search_evaluations} search evaluations (worst certified abscissa "
                f"{self.worst_abscissa:.4g} 1/s at {where}){unknown}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (without the cloud of points)."""
        return {"verdict": self.verdict, "worst_params": self.worst_params,
                "worst_abscissa": self.worst_abscissa, "vertices": self.vertices,
                "samples": self.samples, "search_evaluations": self.search_evaluations,
                "undecided": self.undecided, "message": self.message}

    def plot(self, ax: Any = None, x: str | None = None, y: str | None = None) -> Any:
        """Scatter of the evaluated points over two parameters, coloured by abscissa.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new pyplot figure).
        x, y : str, optional
            Box parameters of the axes (default: the first two).

        Returns
        -------
        matplotlib Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 5))
        x = x or self.names[0]
        y = y or self.names[min(1, len(self.names) - 1)]
        ix, iy = self.names.index(x), self.names.index(y)
        sc = ax.scatter(self.points[:, ix], self.points[:, iy], c=self.abscissae, cmap="coolwarm",
                        s=12)
        plt.colorbar(sc, ax=ax, label="spectral abscissa [1/s]")
        wx, wy = self.worst_params[x], self.worst_params[y]
        ax.plot(wx, wy, "k*", ms=14, label="worst point")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.legend(loc="best")
        ax.set_title(self.verdict)
        return ax


def robust_stability(
    box: ParameterBox,
    law: OutputFeedback,
    *,
    samples: int = 64,
    seed: int = 0,
    search_starts: int = 3,
    search_budget: int = 40,
    progress: bool | Callable[[int], None] = False,
    evaluate: Callable[[np.ndarray], float] | None = None,
) -> RobustSearchResult:
    """Search the box for the least stable closed loop.

    Parameters
    ----------
    box : ParameterBox
        The uncertainty set; needs at least one interval of positive width.
    law : OutputFeedback
        The design (estimator, filter, alpha, d) — fixed over the box.
    samples : int, optional
        Number of seeded uniform samples (>= 0).
    seed : int, optional
        Seed of the samples.
    search_starts : int, optional
        Local searches started from the worst points found (0 = none).
    search_budget : int, optional
        Abscissa evaluations per local search.
    progress : bool, optional
        Show a progress bar on stderr.
    evaluate : callable, optional
        Replaces :func:`loop_abscissa` (point -> abscissa, NaN when unknown), e.g. for
        another design.

    Returns
    -------
    RobustSearchResult
        An unknown (NaN) abscissa decides nothing: only a certified abscissa above
        ``STABILITY_TOL`` makes the verdict "unstable".

    Raises
    ------
    ParameterError
        For a negative sample count or a box with no width.
    """
    if int(samples) != samples or samples < 0:
        raise ParameterError(invalid("samples", samples, "must be an integer >= 0", "pass e.g. 64"))
    width = box.upper - box.lower
    if box.dimension == 0 or not np.any(width > 0):
        raise ParameterError(invalid("box", dict(zip(box.names, box.lower.tolist(), strict=True)),
                                     "has no width (every interval is a point)",
                                     "check the single plant with rightmost_roots, or widen an interval"))
    f = evaluate or (lambda p: loop_abscissa(box, law, p))
    verts = box.vertices()
    pts = [verts]
    if samples:
        pts.append(box.sample(int(samples), seed))
    cloud = np.vstack(pts)
    total = len(cloud) + search_starts * search_budget
    bar = progress_bar(total, "robust stability", enabled=bool(progress))
    values = []
    for p in cloud:
        values.append(f(p))
        bar.update(1)
    values_arr = np.array(values)
    evaluated_pts, evaluated_vals = [cloud], [values_arr]
    n_search = 0
    lo, hi = box.lower, box.upper
    free = width > 0
    order = np.argsort(-values_arr)  # NaN (unknown) last: no search starts from it
    for start in cloud[order[:search_starts]]:
        seen_p, seen_v = _local_search(f, start, free, lo, hi, search_budget, bar)
        n_search += len(seen_v)
        if seen_v:
            evaluated_pts.append(np.array(seen_p))
            evaluated_vals.append(np.array(seen_v))
    bar.close()
    P = np.vstack(evaluated_pts)
    V = np.concatenate(evaluated_vals).astype(float)
    known = ~np.isnan(V)
    k = int(np.nanargmax(V)) if known.any() else 0
    worst = {n: float(v) for n, v in zip(box.names, P[k], strict=True)}
    if known.any() and V[k] > STABILITY_TOL:
        verdict = "unstable"
    else:
        verdict = "no instability found" if known.any() else "undecided"
    return RobustSearchResult(verdict, worst, float(V[k]), len(verts), int(samples), n_search, P, V,
                            tuple(box.names), undecided=int(np.sum(~known)))


def _local_search(
    f: Callable[[np.ndarray], float], start: np.ndarray, free: np.ndarray, lo: np.ndarray,
    hi: np.ndarray, budget: int, bar: Any,
) -> tuple[list[np.ndarray], list[float]]:
    """Bounded Nelder-Mead maximizing the abscissa from ``start``; every evaluation is kept."""
    seen_p: list[np.ndarray] = []
    seen_v: list[float] = []

    def objective(z: np.ndarray) -> float:
        if len(seen_v) >= budget:
            return 0.0
        p = start.copy()
        p[free] = z
        p = np.clip(p, lo, hi)
        v = f(p)
        seen_p.append(p)
        seen_v.append(v)
        bar.update(1)
        return -v if np.isfinite(v) else 1e6

    minimize(objective, start[free], method="Nelder-Mead",
             bounds=list(zip(lo[free], hi[free], strict=True)),
             options={"maxfev": budget, "xatol": 1e-6, "fatol": 1e-9,
                      "initial_simplex": _simplex(start[free], lo[free], hi[free])})
    bar.update(budget - len(seen_v))
    return seen_p, seen_v


def _simplex(x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Initial simplex spanning a tenth of each interval, pointing into the box."""
    step = 0.1 * (hi - lo)
    simplex = [x0]
    for i in range(x0.size):
        p = x0.copy()
        p[i] = p[i] + step[i] if p[i] + step[i] <= hi[i] else p[i] - step[i]
        simplex.append(p)
    return np.array(simplex)
