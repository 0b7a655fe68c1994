"""Result of a time-domain simulation."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError, invalid

__all__ = ["SimulationResult", "envelope_growth", "late_growth"]


def envelope_growth(time: np.ndarray, states: np.ndarray, t_start: float) -> float:
    """Exponential growth rate (1/s) of max_i |x_i|: least-squares slope of its log from ``t_start``."""
    mask = time >= t_start
    mag = np.max(np.abs(states[mask]), axis=1) if states.shape[1] else np.zeros(0)
    good = mag > 0
    if good.sum() < 3:
        return float("nan")
    return float(np.polyfit(time[mask][good], np.log(mag[good]), 1)[0])


def late_growth(time: np.ndarray, states: np.ndarray) -> float:
    """Growth rate (1/s) between the peaks of max_i |x_i| in the two halves of a window.

    A bounded (stable, noise-driven) response gives about 0; a growing one the
    rate of growth.  Used to call a finished run stable or not.
    """
    if time.size < 4 or states.shape[1] == 0:
        return 0.0
    mag = np.max(np.abs(states), axis=1)
    first, second = np.array_split(mag, 2)
    span = (time[-1] - time[0]) / 2
    if first.max() == 0 or span <= 0:
        return 0.0
    return float(np.log(max(second.max(), 1e-300) / first.max()) / span)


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
    status : str
        ``"ok"``, ``"diverged"`` (a state crossed ``threshold``) or
        ``"nonfinite"`` (overflow to inf/NaN).  On failure the arrays stop at
        the last saved point before the crossing.
    t_end : float
        Time actually reached (the crossing time when not ``"ok"``).
    t_final : float
        Requested final time.
    dt : float
        Integration step in seconds.
    threshold : float
        Divergence threshold on max |x_i|.
    meta : dict
        Free-form details (inputs, step choice).
    path : str
        ``"split"`` (forced response taken out of the step) or ``"direct"``; see
        :func:`quietloop.simulate.simulate`.
    """

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    states: np.ndarray
    state_names: tuple[str, ...]
    status: str
    t_end: float
    t_final: float
    dt: float
    threshold: float
    meta: dict[str, Any] = field(default_factory=dict)
    path: str = "direct"

    @property
    def ok(self) -> bool:
        """True when the run reached ``t_final`` without diverging."""
        return self.status == "ok"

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
        """Boolean mask of the saved times in ``[t_start, t_stop]``."""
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

    def growth_rate(self, t_start: float | None = None) -> float:
        """Exponential growth rate of max |x_i| (1/s), by a least-squares fit of its log.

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
