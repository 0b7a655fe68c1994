"""Scenario files: load, validate and write the TOML description of a :class:`Scenario`.

A scenario file has this schema (every key below is the complete list of
allowed keys of its table; anything else is an error)::

    name = "fig1"                 # required, string of letters, digits, '_', '-', '.'
    description = "..."           # optional string
    t_final = 20.0                # required, > 0 (seconds)
    dt = 2.5e-4                   # optional integration step (> 0); default: chosen from rtol
    rtol = 1e-6                   # optional accuracy target of the simulations, relative to
                                  # each state's peak (default 1e-6); dt wins when both are given

    [parameters]                  # optional: named (physical) parameters of the plant
    ks = { nominal = 1.0, range = [0.5, 2.0] }  # uncertain: part of the set Xi
    m1 = { nominal = 1.0 }        # fixed (no range); nominal defaults to the range's middle

    [plant]                       # required; every polynomial is written highest power first
    Q = [1, 0.1, 2, 3, 1]         # required: Q(p), monic; entries are numbers or expressions
    R = [1]                       # optional (default [1]): R(p), monic, Hurwitz
    k = 1.0                       # optional (default 1), > 0
    z0 = [1, 0, 0, -1]            # optional: z(0), z'(0), ... (missing ones are 0)
    # with [parameters], any entry may be an expression in them: Q = [1, 0, "2*ks", 0, 0],
    # k = "ks", z0 = [0, 1, 0, "-ks"] (numbers, names, + - * / ^ and parentheses only)

    [box]                         # optional: independent coefficients of Xi, name = [lower, upper]
    q3 = [-1, 0.1]                # names q0.., r0.., k as in Plant.coefficients (their
                                  # [plant] entries must be numbers)

    [signals.w]                   # optional (default zero); the same for [signals.f]
    type = "sinusoids"            # amplitudes, frequencies (rad/s), phases (optional, rad)
    # type = "constant"           # value
    # type = "zero"               # (no other key)
    # type = "band_limited"       # low, high (rad/s), rms, seed, components (optional)
    # type = "impulse"            # amplitude, time (optional, s; default 0): a state jump
    # type = "step"               # amplitude, time (optional, s; default 0)
    # type = "sampled"            # file = "w.csv" (columns t,value; relative to the TOML
    #                             # file's folder) or t = [...] and values = [...];
    #                             # kind = "cubic" | "linear" (optional)

    [controller]                  # required
    alpha = 7
    D = [0.5, 2, 1.5, 0.9]        # D(lambda) of (20), highest power first like Q and R:
                                  # [d_{g-1}, ..., d_1, d_0], g = relative degree of the plant
    start = "zero"                # optional: the controller's initial history, "zero"
                                  # (default: states and delayed samples 0) or "hold" (at
                                  # rest on the first measurement y(0), as when deployed)

    [controller.estimator]        # required; its order is len(D)
    type = "delayed_differences"  # h (required)
    # type = "high_gain"          # ell (default 110), coefficients a_1..a_g (optional)
    # type = "low_power_high_gain"  # ell (default 110), gains = [[k1, k2], ...]
    #                             # (optional for order 4), inject_input (default false),
    #                             # k (default: the plant's k)

    [controller.filter]           # optional (absent: no filter)
    r = 5                         # integer >= 1
    mu = 0.01
    sigma = 1                     # one number for all filters, or r numbers

    [design]                      # optional: a design problem for `quietloop tune`, read and
                                  # validated by quietloop.tuning._spec (ignored here)

Every problem raises :class:`~quietloop._errors.ScenarioError` whose message
starts with the source (file name or ``<dict>``) and names the key path
(e.g. ``controller.filter.mu``), the value and the fix.  Errors of the model
constructors keep their text, prefixed by the key path.

The scenarios of Section 5 of the paper ship with the package, see
:data:`PACKAGED_SCENARIOS` and :func:`packaged_scenario`.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

from .._errors import ParameterError, ScenarioError, invalid
from .._expressions import Expression, is_identifier
from .._model import (
    START_MODES,
    LowPassCascade,
    OutputFeedback,
    ParameterBox,
    Plant,
    PlantModel,
    Signal,
    Zero,
    signal_types,
)
from ..estimators import Estimator, estimator_types
from ..simulation import check_rtol
from ._scenario import Scenario
from ._table import Table
from ._toml_files import packaged_files, read_toml
from ._values import is_name, is_number, type_name

__all__ = [
    "PACKAGED_SCENARIOS",
    "dump_scenario_toml",
    "load_scenario",
    "packaged_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
]

_TOP_KEYS = ("name", "description", "t_final", "dt", "rtol", "parameters", "plant", "box", "signals",
             "controller", "design")  # [design] is read by quietloop.tuning._spec (ignored here)
_PLANT_KEYS = ("Q", "R", "k", "z0")
_SIGNALS_KEYS = ("w", "f")
_CONTROLLER_KEYS = ("alpha", "D", "estimator", "filter", "start")
_PARAMETER_KEYS = ("nominal", "range")
_FILTER_KEYS = ("r", "mu", "sigma")


# --------------------------------------------------------------------------- reading
def _parameters(t: Table | None) -> dict[str, tuple[float, ...]]:
    """``[parameters]``: ``{name: (value,)}`` for fixed ones, ``(nominal, lo, hi)`` for uncertain ones."""
    if t is None:
        return {}
    if not t.data:
        raise t.error(f"{t.path}: the table is empty. Fix: declare a parameter, e.g. "
                      "ks = { nominal = 1.0, range = [0.5, 2.0] }, or remove the table.")
    out: dict[str, tuple[float, ...]] = {}
    for name in t.data:
        key = t.key(str(name))
        if not is_identifier(name):
            raise t.invalid(str(name), name, "is not a valid parameter name",
                            "use letters, digits and '_', starting with a letter")
        entry = t.require(str(name), "table", hint=" with nominal and/or range")
        sub = t.at(str(name), entry)
        sub.only(_PARAMETER_KEYS)
        rng = sub.get("range", "interval")
        nominal = sub.get("nominal", "number")
        if rng is None and nominal is None:
            raise t.error(f"{key}: has neither nominal nor range. Fix: write e.g. "
                          f"{name} = {{ nominal = 1.0, range = [0.5, 2.0] }}.")
        if rng is not None:
            lo, hi = float(rng[0]), float(rng[1])
            if lo > hi:
                raise sub.invalid("range", rng, "is inverted (lower > upper)",
                                  f"write [{hi:g}, {lo:g}]")
            nom = 0.5 * (lo + hi) if nominal is None else float(nominal)
            if not lo <= nom <= hi:
                raise sub.invalid("nominal", nominal, f"lies outside the range [{lo:g}, {hi:g}]",
                                  "put the nominal value inside the range")
            out[str(name)] = (nom, lo, hi)
        else:
            out[str(name)] = (float(nominal),)
    return out


def _expressions(t: Table, key: str, values: list, names: list[str]) -> list[Expression]:
    out = []
    for i, v in enumerate(values):
        try:
            out.append(Expression.parse(v, names=names, label=f"{t.key(key)}[{i}]"))
        except ParameterError as exc:  # the message starts with the key path already
            raise t.error(str(exc)) from exc
    return out


def _plant(t: Table, params: dict[str, tuple[float, ...]], box_table: Table | None
           ) -> tuple[Plant, ParameterBox | None, tuple[float | Expression, ...]]:
    """The plant, the box (from [parameters] and/or [box]) and z0."""
    t.only(_PLANT_KEYS)
    names = list(params)
    Q = _expressions(t, "Q", t.require("Q", "coefficients"), names)
    R = _expressions(t, "R", t.get("R", "coefficients", [1.0]), names)
    k = _expressions(t, "k", [t.get("k", "coefficient", 1.0)], names)[0]
    # z0 entries in fixed parameters only are numbers; those in uncertain ones vary over the box
    fixed = {name: p[0] for name, p in params.items() if len(p) == 1}
    z0 = tuple(e(fixed) if e.names <= set(fixed) else e
               for e in _expressions(t, "z0", t.get("z0", "coefficients", []), names))
    fields = {"Q": t.key("Q"), "R": t.key("R"), "k": t.key("k")}
    if not params:
        with t.building(fields=fields):
            plant = Plant(Q=tuple(e() for e in Q), R=tuple(e() for e in R), k=k())
        return plant, None if box_table is None else _box(box_table, plant), z0
    # a model in named parameters; [box] entries become parameters named like their coefficient
    spec: dict[str, Any] = {name: p if len(p) == 3 else p[0] for name, p in params.items()}
    if box_table is not None:
        if not box_table.data:
            raise box_table.error(f"{box_table.path}: the table is empty. Fix: give at least "
                                  "one interval, or remove the [box] table.")
        n, m = len(Q) - 1, len(R) - 1
        where = {f"q{i}": ("Q", n - i) for i in range(n)} | {f"r{i}": ("R", m - i) for i in range(m)}
        where["k"] = ("k", 0)
        lists = {"Q": Q, "R": R, "k": [k]}
        for name in box_table.data:
            lo, hi = box_table.require(str(name), "interval")
            if name not in where:
                raise box_table.invalid(str(name), [lo, hi], "is not a coefficient of the plant",
                                        f"use names among {list(where)}")
            if name in params:
                raise box_table.invalid(str(name), [lo, hi], f"is also declared in [parameters] "
                                        f"as {name!r}", "keep one of the two")
            label, idx = where[name]
            expr = lists[label][idx]
            if not expr.is_constant:
                raise box_table.invalid(str(name), [lo, hi], f"is uncertain, but plant.{label} "
                                        f"already writes it as {expr.text!r}", "give its "
                                        "uncertainty through the parameters it depends on")
            spec[str(name)] = (expr(), float(lo), float(hi))
            lists[label][idx] = Expression(str(name), ("name", str(name)))
        k = lists["k"][0]
    with t.building(fields=fields):
        model = PlantModel(Q=tuple(Q), R=tuple(R), k=k, parameters=tuple(spec))
    with t.building("parameters"):
        box = ParameterBox.from_model(model, spec)
    return box.plant, (box if box.dimension else None), z0


def _box(t: Table, plant: Plant) -> ParameterBox:
    if not t.data:
        raise t.error(f"{t.path}: the table is empty. Fix: give at least one interval, "
                      "e.g. q3 = [-1.0, 0.1], or remove the [box] table.")
    intervals: dict[str, tuple[float, float]] = {}
    for name in t.data:
        lo, hi = t.require(str(name), "interval")
        with t.building(t.key(str(name))):
            ParameterBox(plant, {name: (lo, hi)})
        intervals[str(name)] = (lo, hi)
    with t.building():
        return ParameterBox(plant, intervals)


def _read_csv(table: Table, key: str, file: str) -> tuple[list[float], list[float]]:
    path = table.resolve(file)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise table.error(invalid(key, file, f"cannot be read ({exc.strerror or exc})",
                                  "give a CSV path relative to the scenario file's folder"
                                  )) from exc
    t: list[float] = []
    v: list[float] = []
    header_allowed = True
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        try:
            numbers = [float(c) for c in cells]
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise table.error(invalid(key, file, f"has a non-numeric line {lineno}: {row!r}",
                                      "write two numeric columns t,value (one optional header "
                                      "line)")) from None
        header_allowed = False
        if len(numbers) != 2:
            raise table.error(invalid(key, file, f"line {lineno} has {len(numbers)} column(s)",
                                      "write exactly two columns t,value"))
        t.append(numbers[0])
        v.append(numbers[1])
    return t, v


def _signal(t: Table | None) -> Signal:
    if t is None:
        return Zero()
    types = signal_types()
    kind = t.require("type", "string", f" with one of {list(types)}")
    if kind not in types:
        raise t.invalid("type", kind, "is not a known signal type", f"use one of {list(types)}")
    cls = types[kind]
    keys = ("type", *(key for key, _, _ in cls.schema))
    t.only(keys, f' for type = "{kind}"')
    fields = {name: t.key(name) for name in keys}
    values = t.read(cls.schema)
    if any(key == "file" for key, _, _ in cls.schema):  # samples in a CSV file or inline
        has_inline = "t" in values or "values" in values
        if ("file" in values) == has_inline:
            raise t.error(
                f"{t.path}: a {kind} signal needs either file = \"name.csv\" or both t = [...] "
                f"and values = [...], not {'both' if has_inline else 'neither'}. "
                "Fix: keep exactly one of the two forms.")
        if "file" in values:
            values["t"], values["values"] = _read_csv(t, t.key("file"), values.pop("file"))
            fields = {**fields, "t": t.key("file"), "values": t.key("file")}
        else:
            t.require("t", "numbers")
            t.require("values", "numbers")
    with t.building(fields=fields):
        return cls.from_dict(values)


def _estimator(t: Table, order: int, plant: Plant) -> Estimator:
    types = estimator_types()
    kind = t.require("type", "string", f" with one of {list(types)}")
    if kind not in types:
        raise t.invalid("type", kind, "is not a known estimator type",
                        f"use one of {list(types)}")
    cls = types[kind]
    keys = ("type", *(key for key, _, _ in cls.schema))
    t.only(keys, f' for type = "{kind}"')
    fields = {name: t.key(name) for name in keys}
    fields["order"] = "controller.D"  # the order is len(D)
    values = t.read(cls.schema)
    with t.building(fields=fields):
        est = cls.from_dict(values, order=order, k=plant.k)
    if est.order != order and cls.order_key is not None:
        key = cls.order_key
        raise t.invalid(
            key, t.data[key], f"gives an estimator of order {est.order}, "
            f"but controller.D has {order} entries",
            f"give {key} for an estimator of order {order}, one entry per estimated derivative")
    return est


def _filter(t: Table | None) -> LowPassCascade | None:
    if t is None:
        return None
    t.only(_FILTER_KEYS)
    r = t.require("r", "integer")
    mu = t.require("mu", "number")
    sigma = t.get("sigma", "number_or_numbers", 1.0)
    fields = {name: t.key(name) for name in _FILTER_KEYS}
    with t.building(fields=fields):
        return LowPassCascade(r=r, mu=mu, sigma=sigma if is_number(sigma) else tuple(sigma))


def _start(t: Table) -> str:
    """``[controller] start``: "zero" (default) or "hold"."""
    start = t.get("start", "string", "zero")
    if start not in START_MODES:
        raise t.invalid("start", start, "is not a known start of the controller",
                        'write start = "zero" (states and history 0, the default) or '
                        'start = "hold" (initialised from the first measurement)')
    return start


def _controller(t: Table, plant: Plant) -> OutputFeedback:
    if "d" in t.data and "D" not in t.data:
        raise t.invalid(
            "d", t.data["d"], "is not a key of [controller]: the law's polynomial is "
            "written D, highest power first like Q and R",
            f"write D = {list(t.data['d'])[::-1] if isinstance(t.data['d'], list) else '[...]'} "
            "(d_{g-1} first, d_0 last)")
    t.only(_CONTROLLER_KEYS)
    alpha = t.require("alpha", "number")
    D = t.require("D", "numbers")
    if len(D) != plant.gamma:
        raise t.invalid(
            "D", D, f"has {len(D)} entries, but the plant's relative degree is "
            f"gamma = n - m = {plant.gamma}",
            f"give {plant.gamma} coefficients of D, highest power first: [d_{plant.gamma - 1}, ..., d_0]")
    d = list(D)[::-1]
    est_table = t.table("estimator", hint=f" with type = one of {list(estimator_types())}")
    estimator = _estimator(est_table, len(d), plant)
    lp_filter = _filter(t.optional_table("filter"))
    fields = {"alpha": t.key("alpha"), "d": t.key("D"), "estimator": t.key("estimator"),
              "filter": t.key("filter")}
    with t.building(fields=fields):
        return OutputFeedback(alpha=alpha, d=tuple(d), estimator=estimator, filter=lp_filter)


def scenario_from_dict(
    data: Mapping[str, Any], source: str = "<dict>", *, base_dir: str | PathLike | None = None
) -> Scenario:
    """Build and validate a :class:`Scenario` from a dictionary of the file schema.

    Parameters
    ----------
    data : mapping
        The parsed TOML document (see the module docstring for the schema).
    source : str, optional
        Where ``data`` comes from; starts every error message.
    base_dir : path, optional
        Folder against which relative ``file`` paths of sampled signals are
        resolved (default: the current directory).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        For an unknown, missing or mistyped key, or a value a model
        constructor rejects; the message names the key path.
    """
    top = Table(data, "", source, base_dir)
    if not isinstance(data, Mapping):
        raise top.invalid("scenario", data, f"has type {type_name(data)}, expected a table",
                          "pass a dict of the scenario schema")
    top.only(_TOP_KEYS)
    name = top.require("name", "string")
    if not is_name(name):
        raise top.invalid("name", name, "must be a non-empty identifier of letters, digits, "
                          "'_', '-' and '.' (it is used in file names)", 'write e.g. name = "fig1"')
    description = top.get("description", "string", "")
    t_final = top.require("t_final", "number")
    dt = top.get("dt", "number")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise top.invalid("dt", dt, "must be a finite step > 0 (seconds)",
                          "write e.g. dt = 2.5e-4, or omit it for the default step")
    rtol = top.get("rtol", "number")
    if rtol is not None:
        with top.building("rtol"):
            rtol = check_rtol(rtol)
    params = _parameters(top.optional_table("parameters"))
    plant, box, z0 = _plant(top.table("plant", hint=" with Q = [1, q_{n-1}, ..., q_0] (highest "
                                      "power first)"), params, top.optional_table("box"))
    signals_table = top.optional_table("signals")
    w = f = Zero()
    if signals_table is not None:
        signals_table.only(_SIGNALS_KEYS)
        w = _signal(signals_table.optional_table("w"))
        f = _signal(signals_table.optional_table("f"))
    controller_table = top.table("controller", hint=" with alpha, d and a "
                                 "[controller.estimator] table")
    law = _controller(controller_table, plant)
    start = _start(controller_table)
    with top.building(fields={"z0": "plant.z0", "t_final": "t_final", "name": "name"}):
        return Scenario(name=name, plant=plant, law=law, w=w, f=f, z0=z0,
                        t_final=float(t_final), box=box,
                        dt=None if dt is None else float(dt), description=description, rtol=rtol,
                        start=start)


def load_scenario(path: str | PathLike) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : path
        The file; relative ``file`` paths inside it are resolved against its folder.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not valid TOML, or does not follow the schema.
    """
    p = Path(path)
    fix = "give the path of an existing UTF-8 TOML file"
    if not p.exists() and str(path) in packaged_files("scenarios"):
        fix += f" (for the shipped scenario, call packaged_scenario({str(path)!r}))"
    data = read_toml(p, fix)
    return scenario_from_dict(data, source=str(p), base_dir=p.parent)


