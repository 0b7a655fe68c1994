"""The trade-off front of two objectives, by the epsilon-constraint method.

``OBJ`` names an objective as ``TYPE[:OUTPUT]`` (``settling[:OUTPUT[:BAND]]``):

* ``peak:u`` -- the largest ``|u|`` of the scenario's own run;
* ``settling`` or ``settling:z0:0.05`` -- the settling time of ``z0`` into ``|z0| <= 0.05``
  (the band taken from the spec's own settling objective or constraint when not written);
* ``band_peak:e3`` -- the band-worst noise gain ``|w -> e3|``;
* ``band_rms:e3`` -- its RMS over the band (first objective only: it has no constraint form).

``over`` is the spec's own (its objective's, when of the same type, else its constraint's
of that type), else ``"box"``; a ``band_peak`` second objective is a ``band_gain``
constraint, which is nominal, so it is measured nominal.

The first objective is tuned with the second as a limit at a few levels spread between the
second's value at the design tuned for it alone and at the design tuned for the first alone
(in equal ratios where they span more than a decade; a settling time is capped at the
scenario's ``t_final``, since a longer limit cannot be checked in the run);
the levels run tightest first, each tune warm-started from the last design that met the spec.
The spec's own limits on the two objectives are left out (the front shows what each costs the
other); its other lines hold at every point.
Every point is a full :func:`~quietloop.tuning._tune.tune`, certified as a tune is (its
status ``"met"``, ``"infeasible"`` or ``"undecided"``); the front keeps the points not shown
infeasible that no other such point dominates.  The chosen design is the knee: the front point
nearest the ideal point (both objectives at their best on the front), each objective scaled to
the front's range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._scenario import Scenario
from . import _tune
from ._result import TuneResult, law_dict
from ._spec import DesignSpec

__all__ = ["FrontPoint", "ParetoFront", "Target", "pareto_front", "parse_objective"]

_TYPES = ("band_peak", "band_rms", "peak", "settling")
_SYNTAX = ("write TYPE:OUTPUT, e.g. peak:u, band_peak:e3, settling (or settling:z0:0.05, "
           "band 0.05); TYPE among " + str(list(_TYPES)))


@dataclass(frozen=True)
class Target:
    """One objective of the front.

    Attributes
    ----------
    type : str
        ``"band_peak"``, ``"band_rms"``, ``"peak"`` or ``"settling"``.
    output : str
        The output it measures.
    over : str
        ``"nominal"`` or ``"box"``.
    samples : int
        Sobol points of the box search (time domain).
    band : float or None
        Settling band (``"settling"`` only).
    final : float
        Settling final value.
    """

    type: str
    output: str
    over: str
    samples: int = 16
    band: float | None = None
    final: float = 0.0

    @property
    def label(self) -> str:
        """``type:output`` (with the band of a settling time)."""
        tail = f" (band {self.band:g})" if self.type == "settling" else ""
        return f"{self.type}:{self.output}{tail}"

    def as_objective(self, spec: DesignSpec) -> DesignSpec:
        """``spec`` with this as its objective."""
        otime = None
        if self.type in ("peak", "settling"):
            otime = {"samples": self.samples}
            if self.type == "settling":
                otime.update({"output": self.output, "band": self.band, "final": self.final})
        return replace(spec, objective_type=self.type, objective_outputs={self.output: 1.0},
                       objective_over=self.over, objective_time=otime)

    def without_limit(self, spec: DesignSpec) -> DesignSpec:
        """``spec`` without its own limit of this kind (for the end points of the front)."""
        if self.type == "peak" and spec.peak is not None:
            rest = {k: v for k, v in spec.peak["limits"].items() if k != self.output}
            return replace(spec, peak={**spec.peak, "limits": rest} if rest else None)
        if self.type == "settling":
            return replace(spec, settling=None)
        if self.type == "band_peak":
            return replace(spec, band_gain={k: v for k, v in spec.band_gain.items()
                                            if k != self.output})
        return spec

    def as_limit(self, spec: DesignSpec, level: float) -> DesignSpec:
        """``spec`` with this at most ``level``."""
        if self.type == "peak":
            base = spec.peak or {"limits": {}, "over": self.over, "samples": self.samples}
            return replace(spec, peak={**base, "limits": {**base["limits"], self.output: level},
                                       "over": self.over, "samples": self.samples})
        if self.type == "settling":
            return replace(spec, settling={"output": self.output, "time": level, "band": self.band,
                                           "final": self.final, "over": self.over,
                                           "samples": self.samples})
        return replace(spec, band_gain={**spec.band_gain, self.output: level})


def parse_objective(text: str, spec: DesignSpec, scenario: Scenario, second: bool = False,
                    option: str = "--pareto") -> Target:
    """Read ``TYPE[:OUTPUT]`` (``settling[:OUTPUT[:BAND]]``) against the spec it varies.

    Parameters
    ----------
    text : str
        The objective as written.
    spec : DesignSpec
        The problem (gives ``over``, ``samples`` and a settling band).
    scenario : Scenario
        Its loop's outputs are the allowed outputs.
    second : bool, optional
        The objective becomes a limit (``band_rms`` has none).
    option : str, optional
        The name used in error messages.

    Returns
    -------
    Target

    Raises
    ------
    ParameterError
        Naming the option, the value and the fix.
    """
    parts = str(text).split(":")
    kind = parts[0]
    if kind not in _TYPES or len(parts) > (3 if kind == "settling" else 2):
        raise ParameterError(invalid(option, text, "is not an objective", _SYNTAX))
    usable = [n for n in scenario.loop().outputs if n not in ("y", "yhat")]
    own = spec.objective_type == kind
    if len(parts) > 1 and parts[1]:
        output = parts[1]
    elif kind == "settling":
        output = (spec.settling or {}).get("output") or (
            (spec.objective_time or {}).get("output") if own else None) or "z0"
    elif own:
        output = next(iter(spec.objective_outputs))
    else:
        raise ParameterError(invalid(option, text, "names no output",
                                     f"write {kind}:OUTPUT with OUTPUT among {usable}"))
    if output not in usable:
        raise ParameterError(invalid(option, text, f"names {output!r}, not an output of the loop",
                                     f"use {kind}:OUTPUT with OUTPUT among {usable}"))
    if second and kind == "band_rms":
        raise ParameterError(invalid(option, text, "has no limit form (the second objective "
                                     "becomes a limit)", "put band_rms first, or use band_peak"))
    cons = spec.peak if kind == "peak" else spec.settling if kind == "settling" else None
    over, samples = "box", 16
    if own:
        over = spec.objective_over
        samples = (spec.objective_time or {}).get("samples", samples)
    elif cons is not None:
        over, samples = cons["over"], cons["samples"]
    if second and kind == "band_peak":
        over = "nominal"
    if over == "box" and scenario.box is None:
        over = "nominal"
    band: float | None = None
    final = 0.0
    if kind == "settling":
        src = (spec.objective_time if own else None) or spec.settling or {}
        final = float(src.get("final", 0.0))
        if len(parts) == 3:
            try:
                band = float(parts[2])
            except ValueError:
                band = math.nan
            if not band > 0 or not math.isfinite(band):
                raise ParameterError(invalid(option, text, f"has the band {parts[2]!r}, not a "
                                             "number > 0", "write e.g. settling:z0:0.05"))
        elif "band" in src:
            band = float(src["band"])
        else:
            raise ParameterError(invalid(option, text, "gives no settling band and the spec has "
                                         "none", "write settling:OUTPUT:BAND, e.g. settling:z0:0.05"))
    return Target(kind, output, over, int(samples), band, final)


def measure(scenario: Scenario, spec: DesignSpec, target: Target, law: Any, certifier: Any = None
            ) -> float:
    """The value of ``target`` at ``law`` (the tuner's own figure: a search over a box)."""
    from .._model import closed_loop
    from ._objective import Evaluator

    ev = Evaluator(scenario, target.as_objective(replace(spec, band_gain={})), certifier)
    gains, _ = ev._objective(law, closed_loop(scenario.plant, law))
    return float(gains[target.output])


@dataclass(frozen=True)
class FrontPoint:
    """One tuned design of the front: its two objective values and its tune."""

    level: float | None
    values: tuple[float, float]
    result: TuneResult

    @property
    def status(self) -> str:
        """``"met"``, ``"infeasible"`` or ``"undecided"``."""
        return self.result.status

    @property
    def bases(self) -> str:
        """What each line of the spec rests on at this point, e.g. ``"margin at beta = 0.05:
        proved; peak |u| box: search"``."""
        return "; ".join(f"{c.name}: {c.basis}" for c in self.result.evaluation.constraints)

    def to_dict(self, caps: Any = (math.inf, math.inf)) -> dict[str, Any]:
        """JSON-able form (the caller makes it strict); ``settled`` is, per objective, whether
        a settling time lies within the run (its cap, :func:`_caps`), None for the others."""
        settled = [None if math.isinf(c) else bool(v <= c) for c, v in zip(caps, self.values,
                                                                             strict=True)]
        return {"level": self.level, "objectives": list(self.values), "settled": settled,
                "status": self.status, "law": law_dict(self.result.tuned.law),
                "seconds": self.result.seconds,
                "checks": [c.to_dict() for c in self.result.evaluation.constraints]}


def dominates(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """``a`` is no worse than ``b`` in both objectives and better in one."""
    return a[0] <= b[0] and a[1] <= b[1] and (a[0] < b[0] or a[1] < b[1])


@dataclass(frozen=True)
class ParetoFront:
    """The non-dominated designs of two objectives.

    Attributes
    ----------
    targets : tuple of Target
        The first objective (tuned) and the second (a limit).
    front : tuple of FrontPoint
        Points not shown infeasible that no other such point dominates, by the first objective.
    infeasible : tuple of FrontPoint
        Points shown infeasible (drawn hollow).
    dominated : int
        Points dropped as dominated.
    chosen : int or None
        Index into ``front`` of the knee (None for an empty front).
    levels : tuple of float
        The levels of the second objective tuned (none when the end points agree on it).
    t_final : float
        The scenario's horizon: a settling time past it means "not settled within the run"
        (the value is then graded by how far the run ends outside the band, an order, not a
        time), printed as such and drawn at ``t_final``.
    """

    targets: tuple[Target, Target]
    front: tuple[FrontPoint, ...]
    infeasible: tuple[FrontPoint, ...]
    dominated: int
    chosen: int | None
    levels: tuple[float, ...] = ()
    t_final: float = math.inf

    @property
    def caps(self) -> tuple[float, float]:
        """Per objective, the value past which it is "unsettled" (see :func:`_caps`)."""
        return _caps(self.targets, self.t_final)

    def _unsettled(self, i: int, value: float) -> bool:
        return value > self.caps[i]

    def _shown(self, i: int, value: float) -> str:
        if self._unsettled(i, value):
            return f"> {self.t_final:g} (unsettled)"
        return f"{value:.5g}"

    def to_dict(self) -> dict[str, Any]:
        """Strict JSON-able summary."""
        from .._lib import strict_json

        return strict_json({"objectives": [t.label for t in self.targets],
                            "over": [t.over for t in self.targets],
                            "t_final": self.t_final,
                            "points": [p.to_dict(self.caps) for p in self.front],
                            "infeasible": [p.to_dict(self.caps) for p in self.infeasible],
                            "dominated": self.dominated, "chosen": self.chosen,
                            "chosen_by": "knee",
                            "levels": list(self.levels)})

    def format(self) -> str:
        """The front as a table, then what each point's lines rest on."""
        a, b = (f"{t.label} ({t.over})" for t in self.targets)
        rows = [f"trade-off front: {a} against {b} ({len(self.front)} non-dominated, "
                f"{len(self.infeasible)} infeasible, {self.dominated} dominated)",
                f"  {'':2}{'level':>10}  {a:>26}  {b:>26}  status"]
        listed = [("* " if i == self.chosen else "  ", p) for i, p in enumerate(self.front)]
        listed += [("x ", p) for p in self.infeasible]
        for mark, p in listed:
            lev = "-" if p.level is None else f"{p.level:.4g}"
            rows.append(f"  {mark}{lev:>10}  {self._shown(0, p.values[0]):>26}  "
                        f"{self._shown(1, p.values[1]):>26}  {p.status}")
        rows.append("  * the chosen design (the knee: nearest the ideal point); x infeasible")
        if any(self._unsettled(i, p.values[i]) for _, p in listed for i in (0, 1)):
            rows.append(f"  unsettled: not within the band by t_final = {self.t_final:g} s")
        rows.append("  the figures above are searches over the box where 'box' (the worst point "
                    "found, not a bound); each point's lines:")
        rows += [f"  {mark}{p.bases}" for mark, p in listed]
        return "\n".join(rows)

    def plot(self, ax: Any = None) -> Any:
        """First objective against the second; infeasible points hollow, the knee starred, a
        settling time past the horizon drawn at ``t_final`` as a right-pointing triangle.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure).

        Returns
        -------
        matplotlib Axes
            Log scales on an axis whose values span more than a factor 20.
        """
        if ax is None:
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(6.4, 4.2))

        def xy(points: tuple[FrontPoint, ...]) -> np.ndarray:
            return np.minimum(np.array([p.values for p in points], dtype=float).reshape(-1, 2),
                              self.caps)

        colour = "C0"
        if self.front:
            v = xy(self.front)
            colour = ax.plot(v[:, 1], v[:, 0], "o-", label="non-dominated")[0].get_color()
        if self.infeasible:
            v = xy(self.infeasible)
            ax.plot(v[:, 1], v[:, 0], "o", mfc="none", color=colour, label="infeasible")
        late = [p for p in (*self.front, *self.infeasible)
                if self._unsettled(0, p.values[0]) or self._unsettled(1, p.values[1])]
        if late:
            v = xy(tuple(late))
            ax.plot(v[:, 1], v[:, 0], ">", ms=10, color="C1",
                    label=f"unsettled by t_final = {self.t_final:g} s")
        if self.chosen is not None:
            v = xy((self.front[self.chosen],))[0]
            ax.plot([v[1]], [v[0]], "*", ms=16, color="C3", label="chosen (knee)")
        for i, set_label in ((1, ax.set_xlabel), (0, ax.set_ylabel)):
            t = self.targets[i]
            unit = " (s)" if t.type == "settling" else ""
            kind = "search over the box" if t.over == "box" else "nominal"
            set_label(f"{t.label}{unit}, {kind}")
        every = xy((*self.front, *self.infeasible))
        for i, set_scale in ((1, ax.set_xscale), (0, ax.set_yscale)):
            col = every[:, i][np.isfinite(every[:, i])]
            if col.size and col.min() > 0 and col.max() > 20 * col.min():
                set_scale("log")  # a front over decades: equal ratios, equal steps
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        return ax


def _caps(targets: tuple[Target, Target], t_final: float) -> tuple[float, float]:
    """Per objective, ``t_final`` for a settling time (past it the run ends outside the band:
    the value is a graded order, drawn and weighed at ``t_final``), else ``inf``."""
    return tuple(float(t_final) if t.type == "settling" else math.inf  # type: ignore[return-value]
                 for t in targets)


def _knee(values: list[tuple[float, float]], caps: tuple[float, float] = (math.inf, math.inf)
          ) -> int:
    """The point nearest the ideal one, each objective scaled to the front's range (in
    logarithms where it spans more than a factor 20, as the figure draws it).  ``caps``: a
    settling time past the run is drawn at ``t_final``, and counts so here (its graded value
    is an order, not a time, and would squeeze every settled point to one end)."""
    v = np.minimum(np.array(values, dtype=float), np.asarray(caps, dtype=float))
    for i in (0, 1):
        if v[:, i].min() > 0 and v[:, i].max() > 20 * v[:, i].min():
            v[:, i] = np.log(v[:, i])
    span = np.ptp(v, axis=0)
    span[~(span > 0)] = 1.0
    return int(np.argmin(np.hypot(*((v - v.min(axis=0)) / span).T)))


def _spread(lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` levels from ``lo`` to ``hi``: evenly spaced, or in equal ratios where they span
    more than a decade (a front is steep at its ends, and even steps would miss one end)."""
    if lo > 0 and hi > 10 * lo:
        return np.geomspace(lo, hi, n)
    return np.linspace(lo, hi, n)


def pareto_front(scenario: Scenario, spec: DesignSpec, objectives: Any, levels: Any = 5,
                 **tune_kwargs: Any) -> ParetoFront:
    """Tune the first objective with the second as a limit at several levels.

    Parameters
    ----------
    scenario : Scenario
        Start design, plant and box.
    spec : DesignSpec
        The problem: its other lines hold at every point.
    objectives : pair of str or Target
        ``(OBJ1, OBJ2)``, e.g. ``("peak:u", "settling")`` (see the module docstring).
    levels : int or sequence of float, optional
        A number of levels of OBJ2 spread between its values at the end points (default 5),
        or the levels themselves.
    **tune_kwargs
        Passed to :func:`~quietloop.tuning._tune.tune`.

    Returns
    -------
    ParetoFront

    Raises
    ------
    ParameterError
        For objectives that are not two, not known, or equal, or no levels.
    """
    if isinstance(objectives, str) or len(objectives) != 2:
        raise ParameterError(invalid("objectives", objectives, "is not a pair",
                                     "give two, e.g. ('peak:u', 'settling')"))
    t1, t2 = (o if isinstance(o, Target) else parse_objective(o, spec, scenario, second=i == 1,
                                                               option="objectives")
              for i, o in enumerate(objectives))
    if (t1.type, t1.output) == (t2.type, t2.output):
        raise ParameterError(invalid("objectives", objectives, "names one objective twice",
                                     "give two different objectives"))
    cert = tune_kwargs.get("certifier")
    # the spec's own limits on the two objectives are left out (the front is what each costs
    # the other); every other line holds at every point
    base = t1.without_limit(t2.without_limit(spec))
    points: list[FrontPoint] = []

    def run(s: DesignSpec, start: Scenario, level: float | None) -> FrontPoint:
        res = _tune.tune(start, s, **tune_kwargs)
        law = res.tuned.law
        p = FrontPoint(level, (measure(scenario, spec, t1, law, cert),
                               measure(scenario, spec, t2, law, cert)), res)
        points.append(p)
        return p

    best2 = run(t2.as_objective(base), scenario, None)
    best1 = run(t1.as_objective(base), scenario, None)
    if isinstance(levels, (int, np.integer)) and not isinstance(levels, bool):
        if levels < 1:
            raise ParameterError(invalid("levels", levels, "must be >= 1", "give e.g. 5"))
        lo, hi = best2.values[1], best1.values[1]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            grid: list[float] = []
        elif t2.type == "settling" and hi > scenario.t_final:
            # the end point tuned for OBJ1 alone does not settle within the run: a settling
            # limit past t_final cannot be checked, so the levels span (lo, t_final]
            grid = list(_spread(lo, scenario.t_final, int(levels) + 1)[1:]) \
                if scenario.t_final > lo else []
        else:
            grid = list(_spread(lo, hi, int(levels) + 2)[1:-1]) if hi > lo else []
    else:
        grid = [float(v) for v in np.atleast_1d(np.asarray(levels, dtype=float))]
        if not grid or not all(v > 0 and math.isfinite(v) for v in grid):
            raise ParameterError(invalid("levels", levels, "is not a list of numbers > 0",
                                         "give e.g. [1.0, 2.0]"))
    if t2.type == "settling":
        grid = [v for v in grid if v <= scenario.t_final]
    grid = sorted(float(v) for v in grid)
    start = scenario.with_(law=best2.result.tuned.law) if best2.status == "met" else scenario
    for lev in grid:
        p = run(t1.as_objective(t2.as_limit(base, float(lev))), start, float(lev))
        if p.status == "met":
            start = scenario.with_(law=p.result.tuned.law)
    ok = [p for p in points if p.status != "infeasible" and all(map(math.isfinite, p.values))]
    front = sorted((p for p in ok if not any(dominates(q.values, p.values) for q in ok)),
                   key=lambda p: p.values)
    # equal points: keep one
    uniq: list[FrontPoint] = []
    for p in front:
        if not uniq or uniq[-1].values != p.values:
            uniq.append(p)
    bad = tuple(p for p in points if p not in ok)
    caps = _caps((t1, t2), scenario.t_final)
    return ParetoFront((t1, t2), tuple(uniq), bad, len(points) - len(uniq) - len(bad),
                          _knee([p.values for p in uniq], caps) if uniq else None, tuple(grid),
                          float(scenario.t_final))
