"""Frequency-domain analysis of delay systems: responses, steady states, worst cases in a band.

Exact delay factors ``e^{-j omega tau}`` throughout (no Padé).  For a
:class:`~quietloop._systems._systems.DelaySystem` with ``P(s) = C (sI - A)^{-1} B + D`` split
into the blocks of the external and the delay channels,

.. math::

    H(j\\omega) = P_{11} + P_{12} \\Delta (I - P_{22} \\Delta)^{-1} P_{21},
    \\qquad \\Delta = \\operatorname{diag}(e^{-j\\omega\\tau_i}),

evaluated for all frequencies at once (linear solves batched over stacked
``(len(omega), n, n)`` arrays), under :func:`frequency_response`,
:func:`steady_state_amplitude` and :func:`worst_case_band`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ..._errors import ParameterError, ShapeError, invalid
from ..._lib import reject_bool
from ..._model import BandLimitedNoise, Sinusoids
from ..._systems import DelaySystem

__all__ = [
    "BandWorstCaseResult",
    "FrequencyResult",
    "SteadyStateResult",
    "frequency_response",
    "steady_state_amplitude",
    "worst_case_band",
]

_CHUNK = 4096  # frequencies per batched solve (bounds the memory of the stacked arrays)
_MAX_CANDIDATES = 20  # local extrema refined per output in worst_case_band


# ----------------------------------------------------------------- validation
def _system(system: Any) -> DelaySystem:
    if not isinstance(system, DelaySystem):
        raise ParameterError(invalid("system", type(system).__name__, "is not a DelaySystem",
                                     "pass a quietloop._systems._systems.DelaySystem (e.g. scenario.loop())"))
    return system


def _names(label: str, value: Any, valid: Sequence[str], single: bool = False) -> list[str]:
    """``value`` (a name or, unless ``single``, a list of names) as a list, checked against ``valid``."""
    names = [value] if isinstance(value, str) else None if single else value
    try:
        names = list(names)
    except TypeError:
        names = None
    if not names or not all(isinstance(n, str) for n in names):
        what = "one signal name" if single else "a signal name or a non-empty list of names"
        raise ParameterError(invalid(label, value, f"is not {what}", f"use names among {list(valid)}"))
    if unknown := [n for n in names if n not in valid]:
        raise ParameterError(invalid(label, value, f"has the unknown name(s) {unknown}",
                                     f"use names among {list(valid)}"))
    return names


def _real(value: Any) -> bool:  # a real number, not a bool
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _omega(omega: Any) -> np.ndarray:
    reject_bool("omega", omega, "pass frequencies in rad/s")
    if isinstance(omega, str | bytes):
        raise ParameterError(invalid("omega", omega, "is not an array of real numbers",
                                     "pass frequencies in rad/s"))
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid("omega", omega, "is not an array of real numbers",
                                     "pass frequencies in rad/s")) from exc
    if w.ndim > 1 or w.size == 0:
        raise ShapeError(invalid("omega", w.tolist(), "is not a non-empty 1-D array",
                                 "pass a 1-D array of frequencies"))
    w = np.atleast_1d(w)
    bad = ~np.isfinite(w) | (w <= 0)
    if np.any(bad):
        raise ParameterError(invalid("omega", w[bad][:5].tolist(), "has frequencies that are not finite "
                                     "and > 0 (rad/s)", "use e.g. numpy.geomspace(1, 1e4, 500)"))
    return w


# -------------------------------------------------------- batched evaluation
class _Evaluator:
    """``H(j omega)`` of a system restricted to some inputs and outputs, counting evaluations."""

    def __init__(self, system: DelaySystem, inputs: list[str], outputs: list[str]) -> None:
        self.system = system.select(inputs=inputs, outputs=outputs)
        self.calls = 0  # number of frequencies evaluated

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """Response at ``omega`` (rad/s, >= 0), shape (len(omega), p, m)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        self.calls += w.size
        return self.system.transfer_matrix(w)


