"""The step model: from an accuracy target ``rtol`` to the step of a run.

What the target means
---------------------
``rtol`` bounds the integration error of every signal relative to that signal's own size:

.. math::  \\max_t |x_i(t) - x_i^{exact}(t)| \\le \\mathrm{rtol} \\cdot \\max_t |x_i^{exact}(t)|

for every state ``x_i`` (and so for the outputs formed from them), over the run.  The scale
is each signal's peak, not one number for the run (such as the larger of ``|x0|`` and the
inputs' amplitudes), because the states of one loop differ by decades: on the paper's Fig. 1
loop, from ``x0 = (1, 0, 0, -1)`` and unit inputs, ``z0`` peaks at 1 and ``z3`` at 1e3, so an
error bound against one run scale would be either empty for ``z0`` or broken for ``z3``.

The model
---------
Only the delayed signals are interpolated (the matrix exponential integrates the rest
exactly), by polynomials of degree ``p - 1`` (``p = 6`` quintic, ``p = 4`` cubic) whose error
on a signal of bandwidth ``omega`` is ``~ (omega dt)^p`` of its size.  The step is

.. math::  \\omega\\, dt = C_p\\, \\mathrm{rtol}^{1/p}, \\qquad
           \\omega = \\operatorname{clip}(\\rho(A),\\ 5/\\tau_{min},\\ 25/\\tau_{min}),

``rho(A)`` the spectral radius of the delay-free part (the loop's fastest modes, which the
remainder of the split path carries through the first delay intervals), kept at least
``5 / tau_min`` (the delay equation's own root chains, at ``2 pi k / tau``, are excited by
the jump at t = 0 even when ``A`` is slow) and at most ``25 / tau_min`` (faster modes of a
stiff loop are damped within a few steps and carry nothing into the delayed signals that
matters): the bandwidth rule of the earlier default step, ``dt = 0.025 / omega``, which is
this model at ``rtol = 0.025^6 = 2.4e-10``.  Then the step is at most ``t_final / 1000``
(resolution of the outputs) and rounded down to divide every delay.

Calibration (``C_6 = C_4 = 1``)
-------------------------------
For each loop the error ``e(dt)`` (largest over the states of the max error relative to the
state's peak, the definition above) was measured at 15 steps from ``tau/240`` to ``tau/6``
against the direct path at ``tau/1680`` (itself 2e-12 from the split path there and 4e-10
from the stored JiTCDDE solutions at rtol 1e-11, that solver's own error), and
``e = (omega dt / c)^p`` fitted where ``1e-10 < e < 1e-3``.  The constant ``c`` is the
``C_p`` each loop would allow (larger: a step larger than the model's would still do):

===========================  ======  ===========  =========
loop (split path)            omega   c (quintic)  c (cubic)
===========================  ======  ===========  =========
Table 1, r = 2               100     1.31         1.57
random DDEs, 10 seeds        10-250  1.48-6.9     2.8-14
Fig. 1 (r = 5, q of Fig. 1)  118     2.17         2.98
order 3, unstable plant      125     2.01         3.68
Table 1, r = 5               118     2.34         3.03
Fig. 1 law, h = 0.0735       115     2.54         4.18
random, oscillatory A        14-132  3.1-3.7      5.4-8.1
order 2                      121     3.46         6.64
lightly damped (0.03 1/s)    167     8.08         17.1
===========================  ======  ===========  =========

(Random DDEs: the systems of ``tests/test_simulate.py``'s random check, order 1-5, 1-3 delays
in [0.1, 0.6] s, eigenvalues to -300, tones of 3 and 17 rad/s, 3 s runs; "oscillatory" adds a
rotation of 5-60 rad/s to ``A``.  One of them, one state with delays 0.37, 0.42 and 0.53 s,
stays at round-off up to ``dt = 3.3e-3`` and jumps to 5.5e-7 at 5e-3, where the sums of its
delays crowd the stencils; no power law fits it, and at the model's steps it was at most
2.5e-5 of the target.)

``C_p = 1`` is below every measured ``c``: the worst loop, Table 1's r = 2, is then at
``(1 / 1.31)^6 = 0.2`` of the target (quintic), Fig. 1 at 0.01 of it.  At the default
``rtol = 1e-6`` (the count of steps per delay rounded up to a 5-smooth number,
:func:`~quietloop.simulation._grid.aligned_step`) Fig. 1 gets ``dt = h / 60 = 8.3e-4 s`` with a
measured max error 5.7e-9 of each state's peak (the earlier default, 2.1e-4 s, had 2.8e-11);
Table 1's r = 2 loop ``dt = h / 54 = 9.3e-4 s`` with 1.3e-7 (cubic: ``h / 160``, 3.7e-7).
Checked at rtol 1e-4, 1e-6 and 1e-8 on all the loops above (split and direct paths), the
largest error was 0.2 of the target quintic, 0.4 cubic, 0.5 on the direct path.
``tests/test_simulate.py`` checks the paper's loops and three others against independent
references.

The direct path
---------------
When the inputs are sums of tones but the run takes the direct path (a history given as a
function, an input frequency near a root, more tones than the split path takes), the
delayed signals also carry the forced tones, interpolated like the rest: each tone ``w``
adds ``a_w min((w dt / C_p)^p, 1)`` to the error, with ``a_w`` the tone's largest amplitude in a
delay channel over the run's scale ``max(|x0|, sum of input amplitudes, |history|)``, and
the step is the largest with ``(omega dt / C_p)^p + sum_w a_w min((w dt / C_p)^p, 1) <= rtol``.
Inputs without a closed form (sampled, functions) are interpolated through their samples
(cubic); their bandwidth is not known to the model, so pass ``dt`` (or a smaller ``rtol``)
when they carry content faster than the loop.

Limits: below ``dt = 1e-3`` the split path's coarse phase tightens its smoothness test with
the step (:mod:`quietloop.simulation._split`), above it the remainder keeps a floor of about
1e-9 of its scale; so for ``rtol < 1e-8`` the step is also at most
``1e-3 (rtol / 1e-8)^(1/p)`` s.  Round-off bounds what any step achieves at about 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

from .._errors import ParameterError, invalid
from .._systems import DelaySystem

__all__ = ["DEFAULT_RTOL", "ORDERS", "STEP_CONSTANTS", "check_rtol", "loop_frequency", "step_target",
           "tone_weights"]

#: Accuracy target of a run when neither ``dt`` nor ``rtol`` is given.
DEFAULT_RTOL = 1e-6
#: interpolation scheme -> order ``p`` of its error, ``(omega dt)^p``
ORDERS = {"cubic": 4, "quintic": 6}
#: interpolation scheme -> ``C_p`` of ``omega dt = C_p rtol^(1/p)`` (calibrated: module docstring)
STEP_CONSTANTS = {"cubic": 1.0, "quintic": 1.0}
#: Bounds of the loop frequency, in units of 1 / tau_min.
_OMEGA_MIN, _OMEGA_MAX = 5.0, 25.0
#: Below this rtol the split path's floor (about 1e-9 above dt = 1e-3) caps the step.
_FLOOR_RTOL, _FLOOR_STEP = 1e-8, 1e-3
#: Step of delay-free systems (exact for generator inputs; the outputs' resolution only).
_FREE_STEP = 1e-3


def check_rtol(rtol: object) -> float:
    """The accuracy target as a float: :data:`DEFAULT_RTOL` for None.

    Parameters
    ----------
    rtol : float or None
        Relative accuracy target, ``0 < rtol < 1``.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        For a bool, a non-number, or a value outside (0, 1).
    """
    if rtol is None:
        return DEFAULT_RTOL
    fix = f"pass a relative accuracy such as rtol=1e-6 (default {DEFAULT_RTOL:g}), or dt"
    if isinstance(rtol, bool | np.bool_) or not isinstance(rtol, int | float | np.integer | np.floating):
        raise ParameterError(invalid("rtol", rtol, "is not a real number", fix))
    value = float(rtol)
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise ParameterError(invalid("rtol", rtol, "must lie strictly between 0 and 1", fix))
    return value


def loop_frequency(system: DelaySystem) -> float:
    """The model's bandwidth ``omega`` of a delay system, rad/s.

    Parameters
    ----------
    system : DelaySystem
        A system with at least one delay.

    Returns
    -------
    float
        ``clip(rho(A), 5 / tau_min, 25 / tau_min)``, ``rho`` the spectral radius.
    """
    tau_min = float(np.min(system.tau))
    rho = float(np.max(np.abs(np.linalg.eigvals(system.A)))) if system.n_states else 0.0
    return float(np.clip(rho, _OMEGA_MIN / tau_min, _OMEGA_MAX / tau_min))


def tone_weights(forced_channels: np.ndarray, scale: float) -> np.ndarray:
    """``a_w``: each tone's largest amplitude in a delay channel over the run's scale.

    Parameters
    ----------
    forced_channels : ndarray, shape (k, q), complex
        Phasors of the delay-channel signals per tone.
    scale : float
        ``max(|x0|, sum of input amplitudes, |history|)``.

    Returns
    -------
    ndarray, shape (k,)
    """
    amp = np.max(np.abs(forced_channels), axis=1) if forced_channels.size else np.zeros(0)
    return amp / scale if scale > 0 else np.where(amp > 0, np.inf, 0.0)


def step_target(system: DelaySystem, t_final: float, rtol: float, interpolation: str = "quintic",
                tones: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """The model's step before alignment with the delays (module docstring).

    Parameters
    ----------
    system : DelaySystem
        The system to run.
    t_final : float
        Horizon in seconds.
    rtol : float
        Accuracy target (already checked).
    interpolation : {"quintic", "cubic"}, optional
        Stencil of the delayed signals.
    tones : (ndarray, ndarray), optional
        ``(omegas, a_w)`` of the forced tones the interpolated delayed signals carry (the
        direct path with tone inputs), from :func:`tone_weights`.

    Returns
    -------
    float
        The step in seconds, at most ``t_final / 1000``.
    """
    cap = t_final / 1000.0
    if not system.n_delays:
        return min(_FREE_STEP, cap)
    p, c = ORDERS[interpolation], STEP_CONSTANTS[interpolation]
    omega = loop_frequency(system)
    step = c * rtol ** (1.0 / p) / omega
    if rtol < _FLOOR_RTOL:
        step = min(step, _FLOOR_STEP * (rtol / _FLOOR_RTOL) ** (1.0 / p))
    if tones is not None and tones[0].size:
        step = _with_tones(step, omega, np.asarray(tones[0], dtype=float),
                           np.asarray(tones[1], dtype=float), rtol, p, c)
    return min(step, cap)


def _with_tones(step: float, omega: float, w: np.ndarray, a: np.ndarray, rtol: float, p: int,
                c: float) -> float:
    """Largest ``dt <= step`` with ``(omega dt / c)^p + sum a_w min((w dt / c)^p, 1) <= rtol``."""
    keep = (a > 0) & (w > 0)
    w, a = w[keep], a[keep]
    if not w.size:
        return step

    def error(dt: float) -> float:
        return (omega * dt / c) ** p + float(np.sum(a * np.minimum((w * dt / c) ** p, 1.0)))

    if error(step) <= rtol:
        return step
    # every term at most rtol / (k + 1) is enough: a lower end where the error is below rtol
    share = rtol / (w.size + 1)
    lo = min(step * (share / rtol) ** (1.0 / p),
             float(np.min(c * np.minimum(share / a, 1.0) ** (1.0 / p) / w)))
    hi = step
    for _ in range(60):  # bisection on log dt: the error is increasing in dt
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if error(mid) <= rtol else (lo, mid)
    return lo
