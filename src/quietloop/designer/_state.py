"""The designer's state: one scenario dictionary, its design parameters, the URL query and the TOML.

A :class:`DesignState` holds the scenario as the dictionary of the scenario-file schema
(:mod:`quietloop._scenario._scenario_file`) plus its ``[design]`` table (:mod:`quietloop.tuning._spec`).
The page's sliders and fields read and write the design parameters of that dictionary by name
(:attr:`DesignState.parameters`); everything is validated where the files are validated, by
:func:`~quietloop._scenario._scenario_file.scenario_from_dict` and
:func:`~quietloop.tuning._spec.design_spec_from_dict`, so the page's errors are the loader's,
with the same key paths.  Nothing here computes a number about the loop.

The design parameters, in the order the page shows them, by the name the URL query uses:

* ``alpha``, ``D`` (the law; ``D`` highest power first, as in the file);
* the estimator's own entries, whatever its table holds, labelled as the estimator declares
  (:func:`~quietloop.designer._params.estimator_parameters`): ``h`` (delayed differences),
  ``ell`` and ``coefficients`` (high-gain observer), ``ell``, ``gains``, ``inject_input`` and
  ``k`` (low-power observer);
* ``r``, ``mu``, ``sigma`` (the filter, when the scenario has one);
* ``band`` (the noise band, rad/s: the ``band`` of the ``[design]`` table) and ``t_final``
  (the horizon of the page's simulations, the scenario's own).

``?alpha=7&h=0.05&mu=0.01&r=5`` is such a query: :meth:`DesignState.query` writes it and
:meth:`DesignState.apply_query` reads it back to the same values.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any
from urllib.parse import urlencode

from .._errors import ScenarioError, invalid
from .._scenario import Scenario, dump_scenario_toml, scenario_from_dict, scenario_to_dict
from ._params import (
    Parameter,
    default_design,
    estimator_parameters,
    format_short,
    format_value,
    is_number,
    parse_value,
)

__all__ = ["PLANT_TABLES", "DesignState", "refuse_files"]

#: the tables of the scenario that the page's plant editor shows as TOML text
PLANT_TABLES = ("parameters", "plant", "box", "signals")
def refuse_files(data: Mapping[str, Any], source: str) -> None:
    """Refuse a sampled signal read from a file: the page reads no file but the one named at its
    start (whose signals arrive inline) and the ones uploaded.

    Parameters
    ----------
    data : mapping
        A scenario dictionary.
    source : str
        Starts the message.

    Raises
    ------
    ScenarioError
        Naming the key path (``signals.w.file``) and the fix (``t`` and ``values`` inline).
    """
    signals = data.get("signals")
    if not isinstance(signals, Mapping):
        return
    for key, table in signals.items():
        if isinstance(table, Mapping) and "file" in table:
            raise ScenarioError(f"{source}: signals.{key}.file: " + invalid(
                "file", table["file"], "is a file to read, and the designer reads no file but the "
                "one it was started with and the ones uploaded",
                "write the samples inline (t = [...] and values = [...]), or start the designer "
                "with the scenario file that names it"))


def _toml_table(text: str, source: str, allowed: Iterable[str], what: str) -> dict[str, Any]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: is not valid TOML ({exc}). Fix: correct the syntax.") from None
    allowed = tuple(allowed)
    extra = [k for k in data if k not in allowed]
    if extra:
        raise ScenarioError(f"{source}: {extra[0]}: is not a table of the {what}. Fix: write only "
                            f"the tables {list(allowed)} here.")
    return data


class DesignState:
    """The page's design: a scenario dictionary with its ``[design]`` table, edited by name.

    Parameters
    ----------
    data : mapping
        The scenario-file dictionary, optionally with a ``design`` table (a default one,
        :func:`default_design`, is added when it has none).  It is copied.
    source : str, optional
        Starts every error message (the loader's convention), e.g. the file name.
    """

    def __init__(self, data: Mapping[str, Any], source: str = "designer") -> None:
        self.data: dict[str, Any] = copy.deepcopy(dict(data))
        self.source = source
        if "design" not in self.data:
            self.data["design"] = default_design(self.data)

    # ------------------------------------------------------------- construction
    @classmethod
    def from_scenario(cls, scenario: Scenario, design: Mapping[str, Any] | None = None,
                      source: str | None = None) -> DesignState:
        """The state of a scenario (and, optionally, its ``[design]`` table).

        Parameters
        ----------
        scenario : Scenario
            The scenario; written with :func:`~quietloop._scenario._scenario_file.scenario_to_dict`.
        design : mapping, optional
            The ``[design]`` table (default :func:`default_design`).
        source : str, optional
            For the error messages (default the scenario's name).

        Returns
        -------
        DesignState
        """
        data = scenario_to_dict(scenario)
        if design is not None:
            data["design"] = copy.deepcopy(dict(design))
        return cls(data, source or scenario.name)

    @classmethod
    def from_toml(cls, text: str, source: str = "designer") -> DesignState:
        """The state of a scenario file's text (what the page's export writes).

        Parameters
        ----------
        text : str
            TOML of the scenario schema, optionally with ``[design]``.
        source : str, optional
            The file's name, for the messages.

        Returns
        -------
        DesignState
            In canonical form: the scenario is validated and written back, so that every
            default the file leaves out is a visible parameter.

        Raises
        ------
        ScenarioError
            If the text is not TOML or not a valid scenario (the loader's message).
        """
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{source}: is not valid TOML ({exc}). Fix: correct the syntax.") from None
        design = data.pop("design", None)
        refuse_files(data, source)
        scenario = scenario_from_dict(data, source=source)
        return cls.from_scenario(scenario, design, source)

    def copy(self) -> DesignState:
        """An independent copy (another browser session's state)."""
        return DesignState(self.data, self.source)

    # ------------------------------------------------------------- parameters
    @property
    def parameters(self) -> list[Parameter]:
        """The design parameters of this scenario, in the page's order (see the module docstring)."""
        ctrl = self.data.get("controller")
        ctrl = ctrl if isinstance(ctrl, Mapping) else {}
        out = [Parameter("alpha", ("controller", "alpha"), "float", "α"),
               Parameter("D", ("controller", "D"), "floats", "D")]
        out += estimator_parameters(ctrl.get("estimator"))
        if isinstance(ctrl.get("filter"), Mapping):
            out += [Parameter("r", ("controller", "filter", "r"), "int", "r"),
                    Parameter("mu", ("controller", "filter", "mu"), "float", "μ"),
                    Parameter("sigma", ("controller", "filter", "sigma"), "float_or_floats", "σ")]
        out += [Parameter("band", ("design", "band"), "band", "noise band [rad/s]"),
                Parameter("t_final", ("t_final",), "float", "t_final [s]")]
        return out

    def parameter(self, name: str) -> Parameter:
        """The parameter called ``name``.

        Parameters
        ----------
        name : str

        Returns
        -------
        Parameter

        Raises
        ------
        ScenarioError
            When this scenario has no such design parameter (the message lists those it has).
        """
        for p in self.parameters:
            if p.name == name:
                return p
        raise ScenarioError(invalid(name, None, "is not a design parameter of this scenario",
                                    f"use one of {[p.name for p in self.parameters]}"))

    def get(self, name: str) -> Any:
        """The current value of a parameter (None when its key is missing).

        Parameters
        ----------
        name : str
        """
        node: Any = self.data
        for key in self.parameter(name).path:
            if not isinstance(node, Mapping) or key not in node:
                return None
            node = node[key]
        return copy.deepcopy(node)

    def set(self, name: str, value: Any) -> None:
        """Set a parameter; strings are parsed (:func:`parse_value`), nothing else is checked here.

        Parameters
        ----------
        name : str
        value : object
            The value, or its text.

        Raises
        ------
        ScenarioError
            For an unknown name or text that is not of the parameter's kind.
        """
        p = self.parameter(name)
        node = self.data
        for key in p.path[:-1]:
            node = node.setdefault(key, {})
        node[p.path[-1]] = parse_value(p, value)

    def values(self) -> dict[str, Any]:
        """Every design parameter by name."""
        return {p.name: self.get(p.name) for p in self.parameters}

    # ------------------------------------------------------------- keys and labels
    def key(self, *parts: str) -> str:
        """A fingerprint of the parts of the state a result depends on.

        Parameters
        ----------
        *parts : str
            ``"loop"`` (plant, box, parameters and controller: what the certificate depends
            on), ``"band"``, ``"sim"`` (t_final and signals) or ``"design"``; none: everything.

        Returns
        -------
        str
        """
        parts = parts or ("loop", "band", "sim", "design")
        picked: dict[str, Any] = {}
        for part in parts:
            if part == "loop":
                picked.update({k: self.data.get(k) for k in ("parameters", "plant", "box",
                                                              "controller")})
            elif part == "band":
                picked["band"] = self.get("band")
            elif part == "sim":
                picked.update({k: self.data.get(k) for k in ("t_final", "signals", "dt", "rtol")})
            elif part == "design":
                picked["design"] = self.data.get("design")
        return json.dumps(picked, sort_keys=True, default=str)

    def label(self, *extra: str) -> str:
        """The design parameters in words, for "computed for ..." captions.

        Parameters
        ----------
        *extra : str
            Also name these (``"band"``, ``"t_final"``); the law's parameters are always named.

        Returns
        -------
        str
            E.g. ``"α = 7, D = [0.5, 2, 1.5, 0.9], h = 0.05, r = 5, μ = 0.01, σ = 1"``, with
            ``"; plant/box #1a2b3c"`` (a fingerprint of the plant tables) when they were edited.
        """
        shown = [p for p in self.parameters if p.name not in ("band", "t_final") or p.name in extra]
        words = []
        for p in shown:
            v = self.get(p.name)
            text = format_short(v)
            if isinstance(v, list) and p.kind != "json":
                text = f"[{text}]"
            words.append(f"{p.label} = {text}")
        plant = json.dumps({k: self.data.get(k) for k in PLANT_TABLES}, sort_keys=True, default=str)
        digest = hashlib.sha1(plant.encode()).hexdigest()[:6]
        return ", ".join(words) + f"; plant/box #{digest}"

    # ------------------------------------------------------------- validation
    def scenario(self) -> Scenario:
        """The validated scenario.

        Returns
        -------
        Scenario

        Raises
        ------
        ScenarioError
            The loader's message, naming the key path (``designer: controller.filter.mu: ...``);
            also for a sampled signal read from a file (:func:`refuse_files`).
        """
        data = {k: v for k, v in self.data.items() if k != "design"}
        refuse_files(data, self.source)
        return scenario_from_dict(data, source=self.source)

    def band(self) -> tuple[float, float]:
        """The noise band (rad/s), checked: two finite numbers, ``0 < lo < hi``.

        Returns
        -------
        (float, float)

        Raises
        ------
        ScenarioError
        """
        band = self.get("band")
        ok = (isinstance(band, list) and len(band) == 2 and all(is_number(b) for b in band)
              and all(math.isfinite(b) for b in band) and 0 < band[0] < band[1])
        if not ok:
            raise ScenarioError(f"{self.source}: design.band: " + invalid(
                "band", band, "must be two finite frequencies 0 < lo < hi (rad/s)",
                "write e.g. 400, 600"))
        return float(band[0]), float(band[1])

    def design_spec(self, scenario: Scenario | None = None) -> Any:
        """The validated ``[design]`` table (a :class:`~quietloop.tuning.DesignSpec`).

        Parameters
        ----------
        scenario : Scenario, optional
            The scenario it tunes (default :meth:`scenario`).

        Returns
        -------
        DesignSpec

        Raises
        ------
        ScenarioError
            With the key path (``design.free.filter.mu``).
        """
        from ..tuning import design_spec_from_dict

        scenario = self.scenario() if scenario is None else scenario
        return design_spec_from_dict(self.data.get("design"), scenario, source=self.source)

    # ------------------------------------------------------------- query and files
    def query(self) -> str:
        """The design parameters as a URL query (``alpha=7&D=0.5%2C2%2C1.5%2C0.9&h=0.05...``).

        Returns
        -------
        str
            Without the leading ``?``; :meth:`apply_query` reads it back to equal values.
        """
        pairs = [(name, format_value(v)) for name, v in self.values().items() if v is not None]
        return urlencode(pairs)

    def apply_query(self, query: Mapping[str, Any]) -> list[str]:
        """Set the parameters a URL query names; every other one keeps its value.

        Parameters
        ----------
        query : mapping
            Name to text (or to a list of texts: the last one counts), e.g.
            ``pn.state.location.query_params`` or ``urllib.parse.parse_qs(...)``.

        Returns
        -------
        list of str
            One message per entry that could not be applied (unknown name, bad text); the
            others are applied.
        """
        errors = []
        for name, value in query.items():
            text = value[-1] if isinstance(value, list) and value and isinstance(value[-1], str) else value
            try:
                self.set(name, text if isinstance(text, str) else str(text))
            except ScenarioError as exc:
                errors.append(f"URL query: {exc}")
        return errors

    def to_toml(self) -> str:
        """The scenario file of this design: the scenario, then its ``[design]`` table.

        Returns
        -------
        str
            Read by :func:`~quietloop.load_scenario`, by ``quietloop certify`` and ``quietloop
            tune``, and by :meth:`from_toml` back to an equal state.

        Raises
        ------
        ScenarioError
            When the current input is not a valid scenario.
        """
        import tomli_w

        text = dump_scenario_toml(self.scenario())
        return text + "\n" + tomli_w.dumps({"design": self.data.get("design", {})})

    def plant_text(self) -> str:
        """The plant, box, parameters and signals tables as TOML (the page's plant editor)."""
        import tomli_w

        return tomli_w.dumps({k: self.data[k] for k in PLANT_TABLES if k in self.data})

    def set_plant_text(self, text: str) -> None:
        """Replace the plant, box, parameters and signals tables by those of ``text``.

        A table left out of the text is removed (no ``[box]``: no uncertainty).  Only the TOML
        syntax and the table names are checked here; :meth:`scenario` validates the rest.

        Parameters
        ----------
        text : str

        Raises
        ------
        ScenarioError
            For invalid TOML or another table.
        """
        tables = _toml_table(text, f"{self.source} (plant text)", PLANT_TABLES, "plant editor")
        for k in PLANT_TABLES:
            self.data.pop(k, None)
        self.data.update(tables)

    def design_text(self) -> str:
        """The ``[design]`` table as TOML (the page's tune editor)."""
        import tomli_w

        return tomli_w.dumps({"design": self.data.get("design", {})})

    def set_design_text(self, text: str) -> None:
        """Replace the ``[design]`` table by the one in ``text``.

        Parameters
        ----------
        text : str
            TOML with a ``[design]`` table (and nothing else).

        Raises
        ------
        ScenarioError
            For invalid TOML, another table or no ``[design]``.
        """
        tables = _toml_table(text, f"{self.source} (design text)", ("design",), "design editor")
        if "design" not in tables:
            raise ScenarioError(f"{self.source} (design text): design: is missing. Fix: write a "
                                "[design] table (see quietloop.tuning._spec).")
        self.data["design"] = tables["design"]

    def set_controller(self, controller: Mapping[str, Any]) -> None:
        """Replace the controller table (e.g. by a tuned design's).

        Parameters
        ----------
        controller : mapping
            A ``[controller]`` table of the scenario schema.
        """
        self.data["controller"] = copy.deepcopy(dict(controller))