# ----------------------------------------------------------- frequency response
@dataclass(frozen=True, eq=False)
class FrequencyResult:
    """Frequency response between named signals.

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Angular frequencies in rad/s.
    response : ndarray of complex, shape (N, n_out, n_in)
        ``H(j omega)``, exact delays included.
    inputs, outputs : tuple of str
        Names of the columns and rows of ``response``.
    """

    omega: np.ndarray
    response: np.ndarray
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def __post_init__(self) -> None:
        for key in ("omega", "response"):
            object.__setattr__(self, key, np.array(getattr(self, key)))
            getattr(self, key).setflags(write=False)

    def _column(self, output: str, input: str | None) -> np.ndarray:
        if output not in self.outputs:
            raise ParameterError(invalid("output", output, "is not in this result",
                                         f"use one of {list(self.outputs)}"))
        if input is None:
            if len(self.inputs) != 1:
                raise ParameterError(invalid("input", None, f"is ambiguous: the result has inputs "
                                             f"{list(self.inputs)}", "name the input"))
            input = self.inputs[0]
        if input not in self.inputs:
            raise ParameterError(invalid("input", input, "is not in this result",
                                         f"use one of {list(self.inputs)}"))
        return self.response[:, self.outputs.index(output), self.inputs.index(input)]

    def magnitude(self, output: str, input: str | None = None) -> np.ndarray:
        """``|H(j omega)|`` from ``input`` to ``output``.

        Parameters
        ----------
        output : str
            Output name.
        input : str, optional
            Input name (optional when the response has one input).

        Returns
        -------
        ndarray
            One value per frequency.
        """
        return np.abs(self._column(output, input))

    def phase(self, output: str, input: str | None = None, *, unwrap: bool = True) -> np.ndarray:
        """``arg H(j omega)`` in rad from ``input`` to ``output``.

        Parameters
        ----------
        output : str
            Output name.
        input : str, optional
            Input name (optional when the response has one input).
        unwrap : bool
            Unwrap along omega (default), else in ``(-pi, pi]``.

        Returns
        -------
        ndarray
            One value per frequency.
        """
        ang = np.angle(self._column(output, input))
        return np.unwrap(ang) if unwrap else ang

    def plot(self, ax: Any = None, outputs: Sequence[str] | None = None) -> Any:
        """Log-log magnitude ``|H(j omega)|`` against omega, one line per input/output pair.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).
        outputs : sequence of str, optional
            Outputs to draw (default: all).

        Returns
        -------
        matplotlib Axes
        """
        chosen = _names("outputs", list(self.outputs) if outputs is None else outputs, self.outputs)
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots()
        for out in chosen:
            for inp in self.inputs:
                ax.loglog(self.omega, self.magnitude(out, inp), label=f"{inp} → {out}")
        ax.set_xlabel("angular frequency ω (rad/s)")
        ax.set_ylabel("gain |H(jω)| (output units per input unit)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        return ax


def frequency_response(
    system: DelaySystem, omega: Any, input: str | Sequence[str], output: str | Sequence[str]
) -> FrequencyResult:
    """Frequency response ``H(j omega)`` from named inputs to named outputs, exact delays.

    Parameters
    ----------
    system : DelaySystem
        The system, e.g. ``scenario.loop()``.
    omega : array_like
        Angular frequencies in rad/s, each finite and > 0.
    input, output : str or sequence of str
        Input and output names of ``system``.

    Returns
    -------
    FrequencyResult
        ``response`` has shape (len(omega), len(outputs), len(inputs)).

    Raises
    ------
    ParameterError
        For a frequency that is not finite and > 0, an unknown name (the
        message lists the valid ones), or a frequency on an imaginary-axis pole.

    Notes
    -----
    The solves are batched (stacked ``numpy.linalg.solve``, 4096 frequencies at a
    time) and only the requested channels are formed; the result equals
    :meth:`DelaySystem.frequency_response` up to round-off.
    """
    system = _system(system)
    w = _omega(omega)
    ins = _names("input", input, system.inputs)
    outs = _names("output", output, system.outputs)
    return FrequencyResult(w, _Evaluator(system, ins, outs)(w), tuple(ins), tuple(outs))


# ------------------------------------------------------------- steady state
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
    for label, value in (("period_max", period_max), ("window", window)):
        if not (_real(value) and math.isfinite(value) and value > 0):
            raise ParameterError(invalid(label, value, "must be a finite number > 0 (s)", "use e.g. 10"))
    for label, value in (("samples_per_period", samples_per_period), ("max_samples", max_samples)):
        if not (_real(value) and isinstance(value, numbers.Integral) and value >= 8):
            raise ParameterError(invalid(label, value, "must be an integer >= 8", "use e.g. 128"))
    amp, freq, phase = (np.array(v) for v in (signal.amplitudes, signal.frequencies, signal.phases))
    H = _Evaluator(system, [input], outs)(freq)[:, :, 0].T  # (n_out, n_tones); H(0) real
    c = amp * H * np.exp(1j * phase)  # output = Im(sum_k c_k e^{j w_k t})
    dc = freq == 0
    const = c[:, dc].imag.sum(axis=1)  # zero-frequency terms: the constant A H(0) sin(phi)
    c, w = c[:, ~dc], freq[~dc]
    bound = np.abs(c).sum(axis=1) + np.abs(const)
    if w.size == 0:
        return {o: SteadyStateResult(float(abs(const[j])), float(abs(const[j])), 0.0, True, None, 0.0)
                for j, o in enumerate(outs)}
    if w.size == 1 and not np.any(const):  # |c| sin(w t + arg c) peaks at w t + arg c = pi/2
        period = 2.0 * math.pi / float(w[0])
        t_pk = [(math.pi / 2 - float(np.angle(cj))) % math.pi / float(w[0]) for cj in c[:, 0]]
        return {o: SteadyStateResult(float(bound[j]), float(bound[j]), t_pk[j], True, period, period)
                for j, o in enumerate(outs)}
    period = _common_period(w, period_max)
    dt = 2.0 * math.pi / float(w.max()) / samples_per_period
    span = period if period is not None else min(float(window), max_samples * dt)
    if period is not None and span / dt > max_samples:
        dt = span / max_samples
    peak, t_peak = _dense_sup(c, w, const, span, dt)
    return {o: SteadyStateResult(float(bound[j]), float(min(peak[j], bound[j])), float(t_peak[j]),
                           period is not None, period, float(span))
            for j, o in enumerate(outs)}


# --------------------------------------------------------------- worst case
@dataclass(frozen=True)
class BandWorstCaseResult:
    """Largest and smallest gain ``|H_{input -> output}(j omega)|`` over a band.

    Attributes
    ----------
    band : tuple of float
        ``(lo, hi)`` in rad/s.
    input, outputs : str, tuple of str
        Signal names.
    omega_worst, gain_worst : dict of str to float
        Per output, the frequency (rad/s) of the largest gain and that gain.
    omega_min, gain_min : dict of str to float
        Per output, the frequency of the smallest gain (the deepest notch) and that gain.
    evaluations : int
        Frequencies at which ``H`` was evaluated (grid + refinements, all outputs).
    grid_points : int
        Size of the initial grid.
    tol : float
        Relative tolerance on the extremal frequencies.
    """

    band: tuple[float, float]
    input: str
    outputs: tuple[str, ...]
    omega_worst: dict[str, float]
    gain_worst: dict[str, float]
    omega_min: dict[str, float]
    gain_min: dict[str, float]
    evaluations: int
    grid_points: int
    tol: float

    def format(self) -> str:
        """Text table: one line per output."""
        lo, hi = self.band
        lines = [f"{self.input} -> output over [{lo:g}, {hi:g}] rad/s",
                 f"{'output':>8} {'max gain':>12} {'at (rad/s)':>12} {'min gain':>12} {'at (rad/s)':>12}"]
        lines += [f"{o:>8} {self.gain_worst[o]:12.5g} {self.omega_worst[o]:12.6g} "
                  f"{self.gain_min[o]:12.5g} {self.omega_min[o]:12.6g}" for o in self.outputs]
        return "\n".join(lines)


def check_band(band: Any) -> tuple[float, float]:
    fix = "give band=(lo, hi) in rad/s with 0 < lo < hi, both finite"
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError) as exc:
        raise ParameterError(invalid("band", band, "is not a pair of numbers", fix)) from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ParameterError(invalid("band", band, "has a non-finite end", fix))
    if lo <= 0:
        raise ParameterError(invalid("band", band, f"starts at {lo:g} <= 0 rad/s", fix))
    if lo == hi:
        raise ParameterError(invalid("band", band, "is empty (lo == hi)", fix))
    if lo > hi:
        raise ParameterError(invalid("band", band, "is inverted (lo > hi)", f"{fix}: swap the ends"))
    return lo, hi


