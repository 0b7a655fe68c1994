"""Noise quantities of the filter cascade that need a simulation: condition (4).

The closed-form bound of Theorem 2 stays on the filter
(:meth:`quietloop._model._filters.LowPassCascade.theorem2_bound`); the left side of (4)
is a limsup over a simulated response, so it lives here, above the simulator.
"""

from __future__ import annotations

import numpy as np

from ..._errors import ParameterError, invalid
from ..._model import LowPassCascade, Signal, Sinusoids
from ..._systems import DelaySystem
from ...simulation import simulate

__all__ = ["condition4_lhs"]


def condition4_lhs(filter: LowPassCascade, noise: Signal, t_final: float, window: float | None = None,
                   dt: float | None = None) -> float:
    """Left side of (4), ``mu^-1 limsup |int e^{G(t-s)/mu} B w(s) ds|``, by simulation.

    The integral is the state ``zeta`` of (9) driven by ``w`` from
    ``zeta(0) = 0``; its Euclidean norm is maximized over the late window
    ``[t_final - window, t_final]`` (default: the last quarter).

    Parameters
    ----------
    filter : LowPassCascade
        The filter cascade (3).
    noise : Signal
        The noise ``w``.
    t_final : float
        Horizon in seconds; long against ``mu max(sigma)`` so transients are gone.
    window : float, optional
        Length of the late window in seconds.
    dt : float, optional
        Step (default: 1/20 of the shortest period of a sinusoid noise, else 1e-4 s).

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        If ``filter`` is not a LowPassCascade.
    """
    if not isinstance(filter, LowPassCascade):
        raise ParameterError(invalid("filter", type(filter).__name__, "is not a LowPassCascade",
                                     "pass e.g. LowPassCascade(r=5, mu=0.01)"))
    sys = filter.system()
    full = DelaySystem(sys.A, sys.B1, np.eye(filter.r), inputs=["y"],
                       outputs=[f"xi{j + 1}" for j in range(filter.r)], name="zeta")
    if dt is None:
        wmax = float(np.max(noise.frequencies)) if isinstance(noise, Sinusoids) else 0.0
        dt = min(1e-4, 2 * np.pi / wmax / 20) if wmax > 0 else 1e-4
    res = simulate(full, t_final, inputs={"y": noise}, dt=dt)
    mask = res.window(t_final - (t_final / 4 if window is None else window))
    norms = np.linalg.norm(res.states[mask], axis=1)
    return float(norms.max())
