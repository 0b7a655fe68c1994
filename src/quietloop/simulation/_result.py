"""Result of a time-domain simulation."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from ._kernel import STATUS_DIVERGED, STATUS_NONFINITE, STATUS_OK, abs_max_halves

__all__ = ["RunSummary", "SimulationResult", "Status", "StepInfo", "envelope_growth", "late_growth",
           "step_info", "summarize"]


class Status(StrEnum):
    """How a simulation ended.  A ``str`` subclass: ``Status.OK == "ok"``.

    Examples
    --------
    >>> Status.from_code(1)
    <Status.DIVERGED: 'diverged'>
    >>> Status.OK == "ok"
    True
    """

    OK = "ok"  #: reached the final time
    DIVERGED = "diverged"  #: a state crossed the divergence threshold
    NONFINITE = "nonfinite"  #: overflow to inf/NaN

    @classmethod
    def from_code(cls, code: int) -> Status:
        """The status of the compiled kernel's integer return code.

        Parameters
        ----------
        code : int
            ``STATUS_OK``, ``STATUS_DIVERGED`` or ``STATUS_NONFINITE`` of
            :mod:`quietloop.simulation._kernel`.

        Returns
        -------
        Status
        """
        try:
            return _FROM_CODE[int(code)]
        except KeyError:
            raise ParameterError(invalid("code", code, "is not a kernel status code",
                                         f"use one of {sorted(_FROM_CODE)}")) from None


_FROM_CODE = {STATUS_OK: Status.OK, STATUS_DIVERGED: Status.DIVERGED,
              STATUS_NONFINITE: Status.NONFINITE}


def envelope_growth(time: np.ndarray, states: np.ndarray, t_start: float) -> float:
    """Exponential growth rate (1/s) of ``max_i |x_i|``: least-squares slope of its log from ``t_start``."""
    mask = time >= t_start
    mag = np.max(np.abs(states[mask]), axis=1) if states.shape[1] else np.zeros(0)
    good = mag > 0
    if good.sum() < 3:
        return float("nan")
    return float(np.polyfit(time[mask][good], np.log(mag[good]), 1)[0])


def late_growth(time: np.ndarray, states: np.ndarray) -> float:
    """Growth rate (1/s) between the peaks of ``max_i |x_i|`` in the two halves of a window.

    A bounded (stable, noise-driven) response gives about 0; a growing one the
    rate of growth.  This is a measurement of the run, not a stability verdict
    (that is :func:`quietloop.analysis._certificate._stability.loop_stability`).

    Parameters
    ----------
    time : ndarray, shape (N,)
        Times of the window, s.
    states : ndarray, shape (N, n)
        States at those times.

    Returns
    -------
    float
        NaN with fewer than 4 points, ``-inf`` for an identically zero
        response, ``inf`` when it starts from zero and then grows.
    """
    return float(late_growth_many(time, np.asarray(states)[None])[0])


def late_growth_many(time: np.ndarray, states: np.ndarray) -> np.ndarray:
    """:func:`late_growth` of many runs on the same times: ``states`` (P, N, n) -> (P,)."""
    P = states.shape[0]
    if time.size < 4:
        return np.full(P, np.nan)
    if states.shape[2] == 0:
        return np.full(P, -np.inf)
    half = -(-time.size // 2)  # np.array_split's first part
    a, b = abs_max_halves(np.ascontiguousarray(states, dtype=float), half)
    span = (time[-1] - time[0]) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.log(b / a) / span if span > 0 else np.full(P, np.inf)
    out = np.where(a == 0.0, np.inf, out)
    return np.where((a == 0.0) & (b == 0.0), -np.inf, out)


@dataclass(frozen=True)
class RunSummary:
    """What a run did over a window: sup of each signal, growth, status.

    Attributes
    ----------
    status : Status
        How the run ended.
    window : tuple of float
        ``(t_start, t_stop)`` in seconds, as asked.
    sup : mapping of str to float
        ``max |signal|`` over the window for each summarised signal (NaN when
        the run did not reach the window).
    growth_rate : float
        1/s.  For a finished run, :func:`late_growth` over the window; for a
        failed one, the fitted growth of ``max |x|`` over the last half of what
        was run (:func:`envelope_growth`).
    t_end : float
        Time reached, s.
    message : str
        One sentence on how the run ended.
    """

    status: Status
    window: tuple[float, float]
    sup: Mapping[str, float]
    growth_rate: float
    t_end: float
    message: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "sup", MappingProxyType(dict(self.sup)))

    @property
    def ok(self) -> bool:
        """True when the run reached its final time."""
        return self.status is Status.OK

    def sups(self, prefix: str, count: int) -> list[float]:
        """``[sup[prefix0], ..., sup[prefix{count-1}]]``, e.g. ``sups("e", 4)``.

        Parameters
        ----------
        prefix : str
            Signal name without its index, e.g. ``"z"`` or ``"e"``.
        count : int
            Number of indexed signals.

        Returns
        -------
        list of float
        """
        return [self.sup[f"{prefix}{i}"] for i in range(count)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (status as its string)."""
        return {"status": str(self.status), "window": list(self.window), "sup": dict(self.sup),
                "growth_rate": self.growth_rate, "t_end": self.t_end, "message": self.message}


