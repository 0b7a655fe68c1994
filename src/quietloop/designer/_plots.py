"""The page's Bokeh figures, and how a :class:`~quietloop.designer._compute.FloatPanels` fills them.

The figures are built once per session; a change replaces the data of their column sources
(a few kilobytes over the websocket), so the browser redraws without rebuilding anything.
Every figure has a ``name`` (``ql-fig-margin``, ``ql-fig-value``, ``ql-fig-gains``,
``ql-fig-z``, ``ql-fig-u``) and every y-axis its unit.  The margin's axis reaches below
``m* = 1`` (a dip below the line is the point of a design); ``u(t)``'s axis is set by the
bulk of the trace, and a start-up peak far above it is clipped, its size written in the plot.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from bokeh.models import BoxAnnotation, ColumnDataSource, Label, Legend, Range1d, Span, Title
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from ._compute import FloatPanels

__all__ = ["Figures"]

_TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
#: u(t) is clipped when its peak exceeds this many times the bulk of the trace (its 95 % quantile)
_CLIP = 5.0


def _margin_bottom(low: float) -> float:
    """The bottom of the margin's log axis: a decade boundary at least 20 % below ``low`` and
    below 1 (so that ``m* = 1`` is always inside, with room under it)."""
    low = min(low, 1.0) if math.isfinite(low) and low > 0 else 1.0
    return 10.0 ** math.floor(math.log10(0.8 * low))


def _u_range(traces: dict[str, dict[str, np.ndarray]]) -> tuple[float, float, str]:
    """``(bottom, top, note)`` of u(t)'s axis; the note states a clipped peak."""
    parts = [(np.asarray(tr["t"]), np.abs(np.asarray(tr["u"], dtype=float)))
             for tr in traces.values() if tr and len(tr["u"])]
    parts = [(t, u) for t, u in parts if np.isfinite(u).any()]
    if not parts:
        return -1.0, 1.0, ""
    t = np.concatenate([t for t, _ in parts])
    u = np.concatenate([u for _, u in parts])
    ok = np.isfinite(u)
    t, u = t[ok], u[ok]
    k = int(np.argmax(u))
    peak, bulk = float(u[k]), float(np.quantile(u, 0.95))
    if peak > 0 and bulk > 0 and peak > _CLIP * bulk:
        lim = 1.5 * bulk
        return -lim, lim, f"peak |u| = {peak:.2g} at t = {float(t[k]):.3f} s, clipped"
    lim = 1.05 * peak if peak > 0 else 1.0
    return -lim, lim, ""


def _fig(title: str, name: str, **kw: Any) -> Any:
    kw.setdefault("height", 300)
    f = figure(title=title, name=name, tools=_TOOLS, sizing_mode="stretch_width", **kw)
    f.title.text_font_size = "10pt"
    f.toolbar.logo = None
    return f


def _positive(a: np.ndarray) -> np.ndarray:
    """Non-positive values as NaN: a log axis shows a gap instead of failing."""
    a = np.asarray(a, dtype=float)
    return np.where(a > 0, a, np.nan)


