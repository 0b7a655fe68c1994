"""What the page writes: its text panes and the HTML of the verdict, the captions and the gain table.

Formatting only: every number shown comes from :mod:`quietloop.designer._compute`.
"""

from __future__ import annotations

import html
from typing import Any

import panel as pn

from ._compute import FloatPanels
from ._params import format_short

__all__ = ["COLOURS", "Text", "caption_html", "esc", "gain_table_html", "verdict_html"]

#: the verdict's background: proved stable, proved unstable, inconclusive, estimate, input error
COLOURS = {"proof-ok": "#d4edda", "proof-bad": "#f8d7da", "proof-unknown": "#e2e3e5",
           "estimate": "#fff3cd", "error": "#e2e3e5"}
#: the style of the band-gain table
TABLE_CSS = ["table.ql-table { border-collapse: collapse; margin-top: 4px; }",
             "table.ql-table td, table.ql-table th { border: 1px solid #ccc; padding: 2px 8px; "
             "text-align: right; }"]
#: which of the float panels' error notes each caption repeats (by their prefix)
_NOTES = {"margin": "certificate", "value": "certificate", "gains": "worst", "time": "time"}
#: what each panel shows
_WHAT = {"margin": "m*(ω), float estimate", "value": "value set, float estimate",
         "gains": "band gains, float", "time": "simulation"}


def esc(text: Any) -> str:
    """``text`` as HTML text.

    Parameters
    ----------
    text : object

    Returns
    -------
    str
    """
    return html.escape(str(text), quote=False)


class Text:
    """A piece of HTML on the page (a Panel HTML pane: no Markdown to render on each change).

    Parameters
    ----------
    text : str, optional
        The HTML.
    css : str, optional
        Its CSS class (the tests find it by it).
    stylesheets : list of str, optional
    """

    def __init__(self, text: str = "", css: str = "", stylesheets: list[str] | None = None) -> None:
        self.pane = pn.pane.HTML(text, css_classes=[css] if css else [],
                                 stylesheets=stylesheets or [], margin=(2, 10))

    @property
    def object(self) -> str:
        """The HTML shown (set only when it changes: an unchanged text sends nothing)."""
        return self.pane.object

    @object.setter
    def object(self, text: str) -> None:
        if text != self.pane.object:
            self.pane.object = text


def caption_html(key: str, label: str, panels: FloatPanels | None, stale: bool) -> str:
    """The caption of a panel: what it shows, what it was computed for, what it lacks.

    Parameters
    ----------
    key : {"margin", "value", "gains", "time"}
    label : str
        The parameter values it was computed for.
    panels : FloatPanels or None
    stale : bool
        The input has changed (or has an error) since.

    Returns
    -------
    str
    """
    text = ("⚠ <b>stale</b> (not the current input): " if stale else "") + \
        f"{_WHAT[key]}, computed for {esc(label or '—')}"
    if panels is None:
        return text
    notes = [e for e in panels.errors if e.startswith(_NOTES[key])]
    if key == "time":
        notes += [f"{k}: {m}" for k, m in panels.sim_messages.items()]
        if panels.vertex:
            notes.append("corner: " + ", ".join(f"{n} = {format_short(v)}"
                                                for n, v in panels.vertex.items()))
    return text + ("<br>" + esc("; ".join(notes)) if notes else "")


def gain_table_html(panels: FloatPanels, proved: dict[str, Any], verdict: str | None,
                    asked: bool) -> str:
    """The band's peaks per output, nominal and worst over the box, and the proved bounds.

    Parameters
    ----------
    panels : FloatPanels
    proved : dict
        ``certify --band``'s gains per output (empty until proved).
    verdict : str or None
        The proof's verdict for this design (None: not yet).
    asked : bool
        Whether the page was asked to prove the gains.

    Returns
    -------
    str
    """
    rows = []
    for o, (nom, worst) in panels.band_peak.items():
        g = proved.get(o)
        bound = ("error: " + g["error"] if g and "error" in g else
                 f"≤ {g['upper']:.6g}" if g and g.get("certified") else
                 "not proved" if g else "after the proof" if verdict is None else
                 "none (the box is not proved stable)" if verdict != "robustly stable" else
                 "pending" if asked else "not asked for")
        rows.append(f"<tr><td>{o}</td><td>{nom:.4g}</td><td>{worst:.4g}</td><td>{esc(bound)}</td></tr>")
    lo, hi = panels.band
    return (f"Band {lo:g}–{hi:g} rad/s, peaks of the plotted points (float):"
            "<table class='ql-table'><tr><th>output</th><th>nominal</th><th>worst over the box</th>"
            "<th>proved bound</th></tr>" + "".join(rows) + "</table>")


def verdict_html(parts: dict[str, str]) -> str:
    """The verdict card.

    Parameters
    ----------
    parts : dict
        ``head``, ``line`` (certify's message), ``report`` (its other lines), ``for`` (what it
        was computed for) and ``colour`` (a key of :data:`COLOURS`).

    Returns
    -------
    str
    """
    report = esc(parts["report"]).replace("\n", "<br>")
    return (f"<div class='ql-verdict-box' style='background: {COLOURS[parts['colour']]}; "
            "padding: 6px 12px; border-radius: 6px'>"
            f"<div class='ql-verdict-head' style='font-size: 1.25em; font-weight: bold'>"
            f"{esc(parts['head'])}</div>"
            f"<div class='ql-verdict-line' style='font-family: monospace'>{esc(parts['line'])}</div>"
            "<div class='ql-verdict-report' style='font-family: monospace; font-size: 0.85em; "
            f"color: #444'>{report}</div>"
            f"<div class='ql-verdict-for' style='font-size: 0.9em'>{esc(parts['for'])}</div></div>")
