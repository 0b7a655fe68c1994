"""The design parameters of the page: what each is, how the URL query and the text fields write it.

A :class:`Parameter` names one entry of the scenario dictionary (its key path in the
scenario-file schema, :mod:`quietloop._scenario._scenario_file`) and its kind; :func:`format_value`
writes a value as the query and the page's fields show it (floats in shortest exact form)
and :func:`parse_value` reads it back, with an error that names the parameter, the text and
the fix.  :func:`default_design` proposes a ``[design]`` table for a scenario without one.

The estimator's entries are whatever its table holds; their labels, the ones the proposed
table frees and the step that the export's sample time divides come from the estimator's
declarations (:attr:`~quietloop.estimators.Estimator.tunables`), looked up by the table's
``type`` (:func:`estimator_parameters`, :func:`estimator_step`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .._errors import ScenarioError, invalid
from ..estimators import Estimator, estimator_types

__all__ = [
    "DEFAULT_BAND",
    "Parameter",
    "default_design",
    "estimator_parameters",
    "estimator_step",
    "format_short",
    "format_value",
    "is_number",
    "kind_of",
    "parse_value",
]

#: the noise band of a scenario without a [design] table (rad/s), as in ``quietloop analyze``
DEFAULT_BAND = (400.0, 600.0)


@dataclass(frozen=True)
class Parameter:
    """One design parameter of the page.

    Attributes
    ----------
    name : str
        As the URL query spells it (``"alpha"``, ``"h"``, ``"mu"``, ``"band"``).
    path : tuple of str
        Its key path in the scenario dictionary (``("controller", "filter", "mu")``).
    kind : str
        ``"float"``, ``"int"``, ``"bool"``, ``"floats"`` (a list of numbers), ``"float_or_floats"``
        (one number or a list: ``sigma``), ``"band"`` (two numbers) or ``"json"`` (any array,
        e.g. the observer's ``gains``).
    label : str
        What the page writes next to it.
    """

    name: str
    path: tuple[str, ...]
    kind: str
    label: str

    @property
    def key_path(self) -> str:
        """The dotted key path, as the loader's messages name it."""
        return ".".join(self.path)


def is_number(v: Any) -> bool:
    """A number that is not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def kind_of(value: Any) -> str:
    """The :attr:`Parameter.kind` of an estimator entry, from its value."""
    if isinstance(value, bool):
        return "bool"
    if is_number(value):
        return "float"
    if isinstance(value, list) and all(is_number(v) for v in value):
        return "floats"
    return "json"


def _estimator_class(table: Any) -> type[Estimator] | None:
    """The estimator type of a ``[controller.estimator]`` table (None: not a table, unknown type)."""
    if not isinstance(table, Mapping):
        return None
    return estimator_types().get(table.get("type")) if isinstance(table.get("type"), str) else None


def estimator_parameters(table: Any) -> list[Parameter]:
    """The design parameters of a ``[controller.estimator]`` table: every key but ``type``.

    Parameters
    ----------
    table : object
        The table of the scenario dictionary (anything else has no parameters).

    Returns
    -------
    list of Parameter
        In the table's order, each of the kind of its value (:func:`kind_of`) and labelled as
        the estimator's :class:`~quietloop.estimators.Tunable` says (else by its key).
    """
    if not isinstance(table, Mapping):
        return []
    cls = _estimator_class(table)
    out = []
    for key, value in table.items():
        if key == "type":
            continue
        t = None if cls is None else cls.tunable(key)
        label = t.label if t is not None and t.label else key
        out.append(Parameter(key, ("controller", "estimator", key), kind_of(value), label))
    return out


def estimator_step(table: Any) -> float | None:
    """The value of the estimator's step (a tunable of kind ``"step"``, e.g. ``h``), if any.

    Parameters
    ----------
    table : object
        The ``[controller.estimator]`` table.

    Returns
    -------
    float or None
        None when the estimator has no step or the table no number for it.
    """
    cls = _estimator_class(table)
    for t in () if cls is None else cls.tunables:
        if t.kind == "step" and is_number(table.get(t.name)):
            return float(table[t.name])
    return None


def _default(cls: type[Estimator], name: str) -> Any:
    """The default of the estimator's field ``name`` (None without one)."""
    if dataclasses.is_dataclass(cls):
        for f in dataclasses.fields(cls):
            if f.name == name and f.default is not dataclasses.MISSING:
                return f.default
    return None


def format_value(value: Any) -> str:
    """A value as the query and the page's text fields write it (floats in shortest exact form).

    Parameters
    ----------
    value : object
        A number, bool, or list of them.

    Returns
    -------
    str
        ``7.0 -> "7"``, ``0.05 -> "0.05"``, ``[1.0, 2.5] -> "1, 2.5"``, ``True -> "true"``;
        nested lists as compact JSON.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text[:-2] if text.endswith(".0") else text
    if isinstance(value, list | tuple):
        if all(is_number(v) for v in value):
            return ", ".join(format_value(v) for v in value)
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def format_short(value: Any, digits: int = 6) -> str:
    """A value as the page's labels write it: numbers to ``digits`` significant digits.

    Parameters
    ----------
    value : object
        A number, bool, or list of them (anything else as :func:`format_value` writes it).
    digits : int, optional

    Returns
    -------
    str
        ``0.047499999999999994 -> "0.0475"``, ``7.0 -> "7"``, ``[0.5, 2.0] -> "0.5, 2"``.

    Examples
    --------
    >>> format_short(0.047499999999999994), format_short([1.0, 2.5]), format_short(True)
    ('0.0475', '1, 2.5', 'true')
    """
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    if isinstance(value, list | tuple) and all(is_number(v) for v in value):
        return ", ".join(format_short(v, digits) for v in value)
    return format_value(value)


def _parse_float(p: Parameter, text: str) -> float:
    try:
        out = float(text)
    except ValueError:
        raise ScenarioError(invalid(p.name, text, "is not a number", f"give {p.key_path} as a "
                                    "number, e.g. 0.05")) from None
    if not math.isfinite(out):
        raise ScenarioError(invalid(p.name, text, "is not finite", "give a finite number"))
    return out


def _parse_floats(p: Parameter, text: str) -> list[float]:
    parts = [s for s in text.replace(";", ",").split(",") if s.strip()]
    if not parts:
        raise ScenarioError(invalid(p.name, text, "is empty", "give comma-separated numbers, "
                                    "e.g. 0.5, 2, 1.5, 0.9"))
    return [_parse_float(p, s.strip()) for s in parts]


def parse_value(p: Parameter, text: Any) -> Any:
    """The value of ``p`` from what a query or a text field holds.

    Parameters
    ----------
    p : Parameter
        The parameter.
    text : str or object
        A string as :func:`format_value` writes it; anything else is taken as the value itself.

    Returns
    -------
    object

    Raises
    ------
    ScenarioError
        When the text is not of the parameter's kind; the message names the parameter, the
        text and the fix.
    """
    if not isinstance(text, str):
        return list(text) if isinstance(text, tuple) else text
    text = text.strip()
    if p.kind == "float":
        return _parse_float(p, text)
    if p.kind == "int":
        try:
            return int(text)
        except ValueError:
            raise ScenarioError(invalid(p.name, text, "is not an integer",
                                        f"give {p.key_path} as a whole number, e.g. 5")) from None
    if p.kind == "bool":
        if text.lower() not in ("true", "false", "1", "0"):
            raise ScenarioError(invalid(p.name, text, "is not true or false", "write true or false"))
        return text.lower() in ("true", "1")
    if p.kind == "floats":
        return _parse_floats(p, text)
    if p.kind == "float_or_floats":
        values = _parse_floats(p, text)
        return values[0] if len(values) == 1 else values
    if p.kind == "band":
        values = _parse_floats(p, text)
        if len(values) != 2:
            raise ScenarioError(invalid(p.name, text, "is not two numbers",
                                        "write the band as lo, hi in rad/s, e.g. 400, 600"))
        return values
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        raise ScenarioError(invalid(p.name, text, "is not a JSON array", "write e.g. "
                                    "[[0.5, 0.16], [0.5, 0.0525]]")) from None


def default_design(data: Mapping[str, Any]) -> dict[str, Any]:
    """A ``[design]`` table for a scenario that has none: its own values as the centre.

    Free are ``alpha`` and ``D``, the estimator's parameters that it proposes
    (:attr:`~quietloop.estimators.Tunable.proposed`: the step ``h`` from a quarter to twice
    its value, the observers' gain ``ell`` from a quarter to four times) and the filter's
    ``mu``, ``alpha`` and ``mu`` each from a quarter to four times its value; the objective
    is the band peak of the highest estimate's error at the nominal plant over
    :data:`DEFAULT_BAND`, and the tuned design must be robustly stable over the box.

    Parameters
    ----------
    data : mapping
        The scenario dictionary.

    Returns
    -------
    dict
        The table, for :func:`~quietloop.tuning._spec.design_spec_from_dict`.
    """
    ctrl = data.get("controller", {}) if isinstance(data.get("controller"), Mapping) else {}
    free: dict[str, list[float]] = {}
    alpha = ctrl.get("alpha")
    if is_number(alpha) and alpha > 0:
        free["alpha"] = [alpha / 4, alpha * 4]
    free["D"] = [0.25, 4.0]
    est = ctrl.get("estimator")
    cls = _estimator_class(est)
    for t in () if cls is None else cls.tunables:
        value = est.get(t.name, _default(cls, t.name))
        if t.proposed is not None and is_number(value) and value > 0:
            free[t.key] = [value * t.proposed[0], value * t.proposed[1]]
    filt = ctrl.get("filter", {}) if isinstance(ctrl.get("filter"), Mapping) else {}
    if is_number(filt.get("mu")) and filt["mu"] > 0:
        free["filter.mu"] = [filt["mu"] / 4, filt["mu"] * 4]
    D = ctrl.get("D")
    order = len(D) if isinstance(D, list) and D else 1
    return {"band": list(DEFAULT_BAND), "seed": 0, "starts": 2, "screen": 10, "polish": 1,
            "method": "nelder-mead", "max_evaluations": 200, "free": free,
            "objective": {"type": "band_peak", "outputs": {f"e{order - 1}": 1.0},
                          "over": "nominal"}}
