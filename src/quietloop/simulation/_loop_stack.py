"""Stacks of closed loops of one shape, and what the split path computes over a whole stack.

:class:`LoopStack` holds the loops' matrices along a first axis; :class:`ForcedStack` their
forced responses to the input tones (:func:`forced_stack`, with the resonance test per plant);
:func:`history_forcing_stack` the exact contribution of the remainder's initial function over
the first steps; :class:`StackOutputs` the saved samples of a stack of split runs
(:func:`~quietloop.simulation._stack.split_stack`). :func:`real_product` and
:func:`take_rows` are the operations on stacks that keep a plant's numbers independent of the
other plants of its stack.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._systems import polynomial_input_integrals, tone_integrals
from ._kernel import tone_sum
from ._split import _RESONANCE, ForcedResponse, forced_phasors
from ._weights import LoopSteps

__all__ = ["ForcedStack", "LoopStack", "StackOutputs", "forced_stack", "history_forcing_stack",
           "real_product", "take_rows"]

_MATRICES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21")


@dataclass(frozen=True)
class LoopStack:
    """Closed loops of one shape, their matrices stacked along a first axis of length P.

    :meth:`member` gives one of them as the same kind of object with the stack axis
    dropped: a light holder of what the simulator's inner steps read, without building a
    :class:`~quietloop._systems._systems.DelaySystem`.

    Attributes
    ----------
    A, B1, B2, C1, C2, D11, D12, D21 : ndarray, shape (P, ., .)
        The loops' matrices (see :class:`~quietloop._systems._systems.DelaySystem`); (., .) for a member.
    tau : ndarray, shape (q,)
        The delays, shared.
    inputs, outputs : tuple of str
        Names of the inputs and outputs (for the direct path's input plan), shared.
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    tau: np.ndarray
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    @classmethod
    def of(cls, systems: list[Any]) -> LoopStack:
        """Stack loops given one by one (objects with the matrices and ``tau``)."""
        if len(systems) == 1:  # a single run: views with a stack axis, no copies
            mats = {k: np.asarray(getattr(systems[0], k), dtype=float)[None] for k in _MATRICES}
        else:
            mats = {k: np.stack([np.asarray(getattr(s, k), dtype=float) for s in systems])
                    for k in _MATRICES}
        first = systems[0]
        return cls(**mats, tau=np.asarray(first.tau, dtype=float),
                   inputs=tuple(getattr(first, "inputs", ())),
                   outputs=tuple(getattr(first, "outputs", ())))

    def __len__(self) -> int:
        return self.A.shape[0]

    @property
    def n_states(self) -> int:
        """States per loop."""
        return self.A.shape[-1]

    @property
    def n_inputs(self) -> int:
        """Inputs per loop."""
        return self.B1.shape[-1]

    @property
    def n_delays(self) -> int:
        """Delay channels."""
        return self.tau.size

    def take(self, sel: np.ndarray) -> LoopStack:
        """The loops at indices ``sel``."""
        return LoopStack(**{k: getattr(self, k)[sel] for k in _MATRICES}, tau=self.tau,
                         inputs=self.inputs, outputs=self.outputs)

    def member(self, p: int) -> LoopStack:
        """Loop ``p`` alone: its matrices without the stack axis."""
        return LoopStack(**{k: getattr(self, k)[p] for k in _MATRICES}, tau=self.tau,
                         inputs=self.inputs, outputs=self.outputs)


@dataclass(frozen=True)
class ForcedStack:
    """Forced responses of a stack, ``x_p = Re sum_k X[p, k] e^{j w_k t}``.

    Attributes
    ----------
    omegas : ndarray, shape (k,)
    X : ndarray, shape (P, k, n), complex
    S : ndarray, shape (P, k, q), complex
        Phasors of ``s_p = C2 x_p + D21 u``.
    U : ndarray, shape (k, m), complex
        Input phasors (shared).
    ratio : ndarray, shape (P,)
        Each plant's smallest amplification ratio (the resonance test's figure; 0 where
        ``M(j w)`` is singular).
    """

    omegas: np.ndarray
    X: np.ndarray
    S: np.ndarray
    U: np.ndarray
    ratio: np.ndarray

    @property
    def split_ok(self) -> np.ndarray:
        """Plants on which the split path applies (no input frequency near a root)."""
        return self.ratio >= _RESONANCE

    def member(self, p: int) -> ForcedResponse:
        """Plant ``p``'s forced response."""
        return ForcedResponse(self.omegas, self.X[p], self.S[p], self.U, float(self.ratio[p]))

    def take(self, sel: np.ndarray) -> ForcedStack:
        """The plants at indices ``sel``."""
        return ForcedStack(self.omegas, self.X[sel], self.S[sel], self.U, self.ratio[sel])

    @classmethod
    def of(cls, forced: ForcedResponse) -> ForcedStack:
        """A stack of one forced response."""
        return cls(forced.omegas, forced.X[None], forced.S[None], forced.U,
                   np.array([forced.conditioning]))


def forced_stack(stack: LoopStack, omegas: np.ndarray, U: np.ndarray) -> ForcedStack:
    """Forced responses of every loop of ``stack`` to the tones ``(omegas, U)``
    (:func:`~quietloop.simulation._split.forced_phasors`; ``ratio`` is each plant's worst tone)."""
    X, S, ratio = forced_phasors(stack.A, stack.B1, stack.B2, stack.C2, stack.D21, stack.tau,
                                 omegas, U)
    return ForcedStack(np.asarray(omegas, dtype=float), X, S, U,
                       np.min(ratio, axis=1, initial=np.inf))


def history_forcing_stack(stack: LoopStack, forced: ForcedStack, hist: np.ndarray, dt: float,
                          m: np.ndarray, N: int, steps: LoopSteps) -> np.ndarray:
    """Exact contribution of the remainder's initial function over each of the first steps.

    Row ``[p, k]`` is ``int_0^dt e^{A (dt - s)} sum_c B2[:, c] phi_h,c(t_k + s - tau_c) ds`` for
    the channels with ``k < m_c`` (their delayed argument is still negative), zero after: the
    constant part of ``phi_h`` by the step integral ``Psi_0``, its tones by
    :func:`~quietloop._systems._exponentials.tone_integrals` (a resolvent, or where that would lose
    accuracy one complex exponential of ``[[A dt, B2 dt, ...], [0, j w_1 dt I, ...], ...]``).
    Shape (P, N, n).
    """
    P, n, q = len(stack), stack.n_states, stack.n_delays
    F = np.zeros((P, N, n))
    kmax = min(int(m.max()), N)
    ks = np.arange(kmax) * dt
    if np.any(hist):
        _, Psi = polynomial_input_integrals(stack.A, stack.B2, dt, 0)
        for c in range(q):
            F[:, : min(m[c], N)] += (Psi[0][:, :, c] * hist[c])[:, None, :]
    k = forced.omegas.size
    if k == 0:
        return F

    def build() -> np.ndarray:
        W = tone_integrals(stack.A, stack.B2, steps.E[:, :n, :n], dt, forced.omegas)  # (P, k, n, q)
        return np.ascontiguousarray(np.moveaxis(W, 3, 0))  # (q, P, k, n)

    W = steps.forcing(forced.omegas.tobytes(), build)
    phase = np.exp(1j * np.outer(ks, forced.omegas))  # (kmax, k)
    shift = -forced.S * np.exp(-1j * np.outer(forced.omegas, stack.tau))[None]  # (P, k, q)
    for c in range(q):
        kc = min(int(m[c]), N)
        real_product(phase[:kc], W[c] * shift[:, :, c, None], F[:, :kc])
    return F


@dataclass(frozen=True)
class StackOutputs:
    """Saved samples of a stack of split runs.

    Attributes
    ----------
    idx : ndarray, shape (T,)
        Fine grid indices of the saved points (every ``save_every``-th, from ``t_from``).
    X : ndarray, shape (P, T, n)
        States; rows past a plant's ``n_saved`` are NaN.
    V : ndarray, shape (P, T, q)
        Delayed signals, likewise.
    U : ndarray, shape (T, m)
        Inputs (shared).
    status, k_end, n_saved, M : ndarray of int, shape (P,)
        Kernel status, last fine index reached, saved rows and the coarse factor
        (1: the fine step throughout).
    t_switch : ndarray, shape (P,)
        Start of each plant's coarse phase (its horizon when there is none).
    """

    idx: np.ndarray
    X: np.ndarray
    V: np.ndarray
    U: np.ndarray
    status: np.ndarray
    k_end: np.ndarray
    n_saved: np.ndarray
    M: np.ndarray
    t_switch: np.ndarray


def real_product(E: np.ndarray, Z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``out + Re(E @ Z[p])`` for every p: E (T, k) complex, Z (P, k, c) complex -> (P, T, c).

    Summed tone by tone in a fixed order (:func:`~quietloop.simulation._kernel.tone_sum`),
    not by a matrix product whose blocking (and so its rounding) would depend on how
    many plants share the stack: a plant's numbers are the same in any task.

    Parameters
    ----------
    E : numpy.ndarray, shape (T, k), complex
        The tones' phases at the points.
    Z : numpy.ndarray, shape (P, k, c), complex
        Each plant's phasors.
    out : numpy.ndarray, shape (P, T, c), optional
        Added to (zeros when omitted).

    Returns
    -------
    numpy.ndarray, shape (P, T, c)
        ``out``.
    """
    P, _, c = Z.shape
    if out is None:
        out = np.zeros((P, E.shape[0], c))
    tone_sum(np.ascontiguousarray(E.real), np.ascontiguousarray(E.imag),
             np.ascontiguousarray(Z.real), np.ascontiguousarray(Z.imag), out)
    return out


def take_rows(a: np.ndarray, rows: np.ndarray, axis: int = 0) -> np.ndarray:
    """``a`` at the sorted, distinct indices ``rows`` along ``axis``, without a copy when they
    are all of them (in order)."""
    if rows.size == a.shape[axis] and (rows.size == 0 or (rows[0] == 0 and rows[-1] == rows.size - 1)):
        return a
    return np.take(a, rows, axis=axis)
