"""The input widgets of one design parameter (a slider with its number field, a text field, ...).

Every widget marks the page's results stale in the browser when it changes there
(:mod:`quietloop.designer._stale`).  A slider (:class:`SliderField`) commits its value when it
is released, not on every step of a drag, and keeps a range around its last good value.
"""

from __future__ import annotations

import math
from typing import Any

import panel as pn
import param

from ._params import Parameter, format_value
from ._stale import mark_on_change

__all__ = ["SliderField", "parameter_widgets", "slider_range", "text_area"]

#: the slider's number format: up to six decimals, no trailing zeros
_FORMAT = "0.[000000]"
#: a slider whose range is this many times wider than a range around its value gets that one
#: (after alpha = 1e9, alpha = 7 is not a slider from 0 to 4e9)
_WIDE = 1000.0


def slider_range(value: float) -> tuple[float, float, float]:
    """``(start, end, step)`` of a slider around ``value``: from 0 (or ``2 value`` when it is
    negative) to four times it, in steps of a hundredth of its leading digit.

    Typing a value outside the range in the number field extends the slider.

    Parameters
    ----------
    value : float

    Returns
    -------
    (float, float, float)
    """
    if not math.isfinite(value) or value == 0:
        return 0.0, 1.0, 0.01
    step = 10.0 ** (math.floor(math.log10(abs(value))) - 2)
    if value > 0:
        return 0.0, 4 * value, step
    return 2 * value, -2 * value, step


def _clean(value: float) -> float:
    """A slider's value without its float noise (``0.047499999999999994 -> 0.0475``): 12 digits."""
    return float(f"{value:.12g}") if math.isfinite(value) else value


class SliderField(pn.viewable.Viewer):
    """A number field with a slider under it; :attr:`value` is the committed value.

    The value is committed when a number is typed (Enter) or the slider is released: the
    steps of a drag only move the slider (and mark the page stale in the browser).  The page
    calls :meth:`settle` with the value it accepted: the slider goes there, its range is kept
    or, for a value outside it (or far inside a range much wider), made anew around it
    (:func:`slider_range`); after a rejected value the slider stays where it was.

    Parameters
    ----------
    label : str
    value : float or int
    css : str
        The CSS class of the whole field (the tests find it by it).
    integer : bool, optional
        An integer slider (from 1 to ``max(10, 2 value)``).
    """

    value = param.Parameter(doc="The committed value (typed, or where the slider was released).")

    def __init__(self, label: str, value: float, css: str, *, integer: bool = False) -> None:
        super().__init__(value=value)
        self.integer = integer
        start, end, step = self._range(value)
        if integer:
            self._field = pn.widgets.IntInput(label=label, value=int(value), step=1,
                                              sizing_mode="stretch_width")
            self._slider = pn.widgets.IntSlider(label="", value=int(value), start=int(start),
                                                end=int(end), step=1, show_value=False,
                                                sizing_mode="stretch_width")
        else:
            self._field = pn.widgets.FloatInput(label=label, value=value, step=step, format=_FORMAT,
                                                sizing_mode="stretch_width")
            self._slider = pn.widgets.FloatSlider(label="", value=value, start=start, end=end, step=step,
                                                  show_value=False, format=_FORMAT,
                                                  sizing_mode="stretch_width")
        self._quiet = False
        self._field.param.watch(lambda e: self._commit(e.new), "value")
        self._slider.param.watch(lambda e: self._commit(e.new), "value_throttled")
        mark_on_change(self._field, self._slider)
        self._layout = pn.Column(self._field, self._slider, css_classes=[css],
                                 sizing_mode="stretch_width", margin=(0, 0, 4, 0))

    def _range(self, value: float) -> tuple[float, float, float]:
        if self.integer:
            return 1, max(10, 2 * int(value)), 1
        return slider_range(float(value))

    def __panel__(self) -> pn.Column:
        return self._layout

    @property
    def range(self) -> tuple[float, float]:
        """The slider's ``(start, end)``."""
        return self._slider.start, self._slider.end

    def _commit(self, value: Any) -> None:
        if self._quiet or value is None:
            return
        value = int(value) if self.integer else _clean(float(value))
        if value != self.value:
            self.value = value  # the page's watcher runs

    def settle(self, value: Any, good: bool) -> None:
        """Show the value the page accepted (``good``) or keep the slider (a rejected value).

        Parameters
        ----------
        value : float or int
            The value the page now has.
        good : bool
            Whether the page accepted it (no input error).
        """
        if not good or not isinstance(value, int | float) or not math.isfinite(value):
            return
        self._quiet = True
        try:
            start, end = self.range
            fresh = self._range(value)
            if not start <= value <= end or end - start > _WIDE * (fresh[1] - fresh[0]):
                start, end, step = fresh
                self._slider.param.update(start=start, end=end, step=step)
                self._field.step = step
            self._slider.value = value
            self._field.value = value
            with param.edit_constant(self):
                self.param.update(value=value)
        finally:
            self._quiet = False


