"""The ``[design]`` table of a scenario file: what to tune, what to minimize, what must hold.

Schema (every key listed is the complete set of allowed keys of its table)::

    [design]
    band = [400.0, 600.0]          # required: noise band [omega1, omega2] in rad/s
    seed = 0                       # optional (default 0): seeds the extra starts
    starts = 4                     # optional (default 4): starts per filter order r
    screen = 30                    # optional (default 30): random points screened per extra start
    polish = 1                     # optional (default 1): best runs continued (2x the budget)
    method = "nelder-mead"         # optional: "nelder-mead" (default) or "bfgs"
    max_evaluations = 600          # optional (default 600): merit evaluations per start
    global = { method = "differential_evolution", evaluations = 600, points = 2 }
                                   # optional (default on: evaluations = max_evaluations / 2,
                                   # points = 2): a global phase seeding `points` more local
                                   # runs; global = false skips it

    [design.free]                  # required, at least one entry: name = [lower, upper]
    alpha = [1.0, 60.0]
    D = [0.25, 4.0]                # factors on the root parameters of D (D stays Hurwitz)
    "estimator.h" = [0.005, 0.1]   # delayed differences only
    "estimator.ell" = [20, 400]    # observers only
    "estimator.coefficients" = [0.25, 4.0]  # high-gain observer: factors on the roots
    "estimator.gains" = [0.25, 4.0]         # low-power observer: factors on every gain
    "filter.mu" = [0.001, 0.05]
    "filter.sigma" = [0.2, 5.0]    # each sigma_j
    "filter.r" = [1, 8]            # integers >= 1, searched as an outer loop
    # the "estimator.<name>" entries are those the estimator declares (Estimator.tunables):
    # factors for its arrays ("factors", "hurwitz"), absolute bounds for its scalars

    [design.objective]
    type = "band_peak"             # or "band_rms" (RMS gain over the band, white noise),
                                   # "peak" or "settling" (time domain, below)
    outputs = { e3 = 1.0 }         # weights: the objective is max_o weight_o * gain_o
    over = "nominal"               # or "box" (band gains: the exact worst case over Xi;
                                   # peak, settling: a search, see below)

    [design.objective]             # time domain: the largest |output| of the scenario's own
    type = "peak"                  # run (its signals, z0, impulses, t_final)
    output = "u"                   # or outputs = { u = 1.0, z0 = 10.0 } (weights, as above)
    over = "nominal"               # or "box": nominal point, vertices, `samples` scrambled
    samples = 16                   # Sobol points (seeded by seed; default 16), a local search

    [design.objective]             # time domain: the time after which |output - final| <= band
    type = "settling"              # until t_final (s; past t_final, graded, if it never settles)
    band = 0.05                    # required: absolute half-width of the band
    output = "z0"                  # optional (default z0)
    final = 0.0                    # optional (default 0)
    over = "nominal"               # or "box", and samples, as for peak

    [design.constraints]           # all optional
    decay_rate = 0.05              # certified beta* >= this over Xi (1/s); default 0:
                                   # robust stability over Xi is always required
    Ts = 0.001                     # h must be a multiple of this sample time (s)
    [design.constraints.disturbance]
    max = 0.086                    # |f -> z0(j omega)| <= max ...
    omega = 1.0                    # ... at this frequency, or band = [lo, hi]
    over = "nominal"               # or "box"
    [design.constraints.band_gain] # band-worst |w -> output| (nominal) <= value
    u = "start"                    # a number, or "start": no larger than the start design's
    [design.constraints.peak]      # time domain: max |output| over the scenario's own run
    u = 40.0                       # (its signals, z0, impulses, t_final); outputs z_i, e_i, u
    over = "nominal"               # or "box": a search (vertices, Sobol points, local search)
    samples = 16                   # Sobol points of the search (over = "box"; default 16)
    [design.constraints.settling]  # time domain: |z - final| <= band from `time` to t_final
    time = 8.0                     # seconds
    band = 0.05                    # absolute half-width of the band
    output = "z0"                  # optional (default z0)
    final = 0.0                    # optional (default 0: regulation to the origin)
    over = "nominal"               # or "box", as for peak
    samples = 16

Dotted names may also be written as nested tables (``[design.free.filter] mu = [...]``).
Every problem raises :class:`~quietloop._errors.ScenarioError` naming the key path
(``design.free.filter.mu``), the value as given and the fix.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .._scenario import Scenario, Table, flatten, is_integer, is_number
from ..estimators import Estimator, estimator_types
from ._timedomain import SEARCH_SAMPLES

__all__ = ["FILTER_PARAMETERS", "LAW_PARAMETERS", "DesignSpec", "design_spec_from_dict",
           "free_parameters"]

#: the tunable names of the law itself, and of its filter; the estimator's come from its type
LAW_PARAMETERS = ("alpha", "D")
FILTER_PARAMETERS = ("filter.mu", "filter.sigma", "filter.r")


def free_parameters() -> list[str]:
    """Every name ``[design.free]`` may hold: the law's, every estimator type's, the filter's.

    Returns
    -------
    list of str
        ``alpha``, ``D``, the ``estimator.<name>`` of every registered estimator type (its
        :attr:`~quietloop.estimators.Estimator.tunables`, in the order of the types), then
        ``filter.mu``, ``filter.sigma``, ``filter.r``.
    """
    names = [t.key for cls in estimator_types().values() for t in cls.tunables]
    return [*LAW_PARAMETERS, *dict.fromkeys(names), *FILTER_PARAMETERS]


def _is_factor(name: str, est: Estimator) -> bool:
    """True for a parameter whose bounds are factors on the start design's values."""
    if name == "D":
        return True
    t = est.tunable(name[len("estimator."):]) if name.startswith("estimator.") else None
    return t is not None and not t.scalar


