"""Local optimizers on the unit cube for nonsmooth merits (peak gains, certified margins).

* :func:`nelder_mead`: derivative-free, scipy's bounded adaptive Nelder-Mead, restarted
  from the best point with a fresh simplex while the budget lasts (a collapsed simplex on a
  kink is the usual way it stalls).
* :func:`bfgs`: BFGS with the weak Wolfe line search of Lewis & Overton (*Nonsmooth
  optimization via quasi-Newton methods*, Math. Programming 2013), the method of HANSO and
  HIFOO.  Gradients are forward differences in the cube; at a point where the peak is
  attained at one frequency that is Danskin's gradient at the active frequency.  Bounds are
  kept by projecting every trial point onto the cube.

Both take ``f(u) -> float`` (``inf`` for a design that cannot be built), a start point and a
budget of evaluations, and return an :class:`OptimizeResult` with the history of the best
merit after every evaluation.  Both are deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

__all__ = ["OptimizeResult", "bfgs", "nelder_mead"]


class _Budget(Exception):
    pass


@dataclass
class _Counted:
    f: Callable[[np.ndarray], float]
    budget: int
    best_u: np.ndarray | None = None
    best_f: float = math.inf
    history: list[float] = field(default_factory=list)

    def __call__(self, u: np.ndarray) -> float:
        if len(self.history) >= self.budget:
            raise _Budget
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        val = float(self.f(u))
        if not math.isfinite(val):
            val = math.inf
        if val < self.best_f:
            self.best_f, self.best_u = val, u.copy()
        self.history.append(self.best_f)
        return val


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of one local run.

    Attributes
    ----------
    u : ndarray
        Best cube point.
    merit : float
        Its merit.
    history : tuple of float
        Best merit after each evaluation.
    evaluations : int
    message : str
    """

    u: np.ndarray
    merit: float
    history: tuple[float, ...]
    evaluations: int
    message: str


def _result(cf: _Counted, u0: np.ndarray, message: str) -> OptimizeResult:
    u = u0 if cf.best_u is None else cf.best_u
    return OptimizeResult(u, cf.best_f, tuple(cf.history), len(cf.history), message)


def nelder_mead(f: Callable[[np.ndarray], float], u0: np.ndarray, max_evaluations: int,
                initial_step: float = 0.15) -> OptimizeResult:
    """Bounded adaptive Nelder-Mead with restarts, within ``max_evaluations`` calls of ``f``.

    Parameters
    ----------
    f : callable
        Merit on the unit cube.
    u0 : ndarray
        Start point in ``[0, 1]^n``.
    max_evaluations : int
        Budget of calls.
    initial_step : float, optional
        Edge of the first simplex (halved at every restart, floor 0.01).

    Returns
    -------
    OptimizeResult
    """
    cf = _Counted(f, max_evaluations)
    u = np.clip(np.asarray(u0, dtype=float), 0.0, 1.0)
    n = u.size
    step = initial_step
    message = "budget spent"
    try:
        cf(u)
        while len(cf.history) < max_evaluations:
            x = cf.best_u if cf.best_u is not None else u
            simplex = np.vstack([x] + [np.clip(x + step * np.eye(n)[i] * (1 if x[i] < 0.5 else -1),
                                               0, 1) for i in range(n)])
            before = cf.best_f
            minimize(cf, x, method="Nelder-Mead", bounds=[(0.0, 1.0)] * n,
                     options={"initial_simplex": simplex, "adaptive": n > 3, "xatol": 1e-5,
                              "fatol": 1e-7, "maxfev": max_evaluations - len(cf.history)})
            if before - cf.best_f < 1e-6 and step <= 0.01:
                message = "converged (no progress after a restart at the smallest simplex)"
                break
            step = max(step / 2, 0.01)
    except _Budget:
        pass
    return _result(cf, u, message)


def _grad(cf: _Counted, u: np.ndarray, fu: float, step: float) -> np.ndarray:
    g = np.zeros_like(u)
    for i in range(u.size):
        e = np.zeros_like(u)
        s = step if u[i] + step <= 1.0 else -step
        e[i] = s
        g[i] = (cf(u + e) - fu) / s
    return g


def bfgs(f: Callable[[np.ndarray], float], u0: np.ndarray, max_evaluations: int,
         fd_step: float = 1e-5, c1: float = 1e-4, c2: float = 0.5) -> OptimizeResult:
    """BFGS with a weak Wolfe line search (Lewis-Overton), finite-difference gradients.

    Parameters
    ----------
    f : callable
        Merit on the unit cube.
    u0 : ndarray
        Start point in ``[0, 1]^n``.
    max_evaluations : int
        Budget of calls (a gradient costs ``n`` of them).
    fd_step : float, optional
        Forward-difference step in cube units.
    c1, c2 : float, optional
        Armijo and weak-Wolfe constants, ``0 < c1 < c2 < 1``.

    Returns
    -------
    OptimizeResult
    """
    cf = _Counted(f, max_evaluations)
    u = np.clip(np.asarray(u0, dtype=float), 0.0, 1.0)
    n = u.size
    H = np.eye(n) * 0.01
    message = "budget spent"
    try:
        fu = cf(u)
        if not math.isfinite(fu):
            return _result(cf, u, "start point cannot be evaluated")
        g = _grad(cf, u, fu, fd_step)
        for _ in range(10_000):
            d = -H @ g
            slope = float(g @ d)
            if slope >= 0:  # lost descent: reset the metric
                H = np.eye(n) * 0.01
                d, slope = -H @ g, -float(g @ H @ g)
            if np.linalg.norm(d) < 1e-9:
                message = "converged (gradient vanishes)"
                break
            lo, hi, t = 0.0, math.inf, 1.0
            for _ls in range(40):
                un = np.clip(u + t * d, 0.0, 1.0)
                fn = cf(un)
                if fn > fu + c1 * t * slope:
                    hi = t
                else:
                    gn = _grad(cf, un, fn, fd_step)
                    if float(gn @ d) < c2 * slope:
                        lo = t
                    else:
                        break
                t = 2 * lo if math.isinf(hi) else 0.5 * (lo + hi)
            else:
                message = "line search failed (a kink: the usual end of nonsmooth BFGS)"
                break
            s, y = un - u, gn - g
            sy = float(s @ y)
            if sy > 1e-12:
                rho = 1.0 / sy
                V = np.eye(n) - rho * np.outer(s, y)
                H = V @ H @ V.T + rho * np.outer(s, s)
            u, fu, g = un, fn, gn
    except _Budget:
        pass
    return _result(cf, u, message)