def summarize(time: np.ndarray, states: np.ndarray, signals: Mapping[str, np.ndarray],
              status: Status, t_end: float, window: tuple[float, float],
              message: str = "") -> RunSummary:
    """Summarise raw run arrays over a window (what :meth:`SimulationResult.summary` does).

    Parameters
    ----------
    time : ndarray, shape (N,)
        Saved times, s.
    states : ndarray, shape (N, n)
        Saved states.
    signals : mapping of str to ndarray
        Signals to take the sup of, each of shape (N,).
    status : Status
        How the run ended.
    t_end : float
        Time reached, s.
    window : (float, float)
        ``(t_start, t_stop)``, s.
    message : str, optional
        How the run ended, in words.

    Returns
    -------
    RunSummary
    """
    t0, t1 = float(window[0]), float(window[1])
    mask = (time >= t0 - 1e-12) & (time <= t1 + 1e-12)
    reached = status is Status.OK and bool(np.any(mask))
    sup = {name: float(np.max(np.abs(np.asarray(v)[mask]))) if reached else float("nan")
           for name, v in signals.items()}
    if status is Status.OK:
        growth = late_growth(time[mask], states[mask])
    else:
        growth = envelope_growth(time, states, time[-1] / 2 if time.size else 0.0)
    return RunSummary(status=Status(status), window=(t0, t1), sup=sup, growth_rate=growth,
                      t_end=float(t_end), message=message)


@dataclass(frozen=True)
class StepInfo:
    """Step-response figures of one signal over a window (:func:`step_info`).

    Times are measured from the start of the window (the time of the step).

    Attributes
    ----------
    signal : str
        The output or state measured.
    t_start : float
        Start of the window, s (absolute time of the run).
    peak : float
        ``max |y|`` over the window.
    peak_time : float
        When ``|y|`` is largest (the first such sample), s after ``t_start``.
    settling_time : float
        First time after which ``|y - final_value| <= band`` until the end of the window, s
        after ``t_start`` (the crossing of the band's edge, linearly interpolated between
        the samples around it; 0 when the signal never leaves the band); ``inf`` when the
        signal ends outside the band.
    settled : bool
        True when the signal is inside the band from ``settling_time`` to the end of the
        window and entered it before that end.
    overshoot : float
        Percent by which ``y`` goes beyond ``final_value`` in the direction of the step,
        relative to the step's size ``|final_value - initial_value|``; NaN for a step of
        size 0.
    undershoot : float
        Percent by which ``y`` goes below ``initial_value`` against the direction of the
        step, relative to the same size; NaN for a step of size 0.
    final_value : float
        The steady-state value measured against (the last sample unless given).
    initial_value : float
        The value at the start of the window.
    band : float
        The absolute half-width of the settling band used.
    """

    signal: str
    t_start: float
    peak: float
    peak_time: float
    settling_time: float
    settled: bool
    overshoot: float
    undershoot: float
    final_value: float
    initial_value: float
    band: float

    def to_dict(self) -> dict[str, Any]:
        """Every field, as JSON-able Python values (``inf`` and NaN as floats).

        Returns
        -------
        dict
        """
        return {"signal": self.signal, "t_start": self.t_start, "peak": self.peak,
                "peak_time": self.peak_time, "settling_time": self.settling_time,
                "settled": self.settled, "overshoot": self.overshoot,
                "undershoot": self.undershoot, "final_value": self.final_value,
                "initial_value": self.initial_value, "band": self.band}


