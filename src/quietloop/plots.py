"""Figures of runs, drawn on :class:`matplotlib.figure.Figure` objects.

The library never selects a matplotlib backend and never writes files here:
the command line saves what these return.  Paper-specific figures live in
:mod:`quietloop.paper_figures`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from matplotlib.figure import Figure

from .errors import moved

if TYPE_CHECKING:
    from .simulate import SimulationResult

__all__ = ["simulation_figure"]

_MOVED = {
    "plot_fig1": ("quietloop.paper_figures.fig1_figure",
                  "fig1_figure(run, fig1_result).savefig(path), or Reproduction.plot_fig1(path)"),
    "plot_simulation": ("quietloop.plots.simulation_figure",
                        "simulation_figure(res, signals, title).savefig(path)"),
}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        raise moved(f"quietloop.plots.{name}", *_MOVED[name])
    raise AttributeError(f"module 'quietloop.plots' has no attribute {name!r}")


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
