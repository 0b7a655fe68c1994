"""The global phase of :func:`quietloop.tuning.tune` and the count of distinct local optima.

Before the local runs, for every filter order ``r``, scipy's ``differential_evolution``
searches the whole unit cube of the :class:`~quietloop.tuning._space.SearchSpace` within
``[design] global = { evaluations = N }`` merit evaluations (the start design is one member
of its first population; no local polish of its own; seeded by ``[seed, r]``).  The best
``points`` distinct members of its last population (cube distance > :data:`OPTIMUM_TOL`)
then start local runs of their own, alongside the usual starts.

After the local runs, :func:`distinct_optima` counts where they ended: two ends are the same
optimum when they are at one filter order, within :data:`OPTIMUM_TOL` of each other in the
cube, or have the same merit (to :data:`MERIT_RTOL`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["GLOBAL_METHODS", "MERIT_RTOL", "OPTIMUM_TOL", "de_budget", "distinct_optima",
           "global_points"]

#: the global methods known (``[design] global = { method = ... }``)
GLOBAL_METHODS = ("differential_evolution",)
#: cube distance (Euclidean, unit cube) above which two points are distinct optima
OPTIMUM_TOL = 1e-3
#: relative merit difference at or below which two ends count as the same optimum
MERIT_RTOL = 1e-9


def de_budget(evaluations: int, dimension: int) -> tuple[int, int]:
    """Population factor and generations of a differential evolution of at most ``evaluations``.

    scipy's population has ``popsize * dimension`` members (at least 5) and each generation
    evaluates all of them once, the first population included, so the run costs
    ``members * (maxiter + 1)`` evaluations without polish.

    Parameters
    ----------
    evaluations : int
        The budget (>= 5).
    dimension : int
        Dimension of the cube (>= 1).

    Returns
    -------
    (int, int)
        ``popsize`` (the factor scipy takes) and ``maxiter``.
    """
    popsize = max(1, min(15, evaluations // (5 * dimension)))
    members = max(5, popsize * dimension)
    return popsize, max(0, evaluations // members - 1)


def global_points(merit: Callable[[np.ndarray], float], u_start: np.ndarray, evaluations: int,
                  points: int, rng: np.random.Generator) -> list[np.ndarray]:
    """The best distinct points of a differential evolution over the unit cube.

    Parameters
    ----------
    merit : callable
        Merit of a cube point (``inf`` where it cannot be evaluated).
    u_start : ndarray
        The start design's cube point (a member of the first population).
    evaluations : int
        Budget of merit evaluations (see :func:`de_budget`).
    points : int
        How many points to return at most.
    rng : numpy.random.Generator
        Seeds the search (the result depends only on it).

    Returns
    -------
    list of ndarray
        Up to ``points`` members of the last population with a finite merit, best first,
        pairwise farther apart than :data:`OPTIMUM_TOL` (with scipy < 1.12, which returns no
        population, the best member only).
    """
    import inspect

    from scipy.optimize import differential_evolution

    dim = len(u_start)
    popsize, maxiter = de_budget(evaluations, dim)
    # scipy >= 1.15 takes the generator as ``rng``; the lowest allowed (1.11) as ``seed``
    key = "rng" if "rng" in inspect.signature(differential_evolution).parameters else "seed"
    res = differential_evolution(lambda u: min(merit(np.asarray(u)), 1e300), [(0.0, 1.0)] * dim,
                                 maxiter=maxiter, popsize=popsize, polish=False,
                                 x0=np.clip(u_start, 0.0, 1.0), tol=0.0, init="latinhypercube",
                                 **{key: rng})
    if "population" in res:
        pop, energies = np.asarray(res.population), np.asarray(res.population_energies)
    else:  # scipy < 1.12 returns no population: its best member only
        pop, energies = np.asarray([res.x]), np.asarray([res.fun])
    out: list[np.ndarray] = []
    for i in np.argsort(energies, kind="stable"):
        if len(out) >= points or not energies[i] < 1e300:
            break
        if all(np.linalg.norm(pop[i] - p) > OPTIMUM_TOL for p in out):
            out.append(pop[i].copy())
    return out


def distinct_optima(ends: Sequence[tuple[object, np.ndarray, float]]) -> int:
    """How many distinct local optima the runs ended at.

    Parameters
    ----------
    ends : sequence of (group, ndarray, float)
        For each run, in run order: its filter order (ends at different orders are always
        distinct), its end point in the cube and its merit.

    Returns
    -------
    int
        The number of classes, each run joined to the first earlier optimum at the same order
        within :data:`OPTIMUM_TOL` in the cube or with the same merit (to :data:`MERIT_RTOL`);
        a run whose merit is not finite is no optimum.  0 only when no run has a finite merit.
    """
    found: list[tuple[object, np.ndarray, float]] = []
    for group, u, m in ends:
        if not math.isfinite(m):
            continue
        same = any(g == group and (np.linalg.norm(u - v) <= OPTIMUM_TOL
                                   or abs(m - w) <= MERIT_RTOL * max(abs(m), abs(w), 1e-300))
                   for g, v, w in found)
        if not same:
            found.append((group, np.asarray(u), m))
    return len(found)
