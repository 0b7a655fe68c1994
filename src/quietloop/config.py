"""Scenario files: load, validate and write the TOML description of a :class:`Scenario`.

A scenario file has this schema (every key below is the complete list of
allowed keys of its table; anything else is an error)::

    name = "fig1"                 # required, string of letters, digits, '_', '-', '.'
    description = "..."           # optional string
    t_final = 20.0                # required, > 0 (seconds)
    dt = 2.5e-4                   # optional integration step (> 0); default: library's choice

    [plant]                       # required
    Q = [1, 0.1, 2, 3, 1]         # required: Q(p), descending powers, monic
    R = [1]                       # optional (default [1]): R(p), descending, monic, Hurwitz
    k = 1.0                       # optional (default 1), > 0
    z0 = [1, 0, 0, -1]            # optional: z(0), z'(0), ... (missing ones are 0)

    [box]                         # optional: the set Xi, coefficient = [lower, upper]
    q3 = [-1, 0.1]                # names q0.., r0.., k as in Plant.coefficients

    [signals.w]                   # optional (default zero); the same for [signals.f]
    type = "sinusoids"            # amplitudes, frequencies (rad/s), phases (optional, rad)
    # type = "constant"           # value
    # type = "zero"               # (no other key)
    # type = "band_limited"       # low, high (rad/s), rms, seed, components (optional)
    # type = "sampled"            # file = "w.csv" (columns t,value; relative to the TOML
    #                             # file's folder) or t = [...] and values = [...];
    #                             # kind = "cubic" | "linear" (optional)

    [controller]                  # required
    alpha = 7
    d = [0.9, 1.5, 2, 0.5]        # d_0 .. d_{g-1}, g = relative degree of the plant

    [controller.estimator]        # required; its order is len(d)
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
                                  # validated by quietloop.design.spec (ignored here)

Every problem raises :class:`~quietloop.errors.ScenarioError` whose message
starts with the source (file name or ``<dict>``) and names the key path
(e.g. ``controller.filter.mu``), the value and the fix.  Errors of the model
constructors keep their text, prefixed by the key path.

The scenarios of Section 5 of the paper ship with the package, see
:data:`PACKAGED_SCENARIOS` and :func:`packaged_scenario`.
"""

from __future__ import annotations

import csv
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.resources import files
from os import PathLike
from pathlib import Path
from typing import Any

from .control import OutputFeedback
from .errors import ParameterError, ScenarioError, invalid
from .estimators import (
    PAPER_HGO_ELL,
    PAPER_LPHGO_ELL,
    DelayedDifferences,
    Estimator,
    HighGainObserver,
    LowPowerHighGainObserver,
)
from .filters import LowPassCascade
from .plant import ParameterBox, Plant
from .scenario import Scenario
from .signals import BandLimitedNoise, Constant, SampledSignal, Signal, Sinusoids, Zero

__all__ = [
    "PACKAGED_SCENARIOS",
    "dump_scenario_toml",
    "load_scenario",
    "packaged_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
]

_NAME_RE = re.compile(r"[A-Za-z0-9_.\-]+")
_LEADING_NAME_RE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)")
_BARE_KEY_RE = re.compile(r"[A-Za-z0-9_\-]+")

_TOP_KEYS = ("name", "description", "t_final", "dt", "plant", "box", "signals", "controller",
             "design")  # [design] is read by quietloop.design.spec (ignored here)