def _grid(system: DelaySystem, lo: float, hi: float, max_points: int) -> np.ndarray:
    """Log grid: >= 200 points, >= 50 per decade, step <= 2 pi / (20 tau_max), plus the
    imaginary parts of the eigenvalues of A that fall in the band."""
    count = max(200, math.ceil(50 * math.log10(hi / lo)) + 1)
    if system.n_delays:
        dw = 2.0 * math.pi / (20.0 * float(np.max(system.tau)))
        if dw < hi:  # largest step of a log grid is its last: hi (1 - (lo/hi)^(1/(N-1)))
            count = max(count, math.ceil(math.log(hi / lo) / -math.log1p(-dw / hi)) + 1)
    if count > max_points:
        raise ParameterError(invalid("band", (lo, hi), f"needs {count} grid points (> max_points="
                                     f"{max_points}) to resolve the delay phase", "narrow the band"))
    grid = np.geomspace(lo, hi, count)
    grid[0], grid[-1] = lo, hi
    if system.n_states:
        im = np.abs(np.linalg.eigvals(system.A).imag)
        grid = np.union1d(grid, im[(im > lo) & (im < hi)])
    return grid


#: local grid of a refinement round of :func:`worst_case_band` (the bracket shrinks by
#: (ZOOM_POINTS - 1) / 2 a round) and the most rounds
ZOOM_POINTS = 33
ZOOM_ROUNDS = 8


