"""The page's stale mark, set in the browser the moment an input changes, before the server answers.

Every result on the page (the verdict, the four panels) carries the CSS class
:data:`RESULT_CLASS`.  A change of an input runs :data:`MARK_JS` in the browser (a Panel
``jscallback`` on the widget's value: no round trip), which adds :data:`STALE_CLASS` to those
elements: they fade and say that they are for the previous input (:data:`RESULT_CSS`); an
input that only some results depend on (the sample time: the sampled verdict) marks those
(:func:`mark_js`).  The
server, when it has recomputed the page, steps the counter of a hidden widget
(:class:`Freshness`) in a message of its own, after the results; its change runs
:data:`CLEAR_JS`, which takes the mark off.  So a result is never shown unmarked for an input it
was not computed for, however long the server takes.
"""

from __future__ import annotations

from typing import Any

import panel as pn

__all__ = ["CLEAR_JS", "MARK_JS", "RESULT_CLASS", "RESULT_CSS", "STALE_CLASS", "Freshness", "mark_js",
           "mark_on_change"]

#: the class of every result the mark covers, and of the mark itself
RESULT_CLASS = "ql-result"
STALE_CLASS = "ql-stale"

#: the elements of the page, shadow roots included (Panel renders each model in its own)
_WALK = f"""
const qlWalk = (root, f) => {{
  for (const el of root.querySelectorAll('*')) {{
    if (el.classList.contains('{RESULT_CLASS}')) f(el);
    if (el.shadowRoot) qlWalk(el.shadowRoot, f);
  }}
}};
"""


def mark_js(cls: str = RESULT_CLASS) -> str:
    """The browser code that marks the results of class ``cls`` stale.

    Parameters
    ----------
    cls : str, optional
        Every result (default), or a class of some of them.

    Returns
    -------
    str
    """
    return _WALK.replace(f"'{RESULT_CLASS}'", repr(cls)) + \
        f"qlWalk(document, el => el.classList.add('{STALE_CLASS}'));"


#: add the mark (run in the browser on a change of an input)
MARK_JS = mark_js()
#: take it off (run when the server has recomputed the page)
CLEAR_JS = _WALK + f"qlWalk(document, el => el.classList.remove('{STALE_CLASS}'));"
#: how a marked result looks (a stylesheet of each result's own shadow root)
RESULT_CSS = [
    f":host(.{STALE_CLASS}) {{ opacity: 0.45; filter: grayscale(0.7); transition: opacity 0.1s; }}",
    f":host(.{STALE_CLASS})::before {{ content: 'stale: the inputs changed, updating…'; display: block;"
    " font-weight: bold; color: #8a6d00; background: #fff3cd; padding: 2px 8px; }",
]


def mark_on_change(*widgets: Any, prop: str = "value", only: str = RESULT_CLASS) -> None:
    """Run :data:`MARK_JS` in the browser whenever a widget's ``prop`` changes there.

    Parameters
    ----------
    *widgets : panel widget
    prop : str, optional
        The model property to watch (``"value"``; a button: ``"clicks"``).
    only : str, optional
        Mark only the results that also have this class (default: all of them): an input that
        only some results depend on marks those.
    """
    code = mark_js(only)
    for w in widgets:
        w.jscallback(**{prop: code})


class Freshness:
    """A hidden counter that the server steps when the page is recomputed; the browser then
    takes the stale mark off.

    Attributes
    ----------
    widget : panel.widgets.IntInput
        Put it on the page (it is invisible).
    """

    def __init__(self) -> None:
        self.widget = pn.widgets.IntInput(value=0, visible=False, css_classes=["ql-fresh"])
        self.widget.jscallback(value=CLEAR_JS)

    def bump(self) -> None:
        """Step the counter (call it after the results were sent, outside ``pn.io.hold``)."""
        self.widget.value += 1