_PLANT_KEYS = ("Q", "R", "k", "z0")
_SIGNALS_KEYS = ("w", "f")
_CONTROLLER_KEYS = ("alpha", "d", "estimator", "filter")
_FILTER_KEYS = ("r", "mu", "sigma")
_SIGNAL_KEYS = {
    "sinusoids": ("type", "amplitudes", "frequencies", "phases"),
    "constant": ("type", "value"),
    "zero": ("type",),
    "band_limited": ("type", "low", "high", "rms", "seed", "components"),
    "sampled": ("type", "file", "t", "values", "kind"),
}
_ESTIMATOR_KEYS = {
    "delayed_differences": ("type", "h"),
    "high_gain": ("type", "ell", "coefficients"),
    "low_power_high_gain": ("type", "ell", "gains", "inject_input", "k"),
}


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class _Context:
    source: str
    base_dir: Path | None

    def error(self, text: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {text}")

    @contextmanager
    def building(self, path: str, fields: Mapping[str, str] | None = None) -> Iterator[None]:
        """Re-raise a constructor's ParameterError as ScenarioError prefixed with the key path.

        ``fields`` maps the constructor's parameter names (as its messages
        spell them first) to key paths; other messages get ``path``.
        """
        try:
            yield
        except ScenarioError:
            raise
        except ParameterError as exc:
            text = str(exc)
            where = path
            match = _LEADING_NAME_RE.match(text)
            if fields and match and match.group(1) in fields:
                where = fields[match.group(1)]
            raise self.error(f"{where or '<top level>'}: {text}") from exc


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int):
        return "integer"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple):
        return "array"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_numbers(value: Any) -> bool:
    return isinstance(value, list | tuple) and all(_is_number(v) for v in value)


_KINDS: dict[str, tuple[Any, str, str]] = {
    # kind: (predicate, description, example)
    "string": (lambda v: isinstance(v, str), "a string", '"text"'),
    "number": (_is_number, "a number", "1.0"),
    "integer": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer", "5"),
    "boolean": (lambda v: isinstance(v, bool), "a boolean", "true"),
    "table": (lambda v: isinstance(v, Mapping), "a table", "[table] with keys"),
    "numbers": (_is_numbers, "an array of numbers", "[1.0, 2.0]"),
    "number_or_numbers": (lambda v: _is_number(v) or _is_numbers(v),
                          "a number or an array of numbers", "1.0 or [1.0, 2.0]"),
    "pairs": (lambda v: isinstance(v, list | tuple)
              and all(_is_numbers(p) and len(p) == 2 for p in v),
              "an array of [number, number] pairs", "[[0.5, 0.16], [0.5, 0.0525]]"),
    "interval": (lambda v: _is_numbers(v) and len(v) == 2, "a pair [lower, upper]",
                 "[-1.0, 0.1]"),
}


class _Table:
    """A TOML table being read, with its key path."""

    def __init__(self, ctx: _Context, data: Mapping[str, Any], path: str) -> None:
        self.ctx = ctx
        self.data = data
        self.path = path

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    @property
    def label(self) -> str:
        return f"[{self.path}]" if self.path else "the top level"

    def only(self, allowed: tuple[str, ...], why: str = "") -> None:
        unknown = [k for k in self.data if k not in allowed]
        if unknown:
            k = unknown[0]
            raise self.ctx.error(invalid(
                self.key(str(k)), self.data[k],
                f"is not a known key of {self.label}{why}",
                f"remove or rename it; the allowed keys are {list(allowed)}"))

    def _check(self, name: str, value: Any, kind: str) -> Any:
        predicate, what, example = _KINDS[kind]
        if not predicate(value):
            raise self.ctx.error(invalid(
                self.key(name), value, f"has type {_type_name(value)}, expected {what}",
                f"write e.g. {name} = {example}"))
        return value

    def required(self, name: str, kind: str, hint: str = "") -> Any:
        if name not in self.data:
            _, what, example = _KINDS[kind]
            target = f"a [{self.key(name)}] table" if kind == "table" else \
                f"{name} = {example} ({what})"
            raise self.ctx.error(
                f"{self.key(name)}: required key is missing from {self.label}. "
                f"Fix: add {target}{hint}.")
        return self._check(name, self.data[name], kind)

    def optional(self, name: str, kind: str, default: Any = None) -> Any:
        if name not in self.data:
            return default
        return self._check(name, self.data[name], kind)

    def table(self, name: str, hint: str = "") -> _Table:
        """A required sub-table."""
        return _Table(self.ctx, self.required(name, "table", hint), self.key(name))

    def optional_table(self, name: str) -> _Table | None:
        value = self.optional(name, "table")
        return None if value is None else _Table(self.ctx, value, self.key(name))


