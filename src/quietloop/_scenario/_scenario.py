"""A scenario: plant, uncertainty box, signals, controller and horizon, as one object.

Scenarios are what the command line runs and what the TOML files describe
(see :mod:`quietloop._scenario._scenario_file` for the file format).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._errors import ParameterError, ScenarioError, invalid
from .._expressions import Expression
from .._lib import reject_bool
from .._model import (
    OutputFeedback,
    ParameterBox,
    Plant,
    Signal,
    Zero,
    as_signal,
    check_start,
    closed_loop,
    closed_loop_hold,
    closed_loop_state,
)
from .._systems import DelaySystem
from ..simulation import SimulationResult, check_rtol, simulate

__all__ = ["Scenario"]


@dataclass(frozen=True)
class Scenario:
    """Everything needed to build and simulate one closed loop.

    Parameters
    ----------
    name : str
        Identifier (used in reports and file names).
    plant : Plant
        The plant at the simulated parameter point.
    law : OutputFeedback
        Control law with its estimator and optional filter.
    w : Signal, optional
        Measurement noise (default zero).
    f : Signal, optional
        Disturbance (default zero).
    z0 : tuple of float or Expression, optional
        ``z(0), z'(0), ...`` of the plant (filter and estimator start at zero).  With a
        physical box an entry may be an expression in its parameters (e.g. ``"-ks"``);
        :meth:`z0_values` evaluates them.
    t_final : float, optional
        Horizon in seconds.
    box : ParameterBox, optional
        The uncertainty set Xi the design must cope with.
    dt : float, optional
        Integration step (default: chosen from ``rtol``).
    description : str, optional
        Free text.
    rtol : float, optional
        Accuracy target of the simulations, relative to each state's peak (default
        :data:`quietloop.simulation._accuracy.DEFAULT_RTOL`); an explicit ``dt`` wins.
    start : {"zero", "hold"}, optional
        The controller's initial history.  ``"zero"`` (default, the paper's): filter and
        estimator states 0 and the delayed samples 0 for t < 0, so a plant started away from
        0 looks to the delayed differences like a step at t = 0.  ``"hold"``: the controller
        at rest on the first measurement ``y0 = z(0) + w(0)``, as a deployed controller
        initialised from its first sample (:func:`quietloop._model._control.closed_loop_hold`).
    """

    name: str
    plant: Plant
    law: OutputFeedback
    w: Signal = field(default_factory=Zero)
    f: Signal = field(default_factory=Zero)
    z0: tuple[float | Expression, ...] = ()
    t_final: float = 20.0
    box: ParameterBox | None = None
    dt: float | None = None
    description: str = ""
    rtol: float | None = None
    start: str = "zero"

    def __post_init__(self) -> None:
        check_start(self.start)
        if not isinstance(self.plant, Plant):
            raise ParameterError(invalid("plant", type(self.plant).__name__, "is not a Plant",
                                         "pass quietloop._model._plant.Plant(...)"))
        if not isinstance(self.law, OutputFeedback):
            raise ParameterError(invalid("law", type(self.law).__name__, "is not an "
                                         "OutputFeedback", "pass quietloop._model._control.OutputFeedback"))
        object.__setattr__(self, "w", as_signal(self.w))
        object.__setattr__(self, "f", as_signal(self.f))
        z0 = _initial_values(self.z0, self.box)
        if len(z0) > self.plant.n:
            raise ParameterError(invalid("z0", [str(v) for v in z0], f"has more than n = "
                                         f"{self.plant.n} values", "give z(0), z'(0), ... up to "
                                         "z^(n-1)(0)"))
        object.__setattr__(self, "z0", z0)
        if self.box is not None and self.box.is_physical and self.box.plant != self.plant:
            raise ParameterError(invalid("plant", self.plant, "differs from the nominal plant of the "
                                         "physical box", "pass plant=box.plant (the model at the "
                                         "parameters' nominal values)"))
        if not np.isfinite(self.t_final) or self.t_final <= 0:
            raise ParameterError(invalid("t_final", self.t_final, "must be > 0",
                                         "give the horizon in seconds"))
        if self.rtol is not None:
            object.__setattr__(self, "rtol", check_rtol(self.rtol))
        if self.law.order != self.plant.gamma:
            raise ParameterError(
                f"law order {self.law.order} does not match the plant's relative degree "
                f"gamma = {self.plant.gamma}. Fix: give d and the estimator {self.plant.gamma} "
                "entries/order."
            )

    def z0_values(self, point: Any = None) -> tuple[float, ...]:
        """``z(0), z'(0), ...`` as numbers, at the nominal parameters or at a box point.

        Parameters
        ----------
        point : mapping or array_like, optional
            A point of the box (``box.names`` order); default the nominal point.  Only
            entries of ``z0`` written as expressions in the parameters depend on it.

        Returns
        -------
        tuple of float
        """
        if all(isinstance(v, float) for v in self.z0):
            return self.z0  # type: ignore[return-value]
        values = dict(self.box.nominal)
        if point is not None:
            values.update(self.box.point_dict(point))
        return tuple(v if isinstance(v, float) else float(v(values)) for v in self.z0)

    def box_point(self, values: Mapping[str, float] | Any) -> dict[str, float]:
        """A point of the box's parameters, completed with the nominal values.

        Parameters
        ----------
        values : mapping or array_like
            ``{name: value}`` for some of ``box.names`` (the others keep their nominal
            values), or an array of every value in ``box.names`` order.  The point may lie
            outside the box (``box.contains`` tells).

        Returns
        -------
        dict of str to float
            Every name of the box, in ``box.names`` order.

        Raises
        ------
        ParameterError
            When the scenario has no box, a name is not one of the box's (the message lists
            them; a fixed parameter of a physical box is not one), or a value is not a finite
            number.
        """
        box = _require_box(self.box)
        if not isinstance(values, Mapping):
            return box.point_dict(values)
        point = dict(zip(box.names, box.nominal_point.tolist(), strict=True))
        for name, value in values.items():
            _check_box_name(box, name, value)
            point[name] = _finite_value(str(name), value)
        return point

    def at(self, values: Mapping[str, float] | Any) -> Scenario:
        """The scenario at one point of its box: the member of the box there.

        The plant is ``box.plant_at(point)``, and ``z0`` entries written in the parameters
        (e.g. ``"-ks"``) are evaluated there; signals, controller and horizon stay.  Use it to
        look at a certificate's witness: ``scn.at(cert.witness.params).simulate()``.

        Parameters
        ----------
        values : mapping or array_like
            As in :meth:`box_point`: some of ``box.names`` with their values (the others
            nominal), or every value in ``box.names`` order.  Points outside the box are
            allowed wherever the plant is valid.

        Returns
        -------
        Scenario
            A new scenario (this one is unchanged) with the same name and description, the
            plant and numeric ``z0`` at the point, and no box: one point has no uncertainty
            left, and the scenario writes itself with the plant's numbers.

        Raises
        ------
        ParameterError
            As :meth:`box_point`, or when the plant is invalid at the point (e.g. ``k <= 0``).

        Examples
        --------
        >>> from quietloop._scenario._scenario_file import packaged_scenario
        >>> stiff = packaged_scenario("two_mass_spring").at({"ks": 2.0})
        >>> stiff.plant.Q, stiff.plant.k, stiff.z0
        ((1.0, 0.0, 4.0, 0.0, 0.0), 2.0, (0.0, 1.0, 0.0, -2.0))
        """
        point = self.box_point(values)
        return replace(self, plant=_plant_at(self.box, point), z0=self.z0_values(point), box=None)

    def loop(self) -> DelaySystem:
        """The closed loop as a DelaySystem (inputs ``w``, ``f``); built once per scenario."""
        cached = self.__dict__.get("_loop")
        if cached is None:
            cached = closed_loop(self.plant, self.law, name=self.name)
            object.__setattr__(self, "_loop", cached)  # immutable result of immutable fields
        return cached

    def initial_state(self, loop: DelaySystem | None = None) -> np.ndarray:
        """Initial state of :meth:`loop` (computed once for the scenario's own loop).

        Parameters
        ----------
        loop : DelaySystem, optional
            The loop (default :meth:`loop`).

        Returns
        -------
        numpy.ndarray
            Read-only for the scenario's own loop.
        """
        if loop is None or loop is self.__dict__.get("_loop"):
            cached = self.__dict__.get("_x0")
            if cached is None:
                cached, hist = self._start(self.loop())
                cached.flags.writeable = False
                hist.flags.writeable = False
                object.__setattr__(self, "_x0", cached)  # immutable result of immutable fields
                object.__setattr__(self, "_history", hist)
            return cached
        return self._start(loop)[0]

    def initial_history(self, loop: DelaySystem | None = None) -> np.ndarray | None:
        """History of the delay channels for t < 0 that goes with :meth:`initial_state`.

        Parameters
        ----------
        loop : DelaySystem, optional
            The loop (default :meth:`loop`).

        Returns
        -------
        numpy.ndarray or None
            None for the zero start (the simulator's default, 0); for ``start = "hold"``
            the constant value of each delay channel.
        """
        if self.start == "zero":
            return None
        if loop is None or loop is self.__dict__.get("_loop"):
            self.initial_state()
            return self.__dict__["_history"]
        return self._start(loop)[1]

    def _start(self, loop: DelaySystem) -> tuple[np.ndarray, np.ndarray]:
        """(initial state, constant history) of ``loop`` for the scenario's start."""
        x0 = closed_loop_state(loop, self.plant, list(self.z0_values()))
        if self.start == "zero":
            return x0, np.zeros(loop.n_delays)
        inputs0 = np.array([float(self.w(0.0)), float(self.f(0.0))])
        return closed_loop_hold(loop, self.law, x0, inputs0)

    def simulate(self, t_final: float | None = None, **kwargs: Any) -> SimulationResult:
        """Simulate the scenario (keyword arguments go to :func:`quietloop.simulation.simulate`).

        Parameters
        ----------
        t_final : float, optional
            Horizon in seconds (default the scenario's).
        **kwargs
            Keyword arguments of :func:`quietloop.simulation.simulate` (``dt`` defaults to the scenario's).
        """
        loop = self.loop()
        kwargs.setdefault("dt", self.dt)
        kwargs.setdefault("rtol", self.rtol)
        kwargs.setdefault("history", self.initial_history(loop))
        return simulate(loop, self.t_final if t_final is None else t_final,
                        inputs={"w": self.w, "f": self.f}, x0=self.initial_state(loop), **kwargs)

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields replaced.

        Parameters
        ----------
        **changes
            Fields to replace, by name.
        """
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The dictionary of the scenario file schema (see :mod:`quietloop._scenario._scenario_file`).

        The form is canonical: zero signals are written as ``type = "zero"``,
        equal ``sigma`` values as one number, zero phases and an estimator
        ``k`` equal to the plant's are left out, sampled signals are written
        inline (``t``, ``values``).  Each part writes itself (``to_dict`` of
        the signals and the estimator), and
        ``quietloop._scenario._scenario_file.scenario_from_dict(s.to_dict()) == s``.

        Returns
        -------
        dict

        Raises
        ------
        ScenarioError
            If a part cannot be written (a function signal, a sum of signals,
            a custom estimator); the message names the key path.
        """
        plant, law = self.plant, self.law
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out["t_final"] = float(self.t_final)
        if self.dt is not None:
            out["dt"] = float(self.dt)
        if self.rtol is not None:
            out["rtol"] = float(self.rtol)
        box = {} if self.box is None else self.box.to_dict()
        if "parameters" in box:  # the plant is the model at the parameters' nominal values
            out["parameters"] = box["parameters"]
            out["plant"] = box["plant"]
        else:
            out["plant"] = {"Q": list(plant.Q), "R": list(plant.R), "k": plant.k}
        if "box" in box:
            out["box"] = box["box"]
        if self.z0:
            out["plant"]["z0"] = [v if isinstance(v, float) else v.text for v in self.z0]
        signals = {}
        for key in ("w", "f"):
            try:
                signals[key] = getattr(self, key).to_dict()
            except ScenarioError as exc:
                raise ScenarioError(f"signals.{key}: {exc}") from exc
        out["signals"] = signals
        controller: dict[str, Any] = {"alpha": law.alpha, "D": list(law.d)[::-1],
                                      "estimator": law.estimator.to_dict(plant.k)}
        if law.filter is not None:
            sigma = list(law.filter.sigma)
            controller["filter"] = {"r": law.filter.r, "mu": law.filter.mu,
                                    "sigma": sigma[0] if len(set(sigma)) == 1 else sigma}
        if self.start != "zero":
            controller["start"] = self.start
        out["controller"] = controller
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able record of the scenario: the same dictionary as :meth:`to_dict`."""
        return self.to_dict()


def _require_box(box: ParameterBox | None) -> ParameterBox:
    """The box, or the error of a scenario without one (no parameters to set)."""
    if box is None:
        raise ParameterError(invalid("box", None, "is missing, so the scenario has no "
                                     "parameters to set", "declare uncertain [parameters] "
                                     "(with a range) or a [box] table in the scenario"))
    return box


def _check_box_name(box: ParameterBox, name: Any, value: Any) -> None:
    """Raise unless ``name`` is one of the box's parameters (fixed ones named as such)."""
    if name in box.intervals:
        return
    valid = list(box.names)
    if box.is_physical and name in box.nominal:
        raise ParameterError(invalid(str(name), value, "is a fixed parameter (it has no range), "
                                     "not one of the box's", f"give one of {valid}, or change "
                                     "its value in the scenario's [parameters]"))
    raise ParameterError(invalid(str(name), value, "is not a parameter of the box",
                                 f"give one of {valid}"))


def _plant_at(box: ParameterBox, point: dict[str, float]) -> Plant:
    """``box.plant_at(point)``; an invalid plant there is the point's error, with the box's ranges."""
    try:
        return box.plant_at(point)
    except ParameterError as exc:
        why = str(exc).partition(". Fix: ")[0]
        ranges = ", ".join(f"{n} in [{lo:g}, {hi:g}]" for n, (lo, hi) in box.intervals.items())
        raise ParameterError(invalid("point", point, f"gives an invalid plant ({why})",
                                     "choose a point where the plant is valid, e.g. inside the "
                                     f"box ({ranges})")) from exc


def _finite_value(name: str, value: Any) -> float:
    """``value`` as a finite float, or the error naming ``name``."""
    fix = "give a finite number"
    reject_bool(name, value, fix)
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = math.nan
    if isinstance(value, str | bytes) or not math.isfinite(out):
        raise ParameterError(invalid(name, value, "is not a finite number", fix))
    return out


def _initial_values(z0: Any, box: ParameterBox | None) -> tuple[float | Expression, ...]:
    """``z0`` as floats, keeping expressions in the box's parameters (checked against them)."""
    items = list(z0) if isinstance(z0, list | tuple) else np.atleast_1d(np.asarray(z0)).tolist()
    names = set(box.nominal) if box is not None and box.is_physical else set()
    out: list[float | Expression] = []
    for i, v in enumerate(items):
        e = v if isinstance(v, Expression) else Expression.parse(
            v if isinstance(v, str) else float(v), names=sorted(names), label=f"z0[{i}]")
        unknown = sorted(e.names - names)
        if unknown:
            raise ParameterError(invalid(f"z0[{i}]", e.text, f"uses {unknown}, which are not "
                                         "parameters of a physical box", "give a number, or a box "
                                         "built with ParameterBox.from_model"))
        out.append(e() if e.is_constant else e)
    return tuple(out)
