"""Reproduce Section 5: Table 1 and Fig. 1, our numbers beside the paper's.

For each Table 1 row one run of ``STEADY_STOP`` seconds gives both windows:
the paper's ("after 8 s" of a 20 s run, i.e. [8, 20] s) and a late,
steady-state window [30, 40] s.  Because the loops are linear and the noise
is one sinusoid, the steady-state amplitude of every error is also known
exactly from the frequency response ``|H_{w -> e_i}(j 500)|`` (delays
included as ``e^{-j omega tau}``); it is reported beside the simulation as an
independent check.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._lib import dumps as strict_dumps
from .._model import Sinusoids
from .._scenario import Scenario
from ..analysis import loop_stability
from ..simulation import SimulationResult
from . import _paper as paper

__all__ = ["Fig1Result", "Reproduction", "Table1Row", "reproduce", "run_fig1", "run_table1_row"]

WINDOW = (paper.TABLE1_WINDOW_START, 20.0)
STEADY = (30.0, 40.0)
STEADY_STOP = 40.0
OFF_TOLERANCE = 0.10  # a value more than 10 % away from the paper's is flagged


def _sinusoid_amplitudes(scn: Scenario, source: str, outputs: list[str]) -> list[float] | None:
    """Steady-state amplitude of ``outputs`` for a single-sinusoid input, from H(j omega)."""
    sig = getattr(scn, source)
    if not isinstance(sig, Sinusoids) or len(sig.frequencies) != 1:
        return None
    loop = scn.loop()
    H = loop.transfer_matrix([sig.frequencies[0]])[0]
    col = loop.inputs.index(source)
    return [float(abs(H[loop.outputs.index(o), col]) * abs(sig.amplitudes[0])) for o in outputs]


@dataclass(frozen=True)
class Table1Row:
    """One row of Table 1, ours beside the paper's.

    Attributes
    ----------
    row : str
        Row identifier (``hgo``, ``lphgo``, ``lphgo_injected``, ``proposed_r2``, ``proposed_r5``).
    label : str
        What the row is.
    paper : list of float or None
        The printed e^(0..3), None where the paper has no such row.
    window : list of float or None
        Our ``sup |e^(i)|`` over [8, 20] s; None when unstable.
    steady : list of float or None
        Our ``sup |e^(i)|`` over [30, 40] s; None when unstable.
    predicted_steady : list of float or None
        Steady-state amplitudes from the frequency response at the noise frequency.
    stable : bool
        The spectral verdict (:func:`quietloop.analysis._certificate._stability.loop_stability`).
    growth_rate : float or None
        Growth rate of ``max |x|`` (1/s) measured from the run, when unstable.
    abscissa : float or None
        Certified rightmost real part of the loop's characteristic roots (1/s).
    flags : list of str
        Each value more than 10 % off the paper's, in words.
    dt : float
        Integration step used.
    """

    row: str
    label: str
    paper: list[float] | None
    window: list[float] | None
    steady: list[float] | None
    predicted_steady: list[float] | None
    stable: bool
    growth_rate: float | None
    abscissa: float | None
    flags: list[str] = field(default_factory=list)
    dt: float = 0.0


def _flags(ours: list[float] | None, printed: list[float] | None, where: str) -> list[str]:
    if ours is None or printed is None:
        return []
    out = []
    for i, (a, b) in enumerate(zip(ours, printed, strict=True)):
        ratio = a / b
        if abs(ratio - 1.0) > OFF_TOLERANCE:
            word = "larger" if ratio > 1 else "smaller"
            out.append(f"e{i} {where}: ours {a:.4g} is {ratio:.3g}x the paper's {b:.4g} ({word})")
    return out


def run_table1_row(row: str) -> tuple[Table1Row, SimulationResult]:
    """Simulate one Table 1 row for 40 s and summarise it.

    Parameters
    ----------
    row : str
        Row identifier.

    Returns
    -------
    Table1Row, SimulationResult
    """
    scn = paper.table1_scenario(row, t_final=STEADY_STOP)
    res = scn.simulate()
    verdict = loop_stability(scn.loop())
    stable = verdict.stable
    names = [f"e{i}" for i in range(4)]
    paper_window, steady_window = res.summary(WINDOW, names), res.summary(STEADY, names)
    window = paper_window.sups("e", 4) if stable else None
    steady = steady_window.sups("e", 4) if stable else None
    # the measured growth of a run, beside the spectral verdict; for a run that
    # diverged it is the fit over the last half of what was run
    growth = None if stable else (steady_window.growth_rate if res.ok
                                  else res.summary().growth_rate)
    printed = paper.TABLE1_PRINTED[row]
    printed_list = list(printed) if printed is not None else None
    abscissa = verdict.abscissa
    flags = []
    if not stable and printed_list is not None:
        flags.append(f"unstable here (growth rate {growth:.3g} 1/s), the paper prints finite values")
    flags += _flags(window, printed_list, "over [8, 20] s")
    flags += _flags(steady, printed_list, "over [30, 40] s")
    summary = Table1Row(
        row=row, label=paper.TABLE1_ROWS[row], paper=printed_list, window=window, steady=steady,
        predicted_steady=_sinusoid_amplitudes(scn, "w", names) if stable else None,
        stable=stable, growth_rate=growth, abscissa=abscissa, flags=flags, dt=res.dt,
    )
    return summary, res


@dataclass(frozen=True)
class Fig1Result:
    """Fig. 1 of the paper, ours beside the claims.

    Attributes
    ----------
    max_abs_signal_after_10s : list of float
        ``max |z^(i)(t)|``, t >= 10 s, i = 0..3 (paper: all <= 0.014).
    max_abs_error_after_10s : list of float
        ``max |e^(i)(t)|``, t >= 10 s (paper: all <= 2e-3).
    steady_amplitude_from_f : list of float
        Steady-state amplitude of z^(i) due to f = sin t alone, from the loop's
        frequency response at 1 rad/s: what the signals settle to whatever the noise.
    ideal_amplitude : float
        ``|1 / F(j)|`` for exact derivatives, F = Q + alpha k R D: the same with no
        filter and no delay at all.
    signal_flags, error_flags : list of str
        Claims that do not hold here.
    """

    max_abs_signal_after_10s: list[float]
    max_abs_error_after_10s: list[float]
    steady_amplitude_from_f: list[float]
    ideal_amplitude: float
    signal_flags: list[str]
    error_flags: list[str]
    dt: float


def run_fig1() -> tuple[Fig1Result, SimulationResult]:
    """Simulate Fig. 1 (20 s) and compare with the paper's claimed bounds."""
    from .._model import ideal_polynomial

    scn = paper.fig1_scenario()
    res = scn.simulate()
    t0 = paper.FIG1_SIGNAL_BOUND_FROM
    sig = [res.sup(f"z{i}", t0) for i in range(4)]
    err = [res.sup(f"e{i}", t0) for i in range(4)]
    amp_f = _sinusoid_amplitudes(scn, "f", [f"z{i}" for i in range(4)]) or []
    F = ideal_polynomial(scn.plant, scn.law)
    ideal = float(1.0 / abs(np.polyval(F, 1j)))
    sflags = [f"max |z{i}| after 10 s is {v:.4g} > {paper.FIG1_SIGNAL_BOUND}" for i, v in
              enumerate(sig) if v > paper.FIG1_SIGNAL_BOUND]
    eflags = [f"max |e{i}| after 10 s is {v:.4g} > {paper.FIG1_ERROR_BOUND}" for i, v in
              enumerate(err) if v > paper.FIG1_ERROR_BOUND]
    return Fig1Result(sig, err, amp_f, ideal, sflags, eflags, res.dt), res