_TOP = ("band", "seed", "starts", "screen", "polish", "method", "max_evaluations", "free",
        "objective", "constraints", "global")
_GLOBAL = ("method", "evaluations", "points")
_OBJECTIVE = ("type", "outputs", "over", "output", "band", "final", "samples")
#: the objective types: band gains (frequency domain) and time-domain figures of the run
OBJECTIVES = ("band_peak", "band_rms", "peak", "settling")
TIME_DOMAIN = ("peak", "settling")
_CONSTRAINTS = ("decay_rate", "Ts", "disturbance", "band_gain", "peak", "settling")
_SETTLING = ("time", "band", "output", "final", "over", "samples")
_DISTURBANCE = ("max", "omega", "band", "over")
METHODS = ("nelder-mead", "bfgs")


@dataclass(frozen=True)
class DesignSpec:
    """A validated design problem (see the module docstring for the file form).

    Parameters
    ----------
    band : tuple of float
        Noise band ``(omega1, omega2)`` in rad/s.
    free : dict of str to (float, float)
        Tuned parameters and their bounds (``filter.r``: integer bounds).
    objective_outputs : dict of str to float
        Output name -> weight; the objective is ``max_o weight_o * gain_o``.
    objective_type : str
        ``"band_peak"`` (worst gain over the band) or ``"band_rms"``.
    objective_over : str
        ``"nominal"`` or ``"box"``.
    objective_time : dict or None
        For a time-domain objective (``"peak"``, ``"settling"``): ``{"samples": n}`` and, for
        ``"settling"``, ``{"output", "band", "final"}`` as in ``settling``; None otherwise.
    decay_rate : float or None
        Required certified robust decay rate beta_min over the box (1/s); None means 0.
    disturbance : dict or None
        ``{"max": g, "band": (lo, hi), "over": "nominal" | "box"}`` (``lo == hi`` for one frequency).
    band_gain : dict of str to float or str
        Output -> largest band-worst nominal gain, or ``"start"``.
    Ts : float or None
        Sample time that ``h`` must be a multiple of (s).
    peak : dict or None
        ``{"limits": {output: max |output|}, "over": "nominal" | "box", "samples": n}``:
        the largest ``|output|`` of the scenario's own run (time domain).
    settling : dict or None
        ``{"output", "time", "band", "final", "over", "samples"}``: ``|output - final| <= band``
        from ``time`` to the end of the run.
    seed, starts, max_evaluations : int
        Seed of the extra starts, starts per filter order, evaluations per start.
    screen : int
        Seeded random points screened for each start after the first (its start is the best).
    polish : int
        Number of best runs continued with twice ``max_evaluations``.
    method : str
        ``"nelder-mead"`` or ``"bfgs"``.
    global_method : str or None
        The global phase (``"differential_evolution"``), or None to skip it.
    global_evaluations : int or None
        Its budget of merit evaluations per filter order (None: half ``max_evaluations``).
    global_points : int
        Its best distinct points that start local runs of their own.
    """

    band: tuple[float, float]
    free: dict[str, tuple[float, float]]
    objective_outputs: dict[str, float]
    objective_type: str = "band_peak"
    objective_over: str = "nominal"
    objective_time: dict[str, Any] | None = None
    decay_rate: float | None = None
    disturbance: dict[str, Any] | None = None
    band_gain: dict[str, Any] = field(default_factory=dict)
    Ts: float | None = None
    peak: dict[str, Any] | None = None
    settling: dict[str, Any] | None = None
    seed: int = 0
    starts: int = 4
    max_evaluations: int = 600
    method: str = "nelder-mead"
    screen: int = 30
    polish: int = 1
    global_method: str | None = "differential_evolution"
    global_evaluations: int | None = None
    global_points: int = 2

    @property
    def global_budget(self) -> int:
        """Merit evaluations of the global phase per filter order (0 when it is off)."""
        if self.global_method is None:
            return 0
        if self.global_evaluations is None:
            return max(5, self.max_evaluations // 2)
        return self.global_evaluations

    @property
    def r_range(self) -> tuple[int, ...] | None:
        """The filter orders searched, or None when r is not free."""
        if "filter.r" not in self.free:
            return None
        lo, hi = self.free["filter.r"]
        return tuple(range(int(lo), int(hi) + 1))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {"band": list(self.band), "free": {k: list(v) for k, v in self.free.items()},
                "objective": {"type": self.objective_type, "outputs": dict(self.objective_outputs),
                              "over": self.objective_over, **(self.objective_time or {})},
                "constraints": {"decay_rate": self.decay_rate, "disturbance": None if
                                self.disturbance is None else {**self.disturbance,
                                                               "band": list(self.disturbance["band"])},
                                "band_gain": dict(self.band_gain), "Ts": self.Ts,
                                "peak": self.peak, "settling": self.settling},
                "seed": self.seed, "starts": self.starts, "screen": self.screen, "polish": self.polish,
                "max_evaluations": self.max_evaluations,
                "method": self.method,
                "global": False if self.global_method is None else {
                    "method": self.global_method, "evaluations": self.global_budget,
                    "points": self.global_points}}


def _band(t: Table, name: str, v: Any, allow_point: bool = False) -> tuple[float, float]:
    lo, hi = t.interval(name, v, "write e.g. [400.0, 600.0] (rad/s)")
    if lo <= 0:
        raise t.invalid(name, v, "starts at or below 0 rad/s", "use a band of positive frequencies")
    if lo == hi and not allow_point:
        raise t.invalid(name, v, "is empty (lower == upper)", "give omega1 < omega2")
    return lo, hi


def _free(t: Table, scenario: Scenario) -> dict[str, tuple[float, float]]:
    flat = flatten(t.data)
    if not flat:
        raise t.invalid(None, {}, "is empty", "name at least one parameter, e.g. alpha = [1, 50]")
    law = scenario.law
    known = free_parameters()
    own = {f.key for f in law.estimator.tunables}
    out: dict[str, tuple[float, float]] = {}
    for name, v in flat.items():
        if name not in known and name not in own:
            raise t.invalid(name, v, "is not a tunable parameter",
                            f"use names among {known}")
        if name.startswith("filter.") and law.filter is None:
            raise t.invalid(name, v, "names a filter parameter, but the controller has no filter",
                            "add a [controller.filter] table or remove the entry")
        if name.startswith("estimator.") and name not in own:
            raise t.invalid(name, v, f"is not a parameter of the estimator "
                            f"{type(law.estimator).__name__}",
                            "remove it, or use the parameters of the estimator in [controller.estimator]")
        lo, hi = t.interval(name, v, "write name = [lower, upper]")
        if name == "filter.r":
            if not all(is_integer(x) for x in v) or lo < 1:
                raise t.invalid(name, v, "must be integer bounds >= 1", "write e.g. [1, 8]")
        elif _is_factor(name, law.estimator) and not (0 < lo <= 1 <= hi):
            raise t.invalid(name, v, "are factors on the start design's parameters and must satisfy "
                            "0 < lower <= 1 <= upper", "write e.g. [0.25, 4.0]")
        elif lo <= 0:
            raise t.invalid(name, v, "has a lower bound <= 0, but the parameter must be > 0",
                            "use positive bounds")
        out[name] = (lo, hi)
    _check_start_inside(t, out, scenario)
    return out


def _check_start_inside(t: Table, free: dict[str, tuple[float, float]], scenario: Scenario) -> None:
    law = scenario.law
    current: dict[str, Any] = {"alpha": law.alpha}
    if law.filter is not None:
        current.update({"filter.mu": law.filter.mu, "filter.r": law.filter.r,
                        "filter.sigma": law.filter.sigma})
    current.update({t.key: getattr(law.estimator, t.name) for t in law.estimator.tunables
                    if t.scalar})
    for name, (lo, hi) in free.items():
        if name not in current:
            continue
        vals = current[name] if isinstance(current[name], tuple) else (current[name],)
        for val in vals:
            if not lo <= val <= hi:
                raise t.invalid(name, [lo, hi], f"does not contain the start design's "
                                f"value {val:g} (from [controller])",
                                f"widen the bounds to include {val:g}, or change the start design")


def _over(t: Table, scenario: Scenario) -> tuple[str, int]:
    over = t.get("over", default="nominal")
    if over not in ("nominal", "box"):
        raise t.invalid("over", over, "is not known", 'use "nominal" or "box"')
    if over == "box" and scenario.box is None:
        raise t.invalid("over", over, "needs the scenario's box", "add a [box] or [parameters] "
                        'table, or use over = "nominal"')
    samples = t.integer("samples", t.get("samples", default=SEARCH_SAMPLES), 0,
                        "write e.g. samples = 16")
    return over, samples


def _disturbance(cons: Table) -> dict[str, Any] | None:
    """``[design.constraints.disturbance]``: ``{"max", "band", "over"}``, or None without one."""
    if "disturbance" not in cons.data:
        return None
    dt = cons.sub("disturbance")
    dt.only(_DISTURBANCE)
    gmax = dt.positive("max", dt.get("max"), "write e.g. max = 0.086")
    if ("omega" in dt.data) == ("band" in dt.data):
        raise dt.invalid(None, dict(dt.data), "needs exactly one of omega or band",
                         "write omega = 1.0 or band = [0.1, 1.0]")
    if "omega" in dt.data:
        om = dt.positive("omega", dt.data["omega"], "write e.g. omega = 1.0")
        dband = (om, om)
    else:
        dband = _band(dt, "band", dt.data["band"], allow_point=True)
    dover = dt.get("over", default="nominal")
    if dover not in ("nominal", "box"):
        raise dt.invalid("over", dover, "is not known", 'use "nominal" or "box"')
    return {"max": gmax, "band": dband, "over": dover}


def _peak(cons: Table, outputs: list[str], scenario: Scenario) -> dict[str, Any] | None:
    if "peak" not in cons.data:
        return None
    t = cons.sub("peak")
    limits = {}
    for name, lim in t.data.items():
        if name in ("over", "samples"):
            continue
        if name not in outputs or name in ("y", "yhat"):
            raise t.invalid(name, lim, "is not an output of the loop",
                            f"use outputs among {[n for n in outputs if n not in ('y', 'yhat')]}, "
                            "or the keys over and samples")
        limits[name] = t.positive(name, lim, f"write e.g. {name} = 40.0")
    if not limits:
        raise t.invalid(None, dict(t.data), "bounds no output", "write e.g. u = 40.0 (largest |u|)")
    over, samples = _over(t, scenario)
    return {"limits": limits, "over": over, "samples": samples}


def _settling(cons: Table, outputs: list[str], scenario: Scenario) -> dict[str, Any] | None:
    if "settling" not in cons.data:
        return None
    t = cons.sub("settling")
    t.only(_SETTLING)
    for needed in ("time", "band"):
        if needed not in t.data:
            raise t.missing(needed, f"add {needed} = {8.0 if needed == 'time' else 0.05}",
                            located=False)
    time = t.positive("time", t.data["time"], "write e.g. time = 8.0 (s)")
    if time >= scenario.t_final:
        raise t.invalid("time", time, f"is not before the end of the run (t_final = "
                        f"{scenario.t_final:g} s)", "ask for a settling time below t_final, or "
                        "lengthen the scenario's t_final")
    band = t.positive("band", t.data["band"], "write e.g. band = 0.05")
    output = t.get("output", default="z0")
    if output not in outputs or output in ("y", "yhat"):
        raise t.invalid("output", output, "is not an output of the loop",
                        f"use one of {[n for n in outputs if n not in ('y', 'yhat')]}")
    final = t.get("final", default=0.0)
    if not is_number(final, finite=True):
        raise t.invalid("final", final, "is not a finite number", "write e.g. final = 0.0")
    over, samples = _over(t, scenario)
    return {"output": output, "time": time, "band": band, "final": float(final), "over": over,
            "samples": samples}


def _objective(obj: Table, outputs: list[str], scenario: Scenario
               ) -> tuple[str, str, dict[str, float], dict[str, Any] | None]:
    """Type, over, weights and time-domain part of ``[design.objective]``."""
    otype = obj.get("type", default="band_peak")
    if otype not in OBJECTIVES:
        raise obj.invalid("type", otype, "is not a known objective", f"use one of {list(OBJECTIVES)}")
    usable = [n for n in outputs if n not in ("y", "yhat")]
    extra = [k for k in ("output", "band", "final", "samples") if k in obj.data]
    allowed = {"band_peak": (), "band_rms": (), "peak": ("output", "samples"),
               "settling": ("output", "band", "final", "samples")}[otype]
    for k in extra:
        if k not in allowed:
            raise obj.invalid(k, obj.data[k], f'is not a key of a type = "{otype}" objective',
                              f"remove it (keys of {otype}: {['type', 'outputs', 'over', *allowed]})")
    if otype == "settling":
        if "outputs" in obj.data:
            raise obj.invalid("outputs", obj.data["outputs"], "is not a key of a settling "
                              "objective (one output settles)", 'write output = "z0"')
        if "band" not in obj.data:
            raise obj.missing("band", "add band = 0.05 (absolute half-width about final)",
                              located=False)
    if otype in TIME_DOMAIN:
        over, samples = _over(obj, scenario)
    else:
        over = obj.get("over", default="nominal")
        if over not in ("nominal", "box"):
            raise obj.invalid("over", over, "is not known", 'use "nominal" or "box"')
    if "output" in obj.data:
        if "outputs" in obj.data:
            raise obj.invalid("output", obj.data["output"], "is given with outputs",
                              "give one of output or outputs")
        outs: Any = obj.data["output"]
        if not isinstance(outs, str) or outs not in usable:
            raise obj.invalid("output", outs, "is not an output of the loop", f"use one of {usable}")
        outs = {outs: 1.0}
    elif otype == "settling":
        outs = {"z0": 1.0}
    else:
        outs = obj.get("outputs")
    if isinstance(outs, str):
        outs = {outs: 1.0}
    if not isinstance(outs, Mapping) or not outs:
        raise obj.invalid("outputs", outs, "is not a non-empty table of weights",
                          'write e.g. outputs = { e3 = 1.0 }' + (' or output = "u"' if otype in
                                                                TIME_DOMAIN else ""))
    out_t = obj.at("outputs", outs)
    weights: dict[str, float] = {}
    for o, wgt in outs.items():
        if o not in usable:
            raise out_t.invalid(o, wgt, "is not an output of the loop", f"use outputs among {usable}")
        weights[o] = out_t.positive(o, wgt, "use a weight > 0, e.g. 1.0")
    if otype not in TIME_DOMAIN:
        return otype, over, weights, None
    otime: dict[str, Any] = {"samples": samples}
    if otype == "settling":
        band = obj.positive("band", obj.data["band"], "write e.g. band = 0.05")
        final = obj.get("final", default=0.0)
        if not is_number(final, finite=True):
            raise obj.invalid("final", final, "is not a finite number", "write e.g. final = 0.0")
        otime.update({"output": next(iter(weights)), "band": band, "final": float(final)})
    return otype, over, weights, otime


def design_spec_from_dict(data: Any, scenario: Scenario, source: str = "<dict>") -> DesignSpec:
    """Validate a ``[design]`` table against the scenario it tunes.

    Parameters
    ----------
    data : mapping
        The raw ``[design]`` table.
    scenario : Scenario
        The start design, plant and box (the table is checked against its estimator,
        its outputs and its box).
    source : str, optional
        Where the table comes from; starts every error message.

    Returns
    -------
    DesignSpec

    Raises
    ------
    ScenarioError
        For an unknown key or parameter, an empty or inverted band or bound, ``r`` bounds
        below 1, a parameter the estimator does not have, a start point outside the bounds,
        an objective output that the loop does not have, or a constraint over the box
        without a ``[box]``.
    """
    top = Table(data, "design", source)
    if not isinstance(data, Mapping):
        raise top.invalid(None, data, "is not a table", "write a [design] table")
    top.only(_TOP)
    if "band" not in data:
        raise top.missing("band", "add band = [omega1, omega2] (rad/s)", located=False)
    band = _band(top, "band", data["band"])
    free = _free(top.sub("free", required=True), scenario)
    outputs_valid = list(scenario.loop().outputs)
    obj = top.sub("objective", required=True)
    obj.only(_OBJECTIVE)
    otype, over, weights, otime = _objective(obj, outputs_valid, scenario)
    cons = top.sub("constraints")
    cons.only(_CONSTRAINTS)
    decay = cons.get("decay_rate")
    if decay is not None and not is_number(decay, finite=True):
        raise cons.invalid("decay_rate", decay, "is not a finite number",
                           "write e.g. decay_rate = 0.05 (1/s)")
    ts = None if "Ts" not in cons.data else cons.positive("Ts", cons.data["Ts"],
                                                          "write e.g. Ts = 0.001 (s)")
    if ts is not None and not any(t.kind == "step" for t in scenario.law.estimator.tunables):
        raise cons.invalid("Ts", ts, "applies to the step h of the delayed differences, which "
                           "this estimator does not have", "remove it")
    dist = _disturbance(cons)
    bg: dict[str, Any] = {}
    bgt = cons.sub("band_gain")
    for o, lim in bgt.data.items():
        if o not in outputs_valid:
            raise bgt.invalid(o, lim, "is not an output of the loop", f"use outputs among {outputs_valid}")
        bg[o] = "start" if lim == "start" else bgt.positive(o, lim, 'use a number > 0 or "start"')
    peak = _peak(cons, outputs_valid, scenario)
    settling = _settling(cons, outputs_valid, scenario)
    if scenario.box is None:
        raise top.error("design: every tuned design is certified robustly stable over the box Xi, "
                        "but the scenario has no [box]. Fix: add a [box] table.")
    method = top.get("method", default="nelder-mead")
    if method not in METHODS:
        raise top.invalid("method", method, "is not a known method", f"use one of {list(METHODS)}")
    seed = top.integer("seed", top.get("seed", default=0), 0, "write e.g. seed = 0")
    starts = top.integer("starts", top.get("starts", default=4), 1, "write e.g. starts = 4")
    screen = top.integer("screen", top.get("screen", default=30), 1, "write e.g. screen = 30")
    polish = top.integer("polish", top.get("polish", default=1), 0, "write e.g. polish = 1")
    maxev = top.integer("max_evaluations", top.get("max_evaluations", default=600), 10,
                        "write e.g. max_evaluations = 600")
    gmethod, gevals, gpoints = _global(top)
    return DesignSpec(band=band, free=free, objective_outputs=weights, objective_type=otype,
                      objective_over=over, objective_time=otime,
                      decay_rate=None if decay is None else float(decay),
                      disturbance=dist, band_gain=bg, Ts=ts, peak=peak, settling=settling,
                      seed=seed, starts=starts,
                      max_evaluations=maxev, method=method, screen=screen,
                      polish=polish, global_method=gmethod, global_evaluations=gevals,
                      global_points=gpoints)


def _global(top: Table) -> tuple[str | None, int | None, int]:
    """``[design] global``: false (off), true (the defaults) or a table of its keys."""
    from ._global import GLOBAL_METHODS

    value = top.data.get("global", True)
    if value is True:
        return GLOBAL_METHODS[0], None, 2
    if value is False:
        return None, None, 2
    g = top.sub("global")  # refuses anything but a table
    g.only(_GLOBAL)
    method = g.get("method", default=GLOBAL_METHODS[0])
    if method not in GLOBAL_METHODS:
        raise g.invalid("method", method, "is not a known global method",
                        f"use one of {list(GLOBAL_METHODS)}, or write global = false")
    evals = None if "evaluations" not in g.data else g.integer(
        "evaluations", g.data["evaluations"], 5, "write e.g. evaluations = 200, or global = false")
    points = g.integer("points", g.get("points", default=2), 1, "write e.g. points = 2")
    return method, evals, points