# --------------------------------------------------------------------------- writing
def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The dictionary of the file schema for ``scenario``: :meth:`Scenario.to_dict`.

    Parameters
    ----------
    scenario : Scenario
        The scenario to write.

    Returns
    -------
    dict
        ``scenario_from_dict(scenario_to_dict(s)) == s``.

    Raises
    ------
    ScenarioError
        If ``scenario`` is not a Scenario or a part cannot be written.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(invalid("scenario", type(scenario).__name__, "is not a Scenario",
                                    "pass a quietloop._scenario._scenario.Scenario"))
    return scenario.to_dict()


def dump_scenario_toml(scenario: Scenario) -> str:
    """The scenario as TOML text that :func:`load_scenario` reads back to an equal scenario.

    Written by tomli-w; floats in their shortest exact form, so nothing is rounded.

    Parameters
    ----------
    scenario : Scenario
        The scenario to write.

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        As :func:`scenario_to_dict`, or when a number is not finite (TOML's ``inf`` and
        ``nan`` would not read back as a valid scenario).
    """
    import tomli_w

    data = scenario_to_dict(scenario)
    _require_finite(data, "")
    return tomli_w.dumps(data)


def _require_finite(value: Any, key: str) -> None:
    """Refuse a non-finite float anywhere in ``value``, naming its key path."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            _require_finite(v, f"{key}.{k}" if key else str(k))
    elif isinstance(value, list | tuple):
        for v in value:
            _require_finite(v, key)
    elif isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(invalid(key, value, "is not finite", "use finite numbers"))


# --------------------------------------------------------------------------- packaged
#: The scenarios of Section 5 of the paper shipped with the package: name -> file.
PACKAGED_SCENARIOS: dict[str, Path] = packaged_files("scenarios")


def packaged_scenario(name: str) -> Scenario:
    """Load a shipped scenario by name (a key of :data:`PACKAGED_SCENARIOS`, e.g. ``"fig1"``).

    Parameters
    ----------
    name : str
        The scenario's name.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If there is no packaged scenario of that name.
    """
    if name not in PACKAGED_SCENARIOS:
        raise ScenarioError(invalid("name", name, "is not a packaged scenario",
                                    f"use one of {list(PACKAGED_SCENARIOS)}, or load_scenario("
                                    "path) for your own file"))
    return load_scenario(PACKAGED_SCENARIOS[name])
