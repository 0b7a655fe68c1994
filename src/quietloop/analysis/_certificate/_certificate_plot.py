"""Figures of a certificate: m*(omega) and the value sets around the critical frequency.

The library draws on matplotlib Figure objects and never selects a backend;
saving to a file is left to the caller (the CLI).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._characteristic._valueset import margin_curve
from .._characteristic._zero_count import family_cutoff

__all__ = ["draw_value_set", "plot_certificate", "plot_margin_curve", "value_set"]

#: relative size below which a generator, a thickness or a turn counts as zero
_FLAT = 1e-9


def value_set(fam: Any, omega: float, m: float = 1.0, beta: float = 0.0) -> np.ndarray:
    """Vertices (complex, counter-clockwise) of the zonotope at ``-beta + j omega``, scale ``m``.

    The affine part only (the bilinear part of a k-and-r family is not drawn).  The polygon
    is built from its generators sorted by direction (no hull of the ``2^p`` corners), so a
    degenerate value set comes back as what it is: the two ends of a segment when every
    generator is parallel (one uncertain parameter, or coefficients whose generators are
    real multiples of each other), one point when every generator vanishes.

    Parameters
    ----------
    fam : CharacteristicFamily
        The family (its ``evaluate``, ``w_minus`` and ``w_plus``).
    omega : float
        Frequency, rad/s.
    m : float, optional
        Scale of the box about the family's reference point.
    beta : float, optional
        Shift of the line, 1/s.

    Returns
    -------
    ndarray of complex
        The polygon's vertices, counter-clockwise; two points (a segment, lower real part
        first) or one point for a degenerate value set.
    """
    vals = fam.evaluate(np.array([complex(-beta, omega)]))
    c = complex(vals["c"][0])
    g = np.asarray(vals["g"][0], dtype=complex)
    lo, hi = -m * np.asarray(fam.w_minus, dtype=float), m * np.asarray(fam.w_plus, dtype=float)
    centre = c + np.dot((lo + hi) / 2, g)
    half = (hi - lo) / 2 * g  # the value set is centre + sum_i t_i half_i, t_i in [-1, 1]
    size = float(np.abs(half).sum())
    half = half[np.abs(half) > _FLAT * size]
    if not half.size:
        return np.array([centre])
    half = np.where((half.real < 0) | ((half.real == 0) & (half.imag < 0)), -half, half)
    lead = half[np.argmax(np.abs(half))] / np.max(np.abs(half))
    along = (np.conj(lead) * half).real
    if np.all(np.abs((np.conj(lead) * half).imag) <= _FLAT * size):  # every generator parallel
        reach = float(np.abs(along).sum()) * lead
        return np.array(sorted((centre - reach, centre + reach), key=lambda z: (z.real, z.imag)))
    half = half[np.argsort(np.angle(half), kind="stable")]  # directions in (-pi/2, pi/2]
    steps = np.concatenate([2 * half, -2 * half])  # edge vectors, turning counter-clockwise
    path = centre - half.sum() + np.concatenate([[0], np.cumsum(steps)[:-1]])
    edges_in, edges_out = steps[np.arange(len(steps)) - 1], steps
    turn = (np.conj(edges_in) * edges_out).imag
    return path[np.abs(turn) > _FLAT * size * np.abs(edges_out)]


def draw_value_set(ax: Any, pts: np.ndarray, colour: str, label: str, alpha: float = 0.2) -> None:
    """Draw :func:`value_set`'s vertices: a filled polygon, a segment as a line, a point as a dot.

    Parameters
    ----------
    ax : matplotlib Axes
        Where to draw.
    pts : ndarray of complex
        Vertices from :func:`value_set` (scaled as the caller likes).
    colour : str
        Matplotlib colour.
    label : str
        Legend entry (" (a segment)" or " (a point)" is added for a degenerate set).
    alpha : float, optional
        Opacity of the fill.
    """
    pts = np.asarray(pts, dtype=complex)
    if len(pts) >= 3:
        closed = np.append(pts, pts[:1])
        ax.fill(closed.real, closed.imag, color=colour, alpha=alpha, label=label)
        ax.plot(closed.real, closed.imag, color=colour, lw=0.8)
        return
    shape = "a segment" if len(pts) == 2 else "a point"
    ax.plot(pts.real, pts.imag, color=colour, lw=2.0, marker="o", ms=3, label=f"{label} ({shape})")


def plot_margin_curve(cert: Any, ax: Any = None, omega: np.ndarray | None = None) -> Any:
    """``m*(omega)`` of a certificate's family, the level 1 and the critical frequency.

    Parameters
    ----------
    cert : CertificateResult
        The certificate whose family and decay rate ``beta`` are drawn.
    ax : matplotlib Axes, optional
        Where to draw (default: a new pyplot figure).
    omega : ndarray, optional
        Frequencies (rad/s) to draw at (default: 3000 points up to the family's cutoff, with
        the critical frequency).

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:  # pyplot, so that a notebook shows it
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(7, 4))
    fam = cert.family
    if omega is None:
        top = family_cutoff(fam, max(min(cert.margin[0], 10.0), 1.0), cert.beta)
        omega = np.geomspace(top * 1e-4, top, 3000)
        if np.isfinite(cert.critical_omega):
            omega = np.union1d(omega, [cert.critical_omega])
    m = margin_curve(fam, omega, cert.beta, m_max=1e3)
    if cert.margin[1] <= 0:  # the reference member itself is unstable: the value sets do not matter
        ax.loglog(omega, m, lw=1.0, color="0.6", ls="--",
                  label="value-set exclusion per frequency (capped at 1e3)")
        ax.text(0.5, 0.15, "the nominal member already has a root right of the line: m* = 0",
                transform=ax.transAxes, ha="center", color="C3", fontsize="small")
    else:
        ax.loglog(omega, m, lw=1.0, label="m*(omega): largest excluded scale (capped at 1e3)")
    ax.axhline(1.0, color="k", lw=0.8, label="the box as given (m = 1)")
    if np.isfinite(cert.critical_omega):
        ax.axvline(cert.critical_omega, color="C3", ls="--",
                   label=f"critical {cert.critical_omega:.4g} rad/s, m* in "
                         f"[{cert.margin[0]:.4g}, {cert.margin[1]:.4g}]")
    ax.set_xlabel("omega [rad/s]")
    ax.set_ylabel("stability margin m*(omega)")
    ax.set_title(f"{cert.verdict} ({cert.method})", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")
    return ax


def plot_certificate(cert: Any, title: str = "", fig: Any = None) -> Any:
    """The whole figure: ``m*(omega)`` on top, value sets at four frequencies below.

    Parameters
    ----------
    cert : CertificateResult
    title : str
    fig : matplotlib Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.figure

    fig = fig or matplotlib.figure.Figure(figsize=(11, 7.5), constrained_layout=True)
    grid = fig.add_gridspec(2, 4, height_ratios=[1.2, 1])
    plot_margin_curve(cert, ax=fig.add_subplot(grid[0, :]))
    fam = cert.family
    wc = cert.critical_omega if np.isfinite(cert.critical_omega) else 1.0
    for k, factor in enumerate((0.7, 0.9, 1.0, 1.15)):
        ax = fig.add_subplot(grid[1, k])
        w = wc * factor
        scale = abs(fam.evaluate(np.array([complex(-cert.beta, w)]))["c"][0]) or 1.0
        for m, style in ((1.0, "C0"), (min(cert.margin[0], 50.0), "C2")):
            if m <= 0:
                continue
            draw_value_set(ax, value_set(fam, w, m, cert.beta) / scale, style,
                           "box (m = 1)" if m == 1.0 else f"m = {m:.3g}",
                           alpha=0.25 if m == 1.0 else 0.1)
        c = fam.evaluate(np.array([complex(-cert.beta, w)]))["c"][0] / scale
        ax.plot([c.real], [c.imag], "k.", ms=4)
        ax.plot([0], [0], "r+", ms=12, mew=2, label="origin")
        ax.set_title(f"value set at {w:.4g} rad/s", fontsize="small")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(loc="best", fontsize="x-small")
        ax.set_xlabel("Re chi / |chi_ref|")
    fig.suptitle(title or "Zero exclusion: the design holds while the origin stays outside "
                 "every value set", fontsize="medium")
    return fig