@dataclass(frozen=True)
class Reproduction:
    """Table 1 and Fig. 1, with the runs behind them."""

    table1: list[Table1Row]
    fig1: Fig1Result
    runs: dict[str, SimulationResult] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """Every number, JSON-able."""
        return {"table1": [asdict(r) for r in self.table1], "fig1": asdict(self.fig1),
                "windows": {"paper": list(WINDOW), "steady": list(STEADY)}}

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON.

        Parameters
        ----------
        path : str or Path
            The file written.

        Returns
        -------
        Path
        """
        path = Path(path)
        path.write_text(strict_dumps(self.to_dict(), indent=2))
        return path

    def format(self) -> str:
        """Text report: Table 1 rows and the Fig. 1 check."""
        lines = ["Table 1: sup |e^(i)|, i = 0..3 (paper: 'steady state, after 8 s')", ""]

        def fmt(v: list[float] | None) -> str:
            return "  ".join(f"{x:10.4g}" for x in v) if v else "      -"

        for r in self.table1:
            lines.append(f"[{r.row}] {r.label}")
            lines.append(f"  paper            {fmt(r.paper)}")
            if not r.stable:
                lines.append(f"  ours             unstable: max |x| grows at {r.growth_rate:.3g} 1/s"
                             + (f" (certified rightmost root real part {r.abscissa:.4g} 1/s)"
                                if r.abscissa is not None and math.isfinite(r.abscissa) else
                                " (its rightmost roots could not be certified)"
                                if r.abscissa is not None else ""))
            else:
                lines.append(f"  ours [8, 20] s   {fmt(r.window)}")
                lines.append(f"  ours [30, 40] s  {fmt(r.steady)}")
                lines.append(f"  |H(j500)|        {fmt(r.predicted_steady)}")
                if r.paper:
                    lines.append("  ratio [8,20]     " + "  ".join(
                        f"{a / b:10.3g}" for a, b in zip(r.window, r.paper, strict=True)))
                    lines.append("  ratio [30,40]    " + "  ".join(
                        f"{a / b:10.3g}" for a, b in zip(r.steady, r.paper, strict=True)))
            lines += [f"  ! {flag}" for flag in r.flags]
            lines.append("")
        f = self.fig1
        lines.append("Fig. 1 (r = 5, q = (0.1, 2, 3, 1), f = sin t, three noise tones)")
        lines.append(f"  max |z^(i)| after 10 s: {fmt(f.max_abs_signal_after_10s)}   "
                     f"(paper: <= {paper.FIG1_SIGNAL_BOUND})")
        lines.append(f"  max |e^(i)| after 10 s: {fmt(f.max_abs_error_after_10s)}   "
                     f"(paper: <= {paper.FIG1_ERROR_BOUND})")
        lines.append(f"  steady amplitude of z^(i) due to f alone, |H_f(j1)|: "
                     f"{fmt(f.steady_amplitude_from_f)}")
        lines.append(f"  with exact derivatives the loop settles at |1/F(j1)| = {f.ideal_amplitude:.4g}:"
                     " with this alpha and D, f = sin t alone keeps |z| near that level, so a bound"
                     f" of {paper.FIG1_SIGNAL_BOUND} cannot hold after the transient")
        lines += [f"  ! {flag}" for flag in f.signal_flags + f.error_flags]
        return "\n".join(lines)

    def fig1_figure(self) -> Any:
        """Fig. 1 (panels a, b as in the paper, plus the errors) as a matplotlib Figure."""
        from ._paper_figures import fig1_figure

        return fig1_figure(self.runs["fig1"], self.fig1)

    def plot(self) -> Any:
        """Draw Fig. 1; returns its axes (2 x 2 array)."""
        return np.array(self.fig1_figure().axes).reshape(2, 2)

    def plot_fig1(self, path: str | Path) -> Path:
        """Save :meth:`fig1_figure` as PNG.

        Parameters
        ----------
        path : str or Path
            The PNG file.

        Returns
        -------
        Path
        """
        path = Path(path)
        self.fig1_figure().savefig(path, dpi=110)
        return path


def reproduce(progress: Callable[[str], None] | None = None) -> Reproduction:
    """Compute Table 1 (all rows) and Fig. 1.

    Parameters
    ----------
    progress : callable, optional
        Called with a short message before each run.

    Returns
    -------
    Reproduction
    """
    rows, runs = [], {}
    for row in paper.TABLE1_ROWS:
        if progress:
            progress(f"Table 1 row {row} (40 s)")
        summary, res = run_table1_row(row)
        rows.append(summary)
        runs[row] = res
    if progress:
        progress("Fig. 1 (20 s)")
    fig1, res = run_fig1()
    runs["fig1"] = res
    return Reproduction(rows, fig1, runs)
