"""Steady states of delay systems driven by a sum of sinusoids: the sup of each output.

:func:`steady_state_amplitude` forms each output's phasors from the frequency response
(:mod:`~quietloop.analysis._frequency._frequency`), bounds the sup by the triangle inequality
and finds it over one common period (or a long window) by dense evaluation and Brent.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from scipy.optimize import minimize_scalar

from ..._errors import ParameterError, invalid
from ..._model import BandLimitedNoise, Sinusoids
from ..._systems import DelaySystem
from ._frequency import _MAX_CANDIDATES, _Evaluator, _names, _real, _system

__all__ = ["SteadyStateResult", "steady_state_amplitude"]


@dataclass(frozen=True)
class SteadyStateResult:
    """Steady-state sup ``|output(t)|`` for a sum of sinusoids at one input.

    Attributes
    ----------
    bound : float
        Triangle bound ``sum_i |H(j w_i)| |A_i|`` (a zero-frequency term counts with
        its exact constant ``|A H(0) sin phi|``); never below the true sup.
    peak : float
        ``sup_t |sum_i |H_i| A_i sin(w_i t + phi_i + arg H_i)|`` by dense evaluation:
        exact (~1e-9) over one common period when ``commensurate``, else the sup over
        ``span`` s (a lower estimate of the sup over all time).  ``bound`` for one tone.
    t_peak : float
        Time of ``peak`` (s, on the input's time axis).
    commensurate : bool
        True when the tones have a common period <= ``period_max``.
    period : float or None
        That common period in seconds (None when not commensurate).
    span : float
        Length of the evaluated window in seconds.
    """

    bound: float
    peak: float
    t_peak: float
    commensurate: bool
    period: float | None
    span: float

    def __float__(self) -> float:
        return float(self.peak)


def _common_period(freqs: np.ndarray, period_max: float) -> float | None:
    """2 pi / w0 if all ``freqs`` > 0 are integer multiples of w0 (to 1e-9) and that is <= period_max."""
    ref = float(freqs[0])
    fracs = []
    for w in freqs:
        ratio = float(w) / ref
        fr = Fraction(ratio).limit_denominator(10**6)
        if abs(float(fr) - ratio) > 1e-9 * ratio:
            return None
        fracs.append(fr)
    den = math.lcm(*(f.denominator for f in fracs))
    ints = [int(f * den) for f in fracs]
    w0 = ref * math.gcd(*ints) / den
    period = 2.0 * math.pi / w0
    return period if period <= period_max * (1 + 1e-12) else None


def _waveform(c: np.ndarray, w: np.ndarray, const: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``const + sum_k Im(c[:, k] e^{j w_k t})`` at times ``t``: shape (len(t), n_out)."""
    arg = np.outer(t, w)
    return np.sin(arg) @ c.real.T + np.cos(arg) @ c.imag.T + const


def _dense_sup(c: np.ndarray, w: np.ndarray, const: np.ndarray, span: float, dt: float,
               ) -> tuple[np.ndarray, np.ndarray]:
    """Sup of |waveform| on [0, span] per output: sampled every dt, best maxima Brent-polished."""
    n_out, n_t, step = c.shape[0], max(math.ceil(span / dt), 3), 8192
    best: list[list[tuple[float, float]]] = [[] for _ in range(n_out)]
    offsets = np.arange(-1, step + 1)  # one sample of overlap on each side of a chunk
    rot = np.exp(1j * np.outer(offsets * dt, w))  # e^{j w (t - t0)}, computed once
    for k0 in range(0, n_t, step):  # chunk at t0 = k0 dt: one matmul, no trigonometry
        t = (k0 + offsets) * dt
        y = np.abs((rot @ (c * np.exp(1j * w * (k0 * dt))).T).imag + const)
        y[(t < 0) | (t > n_t * dt)] = 0.0  # keep to [0, span]; the ends stay candidates
        for j in range(n_out):
            v = y[:, j]
            loc = np.flatnonzero((v[1:-1] >= v[:-2]) & (v[1:-1] >= v[2:])) + 1
            loc = np.union1d(loc, [int(np.argmax(v))])
            top = loc[np.argsort(v[loc])[::-1][:_MAX_CANDIDATES]]
            best[j] = sorted(best[j] + [(float(v[i]), float(t[i])) for i in top],
                             reverse=True)[:_MAX_CANDIDATES]
    peak, t_peak = np.zeros(n_out), np.zeros(n_out)
    for j in range(n_out):
        for val, tc in best[j]:
            def neg(s: float, j: int = j, tc: float = tc) -> float:  # s = t - tc keeps Brent's
                t = np.array([tc + s])  # sqrt(eps)|x| floor far below dt at late times
                return -abs(float(_waveform(c[j:j + 1], w, const[j:j + 1], t)[0, 0]))

            res = minimize_scalar(neg, bounds=(-dt, dt), method="bounded", options={"xatol": 1e-6 * dt})
            val, tc = max((val, tc), (-float(res.fun), tc + float(res.x)))
            if val > peak[j]:
                peak[j], t_peak[j] = val, tc
    return peak, t_peak


def steady_state_amplitude(
    system: DelaySystem,
    signal: Sinusoids,
    input: str,
    outputs: str | Sequence[str],
    *,
    period_max: float = 10.0,
    window: float = 1000.0,
    samples_per_period: int = 128,
    max_samples: int = 2_000_000,
) -> dict[str, SteadyStateResult]:
    """Steady-state sup ``|output|`` when ``input`` is a sum of sinusoids (all other inputs 0).

    For ``w(t) = sum_i A_i sin(w_i t + phi_i)`` a stable linear system settles to
    ``sum_i |H_i| A_i sin(w_i t + phi_i + arg H_i)``, ``H_i = H(j w_i)``.

    Parameters
    ----------
    system : DelaySystem
        A stable system (not checked: an unstable one has no steady state).
    signal : Sinusoids or BandLimitedNoise
        The input (a BandLimitedNoise through its ``as_sinusoids()``).
    input, outputs : str, str or sequence of str
        Input name and output name(s).
    period_max : float, optional
        Largest common period (s) treated as commensurate (default 10 s).
    window : float, optional
        Span (s) evaluated for tones that are not commensurate (default 1000 s),
        shortened to at most ``max_samples`` samples (default 2e6).
    samples_per_period : int, optional
        Samples per period of the fastest tone before refinement (default 128).
    max_samples : int, optional
        Largest number of samples of the long window (default 2e6).

    Returns
    -------
    dict of str to SteadyStateResult
        Per output ``bound`` (the triangle bound ``sum |H_i||A_i|``) and ``peak``
        (the actual sup, see :class:`SteadyStateResult`); ``float(result[o])`` is the peak.

    Raises
    ------
    ParameterError
        For an unknown name, a signal that is not a sum of sinusoids, or a bad option.

    Notes
    -----
    One tone: ``peak = bound = |H||A|`` exactly.  Several tones: the waveform is
    sampled ``samples_per_period`` times per period of the fastest tone over one
    common period (commensurate: rational frequency ratios, common period <=
    ``period_max``) or over the long window; its largest local maxima (up to 20)
    are polished by bounded Brent: ``peak`` is the sup over that span to ~1e-9.
    """
    system = _system(system)
    if isinstance(signal, BandLimitedNoise):
        signal = signal.as_sinusoids()
    if not isinstance(signal, Sinusoids):
        raise ParameterError(invalid("signal", type(signal).__name__, "is not a sum of sinusoids",
                                     "pass quietloop.Sinusoids(amplitudes, frequencies, phases)"))
    input = _names("input", input, system.inputs, single=True)[0]
    outs = _names("outputs", outputs, system.outputs)
    _check_options(period_max, window, samples_per_period, max_samples)
    c, w, const = _phasors(system, signal, input, outs)
    bound = np.abs(c).sum(axis=1) + np.abs(const)
    if w.size == 0:
        return {o: SteadyStateResult(float(abs(const[j])), float(abs(const[j])), 0.0, True, None, 0.0)
                for j, o in enumerate(outs)}
    if w.size == 1 and not np.any(const):  # |c| sin(w t + arg c) peaks at w t + arg c = pi/2
        period = 2.0 * math.pi / float(w[0])
        t_pk = [(math.pi / 2 - float(np.angle(cj))) % math.pi / float(w[0]) for cj in c[:, 0]]
        return {o: SteadyStateResult(float(bound[j]), float(bound[j]), t_pk[j], True, period, period)
                for j, o in enumerate(outs)}
    return _sampled_sup(outs, c, w, const, bound, period_max, window, samples_per_period,
                        max_samples)


def _check_options(period_max: float, window: float, samples_per_period: int,
                   max_samples: int) -> None:
    """Refuse the options of :func:`steady_state_amplitude` that are not numbers it can use.

    Raises
    ------
    ParameterError
        For a span that is not a finite number > 0, or a sample count that is not an
        integer >= 8.
    """
    for label, value in (("period_max", period_max), ("window", window)):
        if not (_real(value) and math.isfinite(value) and value > 0):
            raise ParameterError(invalid(label, value, "must be a finite number > 0 (s)", "use e.g. 10"))
    for label, value in (("samples_per_period", samples_per_period), ("max_samples", max_samples)):
        if not (_real(value) and isinstance(value, numbers.Integral) and value >= 8):
            raise ParameterError(invalid(label, value, "must be an integer >= 8", "use e.g. 128"))


def _phasors(system: DelaySystem, signal: Sinusoids, input: str,
             outs: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(c, w, const)``: each output is ``const + Im(sum_k c[:, k] e^{j w_k t})``.

    ``c`` has shape (outputs, tones at ``w > 0``), ``const`` (outputs,): the zero-frequency
    tones' constant ``A H(0) sin(phi)``.
    """
    amp, freq, phase = (np.array(v) for v in (signal.amplitudes, signal.frequencies, signal.phases))
    H = _Evaluator(system, [input], outs)(freq)[:, :, 0].T  # (n_out, n_tones); H(0) real
    c = amp * H * np.exp(1j * phase)  # output = Im(sum_k c_k e^{j w_k t})
    dc = freq == 0
    const = c[:, dc].imag.sum(axis=1)  # zero-frequency terms: the constant A H(0) sin(phi)
    return c[:, ~dc], freq[~dc], const


def _sampled_sup(outs: list[str], c: np.ndarray, w: np.ndarray, const: np.ndarray,
                 bound: np.ndarray, period_max: float, window: float, samples_per_period: int,
                 max_samples: int) -> dict[str, SteadyStateResult]:
    """The results of :func:`steady_state_amplitude` for several tones (or one and a constant).

    Over one common period when there is one (at most ``period_max``), else over the window;
    sampled ``samples_per_period`` times per period of the fastest tone (at most
    ``max_samples`` samples) and polished (:func:`_dense_sup`).
    """
    period = _common_period(w, period_max)
    dt = 2.0 * math.pi / float(w.max()) / samples_per_period
    span = period if period is not None else min(float(window), max_samples * dt)
    if period is not None and span / dt > max_samples:
        dt = span / max_samples
    peak, t_peak = _dense_sup(c, w, const, span, dt)
    return {o: SteadyStateResult(float(bound[j]), float(min(peak[j], bound[j])), float(t_peak[j]),
                           period is not None, period, float(span))
            for j, o in enumerate(outs)}