class Figures:
    """The four live panels of one session: margin curve, value set, band gains, time response.

    Parameters
    ----------
    outputs : list of str
        The band-gain outputs (``e0 .. e{g-1}``, ``u``).
    """

    def __init__(self, outputs: list[str]) -> None:
        self.outputs = list(outputs)
        # m*(omega)
        self.margin_src = ColumnDataSource({"omega": [], "m": []})
        f = self.margin = _fig("stability margin m*(ω) over the box", "ql-fig-margin",
                               x_axis_type="log", y_axis_type="log", x_axis_label="ω [rad/s]",
                               y_axis_label="m*(ω) [1]", y_range=Range1d(0.1, 2e3))
        f.line("omega", "m", source=self.margin_src, line_width=1.5, legend_label="m*(ω) (capped at 1e3)")
        f.add_layout(Span(location=1.0, dimension="width", line_color="black", line_width=1.5,
                          line_dash="dotted"))
        f.add_layout(Label(x=0, y=1.0, x_units="screen", text="m* = 1", text_font_size="8pt",
                           x_offset=4, y_offset=2))
        self.critical_src = ColumnDataSource({"omega": [], "m": []})
        f.scatter("omega", "m", source=self.critical_src, size=7, color="#d62728",
                  legend_label="m* at the critical ω")
        self.critical = Span(location=1.0, dimension="height", line_color="#d62728",
                             line_dash="dashed", line_width=1.5, visible=False)
        f.add_layout(self.critical)
        self.margin_note = Label(x=10, y=10, x_units="screen", y_units="screen", text="",
                                 text_font_size="9pt", text_color="#d62728")
        f.add_layout(self.margin_note)
        f.legend.location = "top_left"
        f.legend.label_text_font_size = "8pt"
        # value set at the critical frequency
        self.box_src = ColumnDataSource({"x": [], "y": []})
        self.lower_src = ColumnDataSource({"x": [], "y": []})
        self.chi_src = ColumnDataSource({"x": [], "y": []})
        v = self.value = _fig("value set at the critical ω (scaled by |χ_nom|)", "ql-fig-value",
                              match_aspect=True, x_axis_label="Re χ / |χ_nom| [1]",
                              y_axis_label="Im χ / |χ_nom| [1]")
        v.patch("x", "y", source=self.lower_src, fill_alpha=0.12, color="#2ca02c",
                legend_label="scale = m* lower bound")
        v.patch("x", "y", source=self.box_src, fill_alpha=0.25, color="#1f77b4",
                legend_label="the box (m = 1)")
        v.scatter("x", "y", source=self.chi_src, size=6, color="black", legend_label="nominal χ")
        v.scatter([0.0], [0.0], marker="cross", size=16, line_width=3, color="#d62728",
                  legend_label="origin")
        v.legend.location = "top_left"
        v.legend.label_text_font_size = "8pt"
        # band gains
        self.gain_src = ColumnDataSource(self._empty_gains())
        g = self.gains = _fig("noise gains |w → e_i(jω)|, |w → u(jω)|", "ql-fig-gains",
                              x_axis_type="log", y_axis_type="log", x_axis_label="ω [rad/s]",
                              y_axis_label="|gain| [output units per unit of w]", height=340)
        g.add_layout(Title(text="nominal (solid), worst over the box (dashed)", text_font_size="8pt",
                           text_font_style="normal"), "above")
        self.band = BoxAnnotation(left=400, right=600, fill_alpha=0.12, fill_color="#bcbd22")
        g.add_layout(self.band)
        items = []
        for k, o in enumerate(self.outputs):
            colour = Category10_10[k % 10]
            a = g.line("omega", f"nom_{o}", source=self.gain_src, color=colour, line_width=1.5)
            b = g.line("omega", f"worst_{o}", source=self.gain_src, color=colour, line_width=1.2,
                       line_dash="dashed")
            items.append((o, [a, b]))
        g.add_layout(Legend(items=items, click_policy="hide", label_text_font_size="8pt"), "right")
        # time response
        self.time_src = {k: ColumnDataSource({"t": [], "z": [], "u": []}) for k in ("nominal", "vertex")}
        z = self.z = _fig("z(t): nominal (solid), the witness's box corner (dashed)", "ql-fig-z",
                          x_axis_label="t [s]", y_axis_label="z [plant output units]", height=220)
        u = self.u = _fig("u(t)", "ql-fig-u", x_axis_label="t [s]", y_axis_label="u [plant input units]",
                          height=220, x_range=z.x_range, y_range=Range1d(-1.0, 1.0))
        self.u_note = Label(x=50, y=5, x_units="screen", y_units="screen", text="",
                            text_font_size="8pt", text_color="#d62728")
        u.add_layout(self.u_note)
        for key, dash, colour in (("nominal", "solid", "#1f77b4"), ("vertex", "dashed", "#d62728")):
            z.line("t", "z", source=self.time_src[key], line_dash=dash, color=colour, legend_label=key)
            u.line("t", "u", source=self.time_src[key], line_dash=dash, color=colour, legend_label=key)
        for f in (z, u):
            f.legend.location = "top_right"
            f.legend.label_text_font_size = "8pt"
            f.legend.click_policy = "hide"

    def _empty_gains(self) -> dict[str, list]:
        cols: dict[str, list] = {"omega": []}
        for o in self.outputs:
            cols[f"nom_{o}"], cols[f"worst_{o}"] = [], []
        return cols

    def update(self, p: FloatPanels) -> None:
        """Show the panels' data (a panel without data is emptied).

        Parameters
        ----------
        p : FloatPanels
        """
        cert = p.estimate
        if cert is not None and p.margin.size:
            self.margin_src.data = {"omega": p.margin_omega, "m": _positive(p.margin)}
            wc = cert.critical_omega
            self.critical.visible = bool(math.isfinite(wc) and wc > 0)
            low = float(np.nanmin(_positive(p.margin))) if np.isfinite(_positive(p.margin)).any() else 1.0
            if self.critical.visible:
                self.critical.location = wc
                if cert.margin[1] > 0:
                    low = min(low, cert.margin[1])
                    self.critical_src.data = {"omega": [wc], "m": [cert.margin[1]]}
            if not self.critical.visible or cert.margin[1] <= 0:
                self.critical_src.data = {"omega": [], "m": []}
            self.margin.y_range.start = _margin_bottom(low)
            self.margin_note.text = ("the nominal member already has a root right of the axis: m* = 0"
                                     if cert.margin[1] <= 0 else
                                     f"critical ω = {wc:.5g} rad/s, m* ≈ {cert.margin[1]:.6g}"
                                     if math.isfinite(wc) else "")
        else:
            self.margin_src.data = {"omega": [], "m": []}
            self.critical_src.data = {"omega": [], "m": []}
            self.critical.visible = False
            self.margin_note.text = "no certificate for this design (see the message above)"
        for src, pts in ((self.box_src, p.value_box), (self.lower_src, p.value_lower)):
            src.data = {"x": np.real(pts), "y": np.imag(pts)}
        chi = p.chi_nominal
        self.chi_src.data = ({"x": [chi.real], "y": [chi.imag]} if np.isfinite(chi) else
                             {"x": [], "y": []})
        cols = self._empty_gains()
        if p.gain_omega.size:
            cols["omega"] = p.gain_omega
            nan = np.full(p.gain_omega.size, np.nan)
            for o in self.outputs:
                cols[f"nom_{o}"] = _positive(p.gain_nominal.get(o, nan))
                cols[f"worst_{o}"] = _positive(p.gain_worst.get(o, nan))
        self.gain_src.data = cols
        self.band.left, self.band.right = p.band
        for key, src in self.time_src.items():
            tr = p.traces.get(key)
            src.data = ({"t": tr["t"], "z": tr["z"], "u": tr["u"]} if tr else
                        {"t": [], "z": [], "u": []})
        bottom, top, self.u_note.text = _u_range(p.traces)
        self.u.y_range.start, self.u.y_range.end = bottom, top