def parameter_widgets(p: Parameter, value: Any) -> list[tuple[Any, int | None]]:
    """The widgets of one parameter, each with the list index it edits (None: the whole value).

    Parameters
    ----------
    p : Parameter
    value : object
        Its current value.

    Returns
    -------
    list of (widget, int or None)
        Every widget has the CSS class ``ql-p-<name>`` (``ql-p-<name>-<i>`` for list entries).
    """
    out = _widgets(p, value)
    for w, _ in out:
        if not isinstance(w, SliderField):  # a SliderField marks its own parts
            mark_on_change(w)
    return out


def _widgets(p: Parameter, value: Any) -> list[tuple[Any, int | None]]:
    css = f"ql-p-{p.name}"
    if p.kind == "float" and p.name == "t_final":
        return [(pn.widgets.FloatInput(label=p.label, value=value, start=0.0, css_classes=[css],
                                       sizing_mode="stretch_width"), None)]
    if p.kind == "float" and isinstance(value, int | float):
        return [(SliderField(p.label, float(value), css), None)]
    if p.kind == "int" and isinstance(value, int):
        return [(SliderField(p.label, value, css, integer=True), None)]
    if p.kind == "bool" and isinstance(value, bool):
        return [(pn.widgets.Checkbox(label=p.label, value=value, css_classes=[css]), None)]
    if p.kind == "band" and isinstance(value, list) and len(value) == 2:
        return [(pn.widgets.FloatInput(label=f"{p.label}, {end}", value=float(v), start=0.0,
                                       css_classes=[f"{css}-{i}", css], width=150), i)
                for i, (end, v) in enumerate(zip(("from", "to"), value, strict=True))]
    if p.kind == "floats" and isinstance(value, list) and all(isinstance(v, int | float) for v in value):
        if p.name == "D":  # [d_{g-1}, ..., d_0], the paper's names
            labels = [f"d{len(value) - 1 - i}" for i in range(len(value))]
        else:
            labels = [f"{p.label}[{i}]" for i in range(len(value))]
        return [(SliderField(lab, float(v), f"{css}-{i}"), i)
                for i, (lab, v) in enumerate(zip(labels, value, strict=True))]
    hint = {"float_or_floats": " (one number, or one per filter)", "json": " (JSON)"}.get(p.kind, "")
    return [(pn.widgets.TextInput(label=p.label + hint, value="" if value is None else format_value(value),
                                  css_classes=[css], sizing_mode="stretch_width"), None)]


def text_area(label: str, css: str, height: int = 240) -> Any:
    """A monospace text editor (the plant and design tables).

    Parameters
    ----------
    label : str
    css : str
        Its CSS class.
    height : int, optional
        Pixels.

    Returns
    -------
    panel.widgets.TextAreaInput
    """
    return pn.widgets.TextAreaInput(label=label, css_classes=[css], height=height,
                                    sizing_mode="stretch_width",
                                    stylesheets=["textarea { font-family: monospace; font-size: 12px; }"])