def _real_option(name: str, value: Any, fix: str) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(invalid(name, value, "is not a real number", fix))
    if not np.isfinite(value):
        raise ParameterError(invalid(name, value, "is not finite", fix))
    return float(value)


def step_info(time: np.ndarray, y: np.ndarray, signal: str = "y", band: float = 0.02,
              relative: bool = True, final: float | None = None) -> StepInfo:
    """Peak, settling time and overshoot of a sampled step response (as MATLAB's stepinfo).

    Parameters
    ----------
    time : ndarray, shape (N,)
        Increasing sample times, s; the first is the time of the step.
    y : ndarray, shape (N,)
        The response at those times.
    signal : str, optional
        Name of the signal, for the result.
    band : float, optional
        Half-width of the settling band (default 0.02), > 0.
    relative : bool, optional
        True (default): ``band`` is a fraction of ``|final|`` (of the peak ``max |y|`` when
        ``final`` is 0, as MATLAB's stepinfo does); False: in the units of ``y``.
    final : float, optional
        Steady-state value to settle to (default: the last sample, so that a response still
        moving at the end shows a settling time near the end; give the known steady state
        to test settling against it).

    Returns
    -------
    StepInfo

    Raises
    ------
    ParameterError
        For fewer than 2 samples, non-finite samples, a ``band`` that is not a positive
        number, a non-bool ``relative`` or a non-finite ``final``.
    """
    t = np.asarray(time, dtype=float).reshape(-1)
    v = np.asarray(y, dtype=float).reshape(-1)
    if t.size < 2 or t.size != v.size:
        raise ParameterError(invalid("time, y", (t.size, v.size), "need at least 2 samples each, "
                                     "as many of one as of the other",
                                     "give a window holding several saved points"))
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ParameterError(invalid(signal, "non-finite samples", "cannot be measured",
                                     "measure a run that stayed finite (status 'ok')"))
    width = _real_option("band", band, "pass e.g. band=0.02 (2 %)")
    if width <= 0:
        raise ParameterError(invalid("band", band, "must be > 0", "pass e.g. band=0.02 (2 %)"))
    if not isinstance(relative, bool | np.bool_):
        raise ParameterError(invalid("relative", relative, "is not a bool",
                                     "pass relative=True (band as a fraction) or False (absolute)"))
    y_final = float(v[-1]) if final is None else _real_option("final", final,
                                                               "pass the steady-state value")
    y_init = float(v[0])
    mag = np.abs(v)
    k_peak = int(np.argmax(mag))
    peak = float(mag[k_peak])
    if relative:
        width *= abs(y_final) if y_final != 0 else peak
    outside = np.flatnonzero(np.abs(v - y_final) > width)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == v.size - 1:
        settling = float("inf")
    else:
        j = int(outside[-1])  # last sample outside; j + 1 is inside, and all after it
        edge = y_final + width * np.sign(v[j] - y_final)
        frac = (v[j] - edge) / (v[j] - v[j + 1])
        settling = float(t[j] + frac * (t[j + 1] - t[j]) - t[0])
    size = y_final - y_init
    if size == 0:
        over = under = float("nan")
    else:
        direction = np.sign(size)
        over = 100.0 * max(0.0, float(np.max(direction * (v - y_final)))) / abs(size)
        under = 100.0 * max(0.0, float(np.max(-direction * (v - y_init)))) / abs(size)
    return StepInfo(signal=signal, t_start=float(t[0]), peak=peak, peak_time=float(t[k_peak] - t[0]),
                    settling_time=settling, settled=bool(np.isfinite(settling) and
                                                         t[0] + settling < t[-1]),
                    overshoot=over, undershoot=under, final_value=y_final, initial_value=y_init,
                    band=float(width))


