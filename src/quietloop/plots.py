"""Figures saved to files (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import paper

if TYPE_CHECKING:
    from .reproduce import Fig1Result
    from .simulate import SimulationResult

__all__ = ["plot_fig1", "plot_simulation"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig1(res: SimulationResult, fig1: Fig1Result, path: str | Path) -> Path:
    """Fig. 1 as in the paper (a: z, z'; b: z'', z'''), a zoom after 10 s, and the errors.

    Parameters
    ----------
    res : SimulationResult
        The Fig. 1 run.
    fig1 : Fig1Result
        Its summary (our maxima, printed in the panels).
    path : str or Path
        PNG file to write.

    Returns
    -------
    Path
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    t = res.time
    bound, ebound, t0 = paper.FIG1_SIGNAL_BOUND, paper.FIG1_ERROR_BOUND, paper.FIG1_SIGNAL_BOUND_FROM
    styles = {"z0": ("C0", "-"), "z1": ("C1", "--"), "z2": ("C2", "-"), "z3": ("C3", "--")}
    labels = {"z0": "z", "z1": "z'", "z2": "z''", "z3": "z'''"}
    for ax, names, title in ((axes[0, 0], ("z0", "z1"), "(a) z (solid), z' (dashed)"),
                             (axes[0, 1], ("z2", "z3"), "(b) z'' (solid), z''' (dashed)")):
        for n in names:
            c, ls = styles[n]
            ax.plot(t, res[n], color=c, ls=ls, lw=1, label=labels[n])
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("signal")
        ax.legend(loc="upper right")
        ax.grid(True, alpha=0.3)
    ax = axes[1, 0]
    late = t >= t0
    for i, n in enumerate(("z0", "z1", "z2", "z3")):
        c, ls = styles[n]
        ax.plot(t[late], res[n][late], color=c, ls=ls, lw=1,
                label=f"{labels[n]}: max {fig1.max_abs_signal_after_10s[i]:.3g}")
    for sgn in (1, -1):
        ax.axhline(sgn * bound, color="k", ls=":", lw=1.5,
                   label=f"paper's bound +-{bound}" if sgn > 0 else None)
    ax.set_title("(c) after 10 s: ours vs the paper's bound 0.014")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("signal")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(True, alpha=0.3)
    ax = axes[1, 1]
    for i in range(4):
        e = np.abs(res[f"e{i}"])
        ax.semilogy(t, np.maximum(e, 1e-12), lw=0.6, color=f"C{i}",
                    label=f"|e{i}|: max after 10 s {fig1.max_abs_error_after_10s[i]:.3g}")
    ax.axhline(ebound, color="k", ls=":", lw=1.5, label=f"paper's bound {ebound:g} (after 10 s)")
    ax.axvline(t0, color="0.5", lw=0.8)
    ax.set_ylim(1e-6, None)
    ax.set_title("(d) estimation errors |z^(i) - ybar^(i)|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|error|")
    ax.legend(loc="upper right", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Fig. 1 reproduced: proposed controller, r = 5, q = (0.1, 2, 3, 1), "
                 "f = sin t, w = sin 500t + sin 1000t + sin 10^4 t")
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_simulation(res: SimulationResult, signals: list[str], path: str | Path,
                    title: str = "") -> Path:
    """Plot chosen signals of a run, one panel each, and save as PNG.

    Parameters
    ----------
    res : SimulationResult
    signals : list of str
        Output names.
    path : str or Path
        PNG file.
    title : str, optional
        Figure title.

    Returns
    -------
    Path
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(signals), 1, figsize=(9, 2.2 * len(signals)), sharex=True,
                             constrained_layout=True, squeeze=False)
    for ax, name in zip(axes[:, 0], signals, strict=True):
        ax.plot(res.time, res[name], lw=0.8)
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title or res.message)
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
