"""The paper's figures: Fig. 1 drawn beside the paper's claims (application layer).

Drawing only, on :class:`matplotlib.figure.Figure` objects; the command line
saves them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from . import _paper as paper

if TYPE_CHECKING:
    from ..simulation import SimulationResult

__all__ = ["fig1_figure"]


def fig1_figure(res: SimulationResult, fig1: Any) -> Figure:
    """Fig. 1 as in the paper (a: z, z'; b: z'', z'''), a zoom after 10 s, and the errors.

    Parameters
    ----------
    res : SimulationResult
        The Fig. 1 run.
    fig1 : Fig1Result
        Its summary (our maxima, printed in the panels); typed loosely, so that this module
        does not import the reproduction that draws with it.

    Returns
    -------
    matplotlib.figure.Figure
        A figure not registered with pyplot (save it with ``savefig``).
    """
    fig = Figure(figsize=(12, 8), layout="constrained")
    axes = fig.subplots(2, 2)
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
    return fig
