"""A scenario: plant, uncertainty box, signals, controller and horizon, as one object.

Scenarios are what the command line runs and what the TOML files describe
(see :mod:`quietloop.config` for the file format).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .control import OutputFeedback, closed_loop, closed_loop_state
from .errors import ParameterError, ScenarioError, invalid
from .plant import ParameterBox, Plant
from .signals import Signal, Zero, as_signal
from .simulate import SimulationResult, simulate
from .systems import DelaySystem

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
    z0 : tuple of float, optional
        ``z(0), z'(0), ...`` of the plant (filter and estimator start at zero).
    t_final : float, optional
        Horizon in seconds.
    box : ParameterBox, optional
        The uncertainty set Xi the design must cope with.
    dt : float, optional
        Integration step (default: the library's choice).
    description : str, optional
        Free text.
    """

    name: str
    plant: Plant
    law: OutputFeedback
    w: Signal = field(default_factory=Zero)
    f: Signal = field(default_factory=Zero)
    z0: tuple[float, ...] = ()
    t_final: float = 20.0
    box: ParameterBox | None = None
    dt: float | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.plant, Plant):
            raise ParameterError(invalid("plant", type(self.plant).__name__, "is not a Plant",
                                         "pass quietloop.plant.Plant(...)"))
        if not isinstance(self.law, OutputFeedback):
            raise ParameterError(invalid("law", type(self.law).__name__, "is not an "
                                         "OutputFeedback", "pass quietloop.control.OutputFeedback"))
        object.__setattr__(self, "w", as_signal(self.w))
        object.__setattr__(self, "f", as_signal(self.f))
        z0 = tuple(float(v) for v in np.atleast_1d(np.asarray(self.z0, dtype=float)))
        if len(z0) > self.plant.n:
            raise ParameterError(invalid("z0", list(z0), f"has more than n = {self.plant.n} "
                                         "values", "give z(0), z'(0), ... up to z^(n-1)(0)"))
        object.__setattr__(self, "z0", z0)
        if not np.isfinite(self.t_final) or self.t_final <= 0:
            raise ParameterError(invalid("t_final", self.t_final, "must be > 0",
                                         "give the horizon in seconds"))
        if self.law.order != self.plant.gamma:
            raise ParameterError(
                f"law order {self.law.order} does not match the plant's relative degree "
                f"gamma = {self.plant.gamma}. Fix: give d and the estimator {self.plant.gamma} "
                "entries/order."
            )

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
                cached = closed_loop_state(self.loop(), self.plant, list(self.z0))
                cached.flags.writeable = False
                object.__setattr__(self, "_x0", cached)  # immutable result of immutable fields
            return cached
        return closed_loop_state(loop, self.plant, list(self.z0))

    def simulate(self, t_final: float | None = None, **kwargs: Any) -> SimulationResult:
        """Simulate the scenario (keyword arguments go to :func:`quietloop.simulate.simulate`).

        Parameters
        ----------
        t_final : float, optional
            Horizon in seconds (default the scenario's).
        **kwargs
            Keyword arguments of :func:`quietloop.simulate.simulate` (``dt`` defaults to the scenario's).
        """
        loop = self.loop()
        kwargs.setdefault("dt", self.dt)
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
        """The dictionary of the scenario file schema (see :mod:`quietloop.config`).

        The form is canonical: zero signals are written as ``type = "zero"``,
        equal ``sigma`` values as one number, zero phases and an estimator
        ``k`` equal to the plant's are left out, sampled signals are written
        inline (``t``, ``values``).  Each part writes itself (``to_dict`` of
        the signals and the estimator), and
        ``quietloop.config.scenario_from_dict(s.to_dict()) == s``.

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
        out["plant"] = {"Q": list(plant.Q), "R": list(plant.R), "k": plant.k}
        if self.z0:
            out["plant"]["z0"] = list(self.z0)
        if self.box is not None:
            out["box"] = {name: [float(lo), float(hi)]
                          for name, (lo, hi) in self.box.intervals.items()}
        signals = {}
        for key in ("w", "f"):
            try:
                signals[key] = getattr(self, key).to_dict()
            except ScenarioError as exc:
                raise ScenarioError(f"signals.{key}: {exc}") from exc
        out["signals"] = signals
        controller: dict[str, Any] = {"alpha": law.alpha, "d": list(law.d),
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
