"""Figures of runs, drawn on :class:`matplotlib.figure.Figure` objects.

The library never selects a matplotlib backend and never writes files here:
the command line saves what these return.  Paper-specific figures live in
:mod:`quietloop.app._paper_figures`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from matplotlib.figure import Figure

if TYPE_CHECKING:
    from ..simulation import SimulationResult

__all__ = ["simulation_figure"]

def simulation_figure(res: SimulationResult, signals: list[str], title: str = "") -> Figure:
    """Chosen signals of a run, one panel each.

    Parameters
    ----------
    res : SimulationResult
        The run.
    signals : list of str
        Output names.
    title : str, optional
        Figure title (default: how the run ended).

    Returns
    -------
    matplotlib.figure.Figure
        A figure not registered with pyplot (save it with ``savefig``).
    """
    fig = Figure(figsize=(9, 2.2 * len(signals)), layout="constrained")
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], signals, strict=True):
        ax.plot(res.time, res[name], lw=0.8)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title or res.message)
    return fig