def _candidates(grid: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The best sampled local minima of ``v`` (band ends included, the grid minimum always)."""
    n = v.size
    inner = np.flatnonzero((v[1:-1] < v[:-2]) & (v[1:-1] <= v[2:])) + 1
    ends = [k for k, nb in ((0, 1), (n - 1, n - 2)) if v[k] < v[nb]]
    cand = np.union1d(np.concatenate([inner, ends]).astype(int), [int(np.argmin(v))])
    return cand[np.argsort(v[cand], kind="stable")[:_MAX_CANDIDATES]]


def _refine_all(ev: _Evaluator, grid: np.ndarray, m2: np.ndarray, tol: float,
                notches: bool = True) -> list[tuple[float, float, float, float]]:
    """Per output ``(omega_max, gain_max, omega_min, gain_min)``, every extremum refined at once.

    Each candidate's bracket (its two grid neighbours) is zoomed: ``ZOOM_POINTS`` points, the
    best of them and its neighbours the next bracket, until the bracket is ``tol * omega``
    wide; all brackets of all outputs in one evaluation per round.  A last parabolic step
    through the best point and its neighbours lands on a smooth extremum of ``|H|^2`` (exactly
    on a notch, where ``|H|^2`` is quadratic).
    """
    n, outs = m2.shape
    jobs = []  # (output, sign, lo, hi, centre)
    best: dict[tuple[int, float], tuple[float, float]] = {}
    for j in range(outs):
        for sign in (-1.0, 1.0) if notches else (-1.0,):
            v = sign * m2[:, j]
            cand = _candidates(grid, v)
            best[(j, sign)] = (float(v[cand[0]]), float(grid[cand[0]]))
            for k in cand:
                jobs.append((j, sign, grid[max(k - 1, 0)], grid[min(k + 1, n - 1)], grid[k]))
    jobs = [job for job in jobs if job[3] > job[2]]
    if jobs:
        out_j = np.array([job[0] for job in jobs])
        sign = np.array([job[1] for job in jobs])
        lo = np.array([job[2] for job in jobs], dtype=float)
        hi = np.array([job[3] for job in jobs], dtype=float)
        width = tol * np.array([job[4] for job in jobs], dtype=float)
        frac = np.linspace(0.0, 1.0, ZOOM_POINTS)
        rows = np.arange(len(jobs))

        def values(pts: np.ndarray) -> np.ndarray:
            h = ev(pts.reshape(-1))  # (points, outputs, 1)
            m = np.abs(h[:, :, 0]).reshape(*pts.shape, outs) ** 2
            return sign[:, None] * m[rows, :, out_j]

        for _ in range(ZOOM_ROUNDS):
            pts = lo[:, None] + (hi - lo)[:, None] * frac[None, :]
            v = values(pts)
            k = np.argmin(v, axis=1)
            step = (hi - lo) / (ZOOM_POINTS - 1)
            centre = pts[rows, k]
            for r in rows:
                key = (int(out_j[r]), float(sign[r]))
                if v[r, k[r]] < best[key][0]:
                    best[key] = (float(v[r, k[r]]), float(centre[r]))
            lo, hi = np.maximum(centre - step, lo), np.minimum(centre + step, hi)
            if np.all(hi - lo <= 2 * width):
                break
        # the parabola through (centre - step, centre, centre + step)
        left, mid, right = lo, 0.5 * (lo + hi), hi
        three = values(np.stack([left, mid, right], axis=1))
        d = 0.5 * (hi - lo)
        curv = three[:, 0] - 2 * three[:, 1] + three[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(curv > 0, 0.5 * d * (three[:, 0] - three[:, 2]) / curv, 0.0)
        x = np.clip(mid + np.nan_to_num(shift), lo, hi)
        vx = values(x[:, None])[:, 0]
        for r in rows:
            key = (int(out_j[r]), float(sign[r]))
            for val, at in ((three[r, 1], mid[r]), (vx[r], x[r])):
                if val < best[key][0]:
                    best[key] = (float(val), float(at))
    out = []
    for j in range(outs):
        (vmax, wmax), (vmin, wmin) = best[(j, -1.0)], best.get((j, 1.0), (math.nan, math.nan))
        out.append((wmax, math.sqrt(max(-vmax, 0.0)), wmin, math.sqrt(max(vmin, 0.0))))
    return out


def worst_case_band(
    system: DelaySystem,
    band: tuple[float, float],
    input: str,
    outputs: str | Sequence[str],
    *,
    tol: float = 1e-4,
    max_points: int = 2_000_000,
    notches: bool = True,
) -> BandWorstCaseResult:
    """Largest gain ``max_{lo <= omega <= hi} |H_{input -> output}(j omega)|`` per output,
    and the smallest (the deepest notch).

    Parameters
    ----------
    system : DelaySystem
        The system.
    band : tuple of float
        ``(lo, hi)`` in rad/s, ``0 < lo < hi``, both finite.
    input, outputs : str, str or sequence of str
        Input name and output name(s).
    tol : float, optional
        Relative tolerance on the frequency of each extremum (default 1e-4),
        in ``(0, 0.1)``; below ~1e-8 Brent's own floor ``sqrt(eps) |omega|`` applies.
    max_points : int, optional
        Largest initial grid accepted (default 2e6).
    notches : bool, optional
        Also refine the smallest gains (default); False leaves ``omega_min`` and ``gain_min``
        NaN and costs about half (an optimizer that needs the peaks only).

    Returns
    -------
    BandWorstCaseResult

    Raises
    ------
    ParameterError
        For a band that is empty (lo == hi), inverted (lo > hi), starts at or
        below 0 or is not finite (the message names ``band`` and its value);
        an unknown name; or a bad ``tol``.

    Notes
    -----
    1. Grid: log-spaced, >= 200 points, >= 50 per decade and a step
       ``<= 2 pi / (20 tau_max)`` (>= 20 points per 2 pi of the fastest delay
       phase rotation ``omega tau_max``), plus the imaginary parts of the
       eigenvalues of ``A`` in the band (the delay-free resonances); one batched call.
    2. Refinement: per output, the 20 largest local maxima of the sampled
       ``|H|^2`` (band ends included, and always the grid maximum) are zoomed on the
       bracket of their two grid neighbours: 33 points, the best and its neighbours
       the next bracket, until it is ``tol * omega`` wide (all brackets of all outputs
       in one batched call per round), then one parabolic step through the best
       point and its neighbours; so the extremal frequency is known to ``tol``
       relative.  Notches: the same on ``|H|^2``, smooth (quadratic) at a zero of H,
       where the parabolic step is exact.  A smooth peak's gain is then accurate to
       ~``(tol omega / half-width)^2 / 2``.

    A peak narrower than the grid step that is not the largest sample of its
    bracket could still be missed (the eigenvalue points guard the resonances of A).
    """
    system = _system(system)
    lo, hi = check_band(band)
    input = _names("input", input, system.inputs, single=True)[0]
    outs = _names("outputs", outputs, system.outputs)
    if not _real(tol) or not 0 < tol < 0.1:
        raise ParameterError(invalid("tol", tol, "must be a number in (0, 0.1)", "use e.g. 1e-4"))
    ev = _Evaluator(system, [input], outs)
    grid = _grid(system, lo, hi, max_points)
    m2 = np.abs(ev(grid)[:, :, 0]) ** 2
    w_max, g_max, w_min, g_min = {}, {}, {}, {}
    for o, (a, b, c, d) in zip(outs, _refine_all(ev, grid, m2, float(tol), bool(notches)),
                               strict=True):
        w_max[o], g_max[o], w_min[o], g_min[o] = a, b, c, d
    return BandWorstCaseResult((lo, hi), input, tuple(outs), w_max, g_max, w_min, g_min,
                         ev.calls, int(grid.size), float(tol))