def _plant(t: _Table) -> tuple[Plant, tuple[float, ...]]:
    t.only(_PLANT_KEYS)
    Q = t.required("Q", "numbers")
    R = t.optional("R", "numbers", [1.0])
    k = t.optional("k", "number", 1.0)
    z0 = t.optional("z0", "numbers", [])
    with t.ctx.building(t.path, {"Q": t.key("Q"), "R": t.key("R"), "k": t.key("k")}):
        plant = Plant(Q=tuple(Q), R=tuple(R), k=k)
    return plant, tuple(float(v) for v in z0)


def _box(t: _Table, plant: Plant) -> ParameterBox:
    if not t.data:
        raise t.ctx.error(f"{t.path}: the table is empty. Fix: give at least one interval, "
                          "e.g. q3 = [-1.0, 0.1], or remove the [box] table.")
    intervals: dict[str, tuple[float, float]] = {}
    for name in t.data:
        lo, hi = t.required(str(name), "interval")
        with t.ctx.building(t.key(str(name))):
            ParameterBox(plant, {name: (lo, hi)})
        intervals[str(name)] = (lo, hi)
    with t.ctx.building(t.path):
        return ParameterBox(plant, intervals)


def _read_csv(ctx: _Context, key: str, file: str) -> tuple[list[float], list[float]]:
    path = Path(file)
    if not path.is_absolute() and ctx.base_dir is not None:
        path = ctx.base_dir / path
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ctx.error(invalid(key, file, f"cannot be read ({exc.strerror or exc})",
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
            raise ctx.error(invalid(key, file, f"has a non-numeric line {lineno}: {row!r}",
                                    "write two numeric columns t,value (one optional header "
                                    "line)")) from None
        header_allowed = False
        if len(numbers) != 2:
            raise ctx.error(invalid(key, file, f"line {lineno} has {len(numbers)} column(s)",
                                    "write exactly two columns t,value"))
        t.append(numbers[0])
        v.append(numbers[1])
    return t, v


def _signal(t: _Table | None) -> Signal:
    if t is None:
        return Zero()
    kind = t.required("type", "string", f" with one of {list(_SIGNAL_KEYS)}")
    if kind not in _SIGNAL_KEYS:
        raise t.ctx.error(invalid(t.key("type"), kind, "is not a known signal type",
                                  f"use one of {list(_SIGNAL_KEYS)}"))
    t.only(_SIGNAL_KEYS[kind], f' for type = "{kind}"')
    fields = {name: t.key(name) for name in _SIGNAL_KEYS[kind]}
    if kind == "sinusoids":
        amp = t.required("amplitudes", "numbers")
        freq = t.required("frequencies", "numbers")
        ph = t.optional("phases", "numbers")
        with t.ctx.building(t.path, fields):
            return Sinusoids(tuple(amp), tuple(freq), None if ph is None else tuple(ph))
    if kind == "constant":
        value = t.required("value", "number")
        with t.ctx.building(t.path, fields):
            return Constant(value)
    if kind == "zero":
        return Zero()
    if kind == "band_limited":
        args = [t.required(name, what) for name, what in
                (("low", "number"), ("high", "number"), ("rms", "number"),
                 ("seed", "integer"))]
        components = t.optional("components", "integer", 64)
        with t.ctx.building(t.path, fields):
            return BandLimitedNoise(*args, components=components)
    # sampled
    interp = t.optional("kind", "string", "cubic")
    file = t.optional("file", "string")
    has_inline = "t" in t.data or "values" in t.data
    if (file is None) == (not has_inline):
        raise t.ctx.error(
            f"{t.path}: a sampled signal needs either file = \"name.csv\" or both t = [...] "
            f"and values = [...], not {'both' if file is not None else 'neither'}. "
            "Fix: keep exactly one of the two forms.")
    if file is not None:
        times, values = _read_csv(t.ctx, t.key("file"), file)
        fields = {**fields, "t": t.key("file"), "values": t.key("file")}
    else:
        times = t.required("t", "numbers")
        values = t.required("values", "numbers")
    with t.ctx.building(t.path, fields):
        return SampledSignal(times, values, kind=interp)


def _estimator(t: _Table, order: int, plant: Plant) -> Estimator:
    kind = t.required("type", "string", f" with one of {list(_ESTIMATOR_KEYS)}")
    if kind not in _ESTIMATOR_KEYS:
        raise t.ctx.error(invalid(t.key("type"), kind, "is not a known estimator type",
                                  f"use one of {list(_ESTIMATOR_KEYS)}"))
    t.only(_ESTIMATOR_KEYS[kind], f' for type = "{kind}"')
    fields = {name: t.key(name) for name in _ESTIMATOR_KEYS[kind]}
    fields["order"] = "controller.d"  # the order is len(d)
    est: Estimator
    if kind == "delayed_differences":
        h = t.required("h", "number")
        with t.ctx.building(t.path, fields):
            return DelayedDifferences(h=h, order=order)
    if kind == "high_gain":
        ell = t.optional("ell", "number", PAPER_HGO_ELL)
        coeffs = t.optional("coefficients", "numbers")
        with t.ctx.building(t.path, fields):
            est = HighGainObserver(ell=ell, order=order,
                                   coefficients=None if coeffs is None else tuple(coeffs))
        mismatch = "coefficients"
    else:
        ell = t.optional("ell", "number", PAPER_LPHGO_ELL)
        gains = t.optional("gains", "pairs")
        inject = t.optional("inject_input", "boolean", False)
        k = t.optional("k", "number", plant.k)
        with t.ctx.building(t.path, fields):
            est = LowPowerHighGainObserver(
                ell=ell, order=order, inject_input=inject, k=k,
                gains=None if gains is None else tuple(tuple(g) for g in gains))
        mismatch = "gains"
    if est.order != order:
        raise t.ctx.error(invalid(
            t.key(mismatch), t.data[mismatch], f"gives an estimator of order {est.order}, "
            f"but controller.d has {order} entries",
            f"give {order if mismatch == 'coefficients' else order - 1} "
            f"{'coefficients' if mismatch == 'coefficients' else 'pairs'}, one per "
            "estimated derivative"))
    return est


def _filter(t: _Table | None) -> LowPassCascade | None:
    if t is None:
        return None
    t.only(_FILTER_KEYS)
    r = t.required("r", "integer")
    mu = t.required("mu", "number")
    sigma = t.optional("sigma", "number_or_numbers", 1.0)
    fields = {name: t.key(name) for name in _FILTER_KEYS}
    with t.ctx.building(t.path, fields):
        return LowPassCascade(r=r, mu=mu, sigma=sigma if _is_number(sigma) else tuple(sigma))


def _controller(t: _Table, plant: Plant) -> OutputFeedback:
    t.only(_CONTROLLER_KEYS)
    alpha = t.required("alpha", "number")
    d = t.required("d", "numbers")
    if len(d) != plant.gamma:
        raise t.ctx.error(invalid(
            t.key("d"), d, f"has {len(d)} entries, but the plant's relative degree is "
            f"gamma = n - m = {plant.gamma}",
            f"give d_0..d_{plant.gamma - 1} ({plant.gamma} numbers)"))
    est_table = t.table("estimator", hint=f" with type = one of {list(_ESTIMATOR_KEYS)}")
    estimator = _estimator(est_table, len(d), plant)
    lp_filter = _filter(t.optional_table("filter"))
    fields = {"alpha": t.key("alpha"), "d": t.key("d"), "estimator": t.key("estimator"),
              "filter": t.key("filter")}
    with t.ctx.building(t.path, fields):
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
    ctx = _Context(source, None if base_dir is None else Path(base_dir))
    if not isinstance(data, Mapping):
        raise ctx.error(invalid("scenario", data, f"has type {_type_name(data)}, expected a "
                                "table", "pass a dict of the scenario schema"))
    top = _Table(ctx, data, "")
    top.only(_TOP_KEYS)
    name = top.required("name", "string")
    if not _NAME_RE.fullmatch(name):
        raise ctx.error(invalid("name", name, "must be a non-empty identifier of letters, "
                                "digits, '_', '-' and '.' (it is used in file names)",
                                'write e.g. name = "fig1"'))
    description = top.optional("description", "string", "")
    t_final = top.required("t_final", "number")
    dt = top.optional("dt", "number")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise ctx.error(invalid("dt", dt, "must be a finite step > 0 (seconds)",
                                "write e.g. dt = 2.5e-4, or omit it for the default step"))
    plant, z0 = _plant(top.table("plant", hint=" with Q = [1, q_{n-1}, ..., q_0]"))
    box_table = top.optional_table("box")
    box = None if box_table is None else _box(box_table, plant)
    signals_table = top.optional_table("signals")
    w = f = Zero()
    if signals_table is not None:
        signals_table.only(_SIGNALS_KEYS)
        w = _signal(signals_table.optional_table("w"))
        f = _signal(signals_table.optional_table("f"))
    law = _controller(top.table("controller", hint=" with alpha, d and a "
                                "[controller.estimator] table"), plant)
    with ctx.building("", {"z0": "plant.z0", "t_final": "t_final", "name": "name"}):
        return Scenario(name=name, plant=plant, law=law, w=w, f=f, z0=z0,
                        t_final=float(t_final), box=box,
                        dt=None if dt is None else float(dt), description=description)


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
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(invalid("path", str(p), f"cannot be read ({exc})",
                                    "give the path of an existing UTF-8 TOML file")) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: is not valid TOML ({exc}). Fix: correct the syntax at "
                            "that position.") from exc
    return scenario_from_dict(data, source=str(p), base_dir=p.parent)


# --------------------------------------------------------------------------- writing
def _signal_to_dict(sig: Signal, key: str) -> dict[str, Any]:
    if isinstance(sig, Zero):
        return {"type": "zero"}
    if isinstance(sig, Sinusoids):
        out: dict[str, Any] = {"type": "sinusoids", "amplitudes": list(sig.amplitudes),
                               "frequencies": list(sig.frequencies)}
        if any(sig.phases or ()):
            out["phases"] = list(sig.phases or ())
        return out
    if isinstance(sig, Constant):
        return {"type": "constant", "value": sig.value}
    if isinstance(sig, BandLimitedNoise):
        return {"type": "band_limited", "low": sig.low, "high": sig.high, "rms": sig.rms,
                "seed": sig.seed, "components": sig.components}
    if isinstance(sig, SampledSignal):
        return {"type": "sampled", "kind": sig.kind, "t": [float(x) for x in sig.t],
                "values": [float(x) for x in sig.values]}
    raise ScenarioError(invalid(key, sig, "cannot be written to a scenario file",
                                "use Sinusoids, Constant, Zero, BandLimitedNoise or "
                                "SampledSignal"))


def _estimator_to_dict(est: Estimator, plant: Plant) -> dict[str, Any]:
    if isinstance(est, DelayedDifferences):
        return {"type": "delayed_differences", "h": est.h}
    if isinstance(est, HighGainObserver):
        return {"type": "high_gain", "ell": est.ell, "coefficients": list(est.coefficients or ())}
    if isinstance(est, LowPowerHighGainObserver):
        out: dict[str, Any] = {"type": "low_power_high_gain", "ell": est.ell,
                               "gains": [list(g) for g in est.gains or ()],
                               "inject_input": est.inject_input}
        if est.k != plant.k:
            out["k"] = est.k
        return out
    raise ScenarioError(invalid("controller.estimator", est, "cannot be written to a scenario "
                                "file", "use DelayedDifferences, HighGainObserver or "
                                "LowPowerHighGainObserver"))


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """The dictionary of the file schema for ``scenario`` (inverse of :func:`scenario_from_dict`).

    The form is canonical: zero signals are written as ``type = "zero"``,
    equal ``sigma`` values as one number, zero phases and ``k`` equal to the
    plant's are left out, sampled signals are written inline (``t``,
    ``values``).  ``scenario_from_dict(scenario_to_dict(s)) == s``.

    Raises
    ------
    ScenarioError
        If a part cannot be written (a function signal, a sum of signals, a
        custom estimator).
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(invalid("scenario", type(scenario).__name__, "is not a Scenario",
                                    "pass a quietloop.scenario.Scenario"))
    plant, law = scenario.plant, scenario.law
    out: dict[str, Any] = {"name": scenario.name}
    if scenario.description:
        out["description"] = scenario.description
    out["t_final"] = float(scenario.t_final)
    if scenario.dt is not None:
        out["dt"] = float(scenario.dt)
    out["plant"] = {"Q": list(plant.Q), "R": list(plant.R), "k": plant.k}
    if scenario.z0:
        out["plant"]["z0"] = list(scenario.z0)
    if scenario.box is not None:
        out["box"] = {name: [float(lo), float(hi)]
                      for name, (lo, hi) in scenario.box.intervals.items()}
    out["signals"] = {"w": _signal_to_dict(scenario.w, "signals.w"),
                      "f": _signal_to_dict(scenario.f, "signals.f")}
    controller: dict[str, Any] = {"alpha": law.alpha, "d": list(law.d),
                                  "estimator": _estimator_to_dict(law.estimator, plant)}
    if law.filter is not None:
        sigma = list(law.filter.sigma)
        controller["filter"] = {"r": law.filter.r, "mu": law.filter.mu,
                                "sigma": sigma[0] if len(set(sigma)) == 1 else sigma}
    out["controller"] = controller
    return out


def _toml_string(s: str) -> str:
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
               "\f": "\\f", "\r": "\\r"}
    chars = []
    for ch in s:
        if ch in escapes:
            chars.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            chars.append(f"\\u{ord(ch):04X}")
        else:
            chars.append(ch)
    return '"' + "".join(chars) + '"'


def _toml_value(value: Any, key: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ScenarioError(invalid(key, value, "is not finite", "use finite numbers"))
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v, key) for v in value) + "]"
    raise ScenarioError(invalid(key, value, f"of type {type(value).__name__} cannot be "
                                "written as TOML", "use numbers, strings, booleans, arrays"))


def _toml_key(key: str) -> str:
    return key if _BARE_KEY_RE.fullmatch(key) else _toml_string(key)


def _emit(table: Mapping[str, Any], prefix: list[str], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, Mapping)]
    subtables = [(k, v) for k, v in table.items() if isinstance(v, Mapping)]
    if prefix and (scalars or not subtables):
        if lines:
            lines.append("")
        lines.append("[" + ".".join(_toml_key(p) for p in prefix) + "]")
    for k, v in scalars:
        lines.append(f"{_toml_key(k)} = {_toml_value(v, '.'.join([*prefix, k]))}")
    for k, v in subtables:
        _emit(v, [*prefix, k], lines)


def dump_scenario_toml(scenario: Scenario) -> str:
    """The scenario as TOML text that :func:`load_scenario` reads back to an equal scenario.

    Floats are written with ``repr`` (shortest exact form), so nothing is rounded.

    Raises
    ------
    ScenarioError
        As :func:`scenario_to_dict`.
    """
    lines: list[str] = []
    _emit(scenario_to_dict(scenario), [], lines)
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- packaged
def _packaged() -> dict[str, Path]:
    folder = files("quietloop") / "scenarios"
    found: dict[str, Path] = {}
    if folder.is_dir():
        for entry in folder.iterdir():
            if entry.name.endswith(".toml") and entry.is_file():
                found[entry.name[: -len(".toml")]] = Path(str(entry))
    return dict(sorted(found.items()))


#: The scenarios of Section 5 of the paper shipped with the package: name -> file.
PACKAGED_SCENARIOS: dict[str, Path] = _packaged()


def packaged_scenario(name: str) -> Scenario:
    """Load a shipped scenario by name (a key of :data:`PACKAGED_SCENARIOS`, e.g. ``"fig1"``).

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