@dataclass(frozen=True)
class SimulationResult:
    """Named signals of a simulation on a fixed grid.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Saved times in seconds.
    outputs : dict of str to ndarray
        Every output of the system, each of shape (N,).
    states : ndarray, shape (N, n)
        Saved states.
    state_names : tuple of str
        Names of the state columns.
    status : Status
        ``Status.OK``, ``Status.DIVERGED`` (a state crossed ``threshold``) or
        ``Status.NONFINITE`` (overflow to inf/NaN); equal to the strings
        ``"ok"``, ``"diverged"``, ``"nonfinite"``.  On failure the arrays stop at
        the last saved point before the crossing.
    t_end : float
        Time actually reached (the crossing time when not ``"ok"``).
    t_final : float
        Requested final time.
    dt : float
        Integration step in seconds.
    threshold : float
        Divergence threshold on ``max |x_i|``.
    meta : dict
        Free-form details (inputs, step choice).
    path : str
        ``"split"`` (forced response taken out of the step) or ``"direct"``; see
        :func:`quietloop.simulation.simulate`.
    """

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    states: np.ndarray
    state_names: tuple[str, ...]
    status: Status
    t_end: float
    t_final: float
    dt: float
    threshold: float
    meta: dict[str, Any] = field(default_factory=dict)
    path: str = "direct"

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status(self.status))

    @property
    def ok(self) -> bool:
        """True when the run reached ``t_final`` without diverging."""
        return self.status is Status.OK

    @property
    def message(self) -> str:
        """One sentence on how the run ended."""
        if self.ok:
            return f"reached t = {self.t_final:g} s with dt = {self.dt:.3g} s"
        return (
            f"{self.status}: max |x| exceeded {self.threshold:.3g} at t = {self.t_end:.6g} s "
            f"(of {self.t_final:g} s requested)"
        )

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.outputs:
            return self.outputs[name]
        if name in self.state_names:
            return self.states[:, self.state_names.index(name)]
        raise ParameterError(
            invalid("name", name, "is neither an output nor a state",
                    f"use one of {sorted(self.outputs)}")
        )

    def window(self, t_start: float, t_stop: float | None = None) -> np.ndarray:
        """Boolean mask of the saved times in ``[t_start, t_stop]``.

        Parameters
        ----------
        t_start : float
            Start of the window, s.
        t_stop : float, optional
            End of the window, s (default: the last saved time).
        """
        stop = self.time[-1] if t_stop is None else t_stop
        return (self.time >= t_start - 1e-12) & (self.time <= stop + 1e-12)

    def sup(self, name: str, t_start: float = 0.0, t_stop: float | None = None) -> float:
        """Maximum of ``|signal|`` over a time window.

        Parameters
        ----------
        name : str
            Output or state name.
        t_start, t_stop : float
            Window in seconds (default: from ``t_start`` to the end).

        Returns
        -------
        float
            NaN when the window holds no saved point.
        """
        mask = self.window(t_start, t_stop)
        if not np.any(mask):
            return float("nan")
        return float(np.max(np.abs(self[name][mask])))

    def stepinfo(self, signal: str, band: float = 0.02, relative: bool = True,
                 final: float | None = None,
                 window: tuple[float, float | None] | None = None) -> StepInfo:
        """Peak, settling time and overshoot of one signal's step response (:class:`StepInfo`).

        As MATLAB's ``stepinfo``: the settling time is the first time after which
        ``|y - final| <= band`` until the end of the window, the band relative to
        ``|final|`` (to the peak when ``final`` is 0) or absolute.  On the saved samples
        (``save_every`` coarsens them), the band's crossing interpolated linearly.

        Parameters
        ----------
        signal : str
            Output or state name.
        band : float, optional
            Half-width of the settling band (default 0.02: 2 % of ``|final|``).
        relative : bool, optional
            True (default): ``band`` is a fraction of ``|final|``; False: absolute.
        final : float, optional
            Steady-state value (default: the signal's last saved value in the window).
        window : (float, float or None), optional
            ``(t_start, t_stop)`` in seconds (default the whole run); ``t_start`` is the time
            of the step, and the times reported are measured from it (for a
            :class:`~quietloop._model._signal_events.Step` at ``t0``, pass ``window=(t0, None)``).

        Returns
        -------
        StepInfo

        Raises
        ------
        ParameterError
            For an unknown signal, a window holding fewer than 2 saved points, or a bad
            ``band``, ``relative`` or ``final``.
        """
        values = self[signal]
        if window is not None and (isinstance(window, str) or np.ndim(window) != 1 or len(window) != 2):
            raise ParameterError(invalid("window", window, "is not a (t_start, t_stop) pair",
                                         "pass e.g. window=(1.0, None) for a step at t = 1 s"))
        t0, t1 = (float(self.time[0]), None) if window is None else window
        mask = self.window(t0, t1)
        if np.count_nonzero(mask) < 2:
            raise ParameterError(invalid("window", window, "holds fewer than 2 saved points",
                                         f"use a window inside [0, {self.t_end:g}] s"))
        return step_info(self.time[mask], values[mask], signal, band, relative, final)

    def growth_rate(self, t_start: float | None = None) -> float:
        """Exponential growth rate of ``max |x_i|`` (1/s), by a least-squares fit of its log.

        Parameters
        ----------
        t_start : float, optional
            Start of the fitted window (default: the last half of the run).

        Returns
        -------
        float
            Positive for a growing solution.
        """
        t0 = self.time[-1] / 2 if t_start is None else t_start
        return envelope_growth(self.time, self.states, t0)

    def summary(self, window: tuple[float, float] | None = None,
                signals: Sequence[str] | None = None) -> RunSummary:
        """Sup of each signal, growth rate and status over a window.

        Parameters
        ----------
        window : (float, float), optional
            ``(t_start, t_stop)`` in seconds (default: the last half of
            ``t_final``).
        signals : sequence of str, optional
            Outputs or states to take the sup of (default: every output).

        Returns
        -------
        RunSummary
        """
        win = (self.t_final / 2, self.t_final) if window is None else window
        names = list(self.outputs) if signals is None else list(signals)
        return summarize(self.time, self.states, {n: self[n] for n in names}, self.status,
                         self.t_end, (float(win[0]), float(win[1])), self.message)

    def to_csv(self, path: str | Path, signals: list[str] | None = None) -> Path:
        """Write time and signals as CSV (header row of names).

        Parameters
        ----------
        path : str or Path
            Output file.
        signals : list of str, optional
            Columns to write (default: every output).

        Returns
        -------
        Path
        """
        names = list(self.outputs) if signals is None else list(signals)
        path = Path(path)
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["t", *names])
            cols = np.column_stack([self.time] + [self[n] for n in names])
            writer.writerows(cols.tolist())
        return path

    def plot(self, signals: list[str] | None = None, ax: Any = None, t_start: float = 0.0) -> Any:
        """Plot signals against time.

        Parameters
        ----------
        signals : list of str, optional
            Signals to draw (default: every output).
        ax : matplotlib Axes, optional
            Axes to draw on (a new figure otherwise).
        t_start : float
            Draw only from this time on.

        Returns
        -------
        matplotlib.axes.Axes
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(8, 4))
        mask = self.time >= t_start
        for name in signals or list(self.outputs):
            ax.plot(self.time[mask], self[name][mask], label=name, lw=1)
        ax.set_xlabel("t [s]")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
        if not self.ok:
            ax.set_title(self.message, fontsize="small", color="C3")
        return ax
