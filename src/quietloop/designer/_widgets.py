"""The input widgets of one design parameter (a slider with its number field, a text field, ...)."""

from __future__ import annotations

import math
from typing import Any

import panel as pn

from ._params import Parameter, format_value

__all__ = ["parameter_widgets", "slider_range", "text_area"]

#: the slider's number format: up to six decimals, no trailing zeros
_FORMAT = "0.[000000]"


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


def _slider(label: str, value: float, css: str) -> Any:
    start, end, step = slider_range(value)
    return pn.widgets.EditableFloatSlider(label=label, value=value, start=start, end=end, step=step,
                                          format=_FORMAT, css_classes=[css],
                                          sizing_mode="stretch_width")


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
    css = f"ql-p-{p.name}"
    if p.kind == "float" and p.name == "t_final":
        return [(pn.widgets.FloatInput(label=p.label, value=value, start=0.0, css_classes=[css],
                                       sizing_mode="stretch_width"), None)]
    if p.kind == "float" and isinstance(value, int | float):
        return [(_slider(p.label, float(value), css), None)]
    if p.kind == "int" and isinstance(value, int):
        return [(pn.widgets.EditableIntSlider(label=p.label, value=value, start=1,
                                              end=max(10, 2 * value), step=1, css_classes=[css],
                                              sizing_mode="stretch_width"), None)]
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
        return [(_slider(lab, float(v), f"{css}-{i}"), i)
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
