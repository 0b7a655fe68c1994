"""Time-domain specs of a design: the peak of an output and the settling time of ``z``.

Both are read off the scenario's own run (its noise and disturbance, its initial state and
impulses, its horizon), simulated with the design's law.  At the nominal plant that is one
simulation.  Over the box there is no closed form: the worst case is *searched*, and every
box figure is labelled ``"search"`` (the worst of the points tried, never a bound), with the
point that attains it.  The search (``thorough=True``, a design that is reported) tries

1. the nominal point and the ``2^p`` vertices of the box;
2. the first ``samples`` points (default :data:`SEARCH_SAMPLES`) of a scrambled Sobol
   sequence in the box (:class:`scipy.stats.qmc.Sobol`, ``scramble=True``, seeded by the
   spec's ``seed``: same seed, same points), a low-discrepancy sample that covers the box
   more evenly than independent draws;
3. a local search (Nelder-Mead inside the box, in unit-cube coordinates, a simplex of side
   0.1 and :data:`LOCAL_EVALUATIONS` evaluations per uncertain parameter plus 8) from the
   worst point of 1-2.

Inside an optimizer (``thorough=False``) only the nominal point and the vertices are tried.
``tests/test_design_timedomain.py`` checks the search's worst against a dense grid of 400
points on two zoo plants.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from .._errors import ParameterError, QuietloopError
from .._model import OutputFeedback, closed_loop, closed_loop_state
from .._scenario import Scenario
from ..simulation import SimulationResult, simulate

__all__ = ["SEARCH_SAMPLES", "TimeDomainValue", "peak_search", "search_points", "settling_search"]

#: local-search evaluations per uncertain parameter (plus a floor) after the sampled points
LOCAL_EVALUATIONS = 8
#: Sobol points of a box search when the spec gives no ``samples``
SEARCH_SAMPLES = 16


@dataclass(frozen=True)
class TimeDomainValue:
    """The worst value of a time-domain figure and where it was found.

    Attributes
    ----------
    value : float
        The figure (a peak, or a settling time in s); ``inf`` when a run diverged.
    point : dict of str to float or None
        The box point that attains it (None at the nominal plant).
    runs : int
        Simulations made.
    basis : str
        ``"simulation"`` (the nominal plant: one run, to the integrator's accuracy) or
        ``"search"`` (over the box: the worst of the points tried, not a bound).
    samples : int
        Sobol points the search tried (0 at the nominal plant and inside an optimizer).
    """

    value: float
    point: dict[str, float] | None
    runs: int
    basis: str
    samples: int = 0

    def search_record(self) -> dict[str, Any] | None:
        """What a box search did, for a report (None at the nominal plant).

        Returns
        -------
        dict or None
            ``{"method", "samples", "runs", "worst_point"}``.
        """
        if self.basis != "search":
            return None
        return {"method": "vertices, scrambled Sobol sample, local search from the worst"
                if self.samples else "nominal point and vertices", "samples": self.samples,
                "runs": self.runs, "worst_point": self.point}


#: the last few runs, shared by the searches of one evaluation (a peak and a settling time over
#: the same points need the same runs); keyed by the identity of the scenario and the law
_RUNS: OrderedDict[tuple[int, int, Any], tuple[Scenario, OutputFeedback, SimulationResult]] = \
    OrderedDict()
_RUNS_KEPT = 8
_RUNS_LOCK = threading.Lock()


def run_at(scenario: Scenario, law: OutputFeedback, point: Any = None) -> SimulationResult:
    """The scenario's run with ``law``, at the nominal plant or at a box point.

    The last :data:`_RUNS_KEPT` runs are kept, so that the peak and the settling searches of
    one evaluation simulate each point once (the same objects give the same run).

    Parameters
    ----------
    scenario : Scenario
    law : OutputFeedback
    point : array_like, optional
        A point of ``scenario.box`` (``box.names`` order).

    Returns
    -------
    SimulationResult
    """
    key = (id(scenario), id(law), None if point is None else tuple(float(x) for x in point))
    with _RUNS_LOCK:
        kept = _RUNS.get(key)
        if kept is not None and kept[0] is scenario and kept[1] is law:
            _RUNS.move_to_end(key)
            return kept[2]
    plant = scenario.plant if point is None else scenario.box.plant_at(point)
    loop = closed_loop(plant, law)
    x0 = closed_loop_state(loop, plant, list(scenario.z0_values(point)))
    res = simulate(loop, scenario.t_final, inputs={"w": scenario.w, "f": scenario.f}, x0=x0,
                   dt=scenario.dt)
    with _RUNS_LOCK:
        _RUNS[key] = (scenario, law, res)
        while len(_RUNS) > _RUNS_KEPT:
            _RUNS.popitem(last=False)
    return res


def _peak(res: SimulationResult, output: str) -> float:
    if not res.ok:
        return math.inf
    return float(np.max(np.abs(res[output])))


def _settling(res: SimulationResult, spec: dict[str, Any], t_final: float) -> float:
    """Settling time of ``spec["output"]`` to the band; past ``t_final`` when it never settles,
    graded by how far outside the band the run ends (so that a search can follow it)."""
    if not res.ok:
        return math.inf
    info = res.stepinfo(spec["output"], band=spec["band"], relative=False, final=spec["final"])
    if info.settled and math.isfinite(info.settling_time):
        return float(info.settling_time)
    y = res[spec["output"]]
    tail = np.abs(y[res.time >= 0.9 * res.time[-1]] - spec["final"])
    return float(t_final * (1.0 + np.max(tail) / spec["band"]))


def _search(scenario: Scenario, law: OutputFeedback, figure: Callable[[SimulationResult], float],
            over: str, samples: int, thorough: bool, seed: int) -> TimeDomainValue:
    """Worst ``figure`` over the nominal plant, or over the box (vertices, samples, local search)."""
    if over == "nominal":
        return TimeDomainValue(figure(run_at(scenario, law)), None, 1, "simulation")
    box = scenario.box
    cache: dict[tuple[float, ...], float] = {}

    def value(p: np.ndarray) -> float:
        key = tuple(float(x) for x in np.clip(p, box.lower, box.upper))
        if key not in cache:
            try:
                cache[key] = figure(run_at(scenario, law, np.array(key)))
            except (ParameterError, QuietloopError):  # a point where the plant is invalid
                cache[key] = -math.inf
        return cache[key]

    points = [box.nominal_point, *box.vertices()]
    n_sobol = samples if thorough and box.dimension else 0
    if n_sobol:
        points += list(search_points(box.lower, box.upper, n_sobol, seed))
    values = [value(np.asarray(p)) for p in points]
    best = int(np.argmax(values))
    if thorough and box.dimension and math.isfinite(values[best]):
        span = np.where(box.upper > box.lower, box.upper - box.lower, 1.0)
        start = (np.asarray(points[best]) - box.lower) / span
        res = minimize(lambda u: -value(box.lower + np.clip(u, 0, 1) * span), start,
                       method="Nelder-Mead",
                       options={"maxfev": LOCAL_EVALUATIONS * box.dimension + 8, "xatol": 1e-3,
                                "fatol": 1e-6, "initial_simplex": _simplex(start)})
        candidate = box.lower + np.clip(res.x, 0, 1) * span
        if value(candidate) > values[best]:
            points.append(candidate)
            values.append(value(candidate))
            best = len(values) - 1
    where = dict(zip(box.names, (float(x) for x in np.clip(points[best], box.lower, box.upper)),
                     strict=True))
    return TimeDomainValue(float(values[best]), where, len(cache), "search", n_sobol)


def search_points(lower: Any, upper: Any, n: int, seed: int) -> np.ndarray:
    """The first ``n`` points of a scrambled Sobol sequence in the box ``[lower, upper]``.

    Parameters
    ----------
    lower, upper : array_like
        The box's bounds (one entry per parameter).
    n : int
        Number of points, >= 1.
    seed : int
        Seed of the scrambling (same seed, same points).

    Returns
    -------
    numpy.ndarray, shape (n, p)
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    m = max(0, math.ceil(math.log2(max(n, 1))))
    unit = qmc.Sobol(lo.size, scramble=True, seed=seed).random_base2(m)[:n]
    return lo + (hi - lo) * unit


def _simplex(start: np.ndarray) -> np.ndarray:
    """A simplex of side 0.1 (in the unit cube) about ``start``, pointing inwards."""
    steps = np.where(start > 0.5, -0.1, 0.1)
    return np.vstack([start, start + np.diag(steps)])


def peak_search(scenario: Scenario, law: OutputFeedback, output: str, over: str = "nominal",
                samples: int = SEARCH_SAMPLES, thorough: bool = True,
                seed: int = 0) -> TimeDomainValue:
    """The largest ``|output|`` of the scenario's run with ``law``, nominal or searched over the box.

    Parameters
    ----------
    scenario : Scenario
        Supplies the plant, the box, the signals, z0 and the horizon.
    law : OutputFeedback
    output : str
        A loop output (``z<i>``, ``e<i>``, ``u``).
    over : {"nominal", "box"}
    samples : int
        Scrambled Sobol points besides the vertices (``thorough`` only; see the module).
    thorough : bool
        Over the box: vertices, Sobol points and a local search (True) or the vertices and the
        nominal point only (False, for use inside an optimizer).
    seed : int
        Seed of the Sobol scrambling.

    Returns
    -------
    TimeDomainValue
    """
    return _search(scenario, law, lambda r: _peak(r, output), over, samples, thorough, seed)


def settling_search(scenario: Scenario, law: OutputFeedback, spec: dict[str, Any],
                    over: str = "nominal", samples: int = SEARCH_SAMPLES, thorough: bool = True,
                    seed: int = 0) -> TimeDomainValue:
    """The settling time of the scenario's run with ``law`` (see :func:`peak_search`).

    Parameters
    ----------
    scenario : Scenario
    law : OutputFeedback
    spec : dict
        ``{"output", "band", "final"}`` (absolute band about ``final``).
    over : {"nominal", "box"}
    samples : int
    thorough : bool
    seed : int

    Returns
    -------
    TimeDomainValue
        ``value`` in seconds; past ``t_final`` (graded by how far the run ends outside the band)
        when the output never settles.
    """
    return _search(scenario, law, lambda r: _settling(r, spec, scenario.t_final), over, samples,
                   thorough, seed)
