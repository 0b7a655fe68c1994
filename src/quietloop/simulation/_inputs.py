"""How the external inputs enter the steps of a run.

:func:`input_signals` reads a system's inputs as signals; :func:`plan_inputs` decides, once
for every system with the same inputs, which are integrated exactly through their linear
generators and which are interpolated (cubic) through their grid samples
(:class:`InputPlan`); :func:`input_forcing` turns the plan into each step's propagator and
input contribution.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._errors import ParameterError, invalid
from .._model import Signal, as_signal
from .._systems import DelaySystem, polynomial_input_integrals, stencil_weights

__all__ = ["InputPlan", "input_forcing", "input_signals", "plan_inputs"]

_MAX_EXO_STATES = 256
_CACHE_EXO_VALUES = 8_000_000
_EXO_CHUNK = 16384


def input_signals(system: DelaySystem, inputs: Mapping[str, Any] | None) -> list[Signal]:
    """The system's inputs as Signals, in ``system.inputs`` order (missing ones are zero).

    Parameters
    ----------
    system : DelaySystem
    inputs : mapping of str to signal-like, optional

    Returns
    -------
    list of Signal

    Raises
    ------
    ParameterError
        For a name that is not an input of ``system``.
    """
    inputs = dict(inputs or {})
    unknown = [k for k in inputs if k not in system.inputs]
    if unknown:
        raise ParameterError(
            invalid("inputs", unknown, f"are not inputs of {system.name!r}",
                    f"use names among {list(system.inputs)}")
        )
    return [as_signal(inputs.get(name)) for name in system.inputs]


@dataclass(frozen=True)
class InputPlan:
    """How the external inputs enter the steps; shared by every system with the same inputs.

    Attributes
    ----------
    t : ndarray, shape (N + 1,)
        Grid.
    U : ndarray, shape (N + 1, m)
        Input values at the grid points.
    exact_idx : list of int
        Inputs integrated exactly through their generators.
    sampled_idx : list of int
        Nonzero inputs interpolated (cubic) through their samples.
    Ae : ndarray, shape (ne, ne)
        Block-diagonal generator of the exact inputs.
    Cu : ndarray, shape (len(exact_idx), ne)
        Their output maps.
    blocks : list
        The generators, for evaluating their states on the grid.
    how : dict of str to str
        What each input got, for the result's metadata.
    """

    t: np.ndarray
    U: np.ndarray
    exact_idx: list[int]
    sampled_idx: list[int]
    Ae: np.ndarray
    Cu: np.ndarray
    blocks: list[Any]
    how: dict[str, str]
    cached_states: np.ndarray | None = None

    def exo_states(self, start: int, stop: int) -> np.ndarray:
        """Generator states at grid points ``start..stop-1``."""
        if self.cached_states is not None:
            return self.cached_states[start:stop]
        return np.hstack([b.states(self.t[start:stop]) for b in self.blocks])


def plan_inputs(
    system: DelaySystem, signals: list[Signal], t: np.ndarray, exact_inputs: bool | None,
    cache: bool = False,
) -> InputPlan:
    """Decide, once, how each input is integrated and sample it on the grid.

    Parameters
    ----------
    system : DelaySystem
        The system the inputs drive.
    signals : list of Signal
        Its inputs, in ``system.inputs`` order (:func:`input_signals`).
    t : numpy.ndarray
        The grid.
    exact_inputs : bool or None
        Integrate the inputs that have a generator exactly; None: when the generators have
        at most 256 states in all.
    cache : bool, optional
        Keep the generators' states on the grid (when they are few enough), for runs that
        share the plan.

    Returns
    -------
    InputPlan

    Raises
    ------
    ParameterError
        If a sampled input has fewer than 3 steps to be interpolated on.
    """
    U = np.column_stack([s(t) for s in signals]) if signals else np.zeros((t.size, 0))
    exos = [s.exosystem() for s in signals]
    n_exo = sum(e.A.shape[0] for e in exos if e is not None)
    use_exact = exact_inputs if exact_inputs is not None else n_exo <= _MAX_EXO_STATES
    exact_idx = [i for i, e in enumerate(exos) if use_exact and e is not None and e.A.shape[0]]
    sampled_idx = [i for i in range(len(signals)) if i not in exact_idx and np.any(U[:, i])]
    how = {name: "exact (generator)" if i in exact_idx else (
        "cubic interpolation" if i in sampled_idx else "zero")
        for i, name in enumerate(system.inputs)}
    blocks = [exos[i] for i in exact_idx]
    ne = sum(b.A.shape[0] for b in blocks)
    Ae = np.zeros((ne, ne))
    Cu = np.zeros((len(exact_idx), ne))
    r = 0
    for row, b in enumerate(blocks):
        d = b.A.shape[0]
        Ae[r: r + d, r: r + d] = b.A
        Cu[row, r: r + d] = b.C
        r += d
    if sampled_idx and t.size < 4:
        raise ParameterError(invalid("t_final", float(t[-1]), "gives fewer than 3 steps",
                                     "lengthen the run or reduce dt"))
    plan = InputPlan(t, U, exact_idx, sampled_idx, Ae, Cu, blocks, how)
    if cache and blocks and t.size * ne <= _CACHE_EXO_VALUES:
        plan = replace(plan, cached_states=plan.exo_states(0, t.size))
    return plan


def input_forcing(
    system: DelaySystem, plan: InputPlan, dt: float
) -> tuple[np.ndarray | None, np.ndarray]:
    """Propagator Phi (None when no generator input needs its own) and input contribution F (N, n).

    Parameters
    ----------
    system : DelaySystem
        The system the inputs drive.
    plan : InputPlan
        How each input enters the steps (:func:`plan_inputs`).
    dt : float
        The step.

    Returns
    -------
    (numpy.ndarray or None, numpy.ndarray)
        ``Phi`` (n, n) and ``F`` (N, n), the inputs' part of each step.
    """
    n, N = system.n_states, plan.t.size - 1
    A, B1 = system.A, system.B1
    F = np.zeros((N, n))
    Phi = None  # unless generators augment A, the caller takes it from the delay stencils
    if plan.exact_idx:
        ne = plan.Ae.shape[0]
        Aaug = np.zeros((n + ne, n + ne))
        Aaug[:n, :n] = A
        Aaug[:n, n:] = B1[:, plan.exact_idx] @ plan.Cu
        Aaug[n:, n:] = plan.Ae
        Phi_aug, _ = polynomial_input_integrals(Aaug, np.zeros((n + ne, 1)), dt, 0)
        Phi, Phi_xe = Phi_aug[:n, :n], Phi_aug[:n, n:]
        for start in range(0, N, _EXO_CHUNK):
            stop = min(N, start + _EXO_CHUNK)
            F[start:stop] += plan.exo_states(start, stop) @ Phi_xe.T
    if plan.sampled_idx:
        Bs = B1[:, plan.sampled_idx]
        Us = plan.U[:, plan.sampled_idx]
        k = np.arange(N)
        offset = np.where(k == 0, 0, np.where(k == N - 1, -2, -1))
        offsets = (0, -1, -2)
        _, weights = stencil_weights(A, Bs, dt, [np.arange(o, o + 4) for o in offsets])
        for off, W in zip(offsets, weights, strict=True):
            sel = k[offset == off]
            for j in range(4):
                F[sel] += Us[sel + off + j] @ W[j].T
    return Phi, F
