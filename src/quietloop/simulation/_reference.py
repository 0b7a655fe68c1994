"""A slow, readable reference integrator (method of steps with an adaptive ODE solver).

It shares nothing with the fast path but the model: no matrix exponential,
no grid, no stencils.  Time is cut at every multiple of the shortest delay
and at every sum of up to three delays (where the solution loses smoothness);
on each piece the delayed terms ``v_c(t) = s_c(t - tau_c)`` lie in the past
and are read from the dense output of the pieces already solved (or from
the history before t = 0), and the piece is an ordinary ODE solved by
scipy's DOP853 at tight tolerance.  Use it to check the kernel on new kinds
of systems; it is far too slow for production runs.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Mapping
from itertools import pairwise
from typing import Any

import numpy as np

from .._model import as_signal
from .._systems import DelaySystem

__all__ = ["simulate_reference"]


def simulate_reference(
    system: DelaySystem,
    t_final: float,
    times: np.ndarray,
    inputs: Mapping[str, Any] | None = None,
    x0: np.ndarray | None = None,
    history: float | np.ndarray = 0.0,
    rtol: float = 1e-11,
    atol: float = 1e-13,
    method: str = "DOP853",
) -> np.ndarray:
    """States at ``times`` by the method of steps.

    Parameters
    ----------
    system : DelaySystem
        Retarded (``D22 = 0``).
    t_final : float
        Horizon in seconds.
    times : ndarray
        Output times in [0, t_final].
    inputs : mapping, optional
        ``{input name: signal}`` as for :func:`quietloop.simulation.simulate`.
    x0 : ndarray, optional
        Initial state (default zeros).
    history : float or ndarray
        Constant value of each delay channel's signal ``s`` for t < 0.
    rtol, atol : float
        Tolerances of the ODE solver.
    method : str
        ``solve_ivp`` method ("DOP853", or "Radau" for stiff systems).

    Returns
    -------
    ndarray, shape (len(times), n)
    """
    from scipy.integrate import solve_ivp  # here, not at import: only this checker needs it

    system.require_retarded("simulate_reference()")
    n, q = system.n_states, system.n_delays
    inputs = dict(inputs or {})
    signals = [as_signal(inputs.get(name)) for name in system.inputs]

    def u(t: float) -> np.ndarray:
        return np.array([float(sig(np.array([t]))[0]) for sig in signals])

    hist = np.broadcast_to(np.asarray(history, dtype=float), (q,))
    x_start = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    starts: list[float] = []
    pieces: list[Callable[[float], np.ndarray]] = []

    x_init = x_start.copy()

    def state(t: float) -> np.ndarray:
        if not pieces:  # only t = 0 can be asked for before the first piece is solved
            return x_init
        i = max(bisect.bisect_right(starts, t) - 1, 0)
        return pieces[i](t)

    def delayed(t: float) -> np.ndarray:
        v = np.empty(q)
        for c in range(q):
            td = t - system.tau[c]
            v[c] = hist[c] if td < 0 else system.C2[c] @ state(td) + system.D21[c] @ u(td)
        return v

    cuts = _cut_points(system.tau, t_final)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return system.A @ x + system.B1 @ u(t) + (system.B2 @ delayed(t) if q else 0.0)

    for t0, t1 in pairwise(cuts):
        sol = solve_ivp(rhs, (t0, t1), x_start, method=method, rtol=rtol, atol=atol,
                        dense_output=True)
        starts.append(t0)
        pieces.append(sol.sol)
        x_start = sol.y[:, -1]
    return np.array([state(float(t)) for t in times])


def _cut_points(tau: np.ndarray, t_final: float) -> list[float]:
    """0, multiples of the shortest delay, sums of up to three delays, t_final."""
    cuts = {0.0, float(t_final)}
    if tau.size:
        k = np.arange(1, int(np.floor(t_final / tau.min())) + 1)
        cuts.update((k * tau.min()).tolist())
        level = {0.0}
        for _ in range(3):
            level = {a + float(b) for a in level for b in tau if a + b < t_final}
            cuts.update(level)
    out = sorted(c for c in cuts if 0.0 <= c <= t_final)
    merged = [out[0]]
    for c in out[1:]:
        if c - merged[-1] > 1e-12:
            merged.append(c)
    return merged
