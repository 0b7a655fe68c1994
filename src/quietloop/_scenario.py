"""A scenario: plant, uncertainty box, signals, controller and horizon, as one object.

Scenarios are what the command line runs and what the TOML files describe
(see :mod:`quietloop._scenario_file` for the file format).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._control import OutputFeedback, closed_loop, closed_loop_state
from ._errors import ParameterError, ScenarioError, invalid
from ._expressions import Expression
from ._plant import Plant
from ._signals import Signal, Zero, as_signal
from ._systems import DelaySystem
from ._uncertainty import ParameterBox
from .simulation import SimulationResult, simulate
from .simulation._accuracy import check_rtol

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

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ParameterError(invalid("plant", type(self.plant).__name__, "is not a Plant",
                                         "pass quietloop._plant.Plant(...)"))
        if not isinstance(self.law, OutputFeedback):
            raise ParameterError(invalid("law", type(self.law).__name__, "is not an "
                                         "OutputFeedback", "pass quietloop._control.OutputFeedback"))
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
                cached = closed_loop_state(self.loop(), self.plant, list(self.z0_values()))
                cached.flags.writeable = False
                object.__setattr__(self, "_x0", cached)  # immutable result of immutable fields
            return cached
        return closed_loop_state(loop, self.plant, list(self.z0_values()))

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
        return simulate(loop, self.t_final if t_final is None else t_final,
                        inputs={"w": self.w, "f": self.f}, x0=self.initial_state(loop), **kwargs)

    def with_(self, **changes: Any) -> Scenario:
        """A copy with some fields replaced.

        Parameters
        ----------
        **changes
            Fields to replace, by name.
        """
        from dataclasses import replace

        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The dictionary of the scenario file schema (see :mod:`quietloop._scenario_file`).

        The form is canonical: zero signals are written as ``type = "zero"``,
        equal ``sigma`` values as one number, zero phases and an estimator
        ``k`` equal to the plant's are left out, sampled signals are written
        inline (``t``, ``values``).  Each part writes itself (``to_dict`` of
        the signals and the estimator), and
        ``quietloop._scenario_file.scenario_from_dict(s.to_dict()) == s``.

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
        out["controller"] = controller
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able record of the scenario: the same dictionary as :meth:`to_dict`."""
        return self.to_dict()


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
