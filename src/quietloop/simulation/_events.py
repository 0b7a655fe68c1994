"""Impulses and steps in the inputs: exact, by jumps of the state and by superposition.

An :class:`~quietloop._model._signal_events.Impulse` of area ``a`` on input ``i`` at ``t0`` makes the state
jump by ``a B1[:, i]`` at ``t0`` (``x' = A x + B1 u + B2 v``); a
:class:`~quietloop._model._signal_events.Step` of height ``a`` at ``t0`` switches a constant on.  Neither is
sampled.  With the run split into parts (the system is linear and time-invariant):

* the **base** run holds the regular inputs, the initial state plus the jumps of the impulses
  at ``t0 = 0``, the history, and the steps at ``t0 = 0`` as constants (exact generators);
* each **later event** (``t0 > 0``) is the zero-state, zero-history response to the event
  moved to t = 0 (from the state ``a B1[:, i]`` for an impulse, under the constant ``a`` on
  input ``i`` for a step), run over ``[0, t_end - t0]`` on the same step and added to the
  base from grid index ``t0 / dt`` on.

The sum is the response to the whole input up to the integrator's own error: each part is
an ordinary run, and ``t0`` lies on the grid (the automatic step is chosen so; an explicit
``dt`` that does not divide ``t0`` is refused).  An impulse needs ``D11[:, i] = 0`` and
``D21[:, i] = 0``: through a feedthrough the outputs or the delay channels would carry the
Dirac itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._errors import ParameterError, invalid
from .._model import Constant, Impulse, Signal, Step, SumSignal, Zero
from .._systems import DelaySystem

__all__ = ["Event", "split_events"]


@dataclass(frozen=True)
class Event:
    """One impulse or step of one input.

    Attributes
    ----------
    kind : {"impulse", "step"}
        What acts.
    input : int
        Index of the input in ``system.inputs``.
    amplitude : float
        Area of the impulse or height of the step.
    time : float
        When it acts, s.
    """

    kind: str
    input: int
    amplitude: float
    time: float

    def jump(self, system: DelaySystem) -> np.ndarray:
        """The state jump of an impulse, ``amplitude * B1[:, input]`` (zeros for a step).

        Parameters
        ----------
        system : DelaySystem
            The system the event acts on.

        Returns
        -------
        ndarray, shape (n,)
        """
        if self.kind != "impulse":
            return np.zeros(system.n_states)
        return self.amplitude * np.asarray(system.B1[:, self.input], dtype=float)

    def describe(self, system: DelaySystem) -> dict:
        """``{"kind", "input" (name), "amplitude", "time"}`` for the result's metadata.

        Parameters
        ----------
        system : DelaySystem
            The system, for the input's name.

        Returns
        -------
        dict
        """
        return {"kind": self.kind, "input": system.inputs[self.input],
                "amplitude": self.amplitude, "time": self.time}


def _parts(signal: Signal) -> tuple[Signal, ...]:
    return signal.parts if isinstance(signal, SumSignal) else (signal,)


def split_events(system: DelaySystem, signals: list[Signal]) -> tuple[list[Signal], list[Event]]:
    """The inputs without their impulses and steps, and those as events.

    Parameters
    ----------
    system : DelaySystem
        The system whose inputs the signals are (in ``system.inputs`` order).
    signals : list of Signal
        One per input; impulses and steps may stand alone or inside sums.

    Returns
    -------
    regular : list of Signal
        The inputs with every impulse and every step after t = 0 taken out (a step at
        t = 0 stays, as the constant it is over the run); :class:`~quietloop._model._signal_base.Zero`
        where nothing is left.
    events : list of Event
        The impulses (any time) and the steps after t = 0, in input order.

    Raises
    ------
    ParameterError
        For an impulse on an input with a feedthrough into the outputs (``D11``) or the
        delay channels (``D21``), naming the input.
    """
    regular: list[Signal] = []
    events: list[Event] = []
    for i, signal in enumerate(signals):
        keep: list[Signal] = []
        changed = False
        for part in _parts(signal):
            if isinstance(part, Impulse):
                _require_no_feedthrough(system, i, part)
                changed = True
                if part.amplitude:
                    events.append(Event("impulse", i, part.amplitude, part.time))
            elif isinstance(part, Step):
                changed = True
                if part.time == 0.0:
                    keep.append(Constant(part.amplitude))
                elif part.amplitude:
                    events.append(Event("step", i, part.amplitude, part.time))
            else:
                keep.append(part)
        if not changed:
            regular.append(signal)  # nothing taken out: the signal as given
        elif not keep:
            regular.append(Zero())
        else:
            regular.append(keep[0] if len(keep) == 1 else SumSignal(tuple(keep)))
    return regular, events


def _require_no_feedthrough(system: DelaySystem, i: int, impulse: Impulse) -> None:
    name = system.inputs[i]
    into = [label for label, M in (("outputs (D11)", system.D11), ("delay channels (D21)", system.D21))
            if M.size and np.any(M[:, i] != 0)]
    if into:
        raise ParameterError(invalid(
            f"inputs[{name!r}]", impulse.describe(),
            f"is an impulse on input {name!r}, which feeds through into the {' and the '.join(into)}: "
            "the signal there would hold the Dirac itself, which no grid represents",
            f"put the impulse on an input without feedthrough (a column of B1 only), or use a "
            f"Step or a narrow pulse on {name!r}"))
